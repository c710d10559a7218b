"""Reproduce the paper's CartPole and Acrobot results with the reference baselines.

    python scripts/reproduce_baselines.py --workers 2            # all of the sweep
    python scripts/reproduce_baselines.py --envs CartPole --seeds 0 1 2 3 4
    python scripts/reproduce_baselines.py --summary-only         # re-tabulate
    python scripts/reproduce_baselines.py --batched --seeds $(seq 0 19)   # 20 seeds a group

Resumable: a finished run (``summary.json``) is skipped, an interrupted one resumes
from its ``checkpoint.pt``. Runs go to ``baselines/results/<env>/<agent>/seed<N>/``
(``weights.pt``, ``eval.json``, ``summary.json``, ``episodes.jsonl.gz``); the checkpoint
(replay buffer included) is deleted once a run is finished. After every finished run
``baselines/results/summary.json`` and ``summary.md`` are rewritten.

Settings: the paper's (``baselines/configs``) except the budget, counted in env steps
(the paper trained 500k *decisions*, 750k on LunarLander), and the epsilon decay
shortened to fit it; see ``PROFILES``. LunarLander (3 seeds: ``--envs LunarLander
--seeds 0 1 2``) runs the paper's 750k, as env steps, with its epsilon decay. Each run
uses one torch thread; ``--workers`` processes run at once. ``--batched`` trains the
seeds of each task and agent as one group (``baselines/batched.py``; one job, one core
each), and ``--executor ray`` spreads the jobs -- runs or groups -- over a Ray cluster.
"""

from __future__ import annotations

import argparse
import dataclasses
import gzip
import json
import os
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

RESULTS = ROOT / "baselines" / "results"

# One BLAS/OpenMP thread per worker process (inherited by the spawned workers):
# threaded BLAS on oversubscribed cores is many times slower.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

#: Per task: env id, budget (env steps) and overrides of the paper's DQN settings.
PROFILES: dict[str, dict[str, Any]] = {
    "CartPole": {
        "env_id": "ACNOMDP-CartPole-v0",
        "total_env_steps": 200_000,
        "dqn": {"eps_decay_steps": 60_000},
    },
    "Acrobot": {
        "env_id": "ACNOMDP-Acrobot-v0",
        "total_env_steps": 150_000,
        "dqn": {"eps_decay_steps": 50_000},
    },
    # The cartpole-sticky track (docs/TRACKS.md): sticky controls p = 0.1, c = 2.0.
    "CartPoleSticky": {
        "env_id": "ACNOMDP-CartPole-v0",
        "track": "cartpole-sticky",
        "total_env_steps": 200_000,
        "dqn": {"eps_decay_steps": 60_000},
    },
    # The tabular regret tracks (one-hot observations; the CartPole network settings).
    "TabFrozenLake4x4": {
        "env_id": "ACNOMDP-FrozenLake4x4-v0",
        "total_env_steps": 100_000,
        "dqn": {"eps_decay_steps": 50_000},
    },
    "TabFrozenLake8x8": {
        "env_id": "ACNOMDP-FrozenLake8x8-v0",
        "total_env_steps": 150_000,
        "dqn": {"eps_decay_steps": 75_000},
    },
    "TabCliffWalking": {
        "env_id": "ACNOMDP-CliffWalking-v0",
        "total_env_steps": 150_000,
        "dqn": {"eps_decay_steps": 75_000},
    },
    "TabTrapChain": {
        "env_id": "ACNOMDP-TrapChain-v0",
        "total_env_steps": 50_000,
        "dqn": {"eps_decay_steps": 25_000},
    },
    "LunarLander": {
        "env_id": "ACNOMDP-LunarLander-v0",
        "total_env_steps": 750_000,
        "dqn": {},  # the paper's budget (750k, here env steps) and epsilon decay (569.5k)
    },
    # The lunarlander-wind-defer track (docs/TRACKS.md): LunarLander's wind and
    # turbulence, the extrinsic reward of unmeasured steps deferred; the paper's budget.
    # ``track``: the env settings are read from the track file (one source of truth).
    "LunarLanderWindDefer": {
        "env_id": "ACNOMDP-LunarLander-v0",
        "track": "lunarlander-wind-defer",
        "total_env_steps": 750_000,
        "dqn": {},
    },
    # Its successor, lunarlander-wind-defer-v2 (docs/TRACKS.md, issue #25): the same env
    # with a dearer measurement; the paper's budget.
    "LunarLanderWindDeferV2": {
        "env_id": "ACNOMDP-LunarLander-v0",
        "track": "lunarlander-wind-defer-v2",
        "total_env_steps": 750_000,
        "dqn": {},
    },
    # The sensor tracks (docs/sensors.md): the agents choose the sensor too (OSMBOA
    # through its flattened action, DMSOA's Q_c over (control, sensor) pairs); the
    # budgets and schedules of the task each track is built on.
    "CartPoleSensors": {
        "env_id": "ACNOMDP-CartPole-v0",
        "track": "cartpole-sensors",
        "total_env_steps": 200_000,
        "dqn": {"eps_decay_steps": 60_000},
    },
    "LunarLanderSensors": {
        "env_id": "ACNOMDP-LunarLander-v0",
        "track": "lunarlander-sensors",
        "total_env_steps": 750_000,
        "dqn": {},
    },
}

