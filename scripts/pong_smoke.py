"""CPU smoke run of the Pong pipeline for both agents (the GPU run is in baselines/README).

    OPENBLAS_NUM_THREADS=1 python scripts/pong_smoke.py            # both agents, ~8 min
    python scripts/pong_smoke.py --agents dmsoa --total-env-steps 6000

For each agent it

1. trains on ``ACNOMDP-Pong-v0`` with the paper's network and preprocessing (Nature
   CNN on 84x84 grayscale x4, the control as constant planes for DMSOA's ``Q_m``, the
   freshness plane for OSMBOA) for a few thousand env steps, *killed* after its first checkpoint and
   resumed from ``checkpoint.pt`` (so the checkpoint is written and read back);
2. reloads the final checkpoint (networks, optimisers, replay of uint8 frames) and fits
   one fixed minibatch of stored transitions with the agent's own ``learn`` step (the
   double-DQN target from the frozen target network, uniform weights), logging its TD
   loss. It must fall at least tenfold: gradients reach every layer from stored frames
   through both heads, and the double-DQN targets are consistent.

Why step 2 and not the training loss: a few thousand env steps are far too few for a
DQN to learn to predict Pong's points, and those dominate the TD error -- about 7% of
3-step transitions of random play hold a +-1 point, so a network near 0 everywhere has
a loss near 0.07 whatever else it has learnt, and prioritized replay oversamples
exactly those transitions as the others' errors fall, so the (IS-weighted) training
loss can even rise. ``smoke.json`` records both.

Writes ``baselines/results/Pong/<agent>/smoke_cpu/`` (the logs, ``summary.json``,
``smoke.json``, ``eval.json``); the checkpoint (replay included) and the
untrained weights are deleted afterwards.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

RESULTS = ROOT / "baselines" / "results" / "Pong"

#: The smoke settings: the paper's Pong configs with a CPU-sized budget and buffer.
SMOKE_RUN = {"eval_episodes": 1, "checkpoint_interval": 1000, "log_interval": 200}
SMOKE_DQN = {
    "learning_starts": 1000,
    "buffer_size": 3000,
    "train_freq": 4,
    "target_update_interval": 1000,
}


def fit_fixed_batch(trainer: Any, updates: int, batch_size: int, seed: int = 0) -> list[float]:
    """TD loss of ``updates`` ``learn`` steps on one fixed, uniformly drawn minibatch."""
    import numpy as np

    agent, replay = trainer.agent, trainer.replay
    frozen = dataclasses.replace(agent.cfg, target_update_interval=10**9)
    for value in agent.values.values():
        value.cfg = frozen  # no target sync while fitting: the targets stay fixed
    idx = np.random.default_rng(seed).choice(len(replay), batch_size, replace=False)
    batch = replay.batch_at(idx)  # uniform weights
    return [float(agent.learn(batch)[1]) for _ in range(updates)]


def smoke(agent: str, total_env_steps: int, fit_updates: int, out_root: Path) -> dict[str, Any]:
    """Train (killed half-way, resumed), then fit a fixed batch; write ``smoke.json``."""
    import numpy as np
    import torch

    from baselines.config import apply_overrides
    from baselines.configs import get_config
    from baselines.train import Trainer

    torch.set_num_threads(1)
    out = out_root / agent / "smoke_cpu"
    run, dqn = get_config("ACNOMDP-Pong-v0", agent)  # type: ignore[arg-type]
    run = dataclasses.replace(
        run, total_env_steps=total_env_steps, out_dir=str(out), device="cpu", progress=False
    )
    run = dataclasses.replace(run, **SMOKE_RUN)  # type: ignore[arg-type]
    dqn = apply_overrides(dqn, {k: str(v) for k, v in SMOKE_DQN.items()})
    t0 = time.perf_counter()
    killed_at = Trainer(run, dqn).train(stop_at=total_env_steps * 5 // 8)["stopped_at"]
    trainer = Trainer(run, dqn)
    if not trainer.checkpoint_path.exists():  # checkpoints are written at episode ends
        raise SystemExit(f"no checkpoint before the kill at {killed_at}: raise --total-env-steps")
    checkpoint_bytes = trainer.checkpoint_path.stat().st_size
    summary = trainer.train(resume=True)
    train_seconds = time.perf_counter() - t0
    resumed = Trainer(run, dqn)  # the final checkpoint, read back
    assert resumed.load_checkpoint(), "no checkpoint.pt after training"
    losses = fit_fixed_batch(resumed, fit_updates, dqn.batch_size)
    rows = [json.loads(line) for line in (out / "train.jsonl").open()]
    train_losses = [(r["env_steps"], r["loss"]) for r in rows if r["loss"] is not None]
    report = {
        "agent": agent,
        "env_steps": summary["env_steps"],
        "decisions": summary["decisions"],
        "updates": summary["updates"],
        "killed_at_env_steps": killed_at,
        "checkpoint_bytes_at_kill": checkpoint_bytes,
        "train_and_eval_seconds": round(train_seconds, 1),
        "point_transitions_in_replay": float(
            np.mean(np.abs(resumed.replay.returns[: len(resumed.replay)]) > 0.5)
        ),
        "training_loss": train_losses,
        "fixed_batch_fit": {
            "batch_size": dqn.batch_size,
            "updates": fit_updates,
            "loss_every_10": [round(v, 6) for v in losses[::10]] + [round(losses[-1], 6)],
            "first": losses[0],
            "last": losses[-1],
        },
        "loss_decreased": losses[-1] < 0.1 * losses[0],
    }
    (out / "smoke.json").write_text(json.dumps(report, indent=1))
    resumed.checkpoint_path.unlink()
    (out / "weights.pt").unlink()  # 7-13 MB of untrained CNN weights: not worth keeping
    return report


def main(argv: list[str] | None = None) -> None:
    """CLI."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--agents", nargs="+", choices=["dmsoa", "osmboa"], default=["dmsoa", "osmboa"]
    )
    parser.add_argument("--total-env-steps", type=int, default=4000)
    parser.add_argument("--fit-updates", type=int, default=1000)
    parser.add_argument("--results-dir", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    if args.fit_updates < 1:
        parser.error(f"--fit-updates must be >= 1; got {args.fit_updates}")
    if args.total_env_steps <= SMOKE_DQN["learning_starts"]:
        parser.error(
            f"--total-env-steps must exceed learning_starts={SMOKE_DQN['learning_starts']}; "
            f"got {args.total_env_steps}"
        )
    failed = []
    for agent in args.agents:
        r = smoke(agent, args.total_env_steps, args.fit_updates, args.results_dir)
        fit = r["fixed_batch_fit"]
        print(
            f"{agent}: {r['env_steps']} env steps, {r['updates']} updates, killed at "
            f"{r['killed_at_env_steps']} and resumed, {r['train_and_eval_seconds']} s; "
            f"fixed-batch TD loss {fit['first']:.4f} -> {fit['last']:.4f} in "
            f"{fit['updates']} updates",
            flush=True,
        )
        if not r["loss_decreased"]:
            failed.append(agent)
    if failed:
        raise SystemExit(f"the fixed-batch loss did not fall tenfold for {failed}")


if __name__ == "__main__":
    main()
