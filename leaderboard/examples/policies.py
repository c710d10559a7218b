"""Plain functions usable as policies through ``leaderboard.adapters:CallableAgent``."""

from __future__ import annotations

from typing import Any


def push_right_and_measure(observation: Any) -> int:
    """CartPole, measure interface: always push right (control 1) and measure (+2).

    Example:
        >>> push_right_and_measure([0.0] * 5)
        3
    """
    return 1 + 2


def lean_and_measure_every_other(observation: Any) -> int:
    """Push towards the lean; measure only when the observation is stale (flag 0).

    This alternates measured and unmeasured steps without keeping any state.

    Example:
        >>> lean_and_measure_every_other([0.0, 0.0, 0.1, 0.0, 0.0])
        3
    """
    push_right = int(observation[2] + 0.5 * observation[3] > 0)
    return push_right + 2 * int(observation[-1] == 0)
