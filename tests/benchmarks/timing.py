"""Shared timing helpers of the benchmarks: interleaved rounds, medians, one report line."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym

Run = Callable[[], int]


def single_loop(env: gym.Env[Any, Any], actions: list[Any], steady: bool = False) -> Run:
    """A closure stepping ``env`` through ``actions``; returns the env steps taken.

    By default every run starts with ``reset(seed=0)``. With ``steady`` the seeded reset
    happens once, here, and each run steps on from where the last one stopped (the
    episodes' own resets are unseeded): the steady state, for envs whose seeded reset
    is dear (ALE reloads the game, tens to hundreds of ms) and would pull both sides of
    a ratio toward the same time.
    """
    if steady:
        env.reset(seed=0)

    def run() -> int:
        if not steady:
            env.reset(seed=0)
        step, reset = env.step, env.reset
        total = 0
        for a in actions:
            _, _, term, trunc, info = step(a)
            total += info.get("env_steps", 1)
            if term or trunc:
                reset()
        return total

    return run


def median_ratio(raw: Run, wrapped: Run, rounds: int = 7) -> dict[str, float]:
    """Alternate the two runs; medians of steps/s and of the per-round ratio."""
    raw_rates, wrapped_rates = [], []
    for _ in range(rounds):
        for run, rates in ((raw, raw_rates), (wrapped, wrapped_rates)):
            t0 = time.perf_counter()
            n = run()
            rates.append(n / (time.perf_counter() - t0))
    ratios = [w / r for w, r in zip(wrapped_rates, raw_rates, strict=True)]
    return {
        "raw_steps_per_s": statistics.median(raw_rates),
        "wrapped_steps_per_s": statistics.median(wrapped_rates),
        "ratio": statistics.median(ratios),
        "ratio_min": min(ratios),
        "ratio_max": max(ratios),
        "best_of_ratio": max(wrapped_rates) / max(raw_rates),  # least disturbed rounds
    }


def report(benchmark: Any, name: str, result: dict[str, float], target: float) -> None:
    """Record ``result`` in pytest-benchmark's extra_info and print one line."""
    benchmark.extra_info.update(result, target=target)
    print(
        f"\n{name}: raw {result['raw_steps_per_s']:,.0f} steps/s, AC-NOMDP "
        f"{result['wrapped_steps_per_s']:,.0f} env steps/s, ratio {result['ratio']:.3f} "
        f"[{result['ratio_min']:.3f}, {result['ratio_max']:.3f}], best-of "
        f"{result['best_of_ratio']:.3f} (target >= {target})"
    )
