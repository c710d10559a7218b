"""Train a Stable-Baselines3 entry on a leaderboard track's env (measure interface).

``python -m baselines.sb3.train --track cartpole-sticky --method ppo --seed 0`` trains
:func:`baselines.sb3.config.config_for`'s settings and writes, in
``runs/sb3/<track>/<method>/seed<N>/`` (or ``--out-dir``):

* ``monitor.csv`` files (SB3's ``Monitor``: per training episode the return *as paid*,
  i.e. the costed reward, its length and its measurements);
* ``checkpoint.zip`` (+ ``replay.pkl`` for DQN) every ``checkpoint_every`` env steps
  and at the end: the run resumes from it when the same command is given again, or
  trains on with a larger ``--total-env-steps`` (not bitwise: the envs restart);
* ``policy.pt``: the final policy's weights and what builds it
  (:func:`baselines.sb3.agent.save_policy`), a few tens of KB, what the leaderboard
  entry :class:`baselines.sb3.agent.SB3PolicyAgent` plays;
* ``summary.json``: budget, wall time, env steps per second, the last episodes' mean.

A finished run (``summary.json`` at the budget) is left alone; ``--overwrite`` starts
afresh.

Example (a tiny run):
    >>> import tempfile
    >>> from baselines.sb3.config import config_for
    >>> from dataclasses import replace
    >>> cfg = replace(config_for("cartpole-sticky", "ppo"), total_env_steps=512)
    >>> tmp = tempfile.TemporaryDirectory()
    >>> out = train(cfg, seed=0, out_dir=tmp.name)
    >>> sorted(p.name for p in out.iterdir() if p.is_file())
    ['checkpoint.zip', 'policy.pt', 'summary.json']
    >>> tmp.cleanup()
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import acnomdp_envs  # noqa: F401  (registers the ACNOMDP-* ids)
from baselines.sb3.agent import policy_spec, save_policy
from baselines.sb3.config import METHODS, TRACKS, DQNParams, PPOParams, SB3Config, config_for

CHECKPOINT = "checkpoint.zip"
REPLAY = "replay.pkl"


def make_vec_env(cfg: SB3Config, seed: int, monitor_dir: Path) -> Any:
    """``n_envs`` copies of the track's env, measure interface, each in a ``Monitor``."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    def factory(i: int) -> Any:
        def make() -> gym.Env[Any, Any]:
            env = gym.make(cfg.track.env_id, interface="measure", **cfg.track.env_kwargs)
            log = monitor_dir / f"env{i}"
            return Monitor(  # appends on resume
                env,
                str(log),
                info_keywords=("episode_measurements",),
                override_existing=not Path(f"{log}.monitor.csv").is_file(),
            )

        return make

    return DummyVecEnv([factory(i) for i in range(cfg.params.n_envs)])


def _linear(value: float) -> Any:
    return lambda progress_remaining: progress_remaining * value


def build_model(cfg: SB3Config, env: Any, seed: int) -> Any:
    """A fresh SB3 model of ``cfg.method`` for ``env``, seeded with
    ``seed_offset + 100 * seed`` (SB3 first resets env ``i`` with that seed + ``i``)."""
    p = cfg.params
    seed = cfg.seed_offset + 100 * seed
    if isinstance(p, DQNParams):
        from stable_baselines3 import DQN

        return DQN(
            "MlpPolicy",
            env,
            learning_rate=p.learning_rate,
            buffer_size=p.buffer_size,
            learning_starts=p.learning_starts,
            batch_size=p.batch_size,
            gamma=p.gamma,
            train_freq=p.train_freq,
            gradient_steps=p.gradient_steps,
            target_update_interval=p.target_update_interval,
            exploration_fraction=p.exploration_fraction,
            exploration_final_eps=p.exploration_final_eps,
            policy_kwargs={"net_arch": list(p.net_arch)},
            seed=seed,
            device="cpu",
        )
    assert isinstance(p, PPOParams)
    kwargs: dict[str, Any] = {
        "learning_rate": _linear(p.learning_rate) if p.linear_lr else p.learning_rate,
        "n_steps": p.n_steps,
        "batch_size": p.batch_size,
        "n_epochs": p.n_epochs,
        "gamma": p.gamma,
        "gae_lambda": p.gae_lambda,
        "clip_range": p.clip_range,
        "ent_coef": p.ent_coef,
        "seed": seed,
        "device": "cpu",
    }
    arch = {"pi": list(p.net_arch), "vf": list(p.net_arch)}
    if cfg.method == "recurrent_ppo":
        from sb3_contrib import RecurrentPPO

        policy_kwargs = {"net_arch": arch, "lstm_hidden_size": p.lstm_hidden_size}
        return RecurrentPPO("MlpLstmPolicy", env, policy_kwargs=policy_kwargs, **kwargs)
    from stable_baselines3 import PPO

    return PPO("MlpPolicy", env, policy_kwargs={"net_arch": arch}, **kwargs)


def _model_class(method: str) -> Any:
    if method == "dqn":
        from stable_baselines3 import DQN

        return DQN
    if method == "ppo":
        from stable_baselines3 import PPO

        return PPO
    from sb3_contrib import RecurrentPPO

    return RecurrentPPO


