"""Measure the Pong configs on this machine: training speed and memory (docs/PONG.md).

    nice -n 19 python scripts/pong_measure.py speed --agent dmsoa --config lean --steps 20000
    nice -n 19 python scripts/pong_measure.py memory --agent osmboa
    nice -n 19 python scripts/pong_measure.py updates

``speed`` trains ``ACNOMDP-Pong-v0`` with the given config for ``--steps`` env steps
(learning from ``--learning-starts``, at a fixed ``--epsilon`` so the greedy forward
passes of a trained agent are paid) and reports env steps/s and decisions/s *while
learning*, the mean env steps per decision, the hours per 1M env steps and the peak RSS.

``updates`` times one ``learn`` step (batch 32) and one greedy action of the paper's
DMSOA, the lean DMSOA and OSMBOA in interleaved rounds (ratios robust to load).

``memory`` fills a full-size replay of the config (``buffer_size`` transitions of
preprocessed frames, random pixels, through the trainer's own ``observe``/``add``),
then writes a checkpoint with the trainer's ``save_checkpoint`` and reads it back in a
fresh process with ``load_checkpoint``, reporting the RSS of the filled buffer and the
peak RSS above the pre-save level during save and load (``/proc/self/status``; the
peak is reset with ``/proc/self/clear_refs``). Linux only.

Each prints one JSON object (and append it to ``--out``, default
``runs/pong/measurements.jsonl``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


def _status(field: str) -> int:
    """A ``/proc/self/status`` figure in bytes (``VmRSS``, ``VmHWM``)."""
    text = Path("/proc/self/status").read_text()
    match = re.search(rf"{field}:\s+(\d+) kB", text)
    if match is None:
        raise RuntimeError(f"no {field} in /proc/self/status")
    return int(match.group(1)) * 1024


def _reset_peak() -> None:
    Path("/proc/self/clear_refs").write_text("5")


def _configs(agent: str, config: str, overrides: dict[str, Any]) -> tuple[Any, Any]:
    from baselines.config import apply_overrides
    from baselines.configs import get_config

    run, dqn = get_config("ACNOMDP-Pong-v0", agent, config)  # type: ignore[arg-type]
    run = dataclasses.replace(run, device="cpu", progress=False, torch_threads=1)
    return run, apply_overrides(dqn, {k: str(v) for k, v in overrides.items()})


def speed(args: argparse.Namespace) -> dict[str, Any]:
    """Env steps/s with learning on (see the module docstring)."""
    from baselines.train import Trainer

    out = Path(tempfile.mkdtemp(prefix="pong_speed_"))
    run, dqn = _configs(
        args.agent,
        args.config,
        {
            "learning_starts": args.learning_starts,
            "eps_start": args.epsilon,
            "eps_final": args.epsilon,
        },
    )
    run = dataclasses.replace(
        run,
        total_env_steps=args.steps,
        out_dir=str(out),
        log_interval=500,
        validation_interval=0,
        checkpoint_interval=10**12,
        eval_episodes=1,
    )
    trainer = Trainer(run, dqn)
    marks: list[tuple[int, int, float]] = []
    agent, learn = trainer.agent, trainer.agent.learn

    def timed_learn(batch: Any) -> Any:  # the clock starts at the first update
        if not marks:
            marks.append((trainer.env_steps, trainer.decisions, time.perf_counter()))
        return learn(batch)

    agent.learn = timed_learn  # type: ignore[method-assign]
    trainer.train(stop_at=args.steps)
    end = (trainer.env_steps, trainer.decisions, time.perf_counter())
    (s0, d0, t0) = marks[0]
    seconds = end[2] - t0
    env_rate = (end[0] - s0) / seconds
    return {
        "what": "speed",
        "agent": args.agent,
        "config": args.config or "paper",
        "train_freq": dqn.train_freq,
        "shared_torso": dqn.shared_torso,
        "epsilon": args.epsilon,
        "env_steps_learning": end[0] - s0,
        "decisions_learning": end[1] - d0,
        "seconds_learning": round(seconds, 1),
        "env_steps_per_s": round(env_rate, 1),
        "decisions_per_s": round((end[1] - d0) / seconds, 1),
        "env_steps_per_decision": round((end[0] - s0) / max(end[1] - d0, 1), 3),
        "updates": next(iter(agent.values.values())).updates,
        "hours_per_1m_env_steps": round(1e6 / env_rate / 3600, 2),
        "peak_rss_gib": round(_status("VmHWM") / 2**30, 3),
        "nice": os.nice(0),
    }


def _fill(trainer: Any, rng: Any) -> None:
    """Fill the trainer's replay with random frames, one episode per 2,000 decisions."""
    import numpy as np

    replay, shape = trainer.replay, trainer.agent.pipeline.shape
    stack = np.zeros(shape, np.uint8)
    s = trainer.agent.pipeline.stack
    prev = replay.observe(stack, first=True)
    row = np.zeros(trainer.agent.action_dims, np.int64)
    for t in range(replay.capacity + 1):
        stack[: s - 1] = stack[1:s]
        stack[s - 1] = rng.integers(0, 256, shape[1:], dtype=np.uint8)
        if trainer.agent.pipeline.flag_column:
            stack[s] = 255 if t % 2 else 0
        i = replay.observe(stack)
        replay.add(prev, row, 0.0, 0.99, i)
        prev = i


