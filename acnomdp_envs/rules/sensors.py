"""Measurement channels: several sensors, each with its own price, noise and features.

A :class:`Sensor` is what one measurement choice buys: a reading of some of the
observation's features (:attr:`Sensor.features`, all by default), through a noise
model, at a price. With sensors, the measure part of an action is a choice among
``{0 = none, 1..m = sensor}``.

**Features.** The observation's features are what a sensor may reveal one by one
(:func:`feature_count`): the entries of a 1-D ``Box``, ``MultiBinary`` or
``MultiDiscrete`` observation; any other space (a ``Discrete`` state, an image) is one
feature, index 0.

**Noise models**, each with a one-env form (:meth:`NoiseModel.read`) and a batched form
(:meth:`NoiseModel.read_batch`; row ``i`` draws exactly what :meth:`NoiseModel.read`
draws from the same generator):

* :class:`Exact`: the true observation (draws nothing);
* :class:`Gaussian`: the true observation plus Gaussian noise, one standard deviation
  for every feature or one per feature, rounded for integer spaces and clipped into the
  space (``Box`` observations);
* :class:`Confusion`: for a ``Discrete`` observation (or a one-hot state, as the
  tabular envs show it), the reading is drawn from row ``true`` of a row-stochastic
  matrix (``matrix[true][read]`` = P(read | true)); its
  matrix form (:meth:`NoiseModel.likelihood`) is what a Bayesian belief update uses.

**When a step counts as measured.** A step whose action chose sensor ``s`` is a reading
(the revealed features are fresh); its extrinsic reward is paid or revealed by the
reward mode as a *measured* step iff ``s.reveals_reward`` (default ``True``). The
payment rule (:mod:`acnomdp_envs.rules.payment`) prices each choice.

Sensors are validated on their own when built (named errors for a bad name, price,
noise or feature list) and as a list against the observation space by
:class:`SensorSuite` (no sensors, duplicate names, a feature the space lacks, a noise
model the space cannot carry).

Example:
    >>> import numpy as np
    >>> from gymnasium import spaces
    >>> box = spaces.Box(-1.0, 1.0, (4,))
    >>> suite = SensorSuite(
    ...     [Sensor("exact", 0.5), Sensor("cheap", 0.1, Gaussian(0.2), features=(0, 2))], box
    ... )
    >>> suite.names, suite.prices, suite.max_price
    (('exact', 'cheap'), (0.5, 0.1), 0.5)
    >>> suite.feature_masks.astype(int).tolist()
    [[1, 1, 1, 1], [1, 0, 1, 0]]
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from acnomdp_envs.rules.stale import noisy_fill

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
#: Tolerance of a confusion matrix's row sums.
ROW_SUM_TOLERANCE = 1e-9


def feature_count(space: spaces.Space[Any]) -> int:
    """The number of features of an observation space (what ``features`` indexes).

    Example:
        >>> feature_count(spaces.Box(0.0, 1.0, (4,))), feature_count(spaces.Discrete(16))
        (4, 1)
        >>> feature_count(spaces.Box(0, 255, (84, 84), np.uint8))  # an image: one feature
        1
    """
    if isinstance(space, (spaces.Box, spaces.MultiBinary, spaces.MultiDiscrete)):
        shape = space.shape or ()
        if len(shape) == 1:
            return int(shape[0])
    return 1


def _finite(name: str, value: object) -> float:
    """``value`` as a finite float, else ``ValueError`` naming ``name``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise ValueError(f"{name} must be a finite real number; got {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise ValueError(f"{name} must be a finite real number; got {value!r}")
    return out


# ------------------------------------------------------------------ noise models
class NoiseModel:
    """How a sensor's reading departs from the true observation.

    Subclasses are frozen dataclasses; :meth:`check` validates one against an
    observation space (``ValueError`` naming the sensor), :meth:`read` draws one reading
    and :meth:`read_batch` the readings of some rows of a batch.
    """

    #: The model's name in error messages and the docs.
    kind: ClassVar[str]

    def check(self, space: spaces.Space[Any], sensor: str) -> None:
        """Raise ``ValueError`` naming ``sensor`` if ``space`` cannot carry this noise."""

    def read(self, true_obs: Any, rng: np.random.Generator, space: spaces.Space[Any]) -> Any:
        """One env: a reading of ``true_obs`` (a new object), drawing from ``rng``."""
        raise NotImplementedError

    def draw(self, rng: np.random.Generator, b: int, shape: tuple[int, ...]) -> npt.NDArray[Any]:
        """``b`` consecutive draws of what :meth:`read` draws from ``rng`` for one
        observation of ``shape``, stacked ``(b, ...)`` (``Exact``: nothing, ``(b, 0)``).

        numpy's ``Generator`` fills a block element by element, so the rows equal ``b``
        consecutive single draws: a batch may pre-draw a block per stream
        (:class:`~acnomdp_envs.streams.StreamPool`).
        """
        return np.zeros((b, 0))

    def apply_batch(
        self, true_obs: npt.NDArray[Any], draws: npt.NDArray[Any], space: spaces.Space[Any]
    ) -> npt.NDArray[Any]:
        """A batch: the readings of the rows of ``true_obs``, row ``i`` from its draw
        ``draws[i]`` (a row of :meth:`draw`); a new array."""
        raise NotImplementedError

    def read_batch(
        self,
        true_obs: npt.NDArray[Any],
        rngs: Sequence[np.random.Generator],
        space: spaces.Space[Any],
    ) -> npt.NDArray[Any]:
        """A batch: one reading per row of ``true_obs``; row ``i`` draws from ``rngs[i]``.

        Row ``i`` equals ``read(true_obs[i], rngs[i], space)`` (a new array).
        """
        obs = np.asarray(true_obs)
        if len(obs) == 0:
            empty: npt.NDArray[Any] = obs.copy()
            return empty
        draws = np.concatenate([self.draw(rng, 1, obs.shape[1:]) for rng in rngs])
        return self.apply_batch(obs, draws, space)

    def likelihood(self, n: int) -> FloatArray:
        """Matrix form for a ``Discrete(n)`` observation: ``P[true, read]`` (rows sum to 1)."""
        raise ValueError(f"{self.kind} noise has no matrix form for a Discrete observation")


@dataclass(frozen=True)
class Exact(NoiseModel):
    """No noise: the reading is the true observation.

    Example:
        >>> Exact().read(np.array([0.5]), np.random.default_rng(0), spaces.Box(0, 1, (1,)))
        array([0.5])
        >>> Exact().likelihood(2).tolist()
        [[1.0, 0.0], [0.0, 1.0]]
    """

    kind: ClassVar[str] = "exact"

    def read(self, true_obs: Any, rng: np.random.Generator, space: spaces.Space[Any]) -> Any:
        return true_obs.copy() if isinstance(true_obs, np.ndarray) else true_obs

    def apply_batch(
        self, true_obs: npt.NDArray[Any], draws: npt.NDArray[Any], space: spaces.Space[Any]
    ) -> npt.NDArray[Any]:
        result: npt.NDArray[Any] = np.array(true_obs, copy=True)
        return result

    def likelihood(self, n: int) -> FloatArray:
        return np.eye(n)


@dataclass(frozen=True)
class Gaussian(NoiseModel):
    """The true observation plus Gaussian noise, rounded for integer dtypes, clipped into
    the space (``Box`` observations).

    Args:
        std: One standard deviation for every entry, or a sequence with one per feature
            (a 1-D ``Box``: one per entry). ``0`` leaves a feature exact.

    Example:
        >>> box = spaces.Box(-1.0, 1.0, (2,))
        >>> noise = Gaussian((0.0, 0.5))
        >>> reading = noise.read(np.array([0.2, 0.9], np.float32), np.random.default_rng(0), box)
        >>> round(float(reading[0]), 6), bool(-1.0 <= reading[1] <= 1.0), reading.dtype
        (0.2, True, dtype('float32'))
        >>> Gaussian(-0.1)
        Traceback (most recent call last):
        ...
        ValueError: Gaussian std must be >= 0 for every feature; got -0.1
    """

    kind: ClassVar[str] = "gaussian"
    std: float | tuple[float, ...] = 0.1

    def __post_init__(self) -> None:
        if isinstance(self.std, (list, tuple, np.ndarray)):
            values = tuple(_finite("Gaussian std", s) for s in self.std)
            if not values:
                raise ValueError("Gaussian std must be a number or a non-empty sequence")
            object.__setattr__(self, "std", values)
        else:
            values = (_finite("Gaussian std", self.std),)
            object.__setattr__(self, "std", values[0])
        if min(values) < 0:
            raise ValueError(f"Gaussian std must be >= 0 for every feature; got {self.std!r}")

    def check(self, space: spaces.Space[Any], sensor: str) -> None:
        if not isinstance(space, spaces.Box):
            raise ValueError(
                f"sensor {sensor!r}: Gaussian noise needs a Box observation space; got "
                f"{space}. Use Confusion(...) for a Discrete observation, or Exact()."
            )
        if isinstance(self.std, tuple) and len(self.std) != feature_count(space):
            raise ValueError(
                f"sensor {sensor!r}: Gaussian std has {len(self.std)} entries, but the "
                f"observation has {feature_count(space)} features; give one std per "
                f"feature or a single number"
            )

    def _scale(self) -> Any:
        return np.asarray(self.std, np.float64) if isinstance(self.std, tuple) else self.std

    def read(self, true_obs: Any, rng: np.random.Generator, space: spaces.Space[Any]) -> Any:
        assert isinstance(space, spaces.Box)
        obs = np.asarray(true_obs)
        noise = rng.normal(0.0, 1.0, obs.shape) * self._scale()
        return noisy_fill(obs, noise, space)

    def draw(self, rng: np.random.Generator, b: int, shape: tuple[int, ...]) -> npt.NDArray[Any]:
        return rng.normal(0.0, 1.0, (b, *shape))

    def apply_batch(
        self, true_obs: npt.NDArray[Any], draws: npt.NDArray[Any], space: spaces.Space[Any]
    ) -> npt.NDArray[Any]:
        assert isinstance(space, spaces.Box)
        return noisy_fill(np.asarray(true_obs), draws * self._scale(), space)


@dataclass(frozen=True)
class Confusion(NoiseModel):
    """For a ``Discrete(n)`` observation, or a one-hot state (a 1-D ``Box`` of ``n``
    entries, the tabular envs'): the reading is drawn from a confusion matrix.

    Args:
        matrix: ``n x n``, row-stochastic: ``matrix[true][read]`` is the probability of
            reading ``read`` (offset from the space's ``start``) in state ``true``.

    One uniform ``u`` per reading; the reading is the first column whose cumulative row
    sum exceeds ``u`` (the batched form draws the same ``u`` per row).

    Example:
        >>> noise = Confusion(((0.9, 0.1), (0.0, 1.0)))
        >>> int(noise.read(np.int64(1), np.random.default_rng(0), spaces.Discrete(2)))
        1
        >>> Confusion(((0.5, 0.4), (0.0, 1.0)))
        Traceback (most recent call last):
        ...
        ValueError: Confusion matrix must be row-stochastic; row 0 sums to 0.9
    """

    kind: ClassVar[str] = "confusion"
    matrix: tuple[tuple[float, ...], ...] = field(default=((1.0,),))
    #: Row-wise cumulative sums (derived; not part of equality).
    _cdf: FloatArray = field(init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        rows = self.matrix
        if isinstance(rows, np.ndarray):
            rows = rows.tolist()
        try:
            values = tuple(tuple(_finite("Confusion matrix entry", p) for p in row) for row in rows)
        except TypeError:
            raise ValueError(
                f"Confusion matrix must be a square sequence of rows; got {self.matrix!r}"
            ) from None
        n = len(values)
        if n == 0 or any(len(row) != n for row in values):
            raise ValueError(
                f"Confusion matrix must be square (n rows of n entries); got {self.matrix!r}"
            )
        for i, row in enumerate(values):
            if min(row) < 0 or abs(sum(row) - 1.0) > ROW_SUM_TOLERANCE:
                raise ValueError(
                    f"Confusion matrix must be row-stochastic; row {i} sums to {sum(row):.6g}"
                    + (" and has a negative entry" if min(row) < 0 else "")
                )
        object.__setattr__(self, "matrix", values)
        object.__setattr__(self, "_cdf", np.cumsum(np.array(values), axis=1))

    def check(self, space: spaces.Space[Any], sensor: str) -> None:
        size = len(self.matrix)
        if isinstance(space, spaces.Discrete):
            n = int(space.n)
        elif isinstance(space, spaces.Box) and len(space.shape) == 1:
            n = int(space.shape[0])  # a one-hot state (the tabular envs)
        else:
            raise ValueError(
                f"sensor {sensor!r}: Confusion noise needs a Discrete or a one-hot (1-D "
                f"Box) observation space; got {space}. Use Gaussian(...) or Exact()."
            )
        if n != size:
            raise ValueError(
                f"sensor {sensor!r}: the Confusion matrix is {size}x{size}, but the "
                f"observation space {space} has {n} states"
            )

    def _pick(self, true_index: Any, u: Any) -> Any:
        """The column of each ``(true, u)``: the count of cumulative sums ``<= u``."""
        cdf = self._cdf[true_index]
        picked = (cdf <= np.expand_dims(u, -1)).sum(axis=-1)
        return np.minimum(picked, len(self.matrix) - 1)

    def read(self, true_obs: Any, rng: np.random.Generator, space: spaces.Space[Any]) -> Any:
        if isinstance(space, spaces.Box):  # one-hot: the state is the hot entry
            picked = int(self._pick(int(np.argmax(true_obs)), rng.random()))
            out = np.zeros(space.shape, space.dtype)
            out[picked] = 1
            return out
        assert isinstance(space, spaces.Discrete)
        start = int(space.start)
        return np.int64(start + int(self._pick(int(true_obs) - start, rng.random())))

    def draw(self, rng: np.random.Generator, b: int, shape: tuple[int, ...]) -> npt.NDArray[Any]:
        return rng.random(b)

    def apply_batch(
        self, true_obs: npt.NDArray[Any], draws: npt.NDArray[Any], space: spaces.Space[Any]
    ) -> npt.NDArray[Any]:
        u = np.asarray(draws, np.float64)
        if isinstance(space, spaces.Box):
            picked = self._pick(np.argmax(true_obs, axis=1), u)
            out: npt.NDArray[Any] = np.zeros(true_obs.shape, space.dtype)
            out[np.arange(len(out)), picked] = 1
            return out
        assert isinstance(space, spaces.Discrete)
        start = int(space.start)
        picked = self._pick(np.asarray(true_obs, np.int64) - start, u)
        result: npt.NDArray[Any] = (picked + start).astype(np.int64)
        return result

    def likelihood(self, n: int) -> FloatArray:
        if n != len(self.matrix):
            raise ValueError(
                f"the Confusion matrix is {len(self.matrix)}x{len(self.matrix)}, not {n}x{n}"
            )
        return np.array(self.matrix, np.float64)


#: The noise models by ``kind``: the values of a sensor dict's ``noise["kind"]``.
NOISE_MODELS: dict[str, type[NoiseModel]] = {m.kind: m for m in (Exact, Gaussian, Confusion)}


def noise_from_dict(value: Mapping[str, Any]) -> NoiseModel:
    """A noise model from its dict form (``{"kind": ..., <its fields>}``).

    Example:
        >>> noise_from_dict({"kind": "gaussian", "std": [0.1, 0.0]})
        Gaussian(std=(0.1, 0.0))
    """
    if not isinstance(value, Mapping) or value.get("kind") not in NOISE_MODELS:
        kinds = ", ".join(repr(k) for k in NOISE_MODELS)
        raise ValueError(f"noise must be a dict with 'kind' one of {kinds}; got {value!r}")
    fields = {k: v for k, v in value.items() if k != "kind"}
    try:
        return NOISE_MODELS[value["kind"]](**fields)
    except TypeError:
        raise ValueError(
            f"noise {value['kind']!r} takes other fields; got {sorted(fields)}"
        ) from None


# ------------------------------------------------------------------ the sensor
@dataclass(frozen=True)
class Sensor:
    """One measurement channel: what a reading reveals, how noisily, at what price.

    Args:
        name: A non-empty name, unique among the sensors of one env (``info["sensor"]``).
        price: What a reading costs (finite; the payment rule says how it is paid; a
            negative price is allowed with ``cost_model="bonus"`` only, like ``cost``).
        noise: :class:`Exact` (default), :class:`Gaussian` or :class:`Confusion`.
        features: The indices of the features the reading reveals (see
            :func:`feature_count`); ``None`` (default) for all of them.
        reveals_reward: Whether a step read by this sensor counts as measured for the
            reward modes (its extrinsic reward is paid, and held reward with it).

    Example:
        >>> Sensor("gps", 0.2, Gaussian(0.5), features=[0, 1])
        Sensor(name='gps', price=0.2, noise=Gaussian(std=0.5), features=(0, 1), reveals_reward=True)
        >>> Sensor("x", float("inf"))
        Traceback (most recent call last):
        ...
        ValueError: sensor 'x': price must be a finite real number; got inf
        >>> Sensor("x", 0.1, features=())
        Traceback (most recent call last):
        ...
        ValueError: sensor 'x': features must be None (all) or distinct indices >= 0; got ()
    """

    name: str
    price: float
    noise: NoiseModel = field(default_factory=Exact)
    features: Sequence[int] | None = None  # stored as a tuple
    reveals_reward: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"sensor name must be a non-empty string; got {self.name!r}")
        try:
            object.__setattr__(self, "price", _finite("price", self.price))
        except ValueError as e:
            raise ValueError(f"sensor {self.name!r}: {e}") from None
        if not isinstance(self.noise, NoiseModel):
            raise ValueError(
                f"sensor {self.name!r}: noise must be Exact(), Gaussian(...) or "
                f"Confusion(...); got {self.noise!r}"
            )
        if self.features is not None:
            message = (
                f"sensor {self.name!r}: features must be None (all) or distinct indices "
                f">= 0; got {self.features!r}"
            )
            if isinstance(self.features, (str, bytes)) or not isinstance(self.features, Iterable):
                raise ValueError(message)
            indices = tuple(self.features)
            if (
                not indices
                or any(
                    isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer))
                    for i in indices
                )
                or min(indices) < 0
                or len(set(indices)) != len(indices)
            ):
                raise ValueError(message)
            object.__setattr__(self, "features", tuple(int(i) for i in indices))
        if not isinstance(self.reveals_reward, (bool, np.bool_)):
            raise ValueError(
                f"sensor {self.name!r}: reveals_reward must be True or False; "
                f"got {self.reveals_reward!r}"
            )
        object.__setattr__(self, "reveals_reward", bool(self.reveals_reward))

    def as_dict(self) -> dict[str, Any]:
        """The sensor as plain JSON values (what :meth:`from_dict` reads back).

        Example:
            >>> Sensor("cheap", 0.1, Gaussian(0.2), features=[0]).as_dict()["noise"]
            {'kind': 'gaussian', 'std': 0.2}
        """
        noise: dict[str, Any] = {"kind": self.noise.kind}
        if isinstance(self.noise, Gaussian):
            std = self.noise.std
            noise["std"] = list(std) if isinstance(std, tuple) else std
        elif isinstance(self.noise, Confusion):
            noise["matrix"] = [list(row) for row in self.noise.matrix]
        return {
            "name": self.name,
            "price": self.price,
            "noise": noise,
            "features": None if self.features is None else list(self.features),
            "reveals_reward": self.reveals_reward,
        }

    @classmethod
    def from_dict(cls, value: Mapping[str, Any]) -> Sensor:
        """A sensor from its dict form (a track file's, or ``gym.make(sensors=[{...}])``'s).

        Example:
            >>> Sensor.from_dict({"name": "exact", "price": 0.5})
            Sensor(name='exact', price=0.5, noise=Exact(), features=None, reveals_reward=True)
        """
        allowed = {"name", "price", "noise", "features", "reveals_reward"}
        unknown = sorted(set(value) - allowed)
        if unknown:
            raise ValueError(f"a sensor dict takes {sorted(allowed)}; got unknown keys {unknown}")
        if "name" not in value or "price" not in value:
            raise ValueError(f"a sensor dict needs 'name' and 'price'; got {dict(value)!r}")
        fields = dict(value)
        if "noise" in fields:
            fields["noise"] = noise_from_dict(fields["noise"])
        return cls(**fields)


