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


#: (interface, the issue's target, the regression floor asserted). Measured 2026-12-18
#: (load 4, 3 runs): measure 0.875-0.882, macro 0.831-0.838 -- both below the targets.
#: The floors sit ~0.03 below that (this machine's run-to-run noise) and above the code
#: before the compiled step (0.82-0.83 / 0.76-0.78), so a return to it fails.
CASES = [("measure", 0.90, 0.85), ("macro", 0.85, 0.80)]


@pytest.mark.parametrize(("interface", "target", "floor"), CASES, ids=["measure", "macro"])
def test_cartpole_wrapped_vs_raw(
    benchmark: Any, interface: str, target: float, floor: float
) -> None:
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
        f" (target >= {target}, floor {floor})"
    )
    assert result["ratio"] >= floor, f"{interface}: ratio {result['ratio']:.3f} < {floor}"
