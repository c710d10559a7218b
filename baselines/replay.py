"""Replay: a vectorised sum/min tree, prioritized and uniform buffers, n-step returns.

Transitions are stored already reduced to ``(obs, action, R, discount, next_obs)``:
``R`` is the (n-step, possibly macro) discounted return and ``discount`` the factor
that multiplies the bootstrap value (0 after a termination, never after a
truncation: a truncated episode bootstraps from its true next observation). The
observations live once each in a ring of frames (:class:`ReplayBuffer`); a transition
refers to its two observations by id, and image stacks are rebuilt when sampled.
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


#: Frames of slack beyond ``capacity`` (a fraction of it): room for the frames that
#: belong to no stored transition (episode ends, pending n-step transitions).
FRAME_SLACK = 1 / 32


class ReplayBuffer:
    """Reduced transitions over a ring of single observations; prioritized or uniform.

    **Layout.** Each observation the agent sees is stored *once*, in a ring of frames
    (:meth:`observe` returns its id); a transition holds the ids of its ``obs`` and
    ``next_obs`` (``n`` decisions later, or the episode's last observation), its action
    row, ``R`` and ``discount``. For stacked images (``frame_stack > 1`` or a flag
    plane: ``(stack [+1], H, W)``) only the newest frame of each stack is stored, with
    its position in the episode and its freshness; a stack is rebuilt by index exactly
    as :class:`~baselines.networks.ObsPipeline` built it (the episode's first frame
    repeated before it, the freshness flag as a constant plane: 255 fresh, 0 stale).
    Vectors are stored whole. The frame ring holds ``capacity * (1 + FRAME_SLACK)``
    frames and grows (rarely: very short episodes) when a stored transition would lose
    a frame.

    **Sampling.** Prioritized sampling is stratified: the total priority is split into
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
        frame_stack: Frames per stacked observation (1: observations stored whole).
        flag_plane: The stack's last channel is a freshness plane.

    Example:
        >>> import numpy as np
        >>> buf = ReplayBuffer(8, (2,), np.float32, 1, np.random.default_rng(0))
        >>> ids = [buf.observe(np.full(2, t), first=t == 0) for t in range(4)]
        >>> for t in range(3):
        ...     buf.add(ids[t], np.array([t % 2]), 1.0, 0.99, ids[t + 1])
        >>> batch = buf.sample(4, beta=0.4)
        >>> len(buf), batch.obs.shape, float(batch.weights.max())
        (3, (4, 2), 1.0)
        >>> (batch.next_obs - batch.obs).tolist()[0]  # next_obs is the next observation
        [1.0, 1.0]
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
        frame_stack: int = 1,
        flag_plane: bool = False,
    ) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1; got {capacity}")
        self.capacity = capacity
        self.rng = rng
        self.prioritized = prioritized
        self.alpha = alpha
        self.eps = eps
        self.obs_shape = tuple(obs_shape)
        self.stacked = frame_stack > 1 or flag_plane
        self.stack = frame_stack
        self.flag_plane = flag_plane
        if self.stacked:
            if len(obs_shape) < 2 or obs_shape[0] != frame_stack + int(flag_plane):
                raise ValueError(
                    f"obs_shape {obs_shape} is not (frame_stack [+ flag plane], ...) with "
                    f"frame_stack={frame_stack}, flag_plane={flag_plane}"
                )
            self.frame_shape = self.obs_shape[1:]
        else:
            self.frame_shape = self.obs_shape
        n_frames = self.frames_for(capacity)
        # the ring, then two constant frames (0 and 255): the freshness planes, so that
        # a stack with its flag plane is one gather
        self.frames = np.zeros((n_frames + 2, *self.frame_shape), dtype=obs_dtype)
        self.frames[-1] = 255
        self.fresh = np.zeros(n_frames, dtype=bool)
        self.age = np.zeros(n_frames, dtype=np.uint8)  # position in episode, capped
        self.frame_count = 0  # frames observed so far (ids are 0, 1, ...)
        self.obs_id = np.zeros(capacity, dtype=np.int64)
        self.next_id = np.zeros(capacity, dtype=np.int64)
        self.actions = np.zeros((capacity, action_dims), dtype=np.int64)
        self.returns = np.zeros(capacity, dtype=np.float32)
        self.discounts = np.zeros(capacity, dtype=np.float32)
        self.pos = 0
        self.full = False
        self.tree = SumTree(capacity) if prioritized else None
        self.max_priority = 1.0
        self._back = np.arange(frame_stack - 1, -1, -1, dtype=np.int64)  # stack slot -> lag

    @staticmethod
    def frames_for(capacity: int) -> int:
        """Frames allocated for ``capacity`` transitions (before any growth)."""
        return capacity + int(capacity * FRAME_SLACK) + 16

    @staticmethod
    def bytes_for(capacity: int, frame_bytes: int, action_dims: int = 2) -> int:
        """Bytes a buffer of ``capacity`` transitions allocates (frames and bookkeeping)."""
        per_frame = frame_bytes + 2  # + fresh, age
        per_transition = 8 * (2 + action_dims) + 8 + 32  # ids, actions, R, d, tree
        return ReplayBuffer.frames_for(capacity) * per_frame + capacity * per_transition

    @property
    def nbytes(self) -> int:
        """Bytes held by the buffer's arrays."""
        arrays = [self.frames, self.fresh, self.age, self.obs_id, self.next_id]
        arrays += [self.actions, self.returns, self.discounts]
        if self.tree is not None:
            arrays += [self.tree.sums, self.tree.mins]
        return int(sum(a.nbytes for a in arrays))

    def __len__(self) -> int:
        return self.capacity if self.full else self.pos

    # ------------------------------------------------------------ frames
    def _oldest_needed(self) -> int:
        """The id of the oldest frame a stored transition still reads."""
        if len(self) == 0:
            return 0  # nothing stored yet: every frame observed is pending
        oldest = int(self.obs_id[self.pos if self.full else 0])
        return oldest - int(self.age[oldest % len(self.age)])

    def _grow(self, needed: int) -> None:
        """Reallocate the frame ring to hold at least ``needed`` frames (ids kept)."""
        old_n = len(self.age)
        new_n = max(needed, old_n + old_n // 4)
        ids = np.arange(max(0, self.frame_count - old_n), self.frame_count)
        for name, extra in (("frames", 2), ("fresh", 0), ("age", 0)):
            old = getattr(self, name)
            new = np.zeros((new_n + extra, *old.shape[1:]), dtype=old.dtype)
            new[ids % new_n] = old[ids % old_n]
            new[new_n:] = old[old_n:]  # the constant frames
            setattr(self, name, new)

    def observe(self, obs: np.ndarray, first: bool = False) -> int:
        """Store the observation that follows the last one (``first``: an episode's
        reset observation) and return its id for :meth:`add`."""
        fid = self.frame_count
        if fid - self._oldest_needed() >= len(self.age):
            self._grow(fid - self._oldest_needed() + 1)
        n = len(self.age)
        slot = fid % n
        if self.stacked:
            s = self.stack
            newest = obs[s - 1]
            if first:
                ok = all(np.array_equal(obs[i], newest) for i in range(s - 1))
                age = 0
            else:
                prev = (fid - 1) % n
                ok = s == 1 or np.array_equal(obs[s - 2], self.frames[prev])
                age = min(int(self.age[prev]) + 1, s - 1)
            if not ok:
                raise ValueError(
                    "observe: the stack does not continue the previous observation "
                    "(observe every observation of an episode in order, first=True at reset)"
                )
            self.frames[slot] = newest
            self.age[slot] = age
            self.fresh[slot] = bool(obs[s].flat[0] > 0) if self.flag_plane else True
        else:
            self.frames[slot] = obs
        self.frame_count = fid + 1
        return fid

    def _stacks(self, ids: np.ndarray) -> np.ndarray:
        """The observations with frame ids ``ids``, rebuilt."""
        n = len(self.age)
        slots = ids % n
        if not self.stacked:
            out: np.ndarray = self.frames[slots]
            return out
        lag = np.minimum(self._back[None, :], self.age[slots].astype(np.int64)[:, None])
        frame_slots = (ids[:, None] - lag) % n
        if self.flag_plane:  # the constant frame n (0, stale) or n + 1 (255, fresh)
            flag = n + self.fresh[slots].astype(np.int64)
            frame_slots = np.concatenate((frame_slots, flag[:, None]), axis=1)
        out = self.frames[frame_slots]
        return out

    # ------------------------------------------------------- transitions
    def add(
        self,
        obs_id: int,
        action: np.ndarray,
        ret: float,
        discount: float,
        next_obs_id: int,
    ) -> None:
        """Store one reduced transition between two observed frames (at the highest
        priority seen so far)."""
        if not 0 <= obs_id < next_obs_id < self.frame_count:
            raise ValueError(
                f"add: need 0 <= obs_id < next_obs_id < {self.frame_count} (frames observed); "
                f"got {obs_id}, {next_obs_id}"
            )
        i = self.pos
        self.obs_id[i] = obs_id
        self.next_id[i] = next_obs_id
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
        idx = np.asarray(idx, dtype=np.int64)
        if weights is None:
            weights = np.ones(len(idx), dtype=np.float32)
        return Batch(
            idx,
            self._stacks(self.obs_id[idx]),
            self.actions[idx],
            self.returns[idx],
            self.discounts[idx],
            self._stacks(self.next_id[idx]),
            weights,
        )

    def update_priorities(self, indices: np.ndarray, td_abs: np.ndarray) -> None:
        """Set the priorities of sampled transitions from their absolute TD errors."""
        if self.tree is None:
            return
        priorities = np.asarray(td_abs, dtype=np.float64) + self.eps
        self.max_priority = max(self.max_priority, float(priorities.max()))
        self.tree.update(indices, priorities**self.alpha)

    # -------------------------------------------------------- checkpoints
    _ARRAYS = ("frames", "fresh", "age", "obs_id", "next_id", "actions", "returns", "discounts")

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume: arrays as zero-copy torch tensors (so
        ``torch.save`` writes them without a pickled copy), position, tree, RNG."""
        import torch

        state: dict[str, Any] = {k: torch.from_numpy(getattr(self, k)) for k in self._ARRAYS}
        state.update(
            frame_count=self.frame_count,
            pos=self.pos,
            full=self.full,
            max_priority=self.max_priority,
            rng=self.rng.bit_generator.state,
        )
        if self.tree is not None:
            state["tree_sums"] = torch.from_numpy(self.tree.sums)
            state["tree_mins"] = torch.from_numpy(self.tree.mins)
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` (adopts the loaded arrays: no second copy)."""

        def array(value: Any, like: np.ndarray) -> np.ndarray:
            a = value.numpy() if hasattr(value, "numpy") else np.asarray(value)
            if a.dtype != like.dtype or a.shape[1:] != like.shape[1:]:
                raise ValueError(f"replay state {a.dtype}{a.shape} does not fit {like.shape}")
            return np.ascontiguousarray(a)

        for name in self._ARRAYS:
            setattr(self, name, array(state[name], getattr(self, name)))
        self.frame_count = int(state["frame_count"])
        self.pos, self.full = int(state["pos"]), bool(state["full"])
        self.max_priority = float(state["max_priority"])
        self.rng.bit_generator.state = state["rng"]
        if self.tree is not None:
            self.tree.sums = array(state["tree_sums"], self.tree.sums)
            self.tree.mins = array(state["tree_mins"], self.tree.mins)


class NStepAccumulator:
    """Folds consecutive transitions of one episode into n-step transitions.

    ``obs`` and ``next_obs`` are passed through untouched (the trainer passes the frame
    ids of :meth:`ReplayBuffer.observe`).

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
        self.pending: deque[tuple[Any, np.ndarray, float, float]] = deque()

    def _emit(self, next_obs: Any, terminated: bool) -> None:
        ret, disc = 0.0, 1.0
        for _, _, r, d in self.pending:
            ret += disc * r
            disc *= d
        obs, action, _, _ = self.pending.popleft()
        self.sink(obs, action, ret, 0.0 if terminated else disc, next_obs)

    def push(
        self,
        obs: Any,
        action: np.ndarray,
        reward: float,
        discount: float,
        next_obs: Any,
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


class ReplayGroup:
    """The replays of ``N`` seeds sampled and re-prioritised in one vectorised step.

    Each seed keeps its own :class:`ReplayBuffer` (its frames, transitions, RNG): the
    trainer stores into it exactly as a single run does. The group puts the buffers'
    sum trees into one ``(N, 2 * leaves)`` array (each buffer's tree becomes a view of
    its row), so the tree walks of :meth:`sample` and :meth:`update_priorities` run
    for all seeds at once. Each seed's draw uses its own RNG with the same calls as
    :meth:`ReplayBuffer.sample`, so for equal priorities a seed samples what it would
    sample alone.

    Example:
        >>> import numpy as np
        >>> bufs = [ReplayBuffer(8, (2,), np.float32, 1, np.random.default_rng(s)) for s in (0, 1)]
        >>> for buf in bufs:
        ...     ids = [buf.observe(np.full(2, t), first=t == 0) for t in range(4)]
        ...     for t in range(3):
        ...         buf.add(ids[t], np.array([t % 2]), 1.0, 0.99, ids[t + 1])
        >>> group = ReplayGroup(bufs)
        >>> batch = group.sample(np.array([True, True]), 4, np.array([0.4, 0.4]))
        >>> batch.obs.shape, batch.indices.shape
        ((2, 4, 2), (2, 4))
        >>> alone = ReplayBuffer(8, (2,), np.float32, 1, np.random.default_rng(1))
        >>> ids = [alone.observe(np.full(2, t), first=t == 0) for t in range(4)]
        >>> for t in range(3):
        ...     alone.add(ids[t], np.array([t % 2]), 1.0, 0.99, ids[t + 1])
        >>> bool((alone.sample(4, 0.4).indices == batch.indices[1]).all())
        True
    """

    def __init__(self, buffers: list[ReplayBuffer]) -> None:
        if not buffers:
            raise ValueError("a ReplayGroup needs at least one buffer")
        first = buffers[0]
        if any(b.capacity != first.capacity or b.prioritized != first.prioritized for b in buffers):
            raise ValueError("the buffers of a ReplayGroup must share capacity and prioritization")
        self.buffers = buffers
        self.prioritized = first.prioritized
        self.n = len(buffers)
        self.sums = self.mins = np.zeros((0, 0))
        self.leaves = self.depth = 0
        if self.prioritized:
            trees = [b.tree for b in buffers]
            assert all(t is not None for t in trees)
            self.leaves, self.depth = trees[0].size, trees[0].depth  # type: ignore[union-attr]
            self.sums = np.stack([t.sums for t in trees])  # type: ignore[union-attr]
            self.mins = np.stack([t.mins for t in trees])  # type: ignore[union-attr]
            for i, t in enumerate(trees):
                t.sums, t.mins = self.sums[i], self.mins[i]  # type: ignore[union-attr]
        self.row_offset = np.arange(self.n, dtype=np.int64)[:, None] * (2 * self.leaves)

    def _find(self, rows: np.ndarray, u: np.ndarray) -> np.ndarray:
        """:meth:`SumTree.find` for every row of ``u`` in tree ``rows``."""
        sums = self.sums.reshape(-1)
        base = self.row_offset[rows]
        j = np.ones(u.shape, dtype=np.int64)
        for _ in range(self.depth):
            left = 2 * j
            left_sum = sums[left + base]
            right = u > left_sum
            u = np.where(right, u - left_sum, u)
            j = left + right
        capacity = self.buffers[0].capacity
        found: np.ndarray = np.minimum(j - self.leaves, capacity - 1)
        return found

    def sample(self, rows: np.ndarray, batch_size: int, beta: np.ndarray) -> Batch:
        """A ``(N, batch_size, ...)`` batch: the seeds in ``rows`` (bool, ``N``) sample
        their buffers at their ``beta``; the other rows are zeros (index 0, weight 0)."""
        picked = np.flatnonzero(rows)
        sizes = np.array([len(self.buffers[i]) for i in picked], dtype=np.int64)
        if (sizes == 0).any():
            raise ValueError("cannot sample from an empty replay buffer")
        idx = np.zeros((self.n, batch_size), dtype=np.int64)
        weights = np.zeros((self.n, batch_size), dtype=np.float32)
        if not self.prioritized:
            for i, size in zip(picked, sizes, strict=True):
                idx[i] = self.buffers[i].rng.integers(0, size, size=batch_size)
                weights[i] = 1.0
        elif len(picked):
            draws = np.stack([self.buffers[i].rng.random(batch_size) for i in picked])
            total = self.sums[picked, 1][:, None]
            u = (np.arange(batch_size) + draws) * (total / batch_size)
            found = self._find(picked, u)
            p = self.sums[picked[:, None], found + self.leaves] / total
            p_min = self.mins[picked, 1][:, None] / total
            n = sizes[:, None]
            b = np.asarray(beta, dtype=np.float64)[picked][:, None]
            weights[picked] = ((n * p) ** -b / (n * p_min) ** -b).astype(np.float32)
            idx[picked] = found
        return self._gather(picked, idx, weights)

    def _gather(self, picked: np.ndarray, idx: np.ndarray, weights: np.ndarray) -> Batch:
        first = self.buffers[0]
        obs = np.zeros((self.n, idx.shape[1], *first.obs_shape), dtype=first.frames.dtype)
        next_obs = np.zeros_like(obs)
        actions = np.zeros((self.n, idx.shape[1], first.actions.shape[1]), dtype=np.int64)
        returns = np.zeros(idx.shape, dtype=np.float32)
        discounts = np.zeros(idx.shape, dtype=np.float32)
        for i in picked:
            buf, rows = self.buffers[i], idx[i]
            obs[i] = buf._stacks(buf.obs_id[rows])
            next_obs[i] = buf._stacks(buf.next_id[rows])
            actions[i] = buf.actions[rows]
            returns[i] = buf.returns[rows]
            discounts[i] = buf.discounts[rows]
        return Batch(idx, obs, actions, returns, discounts, next_obs, weights)

    def update_priorities(self, rows: np.ndarray, indices: np.ndarray, td_abs: np.ndarray) -> None:
        """:meth:`ReplayBuffer.update_priorities` of the seeds in ``rows`` at once."""
        if not self.prioritized:
            return
        picked = np.flatnonzero(rows)
        if not len(picked):
            return
        eps, alpha = self.buffers[0].eps, self.buffers[0].alpha
        priorities = np.asarray(td_abs, dtype=np.float64)[picked] + eps
        for i, row_max in zip(picked, priorities.max(axis=1), strict=True):
            buf = self.buffers[i]
            buf.max_priority = max(buf.max_priority, float(row_max))
        values = priorities**alpha
        base = self.row_offset[picked]
        sums, mins = self.sums.reshape(-1), self.mins.reshape(-1)
        j = np.asarray(indices, dtype=np.int64)[picked] + self.leaves
        sums[j + base] = values
        mins[j + base] = values
        for _ in range(self.depth):
            j >>= 1
            left = 2 * j + base
            sums[j + base] = sums[left] + sums[left + 1]
            mins[j + base] = np.minimum(mins[left], mins[left + 1])