def check_sensors(sensors: object) -> tuple[Sensor, ...]:
    """``sensors`` as a tuple of :class:`Sensor`, checked as a list (not yet against a space).

    Entries may be :class:`Sensor` objects or their dict form (:meth:`Sensor.from_dict`).
    Raises ``ValueError`` naming ``sensors`` for no sensors (m = 0), an entry that is
    not a :class:`Sensor`, or two sensors with one name.

    Example:
        >>> check_sensors([Sensor("a", 0.1), Sensor("b", 0.2)])[1].name
        'b'
        >>> check_sensors([])
        Traceback (most recent call last):
        ...
        ValueError: sensors must list at least one Sensor (m >= 1), or be None; got []
        >>> check_sensors([Sensor("a", 0.1), Sensor("a", 0.2)])
        Traceback (most recent call last):
        ...
        ValueError: sensors must have distinct names; 'a' appears 2 times
    """
    if isinstance(sensors, (str, bytes, Sensor)) or not isinstance(sensors, Iterable):
        raise ValueError(f"sensors must be None or a list of Sensor objects; got {sensors!r}")
    out = tuple(Sensor.from_dict(s) if isinstance(s, Mapping) else s for s in sensors)
    if not out:
        raise ValueError(
            f"sensors must list at least one Sensor (m >= 1), or be None; got {sensors!r}"
        )
    for s in out:
        if not isinstance(s, Sensor):
            raise ValueError(f"sensors must be Sensor objects; got {s!r}")
    names = [s.name for s in out]
    for name in names:
        if names.count(name) > 1:
            raise ValueError(
                f"sensors must have distinct names; {name!r} appears {names.count(name)} times"
            )
    return out


