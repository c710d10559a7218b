"""OSMBOA with several sensors: one Q value per (control, choice), the flattened action.

A smoke test of the code path only (a few hundred env steps); no training result.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

torch = pytest.importorskip("torch")

import acnomdp_envs  # noqa: E402, F401
from baselines.configs import get_config  # noqa: E402
from baselines.osmboa import OSMBOA  # noqa: E402
from baselines.train import Trainer  # noqa: E402
from leaderboard.tracks import load_track  # noqa: E402

torch.set_num_threads(1)


def test_osmboa_values_every_sensor_choice_and_trains_on_a_sensor_track(tmp_path: Path) -> None:
    track = load_track("cartpole-sensors")
    env = gym.make(track.env_id, **track.env_kwargs)
    agent = OSMBOA(env.observation_space, env.action_space, seed=0)
    obs, _ = env.reset(seed=0)
    agent.reset(seed=0)
    assert agent.q_values(agent.pipeline.reset(obs)).shape == (2 * 3,)  # 2 controls x 3
    assert env.action_space.contains(agent.act(obs))

    run, cfg = get_config("ACNOMDP-CartPole-v0", "osmboa")
    run = dataclasses.replace(
        run,
        env_kwargs=dict(track.env_kwargs),
        total_env_steps=300,
        eval_episodes=1,
        progress=False,
        out_dir=str(tmp_path),
    )
    trainer = Trainer(run, dataclasses.replace(cfg, learning_starts=100, batch_size=16))
    trainer.train()
    actions = trainer.replay.batch_at(np.arange(len(trainer.replay))).actions[:, 0]
    choices = set((actions // 2).tolist())
    assert choices == {0, 1, 2}  # exploration reads neither, the exact and the noisy sensor
