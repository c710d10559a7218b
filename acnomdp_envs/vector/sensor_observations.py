"""Batched observations with sensors: each sub-env's latest reading per feature.

:class:`BatchSensorObservationFormatter` is the array form of the core
:class:`~acnomdp_envs.sensor_observations.SensorObservationFormatter` (its spaces *are*
the core's). The base env writes the true observations of the rows it shows into
:attr:`~BatchSensorObservationFormatter.true`; :meth:`~BatchSensorObservationFormatter.build`
turns them into what the agent sees:

* a reset row (the free, exact reset) shows the true observation, every feature fresh;
* a row read by sensor ``s`` shows ``s``'s reading (the noise model's batched form,
  :meth:`~acnomdp_envs.rules.sensors.SensorSuite.read_batch`, row ``i`` drawing from
  sub-env ``i``'s stream of sensor ``s``) of the features ``s`` reveals, and the stale
  fill of its latest reading elsewhere;
* a row read by no sensor shows the stale fill of every feature's latest reading.

The stale fill is the rules' batched form (:meth:`acnomdp_envs.rules.StaleFill.fill_batch`),
drawn by a row exactly where the single env draws it: on an unread step and on a step
read by a sensor that reveals only some features. With one sensor of every feature
(``SensorSuite.full_single``) the layout is the env's without sensors: the plain
:class:`~acnomdp_envs.vector.BatchObservationFormatter` shows the readings.
"""

from __future__ import annotations

import math
from functools import partial
from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.vector.utils import batch_space

from acnomdp_envs.config import ObsMode, StaleFill
from acnomdp_envs.observations import MAX_STALE_STEPS, flag_on_value
from acnomdp_envs.rules.sensors import Exact, SensorSuite
from acnomdp_envs.rules.stale import STALE_FILLS
from acnomdp_envs.sensor_observations import SensorObservationFormatter
from acnomdp_envs.streams import StreamPool
from acnomdp_envs.vector.observations import BatchObservationFormatter

BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]