def memory(args: argparse.Namespace) -> dict[str, Any]:
    """RSS of a full-size replay and of a checkpoint save and load (module docstring)."""
    import numpy as np

    from baselines.train import Trainer

    out = Path(tempfile.mkdtemp(prefix="pong_memory_"))
    run, dqn = _configs(args.agent, args.config, {})
    run = dataclasses.replace(run, out_dir=str(out))
    if args.phase == "load":
        trainer = Trainer(run, dataclasses.replace(dqn))
        before = _status("VmRSS")
        _reset_peak()
        t0 = time.perf_counter()
        trainer.load_checkpoint(Path(args.checkpoint))
        seconds = time.perf_counter() - t0
        return {
            "load_seconds": round(seconds, 2),
            "load_peak_above_start_gib": (_status("VmHWM") - before) / 2**30,
            "after_load_rss_above_start_gib": (_status("VmRSS") - before) / 2**30,
        }
    rss0 = _status("VmRSS")
    trainer = Trainer(run, dqn)
    rss_built = _status("VmRSS")
    _fill(trainer, np.random.default_rng(0))
    rss_filled = _status("VmRSS")
    frames_bytes = trainer.replay.frames.nbytes
    _reset_peak()
    before = _status("VmRSS")
    t0 = time.perf_counter()
    trainer.save_checkpoint()
    save_seconds = time.perf_counter() - t0
    save_peak = _status("VmHWM") - before
    size = trainer.checkpoint_path.stat().st_size
    cmd = [sys.executable, __file__, "memory", "--agent", args.agent, "--config", args.config]
    cmd += ["--phase", "load", "--checkpoint", str(trainer.checkpoint_path), "--out", ""]
    loaded = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
    trainer.checkpoint_path.unlink()
    gib = 2**30
    buffer_gib = (rss_filled - rss_built) / gib
    return {
        "what": "memory",
        "agent": args.agent,
        "config": args.config or "paper",
        "buffer_size": dqn.buffer_size,
        "frame_bytes": int(np.prod(trainer.replay.frame_shape)),
        "frames_allocated": len(trainer.replay.age),
        "replay_nbytes_gib": round(trainer.replay.nbytes / gib, 3),
        "frames_stored_gib": round(dqn.buffer_size * trainer.replay.frames[0].nbytes / gib, 3),
        "old_layout_gib": round(
            dqn.buffer_size * 2 * int(np.prod(trainer.agent.pipeline.shape)) / gib, 3
        ),
        "rss_before_trainer_gib": round(rss0 / gib, 3),
        "rss_filled_buffer_gib": round(buffer_gib, 3),
        "ratio_rss_to_frames_stored": round(
            (rss_filled - rss_built) / (dqn.buffer_size * trainer.replay.frames[0].nbytes), 3
        ),
        "checkpoint_gib": round(size / gib, 3),
        "save_seconds": round(save_seconds, 2),
        "save_peak_above_filled_gib": round(save_peak / gib, 3),
        "save_peak_over_buffer": round(save_peak / (rss_filled - rss_built), 3),
        "load_seconds": loaded["load_seconds"],
        "load_peak_above_start_gib": round(loaded["load_peak_above_start_gib"], 3),
        "load_peak_over_buffer": round(loaded["load_peak_above_start_gib"] / buffer_gib, 3),
        "frames_nbytes_gib": round(frames_bytes / gib, 3),
    }


