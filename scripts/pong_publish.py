"""Publish a training run compactly: its logs, best weights and (optionally) a resume state.

    # a compact resume state, to carry a run to another machine (never into the tree)
    python scripts/pong_publish.py runs/pong/dmsoa_lean_seed0 runs/pong/dmsoa_lean_seed0_compact

    # what the repository keeps of a run: the logs and best.pt, no resume state
    python scripts/pong_publish.py runs/pong/dmsoa_lean_seed0 \\
        baselines/results/Pong/dmsoa/lean_seed0 --keep-best --no-state

Reads the run's ``checkpoint.pt`` (the last full checkpoint: replay included) and writes
``<dest>/checkpoint_compact.pt`` -- the same state without the replay, its Adam moments
as bfloat16 (``Trainer.save_checkpoint(replay=False)``, ~30 MB for a lean Pong run) --
with copies of the run's logs (``episodes.jsonl``, ``train.jsonl``,
``validation.jsonl``, trimmed to the checkpoint). The best-validated weights travel
inside the checkpoint (``--keep-best`` also writes them as ``best.pt``: the package
ships every ``results/*/*/*/best.pt``, so only where an entry plays them).
``--no-state`` leaves the compact state out (required for a ``dest`` under
``baselines/results/``: resume states are not tracked, see CONTRIBUTING.md). The run
folder is only read (the run may still be going). A later session continues with::

    python -m baselines.train --env ACNOMDP-Pong-v0 --agent dmsoa --config lean \\
        --out-dir runs/pong/dmsoa_lean_seed0_continued \\
        --resume runs/pong/dmsoa_lean_seed0_compact/checkpoint_compact.pt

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
#: The tracked results: logs and weights only (no resume state: CONTRIBUTING.md).
TRACKED_RESULTS = ROOT / "baselines" / "results"
sys.path.insert(0, str(ROOT))
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


def publish(
    run_dir: Path, dest: Path, keep_best: bool = False, state: bool = True
) -> dict[str, object]:
    """Write the compact checkpoint (unless ``state`` is false) and the logs; return what
    was written.

    The run's settings are read from its checkpoint.
    """
    import dataclasses

    from baselines.config import DQNConfig, RunConfig, from_dict
    from baselines.train import Trainer

    source = run_dir / "checkpoint.pt"
    if not source.exists():
        raise SystemExit(f"no checkpoint.pt in {run_dir}")
    if dest.resolve() == run_dir.resolve():
        raise SystemExit("dest must differ from the run folder")
    if state and dest.resolve().is_relative_to(TRACKED_RESULTS):
        raise SystemExit(
            f"{dest} is under {TRACKED_RESULTS.relative_to(ROOT)}, which keeps no resume "
            "states: pass --no-state (logs and best.pt only), or a dest under ./runs"
        )
    dest.mkdir(parents=True, exist_ok=True)
    names = ("episodes.jsonl", "train.jsonl", "validation.jsonl")
    for name in (*names, "best.pt"):
        (dest / name).unlink(missing_ok=True)  # fresh copies below
    import torch

    saved = torch.load(source, mmap=True, weights_only=False)  # the configs (lazily)
    run = dataclasses.replace(from_dict(RunConfig, saved["run"]), out_dir=str(dest), progress=False)
    dqn = from_dict(DQNConfig, saved["dqn"])
    del saved
    trainer = Trainer(run, dqn)
    # the trainer lives in dest: loading copies the run's logs there and trims the
    # copies to the checkpoint (the run's own files are never touched: it may be live)
    trainer.load_checkpoint(source)
    path = dest / "checkpoint_compact.pt"
    trainer.save_checkpoint(path, replay=False)
    size = path.stat().st_size
    if not state:
        path.unlink()
    if not keep_best:  # it is inside the checkpoint; a resume writes it out again
        (dest / "best.pt").unlink(missing_ok=True)
    copied = [name for name in (*names, "best.pt") if (dest / name).exists()]
    return {
        "checkpoint": str(path) if state else None,
        "bytes": size if state else 0,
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
    parser.add_argument(
        "--keep-best", action="store_true", help="also write best.pt (default: off)"
    )
    parser.add_argument(
        "--no-state",
        action="store_true",
        help="leave out the compact resume state: logs (and best.pt) only, as the "
        "repository keeps them (default: off)",
    )
    args = parser.parse_args(argv)
    print(json.dumps(publish(args.run_dir, args.dest, args.keep_best, not args.no_state)))


if __name__ == "__main__":
    main()