#: Tracks whose profile is ready but whose baselines are not published yet (no
#: ``baselines/results/<profile>/``); ``tests/test_scripts.py`` requires published runs of
#: every other track profile and checks the env of every published run.
UNTRAINED_TRACKS = frozenset({"lunarlander-wind-defer-v2"})

#: Greedy validation (seeds disjoint from training and evaluation) every ``interval``
#: env steps and at the end; the best-validated weights are published as ``best.pt``.
VALIDATION = {"interval": 10_000, "episodes": 10}

#: The paper's numbers (its tables) and the targets set for these runs.
TARGETS: dict[tuple[str, str], dict[str, Any]] = {
    ("CartPole", "dmsoa"): {"length": ">=195", "ratio": ">=1.27", "costed": ">=210"},
    ("CartPole", "osmboa"): {"length": ">=190", "ratio": ">=0.37"},
    ("Acrobot", "dmsoa"): {"costed": ">=-85", "length": "<=90"},
    ("Acrobot", "osmboa"): {"costed": ">=-112"},
}


def profile_env_kwargs(profile: dict[str, Any]) -> dict[str, Any]:
    """The env settings a profile trains on: its track's (``track``) or its own."""
    if "track" in profile:
        from leaderboard.tracks import load_track

        track = load_track(profile["track"])
        if track.env_id != profile["env_id"]:
            raise ValueError(f"profile env_id {profile['env_id']!r} != track's {track.env_id!r}")
        return dict(track.env_kwargs)
    return dict(profile.get("env_kwargs", {}))


def run_dir(task: str, agent: str, seed: int, results: Path = RESULTS) -> Path:
    """``<results>/<env>/<agent>/seed<N>`` (default ``baselines/results``)."""
    return results / task / agent / f"seed{seed}"


def _configs(
    task: str,
    agent: str,
    seed: int,
    out: Path,
    total_env_steps: int | None,
    env_overrides: dict[str, Any] | None = None,
) -> tuple[Any, Any]:
    """The ``RunConfig`` and ``DQNConfig`` of one run of ``task`` (see ``PROFILES``);
    ``env_overrides`` replace env settings of the profile (e.g. ``{"cost": 3.0}``)."""
    from baselines.config import apply_overrides
    from baselines.configs import get_config

    profile = PROFILES[task]
    run, dqn = get_config(profile["env_id"], agent)  # type: ignore[arg-type]
    run = dataclasses.replace(
        run,
        seed=seed,
        total_env_steps=total_env_steps or profile["total_env_steps"],
        out_dir=str(out),
        env_kwargs={**run.env_kwargs, **profile_env_kwargs(profile), **(env_overrides or {})},
        progress=False,
        checkpoint_interval=20_000,
        validation_interval=VALIDATION["interval"],
        validation_episodes=VALIDATION["episodes"],
    )
    dqn = apply_overrides(dqn, {k: str(v) for k, v in profile["dqn"].items()})
    return run, dqn


def _pack(out: Path) -> None:
    """A finished run's folder as published: episodes gzipped, no checkpoint."""
    log = out / "episodes.jsonl"
    with log.open("rb") as src, gzip.open(out / "episodes.jsonl.gz", "wb") as dst:
        shutil.copyfileobj(src, dst)
    log.unlink()
    (out / "checkpoint.pt").unlink(missing_ok=True)


def run_one(
    task: str,
    agent: str,
    seed: int,
    results: Path = RESULTS,
    total_env_steps: int | None = None,
) -> dict[str, Any]:
    """Train (or resume) one run in this process; returns its summary.

    ``total_env_steps`` overrides the task's budget (smoke runs and tests only).
    """
    import torch

    from baselines.train import Trainer

    torch.set_num_threads(1)
    out = run_dir(task, agent, seed, results)
    if (out / "summary.json").exists():
        done: dict[str, Any] = json.loads((out / "summary.json").read_text())
        return done
    run, dqn = _configs(task, agent, seed, out, total_env_steps)
    trainer = Trainer(run, dqn)
    summary = trainer.train(resume=trainer.checkpoint_path.exists())
    _pack(out)
    return summary


