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
from acnomdp_envs.decision import Decision
from acnomdp_envs.info import BASE_INFO
from acnomdp_envs.seeding import fill_rng, sticky_rng

StepResult = tuple[Any, float, bool, bool, dict[str, Any]]


def copy_frame(frame: Any) -> Any:
    """A copy of a cached render frame that shares no array with the cache."""
    return frame.copy() if isinstance(frame, np.ndarray) else frame


class ACNOMDPWrapper(gym.Wrapper[Any, Any, Any, Any], gym.utils.RecordConstructorArgs):
    """Base class of :class:`MeasureWrapper` and :class:`MacroWrapper`.

    Holds the :class:`~acnomdp_envs.config.ACNOMDPConfig` and the
    :class:`~acnomdp_envs.decision.Decision` (accountant, observation formatter, codec)
    and implements ``reset``, ``render`` and the env-side ground truth. ``step`` is the
    decision state machine compiled at construction for the subclass's interface
    (:func:`~acnomdp_envs.decision.measure_step`, :func:`~acnomdp_envs.decision.macro_step`).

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
        self._decision = Decision(
            self.config, self.interface, env.observation_space, env.action_space
        )
        self._accountant = self._decision.acc
        self._formatter = self._decision.fmt
        self._codec = self._decision.codec
        self.observation_space = self._formatter.observation_space
        self.action_space = self._codec.space
        self._frame: Any = None
        self._cache_frames = env.render_mode not in (None, "human")
        # Unmeasured steps skip building the observation where the base env allows it.
        stepper = blind_stepper(env)
        self._env_step = env.step  # bound once: the hot path looks up no attributes
        self.__blind_step: Callable[[Any], Any] = stepper.step if stepper is not None else env.step
        self.__observe_now: Callable[[], Any] | None = (
            stepper.observe if stepper is not None else None
        )
        #: Set by the registry's entry point: ``spec`` is then the registered one.
        self._registered_spec = False
        self._compile()

    # --------------------------------------------------------------- step
    def _compile(self) -> None:
        """(Re)build ``step``: the flat, compiled decision of the subclass's interface."""
        self.step: Callable[[Any], StepResult] = self._compile_step()  # type: ignore[method-assign,assignment]

    def _compile_step(self) -> Callable[[Any], StepResult]:
        raise NotImplementedError

    def step(self, action: Any) -> StepResult:
        """One decision (the instance's ``step`` is its compiled, flat form)."""
        step: Callable[[Any], StepResult] = self.__dict__["step"]
        return step(action)

    @property
    def _blind_step(self) -> Callable[[Any], Any]:
        """Steps the base env without building its observation (unmeasured steps)."""
        return self.__blind_step

    @_blind_step.setter
    def _blind_step(self, stepper: Callable[[Any], Any]) -> None:
        self.__blind_step = stepper
        self._compile()

    @property
    def _observe_now(self) -> Callable[[], Any] | None:
        """Fetches the observation a blind step skipped (``None``: every step builds it)."""
        return self.__observe_now

    @_observe_now.setter
    def _observe_now(self, observe: Callable[[], Any] | None) -> None:
        self.__observe_now = observe
        self._compile()

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state.pop("step", None)  # a compiled function: rebuilt on unpickling
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._compile()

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
        decision = self._decision
        if seed is not None and self.config.sticky_actions > 0:
            decision.seed_sticky(sticky_rng(seed))
        out, info = decision.reset(None if seed is None else fill_rng(seed), obs)
        decision.last_base_info = base_info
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
        info: dict[str, Any] = self._decision.last_base_info
        return info


with_settings_signature(ACNOMDPWrapper.__init__, "env")
