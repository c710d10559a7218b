"""The two vector layouts of a macro info's ``step_rewards`` read as one (info.py)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import acnomdp_envs  # noqa: F401  (registers the ids)
from acnomdp_envs.info import step_rewards_matrix


def test_batched_and_sync_step_rewards_read_the_same() -> None:
    """Padded (N, K) floats from the batched env, tuples from sync: the same matrix."""
    n, k = 4, 3
    rng = np.random.default_rng(0)
    modes = ("vector_entry_point", "sync")
    envs = {
        m: gym.make_vec("ACNOMDP-CartPole-v0", num_envs=n, interface="macro", vectorization_mode=m)
        for m in modes
    }
    for env in envs.values():
        env.reset(seed=0)
    for _ in range(40):
        actions = rng.integers(0, 2 * k, n)
        infos = {m: envs[m].step(actions)[-1] for m in modes}
        batched, sync = infos["vector_entry_point"], infos["sync"]
        assert batched["step_rewards"].dtype == np.float64
        assert batched["step_rewards"].shape == (n, k)
        if "step_rewards" not in sync:  # every sub-env was resetting (NEXT_STEP)
            assert "step_rewards" not in batched
            continue
        assert sync["step_rewards"].dtype == object and sync["step_rewards"].shape == (n,)
        shown = batched["_step_rewards"]
        assert np.array_equal(shown, sync["_step_rewards"])
        np.testing.assert_array_equal(
            step_rewards_matrix(batched, k)[shown], step_rewards_matrix(sync, k)[shown]
        )
