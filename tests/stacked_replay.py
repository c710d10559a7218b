"""The replay layout before the frame ring: whole obs and next_obs stacks per transition.

Kept only as the oracle of ``tests/test_replay.py`` (the ring must sample the same
batches bit for bit) and the baseline of ``tests/benchmarks/test_replay_speed.py``.
This is ``baselines/replay.py``'s ``ReplayBuffer`` as it was, with its state methods
dropped.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from baselines.replay import Batch, SumTree


class StackedReplayBuffer:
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
