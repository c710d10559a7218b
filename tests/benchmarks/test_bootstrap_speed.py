"""Stratified bootstrap speed: 50k reps, 2 agents x 10 seeds x 8 tracks x 4 metrics.

    pytest tests/benchmarks/test_bootstrap_speed.py --benchmark-enable --benchmark-only -s

Target <= 1 s (rliable 1.2's defaults take ~28 s on this work here).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from leaderboard.stats import stratified_bootstrap


def test_bootstrap_50k_reps_2x10x8x4(benchmark: Any) -> None:
    """Mean and IQM CIs of 4 metrics for 2 agents, 50k stratified replicates each."""
    rng = np.random.default_rng(0)
    scores = [rng.normal(size=(10, 8, 4)) for _ in range(2)]

    def run() -> list[Any]:
        return [stratified_bootstrap(s, reps=50_000) for s in scores]

    result = benchmark.pedantic(run, rounds=5, iterations=1)
    assert len(result) == 2 and len(result[0]["iqm"]) == 4
    print(f"\nbootstrap: median {benchmark.stats['median']:.3f} s (target <= 1 s)")