def run_group(
    task: str,
    agent: str,
    seeds: tuple[int, ...],
    results: Path = RESULTS,
    total_env_steps: int | None = None,
    env_overrides: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """Train (or resume) the runs ``seeds`` of one task and agent in one batched group
    (``baselines/batched.py``: their networks updated together); their summaries.

    The folders are those :func:`run_one` writes. Finished seeds are skipped. A seed's
    run is statistically, not bitwise, the run :func:`run_one` trains (docs/BATCHED.md).
    ``env_overrides`` replace env settings of the task's profile (the cost sweep's ``c``).
    """
    import torch

    from baselines.batched import BatchedTrainer

    torch.set_num_threads(1)
    todo = [s for s in seeds if not (run_dir(task, agent, s, results) / "summary.json").exists()]
    if todo:
        root = run_dir(task, agent, 0, results).parent
        run, dqn = _configs(task, agent, 0, root, total_env_steps, env_overrides)
        BatchedTrainer(run, dqn, todo).train(resume=True)
        for s in todo:
            _pack(run_dir(task, agent, s, results))
    return [
        json.loads((run_dir(task, agent, s, results) / "summary.json").read_text()) for s in seeds
    ]


def _check(value: float, target: str) -> bool:
    bound = float(target[2:])
    return value >= bound if target.startswith(">=") else value <= bound


#: Per-run statistics tabulated: (summary.json key, short name).
STATS = (
    ("mean_length", "length"),
    ("mean_costed_return", "costed"),
    ("unmeasured_per_measured", "ratio"),
    ("mean_decisions", "decisions"),
    ("success_rate", "success"),
)
#: The policies compared: summary.json key -> label in the table.
POLICIES = {"eval_best": "best-validated", "eval": "final"}


def _aggregate(summaries: list[dict[str, Any]], source: str) -> dict[str, float]:
    import numpy as np

    out: dict[str, float] = {}
    for key, short in STATS:
        values = [s[source][key] for s in summaries if key in s.get(source, {})]
        if len(values) == len(summaries):
            out[short] = float(np.mean(values))
            out[f"{short}_std"] = float(np.std(values))
    return out


def tabulate(results: Path = RESULTS) -> dict[str, Any]:
    """Aggregate every finished run into ``summary.json`` and ``summary.md``."""
    import numpy as np

    rows = []
    for task in PROFILES:
        for agent in ("dmsoa", "osmboa"):
            runs = sorted((results / task / agent).glob("seed*/summary.json"))
            if not runs:
                continue
            summaries = [json.loads(p.read_text()) for p in runs]
            train = _aggregate(summaries, "train_last_10pct")
            for source, label in POLICIES.items():
                if not all(source in s for s in summaries):
                    continue
                row: dict[str, Any] = {
                    "task": task,
                    "agent": agent,
                    "policy": label,
                    "seeds": len(summaries),
                    "env_steps": int(np.mean([s["env_steps"] for s in summaries])),
                    "eval": _aggregate(summaries, source),
                    "train_last_10pct": train,
                    "env_steps_per_second": float(
                        np.mean([s["env_steps_per_second"] for s in summaries])
                    ),
                }
                if source == "eval_best":
                    row["best_env_steps"] = [s["best_env_steps"] for s in summaries]
                row["targets"] = {
                    short: {
                        "target": target,
                        "eval": _check(row["eval"][short], target),
                        "train": _check(train[short], target),
                    }
                    for short, target in TARGETS.get((task, agent), {}).items()
                }
                rows.append(row)
    results.mkdir(parents=True, exist_ok=True)
    (results / "summary.json").write_text(json.dumps(rows, indent=1))
    lines = [
        "# Reference baselines: measured results",
        "",
        "Greedy evaluation (20 episodes per seed, seeds disjoint from training and from",
        "validation) of two policies per run: *best-validated* (`best.pt`: the weights with",
        f"the best greedy costed return on {VALIDATION['episodes']} validation episodes, "
        f"checked every {VALIDATION['interval']:,} env",
        "steps and at the end) and *final* (`weights.pt`). In brackets: the training episodes",
        "of the last 10% of the budget (epsilon 0.01; what the paper's curves show). Mean +-",
        "std over seeds. Ratio = unmeasured : measured env steps (the paper's 1:x). Success:",
        "balanced to the limit, swung up, landed (`baselines/outcomes.py`). Generated by",
        "`scripts/reproduce_baselines.py`.",
        "",
        "| task | agent | policy | seeds | env steps | length | costed return | ratio 1:x | "
        "decisions/ep | success | targets met (eval) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:

        def cell(short: str, r: dict[str, Any] = r) -> str:
            if short not in r["eval"]:
                return ""
            return (
                f"{r['eval'][short]:.2f} +- {r['eval'][f'{short}_std']:.2f} "
                f"[{r['train_last_10pct'].get(short, float('nan')):.2f}]"
            )

        met = ", ".join(
            f"{k} {v['target']}: {'yes' if v['eval'] else 'NO'}" for k, v in r["targets"].items()
        )
        lines.append(
            f"| {r['task']} | {r['agent']} | {r['policy']} | {r['seeds']} | "
            f"{r['env_steps']:,} | {cell('length')} | {cell('costed')} | {cell('ratio')} | "
            f"{cell('decisions')} | {cell('success')} | {met} |"
        )
    (results / "summary.md").write_text("\n".join(lines) + "\n")
    return {"rows": rows}


def _ray_map(
    jobs: list[tuple[Any, ...]],
    address: str | None,
    results: Path = RESULTS,
    total_env_steps: int | None = None,
    fn: Any = run_one,
) -> None:
    """Run ``jobs`` as Ray tasks (``pip install ray``); same function, same outputs."""
    import ray

    if not ray.is_initialized():
        ray.init(address=address)
    remote = ray.remote(num_cpus=1)(fn)
    pending = {remote.remote(*job, results, total_env_steps): job for job in jobs}
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        job = pending.pop(done[0])
        ray.get(done[0])
        print(f"done {job}", flush=True)
        tabulate(results)


def main(argv: list[str] | None = None) -> None:
    """CLI."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--envs", nargs="+", default=["CartPole", "Acrobot"])
    parser.add_argument("--agents", nargs="+", default=["dmsoa", "osmboa"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    parser.add_argument("--workers", type=int, default=1, help="parallel processes")
    parser.add_argument(
        "--batched",
        action="store_true",
        help="train the seeds of each task and agent as one batched group (one job each)",
    )
    parser.add_argument("--executor", choices=["local", "ray"], default="local")
    parser.add_argument("--ray-address", default=None, help="e.g. 'auto' for a cluster")
    parser.add_argument("--summary-only", action="store_true")
    parser.add_argument("--results-dir", type=Path, default=RESULTS)
    parser.add_argument(
        "--total-env-steps", type=int, default=None, help="override the budget (smoke runs)"
    )
    args = parser.parse_args(argv)
    results: Path = args.results_dir
    if args.summary_only:
        tabulate(results)
        print((results / "summary.md").read_text())
        return
    t0 = time.time()
    if args.batched:
        groups = [(t, a, tuple(args.seeds)) for t in args.envs for a in args.agents]
        if args.executor == "ray":
            _ray_map(groups, args.ray_address, results, args.total_env_steps, run_group)
        else:
            import multiprocessing as mp

            ctx = mp.get_context("spawn")
            with ProcessPoolExecutor(args.workers, mp_context=ctx) as pool:
                pending = {
                    pool.submit(run_group, *g, results, args.total_env_steps): g for g in groups
                }
                for finished in as_completed(pending):
                    finished.result()
                    print(f"[{time.time() - t0:7.0f}s] done {pending[finished]}", flush=True)
                    tabulate(results)
        print((results / "summary.md").read_text())
        return
    jobs = [(t, a, s) for t in args.envs for a in args.agents for s in args.seeds]
    if args.executor == "ray":
        _ray_map(jobs, args.ray_address, results, args.total_env_steps)
    else:
        import multiprocessing as mp

        ctx = mp.get_context("spawn")
        with ProcessPoolExecutor(args.workers, mp_context=ctx) as pool:
            futures = {
                pool.submit(run_one, *job, results, args.total_env_steps): job for job in jobs
            }
            for future in as_completed(futures):
                summary = future.result()
                ev = summary["eval"]
                print(
                    f"[{time.time() - t0:7.0f}s] {futures[future]}: length "
                    f"{ev['mean_length']:.1f} costed {ev['mean_costed_return']:.1f} ratio "
                    f"1:{ev['unmeasured_per_measured']:.2f} "
                    f"({summary['env_steps_per_second']:.0f} env steps/s)",
                    flush=True,
                )
                tabulate(results)
    print((results / "summary.md").read_text())


if __name__ == "__main__":
    main()