class BatchSensorObservationFormatter:
    """Builds a batch of observations from the sensors' readings and per-feature fills.

    Args:
        base_space: The base env's *single* observation space (an array space).
        suite: The env's sensors.
        stale: The fill of unread features: ``"last"``, ``"zeros"``, ``"random"``, ``"noisy"``.
        obs_flag: Whether to append one flag per sensor (``obs_mode="array"`` only).
        obs_mode: ``"array"`` or ``"dict"``.
        noise_std: Standard deviation of the ``"noisy"`` fill.
        num_envs: Number of sub-envs.

    Example:
        >>> from acnomdp_envs.rules.sensors import Sensor
        >>> box = spaces.Box(-1.0, 1.0, (2,))
        >>> suite = SensorSuite([Sensor("all", 0.5), Sensor("first", 0.1, features=[0])], box)
        >>> formatter = BatchSensorObservationFormatter(box, suite, "last", True, "array", 0.1, 2)
        >>> formatter.true[:] = [[0.5, -0.5], [0.25, 0.25]]
        >>> everything = np.ones(2, bool)
        >>> formatter.build(np.zeros(2, np.int64), everything).tolist()  # the resets
        [[0.5, -0.5, 1.0, 1.0], [0.25, 0.25, 1.0, 1.0]]
        >>> formatter.true[:] = [[0.0, 0.0], [0.75, 0.75]]
        >>> formatter.build(np.array([0, 2]), np.zeros(2, bool)).tolist()  # row 1: feature 0
        [[0.5, -0.5, 0.0, 0.0], [0.75, 0.25, 0.0, 1.0]]
    """

    def __init__(
        self,
        base_space: spaces.Space[Any],
        suite: SensorSuite,
        stale: StaleFill,
        obs_flag: bool,
        obs_mode: ObsMode,
        noise_std: float,
        num_envs: int,
    ) -> None:
        n = self.num_envs = int(num_envs)
        self.suite = suite
        self.base_space = base_space
        #: Whether the observation has the sensors' layout (else the plain one).
        self.layout = not suite.full_single
        self.dict_mode = obs_mode == "dict"
        self.plain: BatchObservationFormatter | None = None
        if self.layout:
            core = SensorObservationFormatter(
                base_space, suite, stale, obs_flag, obs_mode, noise_std
            )
            self.single_observation_space: spaces.Space[Any] = core.observation_space
            self.obs_flag = core.obs_flag
        else:
            self.plain = BatchObservationFormatter(
                base_space, stale, obs_flag, obs_mode, noise_std, n
            )
            self.single_observation_space = self.plain.single_observation_space
            self.obs_flag = self.plain.obs_flag
        self.observation_space: spaces.Space[Any] = batch_space(self.single_observation_space, n)
        shape = tuple(base_space.shape or ())
        dtype = base_space.dtype
        assert dtype is not None
        #: Where the base env writes the true observations of the rows shown this step.
        self.true: npt.NDArray[Any] = np.zeros((n, *shape), dtype)
        #: Each sub-env's latest reading of every feature, noise included.
        self.last: npt.NDArray[Any] = np.zeros((n, *shape), dtype)
        f = suite.n_features
        self.per_entry = f > 1
        self.ages: IntArray = np.zeros((n, f), np.int64)
        self.by: IntArray = np.zeros((n, f), np.int64)
        self.since: IntArray = np.zeros(n, np.int64)
        # Per sensor that draws noise: its sub-envs' streams, pre-drawn in blocks (a
        # seeded reset replaces them); an exact sensor's reading is the true row.
        item = math.prod(shape)
        block = max(1, min(64, 4096 // max(1, item)))  # images: a draw or so at a time
        self._pools: list[StreamPool | None] = []
        for sensor in suite.sensors:
            if isinstance(sensor.noise, Exact):
                self._pools.append(None)
                continue
            pool = StreamPool(partial(sensor.noise.draw, shape=shape), block=block)
            pool.reset([np.random.default_rng() for _ in range(n)])
            self._pools.append(pool)
        #: The fill rule, its batched form (the plain formatter's, without the layout).
        self.fill = (
            self.plain.fill
            if self.plain is not None
            else STALE_FILLS[stale](base_space, noise_std, num_envs=n)
        )
        self._row_shape = (n,) + (1,) * len(shape)
        #: Per sensor, whether it reveals every feature.
        self._reveals_all: BoolArray = np.asarray(suite.feature_masks.all(axis=1), np.bool_)
        if self.obs_flag and self.layout:
            assert isinstance(base_space, spaces.Box)
            self._on = flag_on_value(base_space)
            self._flag_axis = 1 if len(shape) == 1 else 2

    # ------------------------------------------------------------ episodes
    def set_rng(self, i: int, rng: np.random.Generator) -> None:
        """Sub-env ``i`` draws its fills from ``rng`` from now on (a seeded reset)."""
        self.fill.set_rng(i, rng)

    def set_sensor_rngs(self, i: int, rngs: list[np.random.Generator]) -> None:
        """Sub-env ``i`` draws sensor ``s``'s noise from ``rngs[s - 1]`` from now on."""
        for pool, rng in zip(self._pools, rngs, strict=True):
            if pool is not None:
                pool.replace(i, rng)

    def write(self, obs: npt.NDArray[Any], rows: BoolArray) -> None:
        """Copy the rows ``rows`` of the base batch ``obs`` into :attr:`true`."""
        np.copyto(self.true, obs, where=rows.reshape(self._row_shape))

    def start_episodes(self, rows: BoolArray) -> None:
        """Start episodes for the sub-envs ``rows`` (what the core does on ``reset``)."""
        for i in np.flatnonzero(rows).tolist():
            self.fill.start_episode(i)

    # ------------------------------------------------------------ building
    def readings(self, choice: IntArray, rows: BoolArray) -> npt.NDArray[Any]:
        """:attr:`true` with the rows ``rows`` replaced by their sensor ``choice``'s reading."""
        out = self.true.copy()
        for s, pool in enumerate(self._pools, start=1):
            if pool is None:
                continue  # exact: the true rows
            read = rows & (choice == s)
            idx = np.flatnonzero(read)
            if len(idx):
                draws = pool.take_distinct(idx, read)
                noise = self.suite.sensors[s - 1].noise
                out[idx] = noise.apply_batch(self.true[idx], draws, self.base_space)
        result: npt.NDArray[Any] = out
        return result

    def build(self, choice: IntArray, resets: BoolArray) -> Any:
        """The batch the agent receives: ``resets`` show :attr:`true`; the other rows are
        read by ``choice`` (0: none)."""
        read = (choice > 0) & ~resets
        reading = self.readings(choice, read)
        fresh = read | resets
        self.since = np.where(fresh, 0, np.minimum(self.since + 1, MAX_STALE_STEPS))
        if self.plain is not None:  # one sensor of every feature: the plain layout
            self.plain.write(reading, fresh)
            return self.plain.build(fresh)
        full: BoolArray = read.copy()
        if self.per_entry:
            full &= self._reveals_all[np.maximum(choice, 1) - 1]
        no_fill = resets | full
        shown = self.fill.fill_batch(self.last, no_fill)
        ages = np.minimum(self.ages + 1, MAX_STALE_STEPS)
        for s in range(1, self.suite.m + 1):
            rows = read & (choice == s)
            if not rows.any():
                continue
            mask = self.suite.feature_masks[s - 1]
            if self.per_entry:
                cells = rows[:, None] & mask[None, :]
                shown = np.where(cells, reading, shown).astype(reading.dtype, copy=False)
                self.last = np.where(cells, reading, self.last).astype(reading.dtype, copy=False)
                ages[cells] = 0
                self.by[cells] = s
            else:
                shown[rows] = reading[rows]
                self.last[rows] = reading[rows]
                ages[rows] = 0
                self.by[rows] = s
        any_reset = resets.any()
        if any_reset:
            shown[resets] = self.true[resets]
            self.last[resets] = self.true[resets]
            ages[resets] = 0
            self.by[resets] = 0
        self.ages = ages
        flags = np.zeros((self.num_envs, self.suite.m), np.bool_)
        flags[read, choice[read] - 1] = True
        if any_reset:
            flags[resets] = True
        if self.obs_flag:
            values = flags.astype(shown.dtype) * np.asarray(self._on, shown.dtype)
            if self._flag_axis == 2:  # images: m columns per sensor flag
                values = np.broadcast_to(
                    values.reshape((self.num_envs, 1, -1) + (1,) * (shown.ndim - 3)),
                    (shown.shape[0], shown.shape[1], self.suite.m, *shown.shape[3:]),
                )
            return np.concatenate([shown, values], axis=self._flag_axis)
        if self.dict_mode:
            return {  # in the space's (sorted) key order
                "feature_age": self.ages.copy(),
                "feature_sensor": self.by.copy(),
                "measured": fresh.astype(np.int64),
                "observation": shown,
                "sensor": np.where(read, choice, 0).astype(np.int64),
                "steps_since_measurement": self.since[:, None].copy(),
            }
        return shown
