"""OSMBOA and DMSOA with several sensors: OSMBOA has one Q value per (control, choice),
the flattened action; DMSOA's ``Q_c`` values (control, sensor) pairs and ``Q_m`` the
repeat given the pair.

Smoke tests of the code paths only (a few hundred env steps); no training result.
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


def test_dmsoa_chooses_control_and_sensor_as_pairs_in_the_envs_encoding(tmp_path: Path) -> None:
    """DMSOA's (control, sensor) pair and k map to the macro env's own flat encoding, and
    a short training explores every sensor and every k."""
    from acnomdp_envs.actions import MacroSensorCodec
    from baselines.dmsoa import DMSOA

    track = load_track("cartpole-sensors")
    kwargs = {**track.env_kwargs, "interface": "macro"}
    env = gym.make(track.env_id, **kwargs)
    config = env.get_wrapper_attr("config")
    m, big_k = len(config.sensors), config.max_repeat
    codec = MacroSensorCodec(gym.spaces.Discrete(2), "flat", max_repeat=big_k, sensors=m)
    agent = DMSOA(env.observation_space, env.action_space, max_repeat=big_k, sensors=m, seed=0)
    assert (agent.n_controls, agent.n_base) == (2 * m, 2)
    for choice in range(agent.n_controls):
        for k_index in range(big_k):
            control, k, sensor = codec.decode(agent.flat(choice, k_index))
            assert (control, k, sensor) == (choice % 2, k_index + 1, choice // 2 + 1)
    with pytest.raises(ValueError, match="sensors"):
        DMSOA(env.observation_space, gym.spaces.Discrete(2 * big_k * m + 1), sensors=m)
    with pytest.raises(ValueError, match="sensors must be"):
        DMSOA(env.observation_space, env.action_space, sensors=0)

    run, cfg = get_config("ACNOMDP-CartPole-v0", "dmsoa")
    run = dataclasses.replace(
        run,
        env_kwargs=dict(track.env_kwargs),
        total_env_steps=300,
        eval_episodes=1,
        progress=False,
        out_dir=str(tmp_path),
    )
    trainer = Trainer(run, dataclasses.replace(cfg, learning_starts=100, batch_size=16))
    assert trainer.agent.sensors == m  # type: ignore[attr-defined]
    trainer.train()
    parts = trainer.replay.batch_at(np.arange(len(trainer.replay))).actions
    assert set((parts[:, 0] // 2).tolist()) == set(range(m))
    assert set(parts[:, 1].tolist()) == set(range(big_k))
