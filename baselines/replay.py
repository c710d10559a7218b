"""Replay: a vectorised sum/min tree, prioritized and uniform buffers, n-step returns.

Transitions are stored already reduced to ``(obs, action, R, discount, next_obs)``:
``R`` is the (n-step, possibly macro) discounted return and ``discount`` the factor
that multiplies the bootstrap value (0 after a termination, never after a
truncation: a truncated episode bootstraps from its true next observation).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np


class SumTree:
    """A complete binary tree of priorities keeping sums and minima, numpy-vectorised.

    Leaves ``0..capacity-1`` hold non-negative priorities; :meth:`find` maps prefix-sum
    values to leaves, so drawing ``u ~ U(0, total)`` draws leaf ``i`` with
    probability ``p_i / total``.

    Example:
        >>> import numpy as np
        >>> tree = SumTree(4)
        >>> tree.update(np.arange(4), np.array([1.0, 2.0, 3.0, 4.0]))
        >>> tree.total, tree.min
        (10.0, 1.0)
        >>> tree.find(np.array([0.5, 1.5, 3.5, 9.9])).tolist()
        [0, 1, 2, 3]
    """

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1; got {capacity}")
        self.capacity = capacity
        self.size = 1 << max(0, (capacity - 1).bit_length())  # leaves, a power of 2
        self.depth = self.size.bit_length() - 1
        self.sums = np.zeros(2 * self.size, dtype=np.float64)
        self.mins = np.full(2 * self.size, np.inf, dtype=np.float64)

    @property
    def total(self) -> float:
        """The sum of all priorities."""
        return float(self.sums[1])

    @property
    def min(self) -> float:
        """The smallest priority set so far (``inf`` when empty)."""
        return float(self.mins[1])

    def leaf_values(self, idx: np.ndarray) -> np.ndarray:
        """The priorities at leaves ``idx``."""
        values: np.ndarray = self.sums[idx + self.size]
        return values

    def update_one(self, i: int, value: float) -> None:
        """Set leaf ``i`` (the scalar fast path used on every insertion)."""
        sums, mins = self.sums, self.mins
        j = i + self.size
        sums[j] = value
        mins[j] = value
        j >>= 1
        while j >= 1:
            a, b = 2 * j, 2 * j + 1
            sums[j] = sums[a] + sums[b]
            mins[j] = mins[a] if mins[a] < mins[b] else mins[b]
            j >>= 1

    def update(self, idx: np.ndarray, values: np.ndarray) -> None:
        """Set leaves ``idx`` to ``values`` (the last value wins for a repeated index)."""
        j = np.asarray(idx, dtype=np.int64) + self.size
        self.sums[j] = values
        self.mins[j] = values
        sums, mins = self.sums, self.mins
        for _ in range(self.depth):
            # A repeated parent is written twice with the same value: no unique needed.
            j >>= 1
            left = 2 * j
            right = left + 1
            sums[j] = sums[left] + sums[right]
            mins[j] = np.minimum(mins[left], mins[right])

    def find(self, u: np.ndarray) -> np.ndarray:
        """For each ``u`` in ``[0, total]``: the first leaf whose prefix sum reaches ``u``."""
        u = np.array(u, dtype=np.float64)
        j = np.ones(u.shape, dtype=np.int64)
        sums = self.sums
        for _ in range(self.depth):
            left = 2 * j
            left_sum = sums[left]
            right = u > left_sum
            u = np.where(right, u - left_sum, u)
            j = left + right
        return np.minimum(j - self.size, self.capacity - 1)


@dataclass
class Batch:
    """A sampled minibatch (numpy arrays; ``weights`` are the IS weights)."""

    indices: np.ndarray
    obs: np.ndarray
    actions: np.ndarray
    returns: np.ndarray
    discounts: np.ndarray
    next_obs: np.ndarray
    weights: np.ndarray


class ReplayBuffer:
    """A ring buffer of reduced transitions; prioritized (Schaul et al.) or uniform.

    Prioritized sampling is stratified: the total priority is split into
    ``batch_size`` equal segments and one leaf is drawn in each. The importance
    weights are ``(N P(i))**-beta`` normalised by their maximum over the buffer
    (``(N P_min)**-beta``). New transitions get the largest priority seen so far.

    Args:
        capacity: Transitions kept.
        obs_shape: Shape of one (preprocessed) observation.
        obs_dtype: Its dtype (``uint8`` for frames).
        action_dims: Integers per stored action (1 OSMBOA, 2 DMSOA: control, k - 1).
        rng: The generator that draws the samples (seeded by the trainer).
        prioritized: Prioritized or uniform replay.
        alpha: Priority exponent.
        eps: Added to ``|td|``.

    Example:
        >>> import numpy as np
        >>> buf = ReplayBuffer(8, (2,), np.float32, 1, np.random.default_rng(0))
        >>> for t in range(3):
        ...     buf.add(np.full(2, t), np.array([t % 2]), 1.0, 0.99, np.full(2, t + 1))
        >>> batch = buf.sample(4, beta=0.4)
        >>> len(buf), batch.obs.shape, float(batch.weights.max())
        (3, (4, 2), 1.0)
    """

    def __init__(
        self,
        capacity: int,
        obs_shape: tuple[int, ...],
        obs_dtype: Any,
        action_dims: int,
        rng: np.random.Generator,
        prioritized: bool = True,
        alpha: float = 0.6,
        eps: float = 1e-6,
    ) -> None:
        self.capacity = capacity
        self.rng = rng
        self.prioritized = prioritized
        self.alpha = alpha
        self.eps = eps
        self.obs = np.zeros((capacity, *obs_shape), dtype=obs_dtype)
        self.next_obs = np.zeros((capacity, *obs_shape), dtype=obs_dtype)
        self.actions = np.zeros((capacity, action_dims), dtype=np.int64)
        self.returns = np.zeros(capacity, dtype=np.float32)
        self.discounts = np.zeros(capacity, dtype=np.float32)
        self.pos = 0
        self.full = False
        self.tree = SumTree(capacity) if prioritized else None
        self.max_priority = 1.0

    def __len__(self) -> int:
        return self.capacity if self.full else self.pos

    def add(
        self,
        obs: np.ndarray,
        action: np.ndarray,
        ret: float,
        discount: float,
        next_obs: np.ndarray,
    ) -> None:
        """Store one reduced transition (at the highest priority seen so far)."""
        i = self.pos
        self.obs[i] = obs
        self.next_obs[i] = next_obs
        self.actions[i] = action
        self.returns[i] = ret
        self.discounts[i] = discount
        if self.tree is not None:
            self.tree.update_one(i, self.max_priority**self.alpha)
        self.pos = (i + 1) % self.capacity
        self.full = self.full or self.pos == 0

    def sample(self, batch_size: int, beta: float) -> Batch:
        """Draw ``batch_size`` transitions (with replacement) and their IS weights."""
        n = len(self)
        if n == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        if self.tree is None:
            idx = self.rng.integers(0, n, size=batch_size)
            weights = np.ones(batch_size, dtype=np.float32)
        else:
            total = self.tree.total
            u = (np.arange(batch_size) + self.rng.random(batch_size)) * (total / batch_size)
            idx = self.tree.find(u)
            p = self.tree.leaf_values(idx) / total
            p_min = self.tree.min / total
            weights = ((n * p) ** -beta / (n * p_min) ** -beta).astype(np.float32)
        return self.batch_at(idx, weights)

    def batch_at(self, idx: np.ndarray, weights: np.ndarray | None = None) -> Batch:
        """The stored transitions ``idx`` as a :class:`Batch` (weights default to 1)."""
        if weights is None:
            weights = np.ones(len(idx), dtype=np.float32)
        return Batch(
            idx,
            self.obs[idx],
            self.actions[idx],
            self.returns[idx],
            self.discounts[idx],
            self.next_obs[idx],
            weights,
        )

    def update_priorities(self, indices: np.ndarray, td_abs: np.ndarray) -> None:
        """Set the priorities of sampled transitions from their absolute TD errors."""
        if self.tree is None:
            return
        priorities = np.asarray(td_abs, dtype=np.float64) + self.eps
        self.max_priority = max(self.max_priority, float(priorities.max()))
        self.tree.update(indices, priorities**self.alpha)

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume (arrays, position, tree, RNG state)."""
        state: dict[str, Any] = {
            "obs": self.obs,
            "next_obs": self.next_obs,
            "actions": self.actions,
            "returns": self.returns,
            "discounts": self.discounts,
            "pos": self.pos,
            "full": self.full,
            "max_priority": self.max_priority,
            "rng": self.rng.bit_generator.state,
        }
        if self.tree is not None:
            state["tree_sums"] = self.tree.sums
            state["tree_mins"] = self.tree.mins
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`."""
        for name in ("obs", "next_obs", "actions", "returns", "discounts"):
            getattr(self, name)[...] = state[name]
        self.pos, self.full = int(state["pos"]), bool(state["full"])
        self.max_priority = float(state["max_priority"])
        self.rng.bit_generator.state = state["rng"]
        if self.tree is not None:
            self.tree.sums[...] = state["tree_sums"]
            self.tree.mins[...] = state["tree_mins"]


class NStepAccumulator:
    """Folds consecutive transitions of one episode into n-step transitions.

    Each pushed transition carries its own reward (already discounted inside a macro
    step) and its own discount (``gamma**k`` for a k-step macro action in the
    semi-MDP mode, ``gamma`` per decision otherwise). The emitted return is
    ``R = r_0 + d_0 r_1 + d_0 d_1 r_2 + ...`` and the emitted discount ``d_0 d_1 ...``
    (0 after a termination). On termination or truncation every pending transition is
    flushed; a truncation keeps its discount and bootstraps from the true next
    observation.

    Example:
        >>> import numpy as np
        >>> out = []
        >>> acc = NStepAccumulator(2, lambda *t: out.append(t))
        >>> acc.push(np.zeros(1), np.array([0]), 1.0, 0.9, np.ones(1), False, False)
        >>> acc.push(np.ones(1), np.array([1]), 2.0, 0.9, np.full(1, 2.0), False, True)
        >>> [(round(t[2], 6), round(t[3], 6)) for t in out]  # (R, discount)
        [(2.8, 0.81), (2.0, 0.9)]
    """

    def __init__(self, n: int, sink: Any) -> None:
        if n < 1:
            raise ValueError(f"n_step must be >= 1; got {n}")
        self.n = n
        self.sink = sink
        self.pending: deque[tuple[np.ndarray, np.ndarray, float, float]] = deque()

    def _emit(self, next_obs: np.ndarray, terminated: bool) -> None:
        ret, disc = 0.0, 1.0
        for _, _, r, d in self.pending:
            ret += disc * r
            disc *= d
        obs, action, _, _ = self.pending.popleft()
        self.sink(obs, action, ret, 0.0 if terminated else disc, next_obs)

    def push(
        self,
        obs: np.ndarray,
        action: np.ndarray,
        reward: float,
        discount: float,
        next_obs: np.ndarray,
        terminated: bool,
        truncated: bool,
    ) -> None:
        """Add one transition; emit the n-step transitions it completes."""
        self.pending.append((obs, action, reward, discount))
        if terminated or truncated:
            while self.pending:
                self._emit(next_obs, terminated)
        elif len(self.pending) == self.n:
            self._emit(next_obs, False)

    def clear(self) -> None:
        """Drop pending transitions (the trainer flushes at every episode end)."""
        self.pending.clear()
