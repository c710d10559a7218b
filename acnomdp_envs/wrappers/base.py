"""The part the measure and macro wrappers share: configuration, reset, render, truth."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from acnomdp_envs.accounting import EpisodeGroundTruth, RewardAccountant
from acnomdp_envs.blind import blind_stepper
from acnomdp_envs.config import (
    ACNOMDPConfig,
    ActionEncoding,
    CostModel,
    Interface,
    ObsMode,
    RewardMode,
    StaleFill,
)
from acnomdp_envs.observations import ObservationFormatter
from acnomdp_envs.seeding import STICKY_BLOCK, fill_rng, sticky_rng

#: "No control applied yet this episode" (the first step never sticks).
_NO_CONTROL: Any = object()


def copy_frame(frame: Any) -> Any:
    """A copy of a cached render frame that shares no array with the cache."""
    return frame.copy() if isinstance(frame, np.ndarray) else frame


class ACNOMDPWrapper(gym.Wrapper[Any, Any, Any, Any], gym.utils.RecordConstructorArgs):
    """Base class of :class:`MeasureWrapper` and :class:`MacroWrapper`.

    Holds the :class:`~acnomdp_envs.config.ACNOMDPConfig`, the reward accountant and
    the observation formatter, and implements ``reset``, ``render`` and the env-side
    ground truth. Subclasses implement ``step``.

    The ground truth (:attr:`ground_truth`, :attr:`last_base_info`) lives on the
    wrapper for an evaluation harness; nothing of it reaches the agent.
    """

    interface: ClassVar[Interface]

    def __init__(
        self,
        env: gym.Env[Any, Any],
        cost: float,
        *,
        cost_model: CostModel = "bonus",
        reward_mode: RewardMode = "withhold",
        stale: StaleFill = "last",
        noise_std: float = 0.1,
        obs_flag: bool | None = None,
        obs_mode: ObsMode = "array",
        action_encoding: ActionEncoding = "flat",
        max_repeat: int = 3,
        time_limit: int | None = None,
        sticky_actions: float = 0.0,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(
            self,
            cost=cost,
            cost_model=cost_model,
            reward_mode=reward_mode,
            stale=stale,
            noise_std=noise_std,
            obs_flag=obs_flag,
            obs_mode=obs_mode,
            action_encoding=action_encoding,
            max_repeat=max_repeat,
            time_limit=time_limit,
            sticky_actions=sticky_actions,
        )
        gym.Wrapper.__init__(self, env)
        self.config = ACNOMDPConfig(
            cost=cost,
            cost_model=cost_model,
            reward_mode=reward_mode,
            stale=stale,
            noise_std=noise_std,
            obs_flag=obs_flag,
            obs_mode=obs_mode,
            action_encoding=action_encoding,
            max_repeat=max_repeat,
            time_limit=time_limit,
            sticky_actions=sticky_actions,
        ).with_interface_defaults(self.interface)
        cfg = self.config
        self._accountant = RewardAccountant(
            cfg.cost, cfg.cost_model, cfg.reward_mode, one_step=self.interface == "measure"
        )
        self._formatter = ObservationFormatter(
            env.observation_space,
            cfg.stale,
            bool(cfg.obs_flag),
            cfg.obs_mode,
            cfg.noise_std,
        )
        self.observation_space = self._formatter.observation_space
        self._time_limit = cfg.time_limit or 0  # 0: no limit of our own
        self._rng = np.random.default_rng()
        # Sticky actions: checked once per env step (a bool) and nothing else at p = 0.
        self._sticky = cfg.sticky_actions > 0
        self._sticky_p = cfg.sticky_actions
        self._sticky_rng = np.random.default_rng()
        self._sticky_draws: list[float] = []
        self._sticky_next = 0
        self._prev_control: Any = _NO_CONTROL
        self._steps_since_measurement = 0
        self._needs_reset = True
        self._frame: Any = None
        self._cache_frames = env.render_mode not in (None, "human")
        #: The base env's info of the most recent env step (env-side only).
        self.last_base_info: dict[str, Any] = {}
        # Unmeasured steps skip building the observation where the base env allows it.
        stepper = blind_stepper(env)
        self._env_step = env.step  # bound once: the hot path looks up no attributes
        self._blind_step = stepper.step if stepper is not None else env.step
        self._observe_now = stepper.observe if stepper is not None else None
        #: Set by the registry's entry point: ``spec`` is then the registered one.
        self._registered_spec = False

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
        if seed is not None:
            self._rng = fill_rng(seed)
            if self._sticky:
                self._sticky_rng = sticky_rng(seed)
                self._sticky_draws, self._sticky_next = [], 0
        self._prev_control = _NO_CONTROL
        self._accountant.reset()
        self._formatter.reset(self._rng)
        self._steps_since_measurement = 0
        self._needs_reset = False
        self.last_base_info = base_info
        self._on_measured()
        info = {
            "measured": True,
            "episode_measurements": 0,
            "episode_decisions": 0,
            "episode_env_steps": 0,
            "base_info": base_info,
        }
        return self._formatter.fresh(obs), info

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
    def _sticky_control(self, control: Any) -> Any:
        """The control to apply this env step under ``sticky_actions`` (p > 0 only).

        One uniform ``u`` from the sticky RNG per env step; if ``u < p`` and a control
        was applied earlier this episode, that control is applied again.
        """
        i = self._sticky_next
        if i == len(self._sticky_draws):
            self._sticky_draws, i = self._sticky_rng.random(STICKY_BLOCK).tolist(), 0
        self._sticky_next = i + 1
        prev = self._prev_control
        if self._sticky_draws[i] < self._sticky_p and prev is not _NO_CONTROL:
            self._accountant.sticky_repeats += 1
            return prev
        self._prev_control = control
        return control

    def _check_can_step(self) -> None:
        if self._needs_reset:
            raise gym.error.ResetNeeded(
                "step() called before reset() or after the episode ended; call reset()"
            )

    def _finish(self, terminated: bool, truncated: bool) -> None:
        acc = self._accountant
        acc.terminated = terminated
        acc.truncated = truncated
        self._needs_reset = True

    def _info(
        self,
        measured: bool,
        intrinsic: float,
        extrinsic: float,
        env_steps: int,
        base_info: dict[str, Any] | None,
    ) -> dict[str, Any]:
        """The agent-visible info of a step: what was paid and the running counts.

        ``base_info`` (the base env's own info) is included only for measured steps.
        """
        info = self._accountant.step_info(measured, intrinsic, extrinsic, env_steps)
        if base_info is not None:
            info["base_info"] = base_info
        return info
