"""The example agents installed with the package (``leaderboard.examples``) are the
repository's ``examples/`` files: the same classes and functions, line for line."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _definitions(source: str) -> dict[str, str]:
    """Every top-level class and function of a module, as normalised source."""
    return {
        node.name: ast.dump(node)
        for node in ast.parse(source).body
        if isinstance(node, ast.ClassDef | ast.FunctionDef)
    }


@pytest.mark.parametrize("name", ["lean_agent", "policies"])
def test_installed_examples_are_the_repository_files(name: str) -> None:
    installed = importlib.import_module(f"leaderboard.examples.{name}")
    assert installed.__file__ is not None
    ours = _definitions(Path(installed.__file__).read_text())
    theirs = _definitions((ROOT / "examples" / f"{name}.py").read_text())
    assert ours and ours == theirs


def test_installed_lean_agent_builds_through_the_protocol() -> None:
    import gymnasium as gym

    import acnomdp_envs  # noqa: F401
    from leaderboard.protocol import build_agent

    env = gym.make("ACNOMDP-CartPole-v0")
    agent = build_agent(
        "leaderboard.examples.lean_agent:LeanAgent",
        env.observation_space,
        env.action_space,
        every=3,
    )
    obs, _ = env.reset(seed=0)
    agent.reset(seed=0)
    assert env.action_space.contains(agent.act(obs))
