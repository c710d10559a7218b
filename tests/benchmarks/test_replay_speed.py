"""Replay speed: the frame ring against the old layout (whole stacks per transition).

    pytest tests/benchmarks/test_replay_speed.py --benchmark-enable --benchmark-only -s

Both buffers hold the same 10,000 Pong-shaped transitions (OSMBOA's input: four
84x84 frames and the freshness plane, random pixels, 3-step links, one episode start
every 1,000 decisions) and draw prioritized minibatches of 32 (the Pong batch) with the
same generator. Rounds alternate (old, ring) in one process; the median of the per-round
ratios of samples/s is reported, and the same for storing a transition. Target:
sampling not slower (ratio >= 1.0 within noise; the ring rebuilds the stacks by index,
the old layout copies them whole).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stacked_replay import StackedReplayBuffer

from baselines.replay import ReplayBuffer
from benchmarks.timing import median_ratio

CAPACITY = 10_000
SHAPE = (5, 84, 84)
SAMPLES = 300


def _filled() -> tuple[ReplayBuffer, StackedReplayBuffer]:
    rng = np.random.default_rng(0)
    ring = ReplayBuffer(CAPACITY, SHAPE, np.uint8, 1, np.random.default_rng(1),
                        frame_stack=4, flag_plane=True)  # fmt: skip
    old = StackedReplayBuffer(CAPACITY, SHAPE, np.uint8, 1, np.random.default_rng(1))
    stacks: dict[int, np.ndarray] = {}
    ids: list[int] = []
    x = np.zeros(SHAPE, np.uint8)
    for t in range(CAPACITY + 3):
        first = t % 1000 == 0
        frame = rng.integers(0, 256, SHAPE[1:], dtype=np.uint8)
        if first:
            x[:4] = frame
        else:
            x[:3], x[3] = x[1:4], frame
        x[4] = 255 * (t % 3 > 0)
        stacks[t] = x.copy()
        ids.append(ring.observe(x, first=first))
        if t >= 3 and (t - 3) % 1000 < 997:  # 3-step links inside an episode
            a = np.array([t % 12])
            ring.add(ids[t - 3], a, 0.0, 0.97, ids[t])
            old.add(stacks[t - 3], a, 0.0, 0.97, stacks[t])
        stacks.pop(t - 3, None)
    td = rng.random(len(old))
    ring.update_priorities(np.arange(len(ring)), td)
    old.update_priorities(np.arange(len(old)), td)
    return ring, old


def test_sampling_ring_vs_old_layout(benchmark: Any) -> None:
    """Samples/s of the ring over the old layout (and transitions stored per second)."""
    ring, old = _filled()
    batch_ring, batch_old = ring.sample(32, 0.5), old.sample(32, 0.5)
    assert batch_ring.obs.shape == batch_old.obs.shape == (32, *SHAPE)

    def sampler(buf: Any) -> Any:
        def run() -> int:
            for _ in range(SAMPLES):
                buf.sample(32, 0.5)
            return SAMPLES

        return run

    result = median_ratio(sampler(old), sampler(ring), rounds=7)
    # storing: the old layout copies two whole stacks, the ring one frame
    x = np.zeros(SHAPE, np.uint8)
    a = np.array([0])

    def store_old() -> int:
        for _ in range(2000):
            old.add(x, a, 0.0, 0.97, x)
        return 2000

    def store_ring() -> int:
        i = ring.observe(x, first=True)
        for _ in range(2000):
            j = ring.observe(x)
            ring.add(i, a, 0.0, 0.97, j)
            i = j
        return 2000

    stored = median_ratio(store_old, store_ring, rounds=5)
    benchmark.extra_info.update(
        old_samples_per_s=result["raw_steps_per_s"],
        ring_samples_per_s=result["wrapped_steps_per_s"],
        sample_ratio=result["ratio"],
        store_ratio=stored["ratio"],
        target=1.0,
    )
    benchmark.pedantic(sampler(ring), rounds=1, iterations=1)
    print(
        f"\nreplay sampling (batch 32, {SHAPE}): old {result['raw_steps_per_s']:,.0f}/s, ring "
        f"{result['wrapped_steps_per_s']:,.0f}/s, ratio {result['ratio']:.3f} "
        f"[{result['ratio_min']:.3f}, {result['ratio_max']:.3f}] (target >= 1.0); storing: "
        f"old {stored['raw_steps_per_s']:,.0f}/s, ring {stored['wrapped_steps_per_s']:,.0f}/s, "
        f"ratio {stored['ratio']:.2f}"
    )
    assert result["ratio"] > 0
