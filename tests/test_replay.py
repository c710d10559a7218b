"""The frame-ring replay against the old layout (whole stacks per transition), bit for bit.

A stream of transitions is recorded once from real AC-NOMDP episodes through the
agents' own preprocessing (Pong on both interfaces: stale frames with the freshness
plane, macro actions; a small image task with frequent terminations and very short
episodes), then fed through the n-step folding into both buffers. Every sampled batch
(indices, IS weights, rebuilt obs and next_obs stacks, actions, returns, discounts)
must be identical, with priority updates in between and the ring wrapping around.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("torch")

from stacked_replay import StackedReplayBuffer

import acnomdp_envs  # noqa: F401
from acnomdp_envs import MacroWrapper, MeasureWrapper
from baselines.networks import ObsPipeline
from baselines.replay import NStepAccumulator, ReplayBuffer
from tests.utils import assert_same

GAMMA = 0.99


class _Blinks(gym.Env[np.ndarray, int]):
    """12x10 RGB frames of noise; terminates with probability 0.2 per step."""

    observation_space = gym.spaces.Box(0, 255, (12, 10, 3), np.uint8)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed: int | None = None, options: Any = None) -> Any:
        super().reset(seed=seed)
        return self._frame(), {}

    def _frame(self) -> np.ndarray:
        return self.np_random.integers(0, 256, (12, 10, 3), dtype=np.uint8)

    def step(self, action: int) -> Any:
        return self._frame(), float(action), bool(self.np_random.random() < 0.2), False, {}


def _blinks(interface: str) -> gym.Env[Any, Any]:
    cls = MeasureWrapper if interface == "measure" else MacroWrapper
    return cls(_Blinks(), cost=0.1, time_limit=6)


Step = tuple[np.ndarray, bool, np.ndarray, float, float, bool, bool]


def record(env: gym.Env[Any, Any], n_steps: int, seed: int) -> tuple[list[Step], tuple[int, ...]]:
    """``n_steps`` random decisions through the agents' preprocessing.

    Each entry: ``(x, first, stored action row, r, d, terminated, truncated)`` where
    ``x`` is the preprocessed observation *before* the step; the episode's last
    observation follows as an entry of its own with ``r = nan``.
    """
    flag = env.get_wrapper_attr("config").obs_flag and env.get_wrapper_attr("interface") == (
        "measure"
    )
    pipe = ObsPipeline(env.observation_space, 4, flag_column=bool(flag))
    macro = env.get_wrapper_attr("interface") == "macro"
    n_controls = int(env.action_space.n) // (3 if macro else 2)  # type: ignore[attr-defined]
    env.action_space.seed(seed)
    out: list[Step] = []
    obs, _ = env.reset(seed=seed)
    x, first = pipe.reset(obs), True
    for _ in range(n_steps):
        a = int(env.action_space.sample())
        obs, reward, term, trunc, info = env.step(a)
        if macro:
            rewards = info["step_rewards"]
            r = float(np.dot(GAMMA ** np.arange(len(rewards)), rewards))
            d = GAMMA ** len(rewards)
            row = np.array([a % n_controls, a // n_controls], np.int64)
        else:
            r, d, row = float(reward), GAMMA, np.array([a], np.int64)
        out.append((x, first, row, r, d, term, trunc))
        x, first = pipe(obs), False
        if term or trunc:
            out.append((x, False, row, float("nan"), 0.0, False, False))
            obs, _ = env.reset()
            x, first = pipe.reset(obs), True
    return out, pipe.shape


def replay_both(
    stream: list[Step], shape: tuple[int, ...], capacity: int, n_step: int, prioritized: bool
) -> tuple[ReplayBuffer, StackedReplayBuffer]:
    """Feed ``stream`` to both layouts, comparing a sampled batch every 7 steps."""
    flag = shape[0] == 5
    dims = len(stream[0][2])
    new = ReplayBuffer(capacity, shape, np.uint8, dims, np.random.default_rng(3), prioritized,
                       frame_stack=4, flag_plane=flag)  # fmt: skip
    old = StackedReplayBuffer(
        capacity, shape, np.uint8, dims, np.random.default_rng(3), prioritized
    )
    acc_new, acc_old = NStepAccumulator(n_step, new.add), NStepAccumulator(n_step, old.add)
    td_rng = np.random.default_rng(4)
    compared, x_id = 0, -1
    for t in range(len(stream) - 1):
        x, first, row, r, d, term, trunc = stream[t]
        if np.isnan(r):
            continue  # an episode's last observation: stored with its transition
        if first:
            x_id = new.observe(x, first=True)
        next_x = stream[t + 1][0]
        next_id = new.observe(next_x)
        acc_new.push(x_id, row, r, d, next_id, term, trunc)
        acc_old.push(x, row, r, d, next_x, term, trunc)
        x_id = next_id
        if len(old) >= 8 and t % 7 == 0:
            beta = 0.4 + 0.6 * t / len(stream)
            a, b = new.sample(16, beta), old.sample(16, beta)
            assert_same(a, b, equal_nan=True)
            td = td_rng.random(16) * 2
            new.update_priorities(a.indices, td)
            old.update_priorities(b.indices, td)
            compared += 1
    assert compared > 20 and len(new) == len(old)
    everything = np.arange(len(old))
    assert_same(new.batch_at(everything), old.batch_at(everything), equal_nan=True)
    return new, old


@pytest.fixture(scope="module")
def pong_streams() -> dict[str, tuple[list[Step], tuple[int, ...]]]:
    pytest.importorskip("ale_py")
    return {
        interface: record(
            gym.make("ACNOMDP-Pong-v0", interface=interface, time_limit=150), 700, seed=1
        )
        for interface in ("measure", "macro")
    }


@pytest.mark.parametrize("interface", ["measure", "macro"])
@pytest.mark.parametrize("prioritized", [True, False], ids=["per", "uniform"])
def test_pong_batches_equal_the_stacked_layout(
    pong_streams: dict[str, Any], interface: str, prioritized: bool
) -> None:
    stream, shape = pong_streams[interface]
    assert shape == ((5, 84, 84) if interface == "measure" else (4, 84, 84))
    trunc = sum(s[6] for s in stream)
    assert trunc >= 2  # several episodes: resets inside the ring
    if interface == "measure":  # stale frames: the freshness plane is 0 somewhere
        planes = np.array([s[0][4, 0, 0] for s in stream])
        assert (planes == 0).any() and (planes == 255).any()
    new, _ = replay_both(stream, shape, capacity=300, n_step=3, prioritized=prioritized)
    assert new.frame_count > 2 * new.capacity  # wrapped around more than twice
    assert len(new.age) == ReplayBuffer.frames_for(300)  # long episodes: no growth


@pytest.mark.parametrize("interface", ["measure", "macro"])
def test_short_episodes_terminations_and_growth(interface: str) -> None:
    stream, shape = record(_blinks(interface), 900, seed=2)
    assert sum(s[5] for s in stream) > 50  # terminations (discount 0)
    new, _ = replay_both(stream, shape, capacity=40, n_step=3, prioritized=True)
    # with episodes of ~3 decisions, one frame in four belongs to no transition: the
    # ring grows past its initial slack instead of losing a stored transition's frame
    assert len(new.age) > ReplayBuffer.frames_for(40)


def test_observe_rejects_an_out_of_order_stream() -> None:
    buf = ReplayBuffer(8, (4, 3, 3), np.uint8, 1, np.random.default_rng(0), frame_stack=4)
    frames = np.arange(4 * 9, dtype=np.uint8).reshape(4, 3, 3)
    with pytest.raises(ValueError, match="first=True at reset"):
        buf.observe(frames, first=True)  # a reset stack repeats one frame
    buf.observe(np.repeat(frames[:1], 4, axis=0), first=True)
    with pytest.raises(ValueError, match="does not continue"):
        buf.observe(frames[::-1].copy())
    with pytest.raises(ValueError, match="next_obs_id"):
        buf.add(0, np.array([0]), 0.0, 0.9, 5)


def _rss() -> int:
    text = Path("/proc/self/status").read_text()
    return int(re.search(r"VmRSS:\s+(\d+)", text).group(1)) * 1024  # type: ignore[union-attr]


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs /proc (Linux)")
def test_memory_is_within_1_2x_of_the_frames_stored() -> None:
    cap, shape = 50_000, (5, 84, 84)
    frame = 84 * 84
    full = ReplayBuffer(
        cap, shape, np.uint8, 1, np.random.default_rng(0), frame_stack=4, flag_plane=True
    )
    assert full.nbytes <= 1.2 * cap * frame  # the paper's Pong buffer, allocated
    estimate = ReplayBuffer.bytes_for(cap, frame, 1)  # what the trainer checks at start
    assert abs(full.nbytes - estimate) < 0.01 * estimate
    del full
    # filled (resident) memory of a 10k buffer: one frame per transition
    cap = 10_000
    before = _rss()
    buf = ReplayBuffer(
        cap, shape, np.uint8, 1, np.random.default_rng(0), frame_stack=4, flag_plane=True
    )
    stack = np.zeros(shape, np.uint8)
    rng = np.random.default_rng(0)
    prev = buf.observe(stack, first=True)
    for _ in range(cap + 10):
        stack[:3] = stack[1:4]
        stack[3] = rng.integers(0, 256, (84, 84), dtype=np.uint8)
        i = buf.observe(stack)
        buf.add(prev, np.array([0]), 0.0, 0.99, i)
        prev = i
    grown = _rss() - before
    assert len(buf) == cap and grown <= 1.2 * cap * frame, grown / (cap * frame)
