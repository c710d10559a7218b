"""What the agent observes: fresh measurements, stale fills and the freshness flag.

:class:`ObservationFormatter` owns the observation space an AC-NOMDP exposes and
turns the base env's observation (when measured) or nothing (when unmeasured) into the
observation the agent receives. It keeps one preallocated buffer and returns a copy, so
no returned array is ever shared with the wrapper or with an earlier return.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces

from acnomdp_envs.codegen import compile_function
from acnomdp_envs.config import ObsMode, StaleFill

#: Largest value of the ``steps_since_measurement`` entry of the dict observation.
MAX_STALE_STEPS = 2**31 - 1


def flag_on_value(space: spaces.Box) -> int:
    """The flag's "fresh" value: 255 for uint8 images (visible in a frame), else 1."""
    return 255 if space.dtype == np.uint8 and len(space.shape) >= 2 else 1


def flagged_space(space: spaces.Space[Any]) -> spaces.Box:
    """The observation space of ``space`` with a freshness flag appended.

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
    column_shape[axis] = 1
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


def nearest_to_zero(space: spaces.Space[Any]) -> Any:
    """The ``"zeros"`` fill: zeros, clipped into the space's bounds.

    Example:
        >>> nearest_to_zero(spaces.Box(1.0, 2.0, (2,)))
        array([1., 1.], dtype=float32)
        >>> nearest_to_zero(spaces.Discrete(3, start=1))
        np.int64(1)
    """
    if isinstance(space, spaces.Box):
        return np.clip(np.zeros(space.shape, space.dtype), space.low, space.high).astype(
            space.dtype
        )
    if isinstance(space, spaces.Discrete):
        return np.int64(space.start)
    if isinstance(space, spaces.MultiBinary):
        return np.zeros(space.shape, space.dtype)
    if isinstance(space, spaces.MultiDiscrete):
        return np.array(space.start, dtype=space.dtype).copy()
    raise ValueError(
        f"stale='zeros' is defined for Box, Discrete, MultiBinary and MultiDiscrete "
        f"observation spaces; got {space}. Use stale='last' or stale='random'."
    )


def noisy_fill(last: np.ndarray, noise: np.ndarray, space: spaces.Box) -> np.ndarray:
    """The ``"noisy"`` fill: ``last`` plus ``noise``, rounded for integer spaces, clipped.

    Works on one observation or a batch of them (``space`` is the single space).

    Example:
        >>> box = spaces.Box(0, 10, (2,), np.int64)
        >>> noisy_fill(np.array([1, 9]), np.array([0.4, 2.0]), box)
        array([ 1, 10])
    """
    noisy = last.astype(np.float64) + noise
    if np.issubdtype(space.dtype, np.integer):
        noisy = np.rint(noisy)
    result: np.ndarray = np.clip(noisy, space.low, space.high).astype(space.dtype)
    return result


#: A fresh flagged observation: the measurement into the buffer (whose flag is on), and
#: a copy of the buffer out. In: ``obs``, ``fmt_buf``, ``fmt_base`` (its base part).
FRESH_FLAGGED = """\
fmt_base[...] = obs
out = fmt_buf.copy()
"""
#: A stale flagged observation with the ``"last"`` fill: the buffer's copy, flag off.
#: In: ``fmt_buf``, ``fmt_flag`` (the flag's index).
STALE_FLAGGED_LAST = """\
out = fmt_buf.copy()
out[fmt_flag] = 0
"""


#: A fresh plain observation for a caller that never asks for a stale one: the copy
#: :meth:`ObservationFormatter.fresh` returns, without the private copy it keeps for the
#: stale fills. In: ``obs``, ``fmt_array`` (``np.array``), ``fmt_ndarray``, ``fmt_fresh``.
FRESH_UNRECORDED = """\
out = fmt_array(obs, copy=True) if type(obs) is fmt_ndarray else fmt_fresh(obs)
"""


class ObservationFormatter:
    """Builds the agent's observation from fresh measurements and stale fills.

    Args:
        base_space: The base env's observation space.
        stale: The unmeasured fill: ``"last"``, ``"zeros"``, ``"random"`` or ``"noisy"``.
        obs_flag: Whether to append the freshness flag (``obs_mode="array"`` only).
        obs_mode: ``"array"`` or ``"dict"``.
        noise_std: Standard deviation of the ``"noisy"`` fill.

    Example:
        >>> fmt = ObservationFormatter(spaces.Box(-1.0, 1.0, (2,)), "last", True, "array")
        >>> fmt.reset(np.random.default_rng(0))
        >>> fmt.fresh(np.array([0.5, -0.5], np.float32))
        array([ 0.5, -0.5,  1. ], dtype=float32)
        >>> fmt.stale(steps_since_measurement=1)
        array([ 0.5, -0.5,  0. ], dtype=float32)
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
        if stale == "noisy" and not isinstance(base_space, spaces.Box):
            raise ValueError(
                f"stale='noisy' needs a Box observation space; got {base_space}. "
                f"Use stale='last', 'zeros' or 'random'."
            )
        self._zeros = nearest_to_zero(base_space) if stale == "zeros" else None
        self._sampler: spaces.Space[Any] | None = None
        self._rng: np.random.Generator = np.random.default_rng()
        self._last: Any = None  # the last measured base observation (a private copy)

        if self.obs_flag:
            self.observation_space: spaces.Space[Any] = flagged_space(base_space)
            assert isinstance(base_space, spaces.Box)
            self._on = flag_on_value(base_space)
            self._flag_index: Any = -1 if len(base_space.shape) == 1 else (slice(None), -1)
            self._base_index: Any = (
                (slice(0, -1),) if len(base_space.shape) == 1 else (slice(None), slice(0, -1))
            )
            # The buffer always holds the last measurement with the flag on; a stale
            # observation is a copy with the flag switched off.
            self._buf = np.zeros(self.observation_space.shape, base_space.dtype)
            self._buf[self._flag_index] = self._on
            self._buf_base = self._buf[self._base_index]  # a view
            self.fresh: Callable[[Any], Any] = self._fresh_flagged
            self.stale: Callable[[int], Any] = (
                self._stale_flagged_last if stale == "last" else self._stale_flagged
            )
        elif obs_mode == "dict":
            self.observation_space = dict_space(base_space)
            self.fresh = self._fresh_dict
            self.stale = self._stale_dict
        else:
            self.observation_space = base_space
            self.fresh = self._fresh_plain
            self.stale = self._stale_plain

    # ----------------------------------------------------------------- pickle
    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state.pop("_buf_base", None)  # a view of _buf: pickle would detach it
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        if self.obs_flag:
            self._buf_base = self._buf[self._base_index]

    # ------------------------------------------------------------------ reset
    def reset(self, rng: np.random.Generator) -> None:
        """Start an episode; ``rng`` drives the ``"random"`` and ``"noisy"`` fills."""
        self._rng = rng
        if self.stale_fill == "random":
            self._sampler = copy.deepcopy(self.base_space)
            self._sampler.seed(int(rng.integers(2**63 - 1)))

    # ------------------------------------------------------------- measured
    _fresh_flagged = compile_function(
        "_fresh_flagged",
        "self, obs",
        f"fmt_buf, fmt_base = self._buf, self._buf_base\n{FRESH_FLAGGED}return out\n",
        {"__name__": __name__},
        qualname="ObservationFormatter._fresh_flagged",
    )

    def _fresh_plain(self, obs: Any) -> Any:
        self._last = np.array(obs, copy=True) if isinstance(obs, np.ndarray) else obs
        return self._last.copy() if isinstance(obs, np.ndarray) else obs

    def _fresh_dict(self, obs: Any) -> dict[str, Any]:
        self._last = copy.deepcopy(obs)
        return {
            "observation": copy.deepcopy(obs),
            "measured": np.int64(1),
            "steps_since_measurement": np.zeros(1, np.int64),
        }

    # ----------------------------------------------------------- unmeasured
    def _fill(self) -> Any:
        """The base-space part of an unmeasured observation."""
        fill = self.stale_fill
        if fill == "last":
            last = self._buf_base if self.obs_flag else self._last
            return copy.deepcopy(last)
        if fill == "zeros":
            return copy.deepcopy(self._zeros)
        if fill == "random":
            assert self._sampler is not None, "reset() must be called first"
            return self._sampler.sample()
        # noisy: last measured plus Gaussian noise, kept inside the space
        space = self.base_space
        assert isinstance(space, spaces.Box)
        last = self._buf_base if self.obs_flag else self._last
        return noisy_fill(last, self._rng.normal(0.0, self.noise_std, last.shape), space)

    # ``stale(steps_since_measurement)`` is bound in ``__init__`` to one of these:
    # the observation of an unmeasured step, which reveals nothing about the state.
    _stale_flagged_last = compile_function(
        "_stale_flagged_last",
        "self, steps_since_measurement",
        f"fmt_buf, fmt_flag = self._buf, self._flag_index\n{STALE_FLAGGED_LAST}return out\n",
        {"__name__": __name__},
        qualname="ObservationFormatter._stale_flagged_last",
    )

    def inline_kernels(self, stale_needed: bool = True) -> tuple[str, str, dict[str, Any]] | None:
        """``(fresh, stale, names)`` for a hot path to inline, where the mode has them.

        * The flagged array with the ``"last"`` fill (the measure interface's default):
          :data:`FRESH_FLAGGED` and :data:`STALE_FLAGGED_LAST`, which the formatter's own
          ``fresh`` and ``stale`` are compiled from.
        * The plain array, for a caller that never asks for a stale observation
          (``stale_needed=False``: the single macro wrapper, every decision measured):
          :data:`FRESH_UNRECORDED`, the copy ``fresh`` returns without keeping the
          private copy a stale fill would need.

        ``names`` are the names the statements use. ``None`` for every other mode (call
        ``fresh`` and ``stale``).
        """
        if self.obs_flag and self.stale_fill == "last":
            names = {"fmt_buf": self._buf, "fmt_base": self._buf_base, "fmt_flag": self._flag_index}
            return FRESH_FLAGGED, STALE_FLAGGED_LAST, names
        if not stale_needed and not self.obs_flag and self.obs_mode == "array":
            names = {"fmt_array": np.array, "fmt_ndarray": np.ndarray, "fmt_fresh": self.fresh}
            return FRESH_UNRECORDED, "", names
        return None

    def _stale_flagged(self, steps_since_measurement: int) -> np.ndarray:
        out = np.empty_like(self._buf)
        out[self._base_index] = self._fill()
        out[self._flag_index] = 0
        return out

    def _stale_dict(self, steps_since_measurement: int) -> dict[str, Any]:
        return {
            "observation": self._fill(),
            "measured": np.int64(0),
            "steps_since_measurement": np.array(
                [min(steps_since_measurement, MAX_STALE_STEPS)], np.int64
            ),
        }

    def _stale_plain(self, steps_since_measurement: int) -> Any:
        return self._fill()
