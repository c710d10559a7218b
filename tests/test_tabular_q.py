"""The tabular Q-learning baseline: it learns TrapChain, follows the agent protocol."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import acnomdp_envs  # noqa: F401  (registers the ids)
from acnomdp_envs.tabular import reference_values
from baselines.tabular_q import TabularQAgent, TabularQConfig, run_episodes


def test_learns_trap_chain_and_round_trips(tmp_path: Path) -> None:
    env = gym.make("ACNOMDP-TrapChain-v0")
    agent = TabularQAgent(
        env.observation_space, env.action_space, max_blind=6, epsilon_decay_steps=20_000
    )
    run_episodes(env, agent, 4000, seed=0)
    agent.train = False
    greedy = np.mean(run_episodes(env, agent, 300, seed=10_000))
    ref = reference_values("ACNOMDP-TrapChain-v0")
    assert ref["always_measure"]["value"] < greedy <= ref["measure"]["upper"] + 1e-9
    agent.save(tmp_path / "q.npz")
    clone = TabularQAgent(env.observation_space, env.action_space, max_blind=6)
    clone.load(str(tmp_path / "q.npz"))
    assert np.array_equal(clone.q, agent.q) and clone.train is False
    assert run_episodes(env, clone, 20, seed=5) == run_episodes(env, agent, 20, seed=5)


def test_at_the_cap_it_measures() -> None:
    env = gym.make("ACNOMDP-FrozenLake4x4-v0")
    agent = TabularQAgent(env.observation_space, env.action_space, max_blind=1, train=False)
    agent.q[..., :4] = 10.0  # blind actions look best everywhere
    obs, _ = env.reset(seed=0)
    agent.reset(0)
    assert agent.act(obs) < 4  # j = 0: blind
    obs, *_ = env.step(0)
    assert agent.act(obs) >= 4  # j = 1 = max_blind: must measure


@pytest.mark.parametrize("field", ["alpha", "gamma", "epsilon_end", "max_blind"])
def test_bad_config_names_the_field(field: str) -> None:
    with pytest.raises(ValueError, match=field):
        TabularQConfig(**{field: -1})
    with pytest.raises(ValueError, match="action_space"):
        TabularQAgent(gym.spaces.Box(0, 1, (5,)), gym.spaces.Discrete(3))
