"""Per-sub-env random streams, drawn in blocks so a batch can take from them at once.

A single env draws from its own generator one value (or one small array) at a time: a
CartPole reset draws 4 uniforms, a ``"noisy"`` stale fill one normal per observation
element. A batch of sub-envs needs the *same* per-sub-env streams (so sub-env ``i`` of a
vector env seeded ``s`` matches a single env seeded ``s + i``) without a Python call per
sub-env per step. :class:`StreamPool` pre-draws a block per sub-env and hands out rows
with one ``take``. numpy's ``Generator`` fills a block element by element from the bit
stream, so a block of ``B`` draws equals ``B`` consecutive single draws
(``tests/test_vector.py`` checks it).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

Draw = Callable[[np.random.Generator, int], npt.NDArray[Any]]
IndexArray = npt.NDArray[np.intp]


class StreamPool:
    """Blocks of pre-drawn values from one generator per sub-env.

    Args:
        draw: ``draw(rng, b)`` returns ``b`` consecutive draws, shape ``(b, *item)``.
        block: Draws pre-drawn per sub-env at a time.

    Example:
        >>> pool = StreamPool(lambda rng, b: rng.random((b, 2)), block=4)
        >>> pool.reset([np.random.default_rng(0), np.random.default_rng(1)])
        >>> rows = pool.take(np.array([1, 1]))  # two consecutive draws of sub-env 1
        >>> bool((rows == np.random.default_rng(1).random((2, 2))).all())
        True
    """

    def __init__(self, draw: Draw, block: int = 64) -> None:
        self._draw = draw
        self.block = max(1, int(block))
        self._rngs: list[np.random.Generator] = []
        # All blocks in one array: sub-env i's block is rows [i * B, (i + 1) * B), and
        # `_ptr[i]` is the row of its next draw.
        self._flat: npt.NDArray[Any] = np.zeros((0, 1))
        self._first: npt.NDArray[np.intp] = np.zeros(0, np.intp)
        self._ptr: npt.NDArray[np.intp] = np.zeros(0, np.intp)
        # take_distinct advances a sub-env by at most one draw per call, so no block can
        # run out within `_budget` calls: the exhaustion check runs once per budget.
        self._budget = 0

    @property
    def rngs(self) -> list[np.random.Generator]:
        """The per-sub-env generators (consumed block by block)."""
        return self._rngs

    def reset(self, rngs: Sequence[np.random.Generator]) -> None:
        """Start every sub-env's stream afresh from ``rngs`` (one per sub-env)."""
        self._rngs = list(rngs)
        self._flat = np.concatenate([self._draw(rng, self.block) for rng in self._rngs])
        self._first = np.arange(len(self._rngs), dtype=np.intp) * self.block
        self._ptr = self._first.copy()
        self._budget = self.block

    def _refill(self, i: int) -> None:
        start = int(self._first[i])
        self._flat[start : start + self.block] = self._draw(self._rngs[i], self.block)
        self._ptr[i] = start

    def replace(self, i: int, rng: np.random.Generator) -> None:
        """Restart sub-env ``i``'s stream from ``rng``."""
        self._rngs[i] = rng
        self._refill(i)

    def _used(self) -> int:
        return int((self._ptr - self._first).max(initial=0))

    def take(self, idx: IndexArray) -> npt.NDArray[Any]:
        """The next draw of each sub-env in ``idx`` (in order; repeats draw again)."""
        out = np.empty((len(idx), *self._flat.shape[1:]), self._flat.dtype)
        for j, i in enumerate(idx.tolist()):
            if self._ptr[i] - self._first[i] == self.block:
                self._refill(i)
            out[j] = self._flat[self._ptr[i]]
            self._ptr[i] += 1
        self._budget = min(self._budget, self.block - self._used())
        return out

    def take_distinct(self, idx: IndexArray, rows: npt.NDArray[np.bool_]) -> npt.NDArray[Any]:
        """:meth:`take` for distinct ``idx`` (``rows``: the same sub-envs as a mask)."""
        if self._budget <= 0:
            for i in np.flatnonzero(self._ptr - self._first >= self.block).tolist():
                self._refill(i)
            self._budget = self.block - self._used()
        self._budget -= 1
        ptr = self._ptr
        out = self._flat.take(ptr.take(idx), axis=0)
        np.add(ptr, rows, out=ptr)
        return out
