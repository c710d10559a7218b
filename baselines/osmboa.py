"""OSMBOA: one double-DQN over the flat measure interface ``Discrete(2n)``.

The input is what the measure interface shows: the last measured observation and the
freshness flag (``stale="last"``, ``obs_flag`` on, the registered defaults). Action
``a = control + n * measure``.

With ``m`` sensors (the env's ``sensors=``) the same network chooses the sensor too,
through the *flattened* action: ``Discrete(n * (m + 1))``, ``a = control + n * choice``,
one Q value per (control, choice) pair, the observation's ``m`` flags as input. We
chose the flat action over an extra head because OSMBOA already values every
(control, measure) pair jointly -- the measure bit becomes a choice among ``m + 1``
-- and nothing else changes (``tests/test_baselines_sensors.py``: the code path only).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from baselines.dqn import DQNAgent
from baselines.replay import Batch


class OSMBOA(DQNAgent):
    """One-step memory-based observationless agent (Bellinger et al.), double DQN.

    A leaderboard agent (``interface = "measure"``, flat encoding) whose ``act`` is the
    greedy policy, loadable from saved weights.

    Example:
        >>> import gymnasium as gym
        >>> import acnomdp_envs
        >>> env = gym.make("ACNOMDP-CartPole-v0")
        >>> agent = OSMBOA(env.observation_space, env.action_space, seed=0)
        >>> obs, _ = env.reset(seed=0)
        >>> agent.reset(seed=0)
        >>> env.action_space.contains(agent.act(obs))
        True
    """

    interface = "measure"

    def _build(self) -> None:
        super()._build()
        self.n_actions = int(self.action_space.n)  # type: ignore[attr-defined]
        self.values = {"q": self._value("q", self._net(self.n_actions))}
        self.q = self.values["q"]

    def greedy(self, x: np.ndarray) -> int:
        """``argmax_a Q(x, a)`` over the ``2n`` (control, measure) pairs."""
        with torch.no_grad():
            return int(self.q.online(self._tensor(x).unsqueeze(0)).argmax())

    def explore(self, x: np.ndarray, epsilon: float) -> tuple[int, np.ndarray]:
        """Uniform over ``Discrete(2n)`` with probability ``epsilon``, else greedy."""
        if self.rng.random() < epsilon:
            a = int(self.rng.integers(self.n_actions))
        else:
            a = self.greedy(x)
        return a, np.array([a], dtype=np.int64)

    def learn(self, batch: Batch) -> tuple[np.ndarray, float]:
        """One double-DQN step."""
        obs, actions, returns, discounts, next_obs, weights = self._batch(batch)
        td, loss, _ = self.q.td_update(obs, actions, returns, discounts, next_obs, weights)
        return td.cpu().numpy(), loss

    def q_values(self, observation: Any) -> np.ndarray:
        """Q values of a preprocessed observation (for analysis)."""
        with torch.no_grad():
            q = self.q.online(self._tensor(observation).unsqueeze(0))[0]
        values: np.ndarray = q.cpu().numpy()
        return values
