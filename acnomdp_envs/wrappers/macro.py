"""The macro-step (DMSOA-style) interface: a control and a repeat count ``k``."""

from __future__ import annotations

from typing import Any

from acnomdp_envs.layer import reset_needed
from acnomdp_envs.wrappers.base import ACNOMDPWrapper, StepResult


class MacroWrapper(ACNOMDPWrapper):
    """An AC-NOMDP whose actions are ``(control, k)``: apply ``control`` k times.

    Only the k-th resulting state is measured: steps ``1..k-1`` are unmeasured and pay
    the unmeasured reward of :mod:`acnomdp_envs.rules.payment`, step ``k`` is measured.
    If the episode ends after ``j < k`` steps, the macro step returns at once with the
    final state measured (so every decision ends in exactly one measurement). The
    reward returned is the sum over the steps taken; ``info["step_rewards"]`` lists
    them so an agent can discount with ``gamma**i``, and ``info["env_steps"]`` is
    the number of env steps taken.

    Args:
        env: The base environment.
        cost: The measurement cost ``c`` (see :class:`~acnomdp_envs.config.ACNOMDPConfig`
            for this and every keyword argument; ``max_repeat`` is ``K``).

    Example:
        >>> import gymnasium as gym
        >>> from acnomdp_envs import MacroWrapper
        >>> env = MacroWrapper(gym.make("CartPole-v1"), cost=1.1, max_repeat=3)
        >>> env.action_space
        Discrete(6)
        >>> obs, info = env.reset(seed=0)
        >>> obs, reward, terminated, truncated, info = env.step(0 + 2 * 2)  # left, k=3
        >>> info["env_steps"], info["step_rewards"], round(reward, 6)
        (3, (1.1, 1.1, 1.0), 3.2)
    """

    interface = "macro"

    def step(self, action: Any) -> StepResult:
        """Apply the control k times; observe only the state after the last one."""
        layer = self._layer
        control = layer.decide(action)
        if layer.needs_reset:
            raise reset_needed()
        applied = control
        closes = False
        while not closes:
            if self._sticky_p:  # every env step of a macro step draws
                applied = layer.sticky_control(control, self._sticky_p)
            # Steps 1..k-1 are never observed: skip their screen where the base allows it.
            observed = layer.taken + 1 == layer.k
            base_step = self._env_step if observed else self._blind_step
            obs, reward, terminated, truncated, base_info = base_step(applied)
            if self._time_limit and self._accountant.env_steps + 1 >= self._time_limit:
                truncated = True  # the wrapper's own time limit, in env steps
            if (terminated or truncated) and not observed and self._observe_now is not None:
                obs = self._observe_now()  # the episode ended early: its end is measured
            closes = layer.pay(float(reward), bool(terminated), bool(truncated), applied)
        layer.last_base_info = base_info
        out, paid, info = layer.close(obs, base_info)
        if self._cache_frames:
            self._on_measured()
        return out, paid, bool(terminated), bool(truncated), info
