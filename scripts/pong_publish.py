"""Publish a training run's state compactly: weights, optimiser, counters, RNG, logs.

    python scripts/pong_publish.py runs/pong/dmsoa_lean_seed0 \\
        baselines/results/Pong/dmsoa/lean_seed0 --env ACNOMDP-Pong-v0 --agent dmsoa --config lean

Reads the run's ``checkpoint.pt`` (the last full checkpoint: replay included) and writes
``<dest>/checkpoint_compact.pt`` -- the same state without the replay, its Adam moments
as bfloat16 (``Trainer.save_checkpoint(replay=False)``) -- and copies the run's logs
(``episodes.jsonl``, ``train.jsonl``, ``validation.jsonl``; the lines up to the
checkpoint). A later session continues with::

    python -m baselines.train --env ACNOMDP-Pong-v0 --agent dmsoa --config lean \\
        --out-dir runs/pong/dmsoa_lean_seed0 \\
        --resume baselines/results/Pong/dmsoa/lean_seed0/checkpoint_compact.pt

which refills the replay for ``learning_starts`` env steps before learning again (so it
is not bitwise the uninterrupted run) and appends to the copied logs.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


def publish(run_dir: Path, dest: Path, env: str, agent: str, config: str) -> dict[str, object]:
    """Write the compact checkpoint and the logs; return what was written."""
    import dataclasses

    from baselines.configs import get_config
    from baselines.train import Trainer

    run, dqn = get_config(env, agent, config)  # type: ignore[arg-type]
    run = dataclasses.replace(run, out_dir=str(run_dir), progress=False)
    trainer = Trainer(run, dqn)
    if not trainer.load_checkpoint():  # also trims the logs to the checkpoint
        raise SystemExit(f"no checkpoint.pt in {run_dir}")
    dest.mkdir(parents=True, exist_ok=True)
    path = dest / "checkpoint_compact.pt"
    trainer.save_checkpoint(path, replay=False)
    copied = []
    for name in ("episodes.jsonl", "train.jsonl", "validation.jsonl"):
        if (run_dir / name).exists():
            (dest / name).write_bytes((run_dir / name).read_bytes())
            copied.append(name)
    return {
        "checkpoint": str(path),
        "bytes": path.stat().st_size,
        "env_steps": trainer.env_steps,
        "episodes": trainer.episodes,
        "updates": next(iter(trainer.agent.values.values())).updates,
        "logs": copied,
    }


def main(argv: list[str] | None = None) -> None:
    """CLI."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0], allow_abbrev=False)
    parser.add_argument("run_dir", type=Path, help="the run's output folder (checkpoint.pt)")
    parser.add_argument("dest", type=Path, help="the folder to publish into")
    parser.add_argument("--env", default="ACNOMDP-Pong-v0", help="(default: ACNOMDP-Pong-v0)")
    parser.add_argument("--agent", choices=["dmsoa", "osmboa"], required=True)
    parser.add_argument("--config", default="lean", help="the config variant (default: lean)")
    args = parser.parse_args(argv)
    print(json.dumps(publish(args.run_dir, args.dest, args.env, args.agent, args.config)))


if __name__ == "__main__":
    main()
