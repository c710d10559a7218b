"""A solved measure-interface policy with sensors, played from what the agent receives.

:class:`SensorOracleAgent` plays a
:class:`~acnomdp_envs.tabular.sensor_solver.SensorMeasurePolicy` on an env made with
the same ``sensors=`` (flat actions ``control + |A| * choice``). It tracks the env
steps since reset and its node of the belief tree: after an exact reading the state
read; after no reading or a noisy one the child of (control, the reading shown, the
reward seen when the agent sees it -- ``info["reward_extrinsic"]``).

Example:
    >>> import gymnasium as gym
    >>> import acnomdp_envs
    >>> from acnomdp_envs.rules.sensors import Sensor
    >>> from acnomdp_envs.tabular.api import solver_config
    >>> from acnomdp_envs.tabular.sensor_solver import solve_measure_sensors
    >>> sensors = [Sensor("dear", 0.05), Sensor("cheap", 0.02, reveals_reward=False)]
    >>> mdp, cfg = solver_config("ACNOMDP-TrapChain-v0", horizon=2, sensors=sensors)
    >>> agent = SensorOracleAgent(solve_measure_sensors(mdp, cfg))
    >>> env = gym.make("ACNOMDP-TrapChain-v0", sensors=sensors)
    >>> obs, info = env.reset(seed=0)
    >>> agent.reset(seed=0)
    >>> int(agent.act(obs)) in range(env.action_space.n)
    True
"""

from __future__ import annotations

from typing import Any

import numpy as np

from acnomdp_envs.tabular.sensor_solver import SensorMeasurePolicy
from acnomdp_envs.tabular.solver import Solution

#: Solutions by (env_id, env_kwargs, horizon), solved once per process.
_SOLVED: dict[str, Solution] = {}


def solve_for_agent(env_id: str, env_kwargs: dict[str, Any], horizon: int | None) -> Solution:
    """The capped measure solution of ``gym.make(env_id, **env_kwargs)`` (with its
    ``sensors``), cached per arguments."""
    from acnomdp_envs.tabular.api import solver_config
    from acnomdp_envs.tabular.sensor_solver import solve_measure_sensors

    key = repr((env_id, sorted(env_kwargs.items()), horizon))
    if key not in _SOLVED:
        mdp, cfg = solver_config(env_id, horizon, **env_kwargs)
        if cfg.sensors is None:
            raise ValueError(f"env_kwargs must give sensors for {env_id!r}; got {env_kwargs!r}")
        _SOLVED[key] = solve_measure_sensors(mdp, cfg)
    return _SOLVED[key]


class SensorOracleAgent:
    """Plays a measure-interface solution with sensors, flat actions (the leaderboard's
    agent protocol: ``interface``, ``action_encoding``, ``reset``, ``act``, ``observe``).

    Args:
        observation_space, action_space: The env's spaces (protocol; unused).
        env_id, env_kwargs, horizon: Solve ``gym.make(env_id, **env_kwargs)`` (its
            ``sensors`` among the kwargs, in either form) with the cap ``horizon`` when
            no ``solution`` is given.
        solution: From :func:`~acnomdp_envs.tabular.sensor_solver.solve_measure_sensors`
            (the lower bound's: the upper bound's free reveals are no moves of the env).
    """

    interface = "measure"
    action_encoding = "flat"

    def __init__(
        self,
        observation_space: Any = None,
        action_space: Any = None,
        *,
        env_id: str | None = None,
        env_kwargs: dict[str, Any] | None = None,
        horizon: int | None = None,
        solution: Solution | None = None,
    ) -> None:
        if isinstance(observation_space, Solution):  # SensorOracleAgent(solution)
            solution, observation_space = observation_space, None
        if solution is None:
            if env_id is None:
                raise ValueError("env_id must be given when no solution is")
            solution = solve_for_agent(env_id, dict(env_kwargs or {}), horizon)
        if not isinstance(solution.policy, SensorMeasurePolicy):
            raise ValueError("solution must be a measure-interface solution with sensors")
        self.policy: SensorMeasurePolicy = solution.policy
        self.n_states = int(solution.state_values.shape[0])
        self.reset(None)

    def reset(self, seed: int | None) -> None:
        """Start an episode: the reset state is shown exactly."""
        self._t = 0
        self._node = -1
        self._last = -1  # the previous flat action (-1: none yet)
        self._extrinsic = 0.0

    def _state(self, observation: Any) -> int:
        obs = observation["observation"] if isinstance(observation, dict) else observation
        arr = np.asarray(obs).reshape(-1)
        return int(arr[0]) if arr.size == 1 else int(np.argmax(arr[: self.n_states]))

    def act(self, observation: Any) -> int:
        """The optimal flat action for the current step."""
        policy, A = self.policy, self.policy.n_actions
        tree, sensors = policy.tree, policy.sensors
        if self._last < 0:
            node = self._state(observation)
        else:
            self._t += 1
            control, choice = self._last % A, self._last // A
            if sensors.exact[choice]:
                node = self._state(observation)
            else:
                reading = -1 if choice == 0 else self._state(observation)
                branch = tree.branch_of(choice, reading, self._extrinsic)
                node = int(tree.child[self._node, control, branch]) if self._node >= 0 else -1
                if node >= tree.n_nodes:  # a certain posterior (or a dropped belief)
                    node = self._collapsed_state(control, branch)
        self._node = node
        if node < 0:  # a belief the solver dropped (probability ~0): read exactly
            choices = sensors.exact_choices
            self._last = A * (choices[0] if choices else 0)
        else:
            self._last = policy.act(self._t, node)
        return self._last

    def _collapsed_state(self, control: int, branch: int) -> int:
        """The state a noisy reading left no doubt about (-1: none, a dropped belief)."""
        col = self.policy.tree.collapsed
        hit = (col["node"] == self._node) & (col["control"] == control)
        hit &= col["branch"] == branch
        return int(col["state"][hit][0]) if hit.any() else -1

    def observe(
        self, reward: float, terminated: bool, truncated: bool, info: dict[str, Any]
    ) -> None:
        """Record the extrinsic reward paid (it identifies the belief when seen)."""
        self._extrinsic = float(info.get("reward_extrinsic", 0.0))