class SensorSuite:
    """The sensors of one env, validated against its observation space.

    Args:
        sensors: One or more :class:`Sensor` (see :func:`check_sensors`).
        space: The base env's observation space.

    Attributes:
        sensors: The sensors, in order: sensor ``s`` is choice ``s + 1``.
        m: The number of sensors.
        names, prices: Per sensor.
        max_price: The dearest sensor's price (the bonus model's reference).
        reveals_reward: Per sensor, whether its reading counts as measured for the
            reward modes.
        feature_masks: ``(m, F)`` booleans: which features each sensor reveals.
        choice_reveals_reward: Per choice ``0..m``: whether the step counts as measured
            for the reward modes (``False`` for choice 0, no reading).
        shows_base_info: Per sensor, whether its reading shows the base env's info
            (exact and revealing every feature; else the info could tell what the
            reading hides).

    Example:
        >>> blurry = Sensor("blurry", 0.01, Confusion(((0.8, 0.2), (0.2, 0.8))))
        >>> suite = SensorSuite([Sensor("exact", 0.05), blurry], spaces.Discrete(2))
        >>> suite.m, suite.full_single, suite.choice_reveals_reward
        (2, False, (False, True, True))
        >>> SensorSuite([Sensor("x", 0.1, features=(4,))], spaces.Discrete(3))
        Traceback (most recent call last):
        ...
        ValueError: sensor 'x': feature 4 is not a feature of Discrete(3) (features 0..0)
    """

    def __init__(self, sensors: Sequence[Sensor], space: spaces.Space[Any]) -> None:
        self.sensors = check_sensors(sensors)
        self.space = space
        self.m = len(self.sensors)
        self.n_features = feature_count(space)
        masks = np.zeros((self.m, self.n_features), np.bool_)
        for row, sensor in enumerate(self.sensors):
            sensor.noise.check(space, sensor.name)
            if sensor.features is None:
                masks[row] = True
                continue
            for f in sensor.features:
                if f >= self.n_features:
                    raise ValueError(
                        f"sensor {sensor.name!r}: feature {f} is not a feature of {space} "
                        f"(features 0..{self.n_features - 1})"
                    )
            masks[row, list(sensor.features)] = True
        self.feature_masks: BoolArray = masks
        self.names: tuple[str, ...] = tuple(s.name for s in self.sensors)
        self.prices: tuple[float, ...] = tuple(s.price for s in self.sensors)
        self.max_price = max(self.prices)
        self.reveals_reward: tuple[bool, ...] = tuple(s.reveals_reward for s in self.sensors)
        self.choice_reveals_reward: tuple[bool, ...] = (False, *self.reveals_reward)
        self.shows_base_info: tuple[bool, ...] = tuple(
            isinstance(s.noise, Exact) and bool(mask.all())
            for s, mask in zip(self.sensors, masks, strict=True)
        )

    @property
    def full_single(self) -> bool:
        """One sensor revealing every feature: the observation layout of an env without
        sensors (one flag, today's dict entries), its noise applied to the readings."""
        return self.m == 1 and bool(self.feature_masks.all())

    @property
    def plain(self) -> bool:
        """One exact sensor of every feature that reveals the reward: exactly an env
        without sensors at ``cost = price``."""
        sensor = self.sensors[0]
        return self.full_single and isinstance(sensor.noise, Exact) and sensor.reveals_reward

    def read(self, choice: int, true_obs: Any, rng: np.random.Generator) -> Any:
        """One env: sensor ``choice``'s (1..m) reading of ``true_obs`` (all features; the
        caller keeps the revealed ones)."""
        return self.sensors[choice - 1].noise.read(true_obs, rng, self.space)

    def read_batch(
        self, choice: int, true_obs: npt.NDArray[Any], rngs: Sequence[np.random.Generator]
    ) -> npt.NDArray[Any]:
        """A batch: sensor ``choice``'s readings of the rows of ``true_obs`` (row ``i``
        draws from ``rngs[i]`` what :meth:`read` draws)."""
        return self.sensors[choice - 1].noise.read_batch(true_obs, rngs, self.space)
