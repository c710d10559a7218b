"""The example agents installed with the package (``leaderboard.examples``) build and
act through the plug-in protocol, by module name and by file path."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import pytest

import acnomdp_envs  # noqa: F401
from leaderboard.protocol import build_agent

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    "name",
    [
        "leaderboard.examples.lean_agent:LeanAgent",
        f"{ROOT / 'leaderboard' / 'examples' / 'lean_agent.py'}:LeanAgent",
    ],
)
def test_lean_agent_builds_through_the_protocol(name: str) -> None:
    env = gym.make("ACNOMDP-CartPole-v0")
    agent = build_agent(name, env.observation_space, env.action_space, every=3)
    obs, _ = env.reset(seed=0)
    agent.reset(seed=0)
    measured = []
    for _ in range(6):
        action = agent.act(obs)
        assert env.action_space.contains(action)
        measured.append(int(action) >= 2)
        obs, *_ = env.step(action)
    assert measured == [False, False, True] * 2
