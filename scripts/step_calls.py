"""Count the Python function calls per env step of a single AC-NOMDP env (cProfile).

The env is ``ACNOMDP-CartPole-v0`` (or ``--env``) with each interface; after a seeded
reset, ``--decisions`` seeded random actions are stepped (resetting at an episode's
end) under :mod:`cProfile`; the figure is the profile's total calls divided by the env
steps taken (the loop's own calls included). Deterministic: a refactor of the step
shows in it exactly, unlike a timing.

Usage::

    python scripts/step_calls.py
    python scripts/step_calls.py --decisions 3000 --env ACNOMDP-CartPole-v0
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
from typing import Any

import gymnasium as gym
import numpy as np

import acnomdp_envs  # noqa: F401  (registers the ids)


def calls_per_env_step(env_id: str, interface: str, decisions: int, **settings: Any) -> float:
    """The profiled function calls per env step of ``decisions`` random decisions."""
    env = gym.make(env_id, interface=interface, **settings)
    n = int(env.action_space.n)  # type: ignore[attr-defined]
    actions = np.random.default_rng(0).integers(0, n, decisions).tolist()
    env.reset(seed=0)
    steps = 0

    def run() -> None:
        nonlocal steps
        for a in actions:
            _, _, terminated, truncated, info = env.step(a)
            steps += info["env_steps"]
            if terminated or truncated:
                env.reset()

    profile = cProfile.Profile()
    profile.runcall(run)
    total = pstats.Stats(profile).total_calls  # type: ignore[attr-defined]
    env.close()
    return float(total) / steps


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="ACNOMDP-CartPole-v0")
    parser.add_argument("--decisions", type=int, default=3000)
    args = parser.parse_args(argv)
    for interface in ("measure", "macro"):
        calls = calls_per_env_step(args.env, interface, args.decisions)
        print(f"{args.env} {interface}: {calls:.3f} calls per env step")
    return 0


if __name__ == "__main__":
    sys.exit(main())