def _checkpoint_callback(cfg: SB3Config, out: Path) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class Checkpoint(BaseCallback):  # type: ignore[misc]
        """Save the model (and DQN's replay) every ``checkpoint_every`` env steps."""

        def __init__(self) -> None:
            super().__init__()
            self.next_at = 0

        def _on_training_start(self) -> None:
            self.next_at = self.model.num_timesteps + cfg.checkpoint_every

        def _on_step(self) -> bool:
            if self.model.num_timesteps >= self.next_at:
                save_checkpoint(self.model, out)
                self.next_at += cfg.checkpoint_every
            return True

    return Checkpoint()


def save_checkpoint(model: Any, out: Path) -> None:
    """Write the resume state atomically (a kill never leaves half a checkpoint)."""
    model.save(out / "checkpoint.tmp.zip")
    if hasattr(model, "replay_buffer"):
        model.save_replay_buffer(out / "replay.tmp.pkl")
        os.replace(out / "replay.tmp.pkl", out / REPLAY)
    os.replace(out / "checkpoint.tmp.zip", out / CHECKPOINT)


def _recent_mean(monitor_dir: Path, last: int = 100) -> dict[str, float]:
    returns: list[float] = []
    lengths: list[float] = []
    measurements: list[float] = []
    for path in sorted(monitor_dir.glob("env*.monitor.csv")):
        lines = [x for x in path.read_text().splitlines() if x[:1].isdigit() or x[:1] == "-"]
        for line in lines[-last:]:
            r, length, _t, m = line.split(",")[:4]
            returns.append(float(r))
            lengths.append(float(length))
            measurements.append(float(m))
    if not returns:
        return {}
    return {
        "episodes": len(returns),
        "return": float(np.mean(returns)),
        "length": float(np.mean(lengths)),
        "measurements": float(np.mean(measurements)),
    }


def train(cfg: SB3Config, seed: int, out_dir: str | Path, overwrite: bool = False) -> Path:
    """Train (or resume, or skip when finished) one run; returns its folder."""
    import torch

    out = Path(out_dir)
    if overwrite and out.exists():
        shutil.rmtree(out)
    if (out / "summary.json").is_file():
        done = json.loads((out / "summary.json").read_text())["env_steps"]
        if done >= cfg.total_env_steps or not (out / CHECKPOINT).is_file():
            return out
    out.mkdir(parents=True, exist_ok=True)
    monitor_dir = out / "monitor"
    monitor_dir.mkdir(exist_ok=True)
    torch.set_num_threads(1)
    env = make_vec_env(cfg, seed, monitor_dir)
    if (out / CHECKPOINT).is_file():
        model = _model_class(cfg.method).load(out / CHECKPOINT, env=env, device="cpu")
        if (out / REPLAY).is_file():
            model.load_replay_buffer(out / REPLAY)
    else:
        model = build_model(cfg, env, seed)
    start_steps = int(model.num_timesteps)
    summary_file = out / "summary.json"
    earlier = json.loads(summary_file.read_text()) if summary_file.is_file() else {}
    started = time.perf_counter()
    model.learn(
        total_timesteps=max(cfg.total_env_steps - start_steps, 0),
        callback=_checkpoint_callback(cfg, out),
        reset_num_timesteps=False,
    )
    wall = time.perf_counter() - started
    save_policy(model.policy, policy_spec(cfg), out / "policy.pt")
    summary = {
        "method": cfg.method,
        "track": cfg.track.name,
        "seed": seed,
        "config": asdict(cfg),
        "env_steps": int(model.num_timesteps),
        "wall_s": round(float(earlier.get("wall_s", 0.0)) + wall, 1),
        "env_steps_this_session": int(model.num_timesteps) - start_steps,
        "wall_s_this_session": round(wall, 1),
        "env_steps_per_s": round((int(model.num_timesteps) - start_steps) / max(wall, 1e-9), 1),
        "last_episodes": _recent_mean(monitor_dir),
    }
    save_checkpoint(model, out)  # kept: a larger --total-env-steps continues the run
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=str) + "\n")
    env.close()
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--track", required=True, choices=sorted(TRACKS))
    parser.add_argument("--method", required=True, choices=METHODS)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--total-env-steps", type=int, default=None, help="override the budget")
    parser.add_argument("--out-dir", default=None)
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args(argv)
    if args.seed < 0:
        parser.error(f"--seed must be >= 0; got {args.seed}")
    cfg = config_for(args.track, args.method)
    if args.total_env_steps is not None:
        if args.total_env_steps < 1:
            parser.error(f"--total-env-steps must be >= 1; got {args.total_env_steps}")
        cfg = replace(cfg, total_env_steps=args.total_env_steps)
    out = args.out_dir or Path("runs") / "sb3" / args.track / args.method / f"seed{args.seed}"
    done = train(cfg, args.seed, out, overwrite=args.overwrite)
    print(json.loads((done / "summary.json").read_text())["env_steps_per_s"], "env steps/s")


if __name__ == "__main__":
    main()
