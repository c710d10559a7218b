"""The part the measure and macro wrappers share: configuration, reset, render, truth."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from acnomdp_envs.accounting import EpisodeGroundTruth
from acnomdp_envs.blind import blind_stepper
from acnomdp_envs.config import (
    SETTING_DEFAULTS,
    ACNOMDPConfig,
    ACNOMDPSettings,
    Interface,
    Unpack,
    with_settings_signature,
)
from acnomdp_envs.info import BASE_INFO
from acnomdp_envs.layer import build_layer
from acnomdp_envs.seeding import fill_rng, sensor_rngs, sticky_rng

StepResult = tuple[Any, float, bool, bool, dict[str, Any]]


def copy_frame(frame: Any) -> Any:
    """A copy of a cached render frame that shares no array with the cache."""
    return frame.copy() if isinstance(frame, np.ndarray) else frame


class ACNOMDPWrapper(gym.Wrapper[Any, Any, Any, Any], gym.utils.RecordConstructorArgs):
    """Base class of :class:`MeasureWrapper` and :class:`MacroWrapper`.

    Holds the :class:`~acnomdp_envs.config.ACNOMDPConfig` and the agent's
    :class:`~acnomdp_envs.layer.AgentLayer` (accountant, observation formatter, codec,
    measurement rule) and implements ``reset``, ``render`` and the env-side ground
    truth; each subclass's ``step`` drives the layer for its interface.

    The ground truth (:attr:`ground_truth`, :attr:`last_base_info`) lives on the
    wrapper for an evaluation harness; nothing of it reaches the agent.
    """

    interface: ClassVar[Interface]

    def __init__(
        self, env: gym.Env[Any, Any], cost: float, **settings: Unpack[ACNOMDPSettings]
    ) -> None:
        # Recorded as given (every setting, defaults included): spec.make() remakes it.
        gym.utils.RecordConstructorArgs.__init__(
            self, cost=cost, **{**SETTING_DEFAULTS, **settings}
        )
        gym.Wrapper.__init__(self, env)
        self.config = ACNOMDPConfig(cost=cost, **settings).with_interface_defaults(self.interface)
        self._layer = build_layer(
            self.config, self.interface, env.observation_space, env.action_space
        )
        self._accountant = self._layer.accountant
        self._formatter = self._layer.formatter
        self._codec = self._layer.codec
        self.observation_space = self._formatter.observation_space
        self.action_space = self._codec.space
        self._frame: Any = None
        self._cache_frames = env.render_mode not in (None, "human")
        self._env_step = env.step
        # Unmeasured steps skip building the observation where the base env allows it.
        stepper = blind_stepper(env)
        #: Steps the base env without building its observation (unmeasured steps).
        self._blind_step: Callable[[Any], Any] = stepper.step if stepper is not None else env.step
        #: Fetches the observation a blind step skipped (``None``: every step builds it).
        self._observe_now: Callable[[], Any] | None = (
            stepper.observe if stepper is not None else None
        )
        #: Set by the registry's entry point: ``spec`` is then the registered one.
        self._registered_spec = False
        self._time_limit = self.config.time_limit or 0  # in env steps; 0: none of its own
        self._sticky_p = self.config.sticky_actions

    # ---------------------------------------------------------------- spec
    @property
    def spec(self) -> gym.envs.registration.EnvSpec | None:  # type: ignore[override]
        """The registered spec for ``gym.make`` ids, else the base spec plus this wrapper."""
        if self._registered_spec:
            return self.env.spec
        return super().spec

    # --------------------------------------------------------------- truth
    @property
    def ground_truth(self) -> EpisodeGroundTruth:
        """The env-side truth of the current episode (for evaluation, not for agents)."""
        return self._accountant.snapshot()

    # --------------------------------------------------------------- reset
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset the base env; the reset observation is measured and free."""
        obs, base_info = self.env.reset(seed=seed, options=options)
        layer = self._layer
        if seed is not None and self.config.sticky_actions > 0:
            layer.seed_sticky(sticky_rng(seed))
        if seed is not None and layer.suite is not None:
            layer.seed_sensors(sensor_rngs(seed, layer.suite.m))
        out, info = layer.reset(None if seed is None else fill_rng(seed), obs)
        layer.last_base_info = base_info
        self._on_measured()
        info[BASE_INFO] = base_info
        return out, info

    # -------------------------------------------------------------- render
    def _on_measured(self) -> None:
        """Cache the frame of a measured state, so stale steps can show it."""
        if self._cache_frames:
            self._frame = self.env.render()

    def render(self) -> Any:
        """The frame of the last *measured* state (``"human"`` mode renders the base).

        While unmeasured, ``rgb_array``/``ansi`` rendering returns a copy of the frame
        cached at the last measurement: a render reveals no more than an observation.
        """
        if not self._cache_frames:
            return self.env.render()
        return copy_frame(self._frame)

    # ------------------------------------------------------------- helpers
    @property
    def last_base_info(self) -> dict[str, Any]:
        """The base env's info of the most recent env step (env-side only)."""
        info: dict[str, Any] = self._layer.last_base_info
        return info


with_settings_signature(ACNOMDPWrapper.__init__, "env")
