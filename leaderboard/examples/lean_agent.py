"""A third-party agent, scored exactly like the reference baselines.

It implements the plug-in protocol of ``leaderboard/protocol.py`` and needs nothing
but numpy; it is installed with the package. Score it with::

    acnomdp-leaderboard run --agent leaderboard.examples.lean_agent:LeanAgent \\
        --entry lean-every-2 --track cartpole-paper --agent-kwargs '{"every": 2}'

(or, from a checkout, as a file: ``--agent leaderboard/examples/lean_agent.py:LeanAgent``;
results under ``./runs/leaderboard/``; the agent runs in the sandbox and sees only what
the AC-NOMDP gives it.)
"""

from __future__ import annotations

from typing import Any

import numpy as np


class LeanAgent:
    """CartPole by hand: push towards the side the pole leans to; measure every N steps.

    The observation is the last measured CartPole state plus the freshness flag (the
    ``measure`` interface's default); the action is ``control + 2 * measure``.

    Example:
        >>> from gymnasium import spaces
        >>> agent = LeanAgent(spaces.Box(-5, 5, (5,)), spaces.Discrete(4), every=2)
        >>> agent.reset(seed=0)
        >>> [agent.act(np.array([0, 0, 0.1, 0, 1.0])) for _ in range(2)]
        [1, 3]
    """

    interface = "measure"
    action_encoding = "flat"

    def __init__(self, observation_space: Any, action_space: Any, every: int = 2) -> None:
        if int(every) < 1:
            raise ValueError(f"every must be >= 1; got {every!r}")
        self.every = int(every)
        self.n_controls = int(action_space.n) // 2
        self.t = 0

    def reset(self, seed: int | None) -> None:
        self.t = 0

    def act(self, observation: np.ndarray) -> int:
        self.t += 1
        push_right = int(observation[2] + 0.5 * observation[3] > 0)
        measure = self.t % self.every == 0
        return push_right + self.n_controls * int(measure)
