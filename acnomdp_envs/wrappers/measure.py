"""The one-step (OSMBOA-style) interface: each action carries a measure bit."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from acnomdp_envs.actions import MeasureActionCodec
from acnomdp_envs.wrappers.base import ACNOMDPWrapper


class MeasureWrapper(ACNOMDPWrapper):
    """An AC-NOMDP whose actions are ``(control, measure)`` pairs.

    The measurement choice made with the action at time ``t`` decides whether
    ``s_{t+1}`` is observed; the reset observation is measured and free. An unmeasured
    step returns the stale fill (``stale``) with the freshness flag off, pays the
    reward of the table in :mod:`acnomdp_envs.accounting`, and its info carries no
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

    def __init__(self, env: gym.Env[Any, Any], cost: float, **kwargs: Any) -> None:
        super().__init__(env, cost, **kwargs)
        self._codec = MeasureActionCodec(env.action_space, self.config.action_encoding)
        self.action_space = self._codec.space
        # Bound methods looked up once: the step below is every agent's hot path.
        self._decode = self._codec.decode
        self._pay = self._accountant.pay
        self._fresh = self._formatter.fresh
        self._stale = self._formatter.stale

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Apply the control; observe the next state only if the action measures."""
        # The hot path of every measure-interface agent: kept flat on purpose (no
        # helper calls beyond the codec, the base env, the accountant and the
        # formatter); ACNOMDPWrapper._info documents the info it builds.
        control, measure = self._decode(action)
        if self._needs_reset:
            self._check_can_step()
        acc = self._accountant
        if self._sticky:
            control = self._sticky_control(control)
        step = self._env_step if measure else self._blind_step  # no screen fetch if unseen
        obs, reward, terminated, truncated, base_info = step(control)
        if self._time_limit and acc.env_steps + 1 >= self._time_limit:
            truncated = True
        paid, intrinsic, extrinsic = self._pay(
            float(reward), measure, terminated or truncated, control
        )
        self.last_base_info = base_info
        if measure:
            self._steps_since_measurement = 0
            out = self._fresh(obs)
            if self._cache_frames:
                self._on_measured()
            info = {
                "measured": True,
                "reward_intrinsic": intrinsic,
                "reward_extrinsic": extrinsic,
                "env_steps": 1,
                "episode_measurements": acc.measurements,
                "episode_decisions": acc.env_steps,
                "episode_env_steps": acc.env_steps,
                "base_info": base_info,
            }
        else:
            self._steps_since_measurement += 1
            out = self._stale(self._steps_since_measurement)
            info = {
                "measured": False,
                "reward_intrinsic": intrinsic,
                "reward_extrinsic": extrinsic,
                "env_steps": 1,
                "episode_measurements": acc.measurements,
                "episode_decisions": acc.env_steps,
                "episode_env_steps": acc.env_steps,
            }
        if terminated or truncated:
            self._finish(bool(terminated), bool(truncated))
            return out, paid, bool(terminated), bool(truncated), info
        return out, paid, False, False, info
