"""Batched and sequential runs of the same seeds, compared statistically.

    python scripts/batched_equivalence.py                   # 20 seeds x 6,000 env steps
    python scripts/batched_equivalence.py --seeds 10 --env-steps 20000

Trains seeds ``0..N-1`` of DMSOA (``--agent``) on ACNOMDP-CartPole-v0 twice: once with
:class:`~baselines.batched.BatchedTrainer` (all seeds in one group) and once with the
single :class:`~baselines.train.Trainer`, one seed after the other. Learning starts
after 1/6 of the budget and epsilon decays over half of it; there is no validation,
and the final weights get ``--eval-episodes`` greedy episodes. For each run it takes
three numbers:

* the mean costed return of its training episodes in the last quarter of the budget;
* the mean costed return of its greedy evaluation;
* the unmeasured : measured ratio of that evaluation.

For each number it compares the batched runs with the sequential runs using a
two-sided Mann-Whitney U test and a two-sample Kolmogorov-Smirnov test (scipy).

Runs go to ``runs/batched_equivalence/<agent>/{batched,single}/seed<N>``. A finished
single run (with its ``summary.json``) is skipped, and a batched group that finished
is reused, so a rerun only trains what is missing. The comparison is printed and
written to ``runs/batched_equivalence/<agent>/comparison.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

from baselines.batched import BatchedTrainer  # noqa: E402
from baselines.config import apply_overrides  # noqa: E402
from baselines.configs import get_config  # noqa: E402
from baselines.train import Trainer  # noqa: E402


def _late_return(run_dir: Path, after: float) -> float:
    rows = [json.loads(line) for line in (run_dir / "episodes.jsonl").read_text().splitlines()]
    return float(np.mean([r["costed_return"] for r in rows if r["env_steps"] > after]))


def _numbers(run_dir: Path, env_steps: int) -> dict[str, float]:
    summary = json.loads((run_dir / "summary.json").read_text())
    return {
        "late_training_return": _late_return(run_dir, 0.75 * env_steps),
        "eval_return": float(summary["eval"]["mean_costed_return"]),
        "eval_ratio": float(summary["eval"]["unmeasured_per_measured"]),
    }


def main(argv: list[str] | None = None) -> None:
    """Command line: see the module docstring."""
    from scipy.stats import ks_2samp, mannwhitneyu  # type: ignore[import-untyped]

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent", default="dmsoa", choices=["dmsoa", "osmboa"])
    parser.add_argument("--seeds", type=int, default=20, help="seeds each way (default 20)")
    parser.add_argument("--env-steps", type=int, default=6_000, help="per run (default 6000)")
    parser.add_argument("--eval-episodes", type=int, default=5, help="greedy, per run (5)")
    args = parser.parse_args(argv)
    root = Path("runs") / "batched_equivalence" / args.agent
    run, dqn = get_config("ACNOMDP-CartPole-v0", args.agent)  # type: ignore[arg-type]
    run = dataclasses.replace(
        run,
        total_env_steps=args.env_steps,
        eval_episodes=args.eval_episodes,
        validation_interval=0,
        progress=False,
    )
    dqn = apply_overrides(
        dqn,
        {
            "learning_starts": str(args.env_steps // 6),
            "eps_decay_steps": str(args.env_steps // 2),
        },
    )
    seeds = list(range(args.seeds))
    batched_root = root / "batched"
    if not all((batched_root / f"seed{s}" / "summary.json").exists() for s in seeds):
        group = BatchedTrainer(dataclasses.replace(run, out_dir=str(batched_root)), dqn, seeds)
        group.train(resume=True)
    for s in seeds:
        out = root / "single" / f"seed{s}"
        if not (out / "summary.json").exists():
            trainer = Trainer(dataclasses.replace(run, seed=s, out_dir=str(out)), dqn)
            trainer.train(resume=True)
    batched = [_numbers(batched_root / f"seed{s}", args.env_steps) for s in seeds]
    single = [_numbers(root / "single" / f"seed{s}", args.env_steps) for s in seeds]
    result: dict[str, Any] = {"seeds": len(seeds), "env_steps": args.env_steps, "stats": {}}
    for key in batched[0]:
        a = [row[key] for row in batched]
        b = [row[key] for row in single]
        result["stats"][key] = {
            "batched_mean": float(np.mean(a)),
            "batched_std": float(np.std(a)),
            "single_mean": float(np.mean(b)),
            "single_std": float(np.std(b)),
            "mann_whitney_p": float(mannwhitneyu(a, b).pvalue),
            "ks_p": float(ks_2samp(a, b).pvalue),
        }
        print(key, json.dumps(result["stats"][key]))
    (root / "comparison.json").write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
