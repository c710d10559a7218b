"""The stale fills: what an unmeasured step shows in place of the state it did not measure.

A fill sees only what the agent already has (the last measured observation) and its own
random stream, seeded by ``reset(seed=...)`` and drawn from nothing the agent controls,
so an unmeasured observation reveals nothing about the state.

Each fill states its rule twice, side by side: for one env (:meth:`StaleFill.fill`) and
for a batch of sub-envs (:meth:`StaleFill.fill_batch`, the vector layer's). Sub-env ``i``
of a batch draws exactly what a single env with the same stream draws, in the same
order, so the two forms give equal observations (``tests/test_rules.py``).

Adding a fill is one subclass here and one line in :data:`STALE_FILLS`: the settings'
validation, the docs and the tests read the registry.
"""

from __future__ import annotations

import copy
import math
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from acnomdp_envs.streams import StreamPool

BoolArray = npt.NDArray[np.bool_]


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
    """``last`` plus ``noise``, rounded for integer spaces, clipped into ``space``.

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


class StaleFill:
    """The observation of an unmeasured step, for one env or a batch of ``num_envs``.

    Args:
        space: The base env's (single) observation space.
        noise_std: The standard deviation of the ``"noisy"`` fill (others ignore it).
        num_envs: The batch size of :meth:`fill_batch`; ``None`` for one env
            (:meth:`fill`, row 0).

    Each row draws from its own generator (:meth:`set_rng`); :meth:`start_episode`
    is called at every reset of that row.
    """

    #: The setting's value (``stale="..."``).
    name: ClassVar[str]
    #: One line for the docs' table of fills.
    summary: ClassVar[str]
    #: Whether the fill is the last measurement itself (a formatter that keeps the last
    #: measurement in its output buffer then has nothing to fill).
    shows_last: ClassVar[bool] = False

    def __init__(
        self, space: spaces.Space[Any], noise_std: float, num_envs: int | None = None
    ) -> None:
        self.space = space
        self.noise_std = float(noise_std)
        #: Whether this fill serves a batch (:meth:`fill_batch`) rather than one env.
        self.batched = num_envs is not None
        self.num_envs = 1 if num_envs is None else int(num_envs)
        self.rngs = [np.random.default_rng() for _ in range(self.num_envs)]

    def set_rng(self, row: int, rng: np.random.Generator) -> None:
        """Row ``row`` draws from ``rng`` from now on (a seeded reset)."""
        self.rngs[row] = rng

    def start_episode(self, row: int) -> None:
        """Row ``row`` starts an episode."""

    def fill(self, last: Any) -> Any:
        """One env: the base-space part of an unmeasured observation (a new object)."""
        raise NotImplementedError

    def fill_batch(self, last: npt.NDArray[Any], measured: BoolArray) -> npt.NDArray[Any]:
        """A batch: ``last`` (each row's last measurement) with the unmeasured rows filled.

        Returns a new array; ``last`` is not changed.
        """
        raise NotImplementedError


class LastFill(StaleFill):
    """The last measured observation, unchanged (the paper's memory).

    Example:
        >>> fill = LastFill(spaces.Box(-1.0, 1.0, (2,)), 0.0)
        >>> fill.fill(np.array([0.5, -0.5], np.float32))
        array([ 0.5, -0.5], dtype=float32)
    """

    name = "last"
    summary = "the last measured observation"
    shows_last = True

    def fill(self, last: Any) -> Any:
        return last.copy() if isinstance(last, np.ndarray) else copy.deepcopy(last)

    def fill_batch(self, last: npt.NDArray[Any], measured: BoolArray) -> npt.NDArray[Any]:
        out: npt.NDArray[Any] = last.copy()
        return out


class ZerosFill(StaleFill):
    """Zeros, clipped into the space (the space's start for discrete spaces).

    Example:
        >>> fill = ZerosFill(spaces.Box(1.0, 2.0, (2,)), 0.0)
        >>> fill.fill(np.array([1.5, 1.5], np.float32))
        array([1., 1.], dtype=float32)
    """

    name = "zeros"
    summary = "zeros, clipped into the observation space"

    def __init__(
        self, space: spaces.Space[Any], noise_std: float, num_envs: int | None = None
    ) -> None:
        super().__init__(space, noise_std, num_envs)
        self.zeros = nearest_to_zero(space)
        self._row_shape = (self.num_envs,) + (1,) * len(space.shape or ())

    def fill(self, last: Any) -> Any:
        return copy.deepcopy(self.zeros)

    def fill_batch(self, last: npt.NDArray[Any], measured: BoolArray) -> npt.NDArray[Any]:
        result: npt.NDArray[Any] = np.where(measured.reshape(self._row_shape), last, self.zeros)
        return result


class RandomFill(StaleFill):
    """A sample of the observation space, from a sampler seeded at each episode's start.

    Example:
        >>> fill = RandomFill(spaces.Discrete(5), 0.0)
        >>> fill.set_rng(0, np.random.default_rng(0))
        >>> fill.start_episode(0)
        >>> int(fill.fill(np.int64(0))) in range(5)
        True
    """

    name = "random"
    summary = "a seeded sample of the observation space"

    def __init__(
        self, space: spaces.Space[Any], noise_std: float, num_envs: int | None = None
    ) -> None:
        super().__init__(space, noise_std, num_envs)
        self.samplers: list[spaces.Space[Any]] = [space] * self.num_envs

    def start_episode(self, row: int) -> None:
        sampler = copy.deepcopy(self.space)
        sampler.seed(int(self.rngs[row].integers(2**63 - 1)))
        self.samplers[row] = sampler

    def fill(self, last: Any) -> Any:
        return self.samplers[0].sample()

    def fill_batch(self, last: npt.NDArray[Any], measured: BoolArray) -> npt.NDArray[Any]:
        out: npt.NDArray[Any] = last.copy()
        for i in np.flatnonzero(~measured).tolist():
            out[i] = self.samplers[i].sample()
        return out


class NoisyFill(StaleFill):
    """The last measured observation plus Gaussian noise (``noise_std``), kept in the space.

    Example:
        >>> fill = NoisyFill(spaces.Box(0.0, 1.0, (2,)), 0.1)
        >>> fill.set_rng(0, np.random.default_rng(0))
        >>> noisy = fill.fill(np.array([0.5, 0.5], np.float32))
        >>> bool(((0.0 <= noisy) & (noisy <= 1.0)).all()), noisy.dtype
        (True, dtype('float32'))
    """

    name = "noisy"
    summary = "the last measured observation plus seeded Gaussian noise (Box spaces)"

    def __init__(
        self, space: spaces.Space[Any], noise_std: float, num_envs: int | None = None
    ) -> None:
        if not isinstance(space, spaces.Box):
            raise ValueError(
                f"stale='noisy' needs a Box observation space; got {space}. "
                f"Use stale='last', 'zeros' or 'random'."
            )
        super().__init__(space, noise_std, num_envs)
        self.box = space
        # A batch draws each row's noise in blocks: the same stream a single env draws
        # one observation at a time.
        self._pool = StreamPool(
            self._noise_block, block=min(64, 2**16 // max(1, math.prod(space.shape)))
        )
        if self.batched:
            self._pool.reset(self.rngs)

    def _noise_block(self, rng: np.random.Generator, b: int) -> npt.NDArray[np.float64]:
        """``b`` consecutive noise draws of one row: what ``b`` single fills draw."""
        return rng.normal(0.0, self.noise_std, (b, *self.box.shape))

    def set_rng(self, row: int, rng: np.random.Generator) -> None:
        super().set_rng(row, rng)
        if self.batched:
            self._pool.replace(row, rng)

    def fill(self, last: Any) -> Any:
        return noisy_fill(last, self.rngs[0].normal(0.0, self.noise_std, last.shape), self.box)

    def fill_batch(self, last: npt.NDArray[Any], measured: BoolArray) -> npt.NDArray[Any]:
        out: npt.NDArray[Any] = last.copy()
        unmeasured = ~measured
        stale = unmeasured.nonzero()[0]
        if len(stale):
            noise = self._pool.take_distinct(stale, unmeasured)
            out[stale] = noisy_fill(last[stale], noise, self.box)
        return out


#: The stale fills by name: the allowed values of ``stale``.
STALE_FILLS: dict[str, type[StaleFill]] = {
    rule.name: rule for rule in (LastFill, ZerosFill, RandomFill, NoisyFill)
}
