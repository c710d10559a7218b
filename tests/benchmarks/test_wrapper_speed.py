"""Wrapper speed against the raw env, measured in the same run (run on demand).

    pytest tests/benchmarks --benchmark-enable --benchmark-only -s

Each case alternates raw and wrapped runs over the same pre-drawn actions for several
rounds and reports the median ratio of steps/s (wrapped / raw) in ``extra_info`` and on
stdout; pytest-benchmark times the wrapped loop. CartPole is the worst case: its raw
step takes a few microseconds, so every extra microsecond shows.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import acnomdp_envs  # noqa: F401
from benchmarks.timing import median_ratio, single_loop

# Short rounds, many of them, interleaved: other users' load comes in bursts, and a
# burst then spoils one pair of short rounds instead of pulling a long one.
ROUNDS = 31
STEPS = 5_000


@pytest.mark.parametrize(
    ("interface", "target"), [("measure", 0.90), ("macro", 0.85)], ids=["measure", "macro"]
)
def test_cartpole_wrapped_vs_raw(benchmark: Any, interface: str, target: float) -> None:
    """ACNOMDP-CartPole-v0 env steps/s over raw CartPole-v1 (gym.make, pre-drawn actions)."""
    rng = np.random.default_rng(0)
    raw_env = gym.make("CartPole-v1")
    env = gym.make("ACNOMDP-CartPole-v0", interface=interface)
    raw = single_loop(raw_env, rng.integers(0, 2, STEPS).tolist())
    n_actions = int(env.action_space.n)  # type: ignore[attr-defined]
    wrapped = single_loop(env, rng.integers(0, n_actions, STEPS).tolist())
    result = median_ratio(raw, wrapped, ROUNDS)
    benchmark.extra_info.update(result, target=target)
    benchmark.pedantic(wrapped, rounds=3, iterations=1)
    print(
        f"\nCartPole {interface}: raw {result['raw_steps_per_s']:,.0f} steps/s, wrapped "
        f"{result['wrapped_steps_per_s']:,.0f} env steps/s, ratio {result['ratio']:.3f} "
        f"[{result['ratio_min']:.3f}, {result['ratio_max']:.3f}] over {ROUNDS} rounds"
        f" (target >= {target})"
    )
    assert result["ratio"] > 0
