"""The one-step (OSMBOA-style) interface: each action carries a measure bit."""

from __future__ import annotations

from typing import Any

from acnomdp_envs.layer import reset_needed
from acnomdp_envs.wrappers.base import ACNOMDPWrapper, StepResult


class MeasureWrapper(ACNOMDPWrapper):
    """An AC-NOMDP whose actions are ``(control, measure)`` pairs.

    The measurement choice made with the action at time ``t`` decides whether
    ``s_{t+1}`` is observed; the reset observation is measured and free. An unmeasured
    step returns the stale fill (``stale``) with the freshness flag off, pays the
    reward of the table in :mod:`acnomdp_envs.rules.payment`, and its info carries no
    base-env info. Works on any Gymnasium env with a Discrete or Box action space
    (``action_encoding="tuple"`` for any other).

    Args:
        env: The base environment.
        cost: The measurement cost ``c`` (see :class:`~acnomdp_envs.config.ACNOMDPConfig`
            for this and every keyword argument).

    Example:
        >>> import gymnasium as gym
        >>> from acnomdp_envs import MeasureWrapper
        >>> env = MeasureWrapper(gym.make("CartPole-v1"), cost=1.1)
        >>> env.action_space, env.observation_space.shape
        (Discrete(4), (5,))
        >>> obs, info = env.reset(seed=0)
        >>> obs, reward, terminated, truncated, info = env.step(0)  # push left, no measure
        >>> float(obs[-1]), reward, info["measured"]
        (0.0, 1.1, False)
        >>> obs, reward, *_ = env.step(2 + 1)  # push right and measure
        >>> float(obs[-1]), reward
        (1.0, 1.0)
    """

    interface = "measure"

    def step(self, action: Any) -> StepResult:
        """Apply the control; observe the next state only if the action measures."""
        layer = self._layer
        control = layer.decide(action)
        if layer.needs_reset:
            raise reset_needed()
        if self._sticky_p:
            control = layer.sticky_control(control, self._sticky_p)
        measured = layer.measure
        base_step = self._env_step if measured else self._blind_step
        obs, reward, terminated, truncated, base_info = base_step(control)
        terminated, truncated = bool(terminated), bool(truncated)
        if self._time_limit and self._accountant.env_steps + 1 >= self._time_limit:
            truncated = True  # the wrapper's own time limit, in env steps
        layer.pay(float(reward), terminated, truncated, control)
        layer.last_base_info = base_info
        out, paid, info = layer.close(obs, base_info)
        if measured and self._cache_frames:
            self._on_measured()
        return out, paid, terminated, truncated, info
