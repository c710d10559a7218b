"""The macro-step (DMSOA-style) interface: a control and a repeat count ``k``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from acnomdp_envs.actions import MacroActionCodec
from acnomdp_envs.wrappers.base import ACNOMDPWrapper


class MacroWrapper(ACNOMDPWrapper):
    """An AC-NOMDP whose actions are ``(control, k)``: apply ``control`` k times.

    Only the k-th resulting state is measured: steps ``1..k-1`` are unmeasured and pay
    the unmeasured reward of :mod:`acnomdp_envs.accounting`, step ``k`` is measured.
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

    def __init__(self, env: gym.Env[Any, Any], cost: float, **kwargs: Any) -> None:
        super().__init__(env, cost, **kwargs)
        self._codec = MacroActionCodec(
            env.action_space, self.config.action_encoding, self.config.max_repeat
        )
        self.action_space = self._codec.space

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Apply the control k times; observe only the state after the last one."""
        control, k = self._codec.decode(action)
        if self._needs_reset:
            self._check_can_step()
        acc = self._accountant
        env_step, blind_step, pay, limit = (
            self.env.step,
            self._blind_step,
            acc.pay,
            self._time_limit,
        )
        step_rewards: list[float] = []
        intrinsic = extrinsic = 0.0
        terminated = truncated = False
        obs: Any = None
        base_info: dict[str, Any] = {}
        sticky = self._sticky
        applied = control
        for i in range(k):
            last = i == k - 1
            if sticky:  # every env step of the macro step draws
                applied = self._sticky_control(control)
            # Steps 1..k-1 are never observed: skip their screen where the base allows it.
            obs, reward, terminated, truncated, base_info = (env_step if last else blind_step)(
                applied
            )
            if limit and acc.env_steps + 1 >= limit:
                truncated = True
            done = bool(terminated or truncated)
            if done and not last and self._observe_now is not None:
                obs = self._observe_now()  # the episode ended early: its end is measured
            paid, step_intrinsic, step_extrinsic = pay(float(reward), done or last, done, applied)
            step_rewards.append(paid)
            intrinsic += step_intrinsic
            extrinsic += step_extrinsic
            if done:
                break
        acc.end_decision(len(step_rewards))
        self.last_base_info = base_info
        self._steps_since_measurement = 0
        out = self._formatter.fresh(obs)
        self._on_measured()
        terminated, truncated = bool(terminated), bool(truncated)
        if terminated or truncated:
            self._finish(terminated, truncated)
        info = self._info(True, intrinsic, extrinsic, len(step_rewards), base_info)
        info["step_rewards"] = tuple(step_rewards)
        info["repeat"] = k
        return out, sum(step_rewards), terminated, truncated, info
