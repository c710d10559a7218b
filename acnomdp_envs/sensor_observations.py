"""What the agent observes with sensors: the latest reading of each feature, its age and
the sensor that read it.

:class:`SensorObservationFormatter` is the :class:`~acnomdp_envs.observations.ObservationFormatter`
of an env with more than one sensor, or with a sensor that reveals only some features.
It keeps the latest reading of every feature (noise included: a later unpaid step never
removes it) and, per feature, the steps since its last reading and the sensor that
read it. A step shows:

* the features the chosen sensor reveals: its reading;
* every other feature: the stale fill of its latest reading (``stale="last"`` shows
  the reading itself, ``"zeros"`` zeros, ``"random"`` a sample, ``"noisy"`` the reading
  plus fresh noise), so nothing the agent did not pay for is shown.

Layouts:

* ``obs_mode="array"``: the observation, with ``obs_flag`` one flag per sensor appended
  (``(d,)`` becomes ``(d + m,)``; images get ``m`` columns): flag ``s`` is on iff sensor
  ``s`` read this step; the reset (free and exact) turns every flag on.
* ``obs_mode="dict"``: ``observation``; ``measured`` (a sensor read this step);
  ``sensor`` (its choice ``1..m``, 0 for none); ``steps_since_measurement`` (since any
  reading); ``feature_age`` (per feature, steps since its last reading);
  ``feature_sensor`` (per feature, the sensor of its last reading, 0 for the reset's).
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
from gymnasium import spaces

from acnomdp_envs.config import ObsMode, StaleFill
from acnomdp_envs.observations import (
    MAX_STALE_STEPS,
    ObservationFormatter,
    flag_on_value,
    flagged_space,
)
from acnomdp_envs.rules.sensors import SensorSuite


def sensor_dict_space(space: spaces.Space[Any], suite: SensorSuite) -> spaces.Dict:
    """The ``obs_mode="dict"`` observation space around ``space`` with sensors.

    Example:
        >>> from acnomdp_envs.rules.sensors import Sensor
        >>> suite = SensorSuite([Sensor("a", 0.1), Sensor("b", 0.2)], spaces.Discrete(4))
        >>> list(sensor_dict_space(spaces.Discrete(4), suite))[:3]  # Gymnasium sorts the keys
        ['feature_age', 'feature_sensor', 'measured']
    """
    f = suite.n_features
    return spaces.Dict(
        {
            "observation": space,
            "measured": spaces.Discrete(2),
            "sensor": spaces.Discrete(suite.m + 1),
            "steps_since_measurement": spaces.Box(0, MAX_STALE_STEPS, (1,), np.int64),
            "feature_age": spaces.Box(0, MAX_STALE_STEPS, (f,), np.int64),
            "feature_sensor": spaces.Box(0, suite.m, (f,), np.int64),
        }
    )


class SensorObservationFormatter(ObservationFormatter):
    """Builds the agent's observation from sensor readings and per-feature stale fills.

    The :class:`~acnomdp_envs.observations.ObservationFormatter` (its stale fill, its
    reset) with the sensors' layout: :meth:`fresh`, :meth:`read` and :meth:`stale` are
    its own.

    Args:
        base_space: The base env's observation space.
        suite: The env's sensors.
        stale: The fill of unread features, a name in :data:`acnomdp_envs.rules.STALE_FILLS`.
        obs_flag: Whether to append one flag per sensor (``obs_mode="array"`` only).
        obs_mode: ``"array"`` or ``"dict"``.
        noise_std: Standard deviation of the ``"noisy"`` fill.

    Example:
        >>> from acnomdp_envs.rules.sensors import Sensor
        >>> box = spaces.Box(-1.0, 1.0, (2,))
        >>> suite = SensorSuite([Sensor("all", 0.5), Sensor("first", 0.1, features=[0])], box)
        >>> formatter = SensorObservationFormatter(box, suite, "last", True, "array")
        >>> formatter.reset(np.random.default_rng(0))
        >>> formatter.fresh(np.array([0.5, -0.5], np.float32))  # the reset: every flag on
        array([ 0.5, -0.5,  1. ,  1. ], dtype=float32)
        >>> formatter.read(np.array([0.25, 0.75], np.float32), 2)  # only feature 0 is read
        array([ 0.25, -0.5 ,  0.  ,  1.  ], dtype=float32)
        >>> formatter.stale(1)
        array([ 0.25, -0.5 ,  0.  ,  0.  ], dtype=float32)
    """

    def __init__(
        self,
        base_space: spaces.Space[Any],
        suite: SensorSuite,
        stale: StaleFill,
        obs_flag: bool,
        obs_mode: ObsMode,
        noise_std: float = 0.1,
    ) -> None:
        super().__init__(base_space, stale, obs_flag, obs_mode, noise_std)
        self.suite = suite
        #: Whether features are entries of a 1-D array (else the observation is one).
        self.per_entry = suite.n_features > 1
        self._last: Any = None  # the latest reading of every feature (a private copy)
        self.ages = np.zeros(suite.n_features, np.int64)
        self.by = np.zeros(suite.n_features, np.int64)
        self.steps_since = 0
        if self.obs_flag:
            self.observation_space = flagged_space(base_space, suite.m)
            assert isinstance(base_space, spaces.Box)
            self._on = flag_on_value(base_space)
            self._vector = len(base_space.shape) == 1
        elif obs_mode == "dict":
            self.observation_space = sensor_dict_space(base_space, suite)

    def fresh(self, obs: Any, choice: int = 1) -> Any:
        """The reset's observation: free, exact, every feature fresh and every flag on
        (``choice``, the plain formatter's argument, plays no part)."""
        self._last = copy.deepcopy(obs)
        self.ages[:] = 0
        self.by[:] = 0
        self.steps_since = 0
        return self._render(copy.deepcopy(obs), np.ones(self.suite.m, np.bool_), 0)

    def read(self, reading: Any, choice: int = 1) -> Any:
        """The observation of a step read by sensor ``choice`` (1..m); ``reading`` is the
        sensor's reading of every feature (only the revealed ones are used)."""
        mask = self.suite.feature_masks[choice - 1]
        if self.per_entry and not mask.all():
            shown = np.where(mask, reading, self.fill.fill(self._last)).astype(reading.dtype)
            self._last = np.where(mask, reading, self._last).astype(reading.dtype)
            self.ages = np.where(mask, 0, np.minimum(self.ages + 1, MAX_STALE_STEPS))
        else:
            shown = copy.deepcopy(reading)
            self._last = copy.deepcopy(reading)
            self.ages[:] = 0
        self.by[mask] = choice
        self.steps_since = 0
        flags = np.zeros(self.suite.m, np.bool_)
        flags[choice - 1] = True
        return self._render(shown, flags, choice)

    def stale(self, steps_since_measurement: int) -> Any:
        """The observation of a step no sensor read: the stale fill of every feature."""
        self.ages = np.minimum(self.ages + 1, MAX_STALE_STEPS)
        self.steps_since = min(steps_since_measurement, MAX_STALE_STEPS)
        return self._render(self.fill.fill(self._last), np.zeros(self.suite.m, np.bool_), 0)

    def _render(self, shown: Any, flags: np.ndarray, choice: int) -> Any:
        if self.obs_flag:
            values = flags.astype(shown.dtype) * self._on
            if self._vector:
                return np.concatenate([shown, values])
            columns = np.broadcast_to(
                values.reshape((1, -1) + (1,) * (shown.ndim - 2)),
                (shown.shape[0], len(values), *shown.shape[2:]),
            )
            return np.concatenate([shown, columns], axis=1)
        if self.obs_mode == "dict":
            return {  # in the space's (sorted) key order
                "feature_age": self.ages.copy(),
                "feature_sensor": self.by.copy(),
                "measured": np.int64(choice > 0 or bool(flags.all())),
                "observation": shown,
                "sensor": np.int64(choice),
                "steps_since_measurement": np.array([self.steps_since], np.int64),
            }
        return shown
