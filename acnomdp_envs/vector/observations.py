"""Batched observations: fresh measurements, stale fills and the flag for a batch.

:class:`BatchObservationFormatter` is the array form of the core
:class:`~acnomdp_envs.observations.ObservationFormatter`: it builds a core formatter for
the single observation space (so the spaces, the flag's value and the ``"zeros"`` fill
*are* the core's) and keeps one buffer ``last`` of shape ``(num_envs, *base_shape)``
holding each sub-env's last measured observation. Measured rows are written into it
(by the base env's ``observe`` or from its observation batch); unmeasured rows are never
touched, so an unmeasured step copies no observation. Each step returns a new array.

The unmeasured rows are filled by the batched form of the stale fill
(:meth:`acnomdp_envs.rules.StaleFill.fill_batch`): ``"random"`` and ``"noisy"`` draw from
one generator per sub-env, exactly as the single env does (same seeds, same order of
draws), so every sub-env's fill equals a single env's.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.vector.utils import batch_space

from acnomdp_envs.config import ObsMode, StaleFill
from acnomdp_envs.observations import MAX_STALE_STEPS, ObservationFormatter, flag_on_value
from acnomdp_envs.rules.stale import STALE_FILLS

BoolArray = npt.NDArray[np.bool_]
_ARRAY_SPACES = (spaces.Box, spaces.Discrete, spaces.MultiBinary, spaces.MultiDiscrete)


class BatchObservationFormatter:
    """Builds a batch of AC-NOMDP observations from the measured rows of a base batch.

    Args:
        base_space: The base env's *single* observation space (an array space).
        stale: The unmeasured fill: ``"last"``, ``"zeros"``, ``"random"`` or ``"noisy"``.
        obs_flag: Whether to append the freshness flag (``obs_mode="array"`` only).
        obs_mode: ``"array"`` or ``"dict"``.
        noise_std: Standard deviation of the ``"noisy"`` fill.
        num_envs: Number of sub-envs.

    Example:
        >>> box = spaces.Box(-1.0, 1.0, (2,))
        >>> formatter = BatchObservationFormatter(box, "last", True, "array", 0.1, 2)
        >>> formatter.write(np.array([[0.5, -0.5], [0.25, 0.25]], np.float32), np.ones(2, bool))
        >>> formatter.build(np.array([True, True])).tolist()
        [[0.5, -0.5, 1.0], [0.25, 0.25, 1.0]]
        >>> formatter.write(np.zeros((2, 2), np.float32), np.array([False, True]))
        >>> formatter.build(np.array([False, True])).tolist()  # row 0 is stale: last + flag 0
        [[0.5, -0.5, 0.0], [0.0, 0.0, 1.0]]
    """

    def __init__(
        self,
        base_space: spaces.Space[Any],
        stale: StaleFill,
        obs_flag: bool,
        obs_mode: ObsMode,
        noise_std: float,
        num_envs: int,
    ) -> None:
        if not isinstance(base_space, _ARRAY_SPACES):
            raise ValueError(
                f"the vector AC-NOMDP layer needs an array observation space (Box, Discrete, "
                f"MultiBinary, MultiDiscrete); got {base_space}. Use "
                f"vectorization_mode='sync' (one single-env wrapper per sub-env)."
            )
        core = ObservationFormatter(base_space, stale, obs_flag, obs_mode, noise_std)
        n = self.num_envs = int(num_envs)
        self.base_space = base_space
        self.stale_fill = stale
        self.noise_std = float(noise_std)
        self.obs_flag = core.obs_flag
        self.dict_mode = obs_mode == "dict"
        self.single_observation_space: spaces.Space[Any] = core.observation_space
        self.observation_space: spaces.Space[Any] = batch_space(core.observation_space, n)
        shape = tuple(base_space.shape or ())
        dtype = base_space.dtype
        assert dtype is not None
        #: Each sub-env's last measured base observation, ``(num_envs, *base_shape)``.
        self.last: npt.NDArray[Any]
        if self.obs_flag:
            # One buffer holds the last measurements with the flag on (the core's layout);
            # `last` is a view of its base part.
            row: tuple[Any, ...] = (slice(None),)
            self._base_index = row + (
                (slice(0, -1),) if len(shape) == 1 else (slice(None), slice(0, -1))
            )
            self._flag_index = row + ((-1,) if len(shape) == 1 else (slice(None), -1))
            self._buf = np.zeros((n, *core.observation_space.shape), dtype)  # type: ignore[misc]
            on = flag_on_value(base_space)  # type: ignore[arg-type]
            self._on = np.asarray(on, dtype)
            self._buf[self._flag_index] = self._on
            self.last = self._buf[self._base_index]
            flag_ndim = self._buf[self._flag_index].ndim
            self._flag_shape = (n,) + (1,) * (flag_ndim - 1)
        else:
            self.last = np.zeros((n, *shape), dtype)
        #: Where the base env writes the measured rows' observations (:meth:`write`, its
        #: ``observe``): here the last measurement itself.
        self.true = self.last
        #: Per sub-env, steps since its last measurement (dict mode).
        self.since: npt.NDArray[np.int64] = np.zeros(n, np.int64)
        self._row_shape = (n,) + (1,) * len(shape)  # a (num_envs,) mask against `last`
        self._small_rows = math.prod(shape) <= 64
        #: The fill rule (:mod:`acnomdp_envs.rules.stale`), its batched form.
        self.fill = STALE_FILLS[stale](base_space, noise_std, num_envs=n)

    # ------------------------------------------------------------ episodes
    def set_rng(self, i: int, rng: np.random.Generator) -> None:
        """Sub-env ``i`` draws its fills from ``rng`` from now on (a seeded reset)."""
        self.fill.set_rng(i, rng)

    def start_episodes(self, rows: BoolArray) -> None:
        """Start episodes for the sub-envs ``rows`` (what the core does on ``reset``)."""
        for i in np.flatnonzero(rows).tolist():
            self.fill.start_episode(i)

    # ------------------------------------------------------------ building
    def write(self, obs: npt.NDArray[Any], rows: BoolArray) -> None:
        """Copy the rows ``rows`` of the base batch ``obs`` into :attr:`last`."""
        if self._small_rows:  # a masked copy: one pass, no index array
            np.copyto(self.last, obs, where=rows.reshape(self._row_shape))
        else:  # images: a masked copy tests every byte; copy whole rows instead
            idx = rows.nonzero()[0]
            self.last[idx] = obs[idx]

    def build(self, measured: BoolArray, resets: BoolArray | None = None) -> Any:
        """The batch the agent receives: the rows ``measured`` (the reset rows among them)
        show :attr:`last`, the others its stale fill.

        ``resets`` is the sensors' formatter's argument: here a reset row is a measured
        one. Dict mode counts the steps since each row's measurement.
        """
        if self.obs_flag:
            if self.fill.shows_last:
                out = self._buf.copy()
            else:
                out = np.empty_like(self._buf)
                out[self._base_index] = self.fill.fill_batch(self.last, measured)
            on = self._on
            flags = measured.reshape(self._flag_shape)
            out[self._flag_index] = flags if on == 1 else flags * on
            return out
        if self.dict_mode:
            self.since = np.where(measured, 0, self.since + 1)
            return {
                "observation": self.fill.fill_batch(self.last, measured),
                "measured": measured.astype(np.int64),
                "steps_since_measurement": np.minimum(self.since, MAX_STALE_STEPS)[:, None],
            }
        return self.fill.fill_batch(self.last, measured)
