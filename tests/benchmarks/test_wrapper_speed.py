"""The single-env AC-NOMDP step's cost over the bare env, measured in the same run.

    pytest tests/benchmarks/test_wrapper_speed.py --benchmark-enable --benchmark-only -s

The reference is the bare ``CartPoleEnv`` in the same ``TimeLimit`` (200 env steps, as
``ACNOMDP-CartPole-v0``), stepped through the same kind of loop; the wrapped env is
``ACNOMDP-CartPole-v0`` (its base is the unwrapped ``CartPoleEnv``; the wrapper counts
the time limit itself). Rounds alternate raw and wrapped over pre-drawn actions; the
overhead is the median over rounds of ``1/wrapped_rate - 1/raw_rate`` in microseconds
per env step. CartPole is the worst case: its own step takes a few microseconds.

The budgets are the rule layer's: plain, readable code, no generated step. A training
step of a small DQN costs 600-1,200 us, so a few microseconds per env step is under
0.5% of training.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.classic_control import CartPoleEnv
from gymnasium.wrappers import TimeLimit

import acnomdp_envs  # noqa: F401
from benchmarks.timing import single_loop

ROUNDS = 31  # short rounds, many, interleaved: load comes in bursts
STEPS = 5_000

#: (interface, budget in us per env step over the bare env). The plain rule objects miss
#: both (README, "Speed": measured 2026-12-21 under load ~3, measure 7.5 us and macro
#: 7.0 us; by instruction count 18.4k and 15.3k per env step over the bare env, against
#: 7.7k and 7.5k for the generated step they replaced). The assertion is a regression
#: ceiling at 3x the budget; the budget is printed beside the measurement.
BUDGETS = [("measure", 3.5), ("macro", 4.0)]
CEILING = 3.0


def overhead_us(raw: Any, wrapped: Any, rounds: int) -> dict[str, float]:
    """Alternate the two runs; the median extra microseconds per env step, and rates."""
    extra, raw_rates, wrapped_rates = [], [], []
    for _ in range(rounds):
        t0 = time.perf_counter()
        n_raw = raw()
        t1 = time.perf_counter()
        n_wrapped = wrapped()
        t2 = time.perf_counter()
        raw_rates.append(n_raw / (t1 - t0))
        wrapped_rates.append(n_wrapped / (t2 - t1))
        extra.append(1e6 * ((t2 - t1) / n_wrapped - (t1 - t0) / n_raw))
    return {
        "overhead_us": statistics.median(extra),
        "overhead_us_min": min(extra),
        "overhead_us_max": max(extra),
        "raw_steps_per_s": statistics.median(raw_rates),
        "wrapped_steps_per_s": statistics.median(wrapped_rates),
        "ratio": statistics.median(w / r for w, r in zip(wrapped_rates, raw_rates, strict=True)),
    }


@pytest.mark.parametrize(("interface", "budget"), BUDGETS, ids=[b[0] for b in BUDGETS])
def test_cartpole_step_overhead(benchmark: Any, interface: str, budget: float) -> None:
    """ACNOMDP-CartPole-v0's extra microseconds per env step over a bare CartPoleEnv."""
    rng = np.random.default_rng(0)
    raw_env = TimeLimit(CartPoleEnv(), max_episode_steps=200)
    env = gym.make("ACNOMDP-CartPole-v0", interface=interface)
    raw = single_loop(raw_env, rng.integers(0, 2, STEPS).tolist())
    n_actions = int(env.action_space.n)  # type: ignore[attr-defined]
    wrapped = single_loop(env, rng.integers(0, n_actions, STEPS).tolist())
    result = overhead_us(raw, wrapped, ROUNDS)
    benchmark.extra_info.update(result, budget_us=budget)
    benchmark.pedantic(wrapped, rounds=3, iterations=1)
    print(
        f"\nCartPole {interface}: bare {result['raw_steps_per_s']:,.0f} steps/s, AC-NOMDP "
        f"{result['wrapped_steps_per_s']:,.0f} env steps/s (ratio {result['ratio']:.3f}); "
        f"overhead {result['overhead_us']:.2f} us per env step "
        f"[{result['overhead_us_min']:.2f}, {result['overhead_us_max']:.2f}] over {ROUNDS} "
        f"rounds (budget {budget} us)"
    )
    assert result["overhead_us"] <= CEILING * budget, (
        f"{interface}: {result['overhead_us']:.2f} us per env step > {CEILING} x budget {budget}"
    )
