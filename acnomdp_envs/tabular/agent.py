"""The solver's optimal policy as an agent of the leaderboard protocol.

:class:`OracleAgent` plays a solved policy from exactly what an agent receives: the
observation (one-hot state when measured), the reward paid and the info. It tracks
the env steps since reset and, on the measure interface, its node of the belief tree
(last measured state and controls since; with ``reward_mode="reveal"`` also the
rewards those steps paid, read from ``observe``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from acnomdp_envs.tabular.solver import MacroPolicy, MeasurePolicy, Solution


def _state_of(observation: Any, n_states: int) -> int:
    """The state shown by a measured observation (one-hot, flagged, or dict)."""
    obs = observation["observation"] if isinstance(observation, dict) else observation
    arr = np.asarray(obs).reshape(-1)
    if arr.size == 1:  # an integer state
        return int(arr[0])
    return int(np.argmax(arr[:n_states]))


class OracleAgent:
    """Plays an optimal policy of a tabular AC-NOMDP (flat action encoding).

    Args:
        observation_space, action_space: The AC-NOMDP's spaces (protocol).
        env_id: A registered tabular id to solve (with ``env_kwargs``), when no
            ``solution`` is given.
        env_kwargs: Keyword arguments of ``env_id`` (the track's).
        interface: ``"measure"`` or ``"macro"`` (default: the class's,
            ``"measure"`` here, ``"macro"`` for :class:`MacroOracleAgent`).
        horizon: ``H`` of the measure solver (default: the task's).
        solution: A solved :class:`~acnomdp_envs.tabular.solver.Solution` to play.
        bonus: With ``solution``: the intrinsic reward of an unmeasured step (``c``
            with ``cost_model="bonus"``, else 0), read from ``env_id`` otherwise.
        reveal: With ``solution``: whether ``reward_mode`` is ``"reveal"`` (the
            agent then reads the rewards of unmeasured steps from ``observe``).

    Example:
        >>> import gymnasium as gym
        >>> import acnomdp_envs
        >>> env = gym.make("ACNOMDP-FrozenLake4x4-v0")
        >>> agent = OracleAgent(env.observation_space, env.action_space,
        ...                     env_id="ACNOMDP-FrozenLake4x4-v0")
        >>> obs, info = env.reset(seed=0)
        >>> agent.reset(seed=0)
        >>> int(agent.act(obs)) in range(env.action_space.n)
        True
    """

    interface = "measure"
    action_encoding = "flat"

    def __init__(
        self,
        observation_space: spaces.Space[Any],
        action_space: spaces.Space[Any],
        *,
        env_id: str | None = None,
        env_kwargs: dict[str, Any] | None = None,
        interface: str | None = None,
        horizon: int | None = None,
        solution: Solution | None = None,
        bonus: float = 0.0,
        reveal: bool = False,
    ) -> None:
        interface = type(self).interface if interface is None else interface
        if interface not in ("measure", "macro"):
            raise ValueError(f"interface must be 'measure' or 'macro'; got {interface!r}")
        self.interface = interface
        if solution is None:
            if env_id is None:
                raise ValueError("env_id must be given when no solution is")
            from acnomdp_envs.tabular.api import solve_env

            solved = solve_env(env_id, interface=interface, horizon=horizon, **(env_kwargs or {}))
            solution, bonus, reveal = solved.solution, solved.cfg.bonus, solved.reveal
        self.solution = solution
        self.policy = solution.policy
        if interface == "measure" and not isinstance(self.policy, MeasurePolicy):
            raise ValueError("interface='measure' needs a measure-interface solution")
        if interface == "macro" and not isinstance(self.policy, MacroPolicy):
            raise ValueError("interface='macro' needs a macro-interface solution")
        if not isinstance(action_space, spaces.Discrete):
            raise ValueError(f"action_space must be Discrete (flat encoding); got {action_space}")
        self.n_actions = self.policy.n_actions
        self.n_states = int(solution.state_values.shape[0])
        self._bonus = float(bonus)
        self._reveal = bool(reveal)
        self.reset(None)

    def reset(self, seed: int | None) -> None:
        """Start an episode: the reset observation is measured."""
        self._t = 0  # env steps taken this episode
        self._node = -1
        self._last_action = -1  # -1: none yet (the reset observation is measured)
        self._last_reward = 0.0

    def _observation_class(self) -> int:
        policy = self.policy
        assert isinstance(policy, MeasurePolicy)
        classes = policy.tree.classes
        if not self._reveal or classes.size == 1:
            return 0
        r = self._last_reward - self._bonus
        return int(np.argmin(np.abs(classes - r)))

    def act(self, observation: Any) -> int:
        """The optimal flat action for the current step."""
        policy = self.policy
        A = self.n_actions
        if self._last_action >= 0:  # the previous decision's env steps (k on macro)
            self._t += self._last_action // A + 1 if isinstance(policy, MacroPolicy) else 1
        if isinstance(policy, MacroPolicy):
            self._last_action = policy.act(self._t, _state_of(observation, self.n_states))
            return self._last_action
        if self._last_action < 0 or self._last_action >= A:  # measured: a root node
            node = _state_of(observation, self.n_states)
        else:
            node = int(policy.tree.child[self._node, self._last_action, self._observation_class()])
        if node >= policy.tree.n_nodes:  # a belief the solver dropped (probability ~0)
            node, action = -1, A  # control 0, measured
        else:
            action = policy.act(self._t, node)
        self._node = node
        self._last_action = action
        return action

    def observe(
        self, reward: float, terminated: bool, truncated: bool, info: dict[str, Any]
    ) -> None:
        """Record the reward paid (it identifies the belief with ``"reveal"``)."""
        self._last_reward = float(reward)


class MacroOracleAgent(OracleAgent):
    """:class:`OracleAgent` declaring the macro interface (for harnesses that read the
    interface from the class before building the agent).

    Example:
        >>> MacroOracleAgent.interface
        'macro'
    """

    interface = "macro"
