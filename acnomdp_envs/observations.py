"""What the agent observes: fresh measurements, stale fills and the freshness flag.

:class:`ObservationFormatter` owns the observation space an AC-NOMDP exposes and
turns the base env's observation (when measured) or nothing (when unmeasured) into the
observation the agent receives. It keeps one preallocated buffer and returns a copy, so
no returned array is ever shared with the wrapper or with an earlier return.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
from gymnasium import spaces

from acnomdp_envs.config import ObsMode, StaleFill
from acnomdp_envs.rules.stale import STALE_FILLS
from acnomdp_envs.rules.stale import StaleFill as StaleFillRule

#: Largest value of the ``steps_since_measurement`` entry of the dict observation.
MAX_STALE_STEPS = 2**31 - 1


def flag_on_value(space: spaces.Box) -> int:
    """The flag's "fresh" value: 255 for uint8 images (visible in a frame), else 1."""
    return 255 if space.dtype == np.uint8 and len(space.shape) >= 2 else 1


def flagged_space(space: spaces.Space[Any], width: int = 1) -> spaces.Box:
    """The observation space of ``space`` with a freshness flag appended (``width``
    flags with sensors: one per sensor).

    Vectors ``(d,)`` become ``(d + 1,)``; images ``(H, W[, C])`` get one extra column
    ``(H, W + 1[, C])``. The flag's bounds are ``[0, on]`` with ``on`` from
    :func:`flag_on_value`; dtype and the base bounds are kept exactly.

    Example:
        >>> flagged_space(spaces.Box(-1.0, 1.0, (4,))).shape
        (5,)
        >>> flagged_space(spaces.Box(0, 255, (210, 160, 3), np.uint8)).shape
        (210, 161, 3)
    """
    if not isinstance(space, spaces.Box) or len(space.shape) == 0:
        raise ValueError(
            f"obs_flag=True needs a Box observation space with at least one dimension "
            f"to carry the flag; got {space}. Use obs_flag=False or obs_mode='dict'."
        )
    on = flag_on_value(space)
    axis = 0 if len(space.shape) == 1 else 1
    column_shape = list(space.shape)
    column_shape[axis] = width
    low = np.concatenate([space.low, np.zeros(column_shape, space.dtype)], axis=axis)
    high = np.concatenate([space.high, np.full(column_shape, on, space.dtype)], axis=axis)
    return spaces.Box(low=low, high=high, dtype=space.dtype)  # type: ignore[arg-type]


def dict_space(space: spaces.Space[Any]) -> spaces.Dict:
    """The ``obs_mode="dict"`` observation space around ``space``."""
    return spaces.Dict(
        {
            "observation": space,
            "measured": spaces.Discrete(2),
            "steps_since_measurement": spaces.Box(0, MAX_STALE_STEPS, (1,), np.int64),
        }
    )


class ObservationFormatter:
    """Builds the agent's observation from fresh measurements and stale fills.

    Args:
        base_space: The base env's observation space.
        stale: The unmeasured fill, a name in :data:`acnomdp_envs.rules.STALE_FILLS`.
        obs_flag: Whether to append the freshness flag (``obs_mode="array"`` only).
        obs_mode: ``"array"`` or ``"dict"``.
        noise_std: Standard deviation of the ``"noisy"`` fill.

    Every returned observation is a new object, shared with nothing the formatter keeps
    or returned before.

    Example:
        >>> formatter = ObservationFormatter(spaces.Box(-1.0, 1.0, (2,)), "last", True, "array")
        >>> formatter.reset(np.random.default_rng(0))
        >>> formatter.fresh(np.array([0.5, -0.5], np.float32))
        array([ 0.5, -0.5,  1. ], dtype=float32)
        >>> formatter.stale(steps_since_measurement=1)
        array([ 0.5, -0.5,  0. ], dtype=float32)
        >>> formatter.read(np.array([0.25, 0.0], np.float32))  # a measured step
        array([0.25, 0.  , 1.  ], dtype=float32)

    :class:`~acnomdp_envs.sensor_observations.SensorObservationFormatter` builds on it
    for sensors that reveal only some features or are more than one.
    """

    def __init__(
        self,
        base_space: spaces.Space[Any],
        stale: StaleFill,
        obs_flag: bool,
        obs_mode: ObsMode,
        noise_std: float = 0.1,
    ) -> None:
        self.base_space = base_space
        self.stale_fill = stale
        self.noise_std = float(noise_std)
        self.obs_mode = obs_mode
        self.obs_flag = bool(obs_flag) and obs_mode == "array"
        #: The fill rule (:mod:`acnomdp_envs.rules.stale`), one env's form.
        self.fill: StaleFillRule = STALE_FILLS[stale](base_space, noise_std)
        self._last: Any = None  # the last measured base observation (a private copy)
        if self.obs_flag:
            self.observation_space: spaces.Space[Any] = flagged_space(base_space)
            assert isinstance(base_space, spaces.Box)
            self._flag_index: Any = -1 if len(base_space.shape) == 1 else (slice(None), -1)
            self._base_index: Any = (
                (slice(0, -1),) if len(base_space.shape) == 1 else (slice(None), slice(0, -1))
            )
            # The buffer holds the last measurement with the flag on; a stale observation
            # is built from it with the flag off.
            self._buf = np.zeros(self.observation_space.shape, base_space.dtype)
            self._buf[self._flag_index] = flag_on_value(base_space)
        elif obs_mode == "dict":
            self.observation_space = dict_space(base_space)
        else:
            self.observation_space = base_space

    def reset(self, rng: np.random.Generator) -> None:
        """Start an episode; ``rng`` drives the ``"random"`` and ``"noisy"`` fills."""
        self.fill.set_rng(0, rng)
        self.fill.start_episode(0)

    def read(self, obs: Any, choice: int = 1) -> Any:
        """The observation of a state read by sensor ``choice`` (here the one sensor of
        every feature: ``obs`` is its reading, shown whole, flag on)."""
        if self.obs_flag:
            buf = self._buf
            buf[self._base_index] = obs
            return buf.copy()
        if self.obs_mode == "dict":
            self._last = copy.deepcopy(obs)
            return {
                "observation": copy.deepcopy(obs),
                "measured": np.int64(1),
                "steps_since_measurement": np.zeros(1, np.int64),
            }
        if isinstance(obs, np.ndarray):
            self._last = obs.copy()
            return obs.copy()
        self._last = obs
        return obs

    #: The reset's observation (free and measured): a reading of every feature.
    fresh = read

    def stale(self, steps_since_measurement: int) -> Any:
        """The observation of an unmeasured step (flag off): it reveals nothing new."""
        if self.obs_flag:
            buf = self._buf
            if self.fill.shows_last:
                out = buf.copy()
            else:
                out = np.empty_like(buf)
                out[self._base_index] = self.fill.fill(buf[self._base_index])
            out[self._flag_index] = 0
            return out
        if self.obs_mode == "dict":
            return {
                "observation": self.fill.fill(self._last),
                "measured": np.int64(0),
                "steps_since_measurement": np.array(
                    [min(steps_since_measurement, MAX_STALE_STEPS)], np.int64
                ),
            }
        return self.fill.fill(self._last)