def updates(args: argparse.Namespace) -> dict[str, Any]:
    """Milliseconds per ``learn`` (batch 32) and per greedy action, interleaved rounds.

    The paper's DMSOA (two CNNs), the lean DMSOA (one shared torso) and OSMBOA, each on
    its own full-shape Pong replay of 2,000 random transitions; rounds alternate so that
    the ratios hold under a changing machine load.
    """
    import statistics

    import numpy as np

    from baselines.train import Trainer

    variants = {"dmsoa_paper": ("dmsoa", ""), "dmsoa_lean": ("dmsoa", "lean")}
    variants["osmboa"] = ("osmboa", "")
    trainers = {}
    for key, (agent, config) in variants.items():
        run, dqn = _configs(agent, config, {"buffer_size": 2_000})
        run = dataclasses.replace(run, out_dir=tempfile.mkdtemp(prefix="pong_updates_"))
        trainer = Trainer(run, dqn)
        _fill(trainer, np.random.default_rng(0))
        trainers[key] = trainer
    learn_ms: dict[str, list[float]] = {k: [] for k in trainers}
    act_ms: dict[str, list[float]] = {k: [] for k in trainers}
    for _ in range(args.rounds):
        for key, t in trainers.items():
            batch = t.replay.sample(t.dqn.batch_size, 0.5)
            t0 = time.perf_counter()
            for _ in range(args.updates):
                t.agent.learn(batch)
            learn_ms[key].append(1e3 * (time.perf_counter() - t0) / args.updates)
            x = t.replay.batch_at(np.arange(1)).obs[0]
            t0 = time.perf_counter()
            for _ in range(5 * args.updates):
                t.agent.greedy(x)
            act_ms[key].append(1e3 * (time.perf_counter() - t0) / (5 * args.updates))
    out: dict[str, Any] = {"what": "updates", "rounds": args.rounds, "updates": args.updates}
    for key in trainers:
        out[f"{key}_learn_ms"] = round(statistics.median(learn_ms[key]), 1)
        out[f"{key}_act_ms"] = round(statistics.median(act_ms[key]), 2)
    pairs = zip(learn_ms["dmsoa_paper"], learn_ms["dmsoa_lean"], strict=True)
    out["learn_ratio_paper_over_lean_dmsoa"] = round(statistics.median(a / b for a, b in pairs), 2)
    out["load_average"] = os.getloadavg()[0]
    return out


def main(argv: list[str] | None = None) -> None:
    """CLI."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0], allow_abbrev=False)
    parser.add_argument("what", choices=["speed", "memory", "updates"])
    parser.add_argument("--agent", choices=["dmsoa", "osmboa"], default="dmsoa")
    parser.add_argument("--config", default="", help="'' (the paper's) or 'lean'")
    parser.add_argument("--steps", type=int, default=20_000, help="speed: env steps in all")
    parser.add_argument("--learning-starts", type=int, default=2_000, help="speed")
    parser.add_argument("--epsilon", type=float, default=0.05, help="speed: fixed epsilon")
    parser.add_argument("--rounds", type=int, default=5, help="updates: interleaved rounds")
    parser.add_argument("--updates", type=int, default=10, help="updates: learn calls a round")
    parser.add_argument("--phase", default="save", choices=["save", "load"], help=argparse.SUPPRESS)
    parser.add_argument("--checkpoint", default="", help=argparse.SUPPRESS)
    parser.add_argument("--out", default=str(ROOT / "runs" / "pong" / "measurements.jsonl"))
    args = parser.parse_args(argv)
    if args.what == "speed" and args.steps <= args.learning_starts:
        parser.error(f"--steps must exceed --learning-starts; got {args.steps}")
    import torch

    torch.set_num_threads(1)
    result = {"speed": speed, "memory": memory, "updates": updates}[args.what](args)
    print(json.dumps(result))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        with open(args.out, "a") as f:
            f.write(json.dumps({**result, "utc": time.strftime("%Y-%m-%dT%H:%M:%SZ")}) + "\n")


if __name__ == "__main__":
    main()
