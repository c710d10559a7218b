"""Vector AC-NOMDP envs: the same semantics as the single env, for every sub-env.

* ``make_vec`` works for every registered id in ``sync`` and ``async`` modes and, where a
  batched implementation exists, ``vector_entry_point`` (the default for those ids).
* For a fixed seed and action sequence, sub-env ``i`` of a vector env seeded ``s``
  returns the observations, rewards, flags, infos, counts and ground truth of a single
  env seeded ``s + i`` driven with NEXT_STEP autoresets, under both interfaces, every
  cost model, reward mode, stale fill and flag; ``vector_entry_point`` equals ``sync``
  bit for bit, infos (``key``/``_key`` layout) included.
* The batched accountant equals the core ``RewardAccountant`` (Hypothesis); the batched
  codecs equal the core codecs; pre-drawn streams equal sequential draws.
* Checker-style properties of the vector envs (spaces, dtypes, no aliasing, seeding,
  metadata), no copy of unmeasured observations, no leak of hidden base info, bounded
  logs (the 1M-step RSS check is in ``tests/benchmarks/test_vector_speed.py``).
"""

from __future__ import annotations

import itertools
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from hypothesis import given, settings
from hypothesis import strategies as st

import acnomdp_envs
from acnomdp_envs import InvalidActionError, MacroWrapper, MeasureWrapper, RewardAccountant
from acnomdp_envs.actions import MacroActionCodec, MeasureActionCodec
from acnomdp_envs.defaults import TASKS
from acnomdp_envs.envs.atari import vector_protocol
from acnomdp_envs.rules.sensors import Gaussian, Sensor
from acnomdp_envs.vector import (
    ATARI_VECTOR_PROTOCOL,
    ACNOMDPVectorWrapper,
    AtariBatchVectorEnv,
    BatchAccountant,
    BatchMacroCodec,
    BatchMeasureCodec,
    CartPoleBatchVectorEnv,
    PausableVectorEnv,
    SensorVectorWrapper,
    StreamPool,
    ground_truths,
)

ale_py = pytest.importorskip("ale_py")
from ale_py.vector_env import AtariVectorEnv  # noqa: E402

from tests.utils import (  # noqa: E402
    ALL_IDS,
    CLASSIC_IDS,
    COST_MODELS,
    INTERFACES,
    REWARD_MODES,
    assert_same,
    compare_with_singles,
    property_settings,
)

gym.register_envs(ale_py)

BATCHED_IDS = [i for i in ALL_IDS if i == "ACNOMDP-CartPole-v0" or i not in CLASSIC_IDS]

FAST = property_settings(40)

#: A short Pong protocol: episodes truncate after 240 frames, so autoresets happen.
SHORT_PONG: dict[str, Any] = {"max_num_frames_per_episode": 240}


# ---------------------------------------------------------------------------
# Comparing a vector env with single envs
# ---------------------------------------------------------------------------
class LaneEnv(gym.Env[np.ndarray, int]):
    """A single env with AtariVectorEnv's protocol: ``AtariVectorEnv(num_envs=1)``."""

    def __init__(self, game: str, **protocol: Any) -> None:
        self.lane = AtariVectorEnv(game, 1, num_threads=1, **protocol)
        self.observation_space = self.lane.single_observation_space
        self.action_space = self.lane.single_action_space

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.lane.reset(seed=seed)
        return obs[0], {k: v[0] for k, v in info.items() if k != "env_id"}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, r, te, tr, info = self.lane.step(np.array([action]))
        base_info = {k: v[0] for k, v in info.items() if k != "env_id"}
        return obs[0], float(r[0]), bool(te[0]), bool(tr[0]), base_info


# ---------------------------------------------------------------------------
# Registry and make_vec modes
# ---------------------------------------------------------------------------
def test_vector_entry_points_are_registered_where_a_batched_implementation_exists() -> None:
    """CartPole and every ALE game have one; the other classic tasks use sync."""
    for env_id in ALL_IDS:
        expected = (
            "acnomdp_envs.vector.entry:make_acnomdp_vector" if env_id in BATCHED_IDS else None
        )
        assert gym.spec(env_id).vector_entry_point == expected, env_id
    assert isinstance(gym.make_vec("ACNOMDP-CartPole-v0", num_envs=2), ACNOMDPVectorWrapper)
    assert isinstance(gym.make_vec("ACNOMDP-Acrobot-v0", num_envs=2), gym.vector.SyncVectorEnv)
    with pytest.raises(gym.error.Error, match="vector entry point"):
        gym.make_vec("ACNOMDP-Acrobot-v0", num_envs=2, vectorization_mode="vector_entry_point")


def _smoke(envs: Any, steps: int = 4) -> None:
    obs, info = envs.reset(seed=0)
    assert envs.observation_space.contains(obs)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    envs.action_space.seed(0)
    for _ in range(steps):
        obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        assert envs.observation_space.contains(obs)
        assert reward.shape == terminated.shape == truncated.shape == (envs.num_envs,)
        assert info["_measured"].all()
    envs.close()


@pytest.mark.parametrize("interface", INTERFACES)
@pytest.mark.parametrize("env_id", [*CLASSIC_IDS, "ACNOMDP-Pong-v0"])
def test_make_vec_sync_and_async(env_id: str, interface: str) -> None:
    """Every classic id and Pong run in sync and async mode, both interfaces."""
    for mode in ("sync", "async"):
        _smoke(gym.make_vec(env_id, num_envs=2, vectorization_mode=mode, interface=interface))


@pytest.mark.parametrize("interface", INTERFACES)
@pytest.mark.parametrize(
    "env_id", ["ACNOMDP-CartPole-v0", "ACNOMDP-Pong-v0", "ACNOMDP-Breakout-v0"]
)
def test_make_vec_vector_entry_point(env_id: str, interface: str) -> None:
    """The batched implementations make, reset and step; spec records the mode."""
    envs = gym.make_vec(
        env_id, num_envs=2, vectorization_mode="vector_entry_point", interface=interface
    )
    assert envs.spec is not None and envs.spec.kwargs["vectorization_mode"] == "vector_entry_point"
    assert envs.spec.kwargs["interface"] == interface
    _smoke(envs)


@pytest.mark.slow
@pytest.mark.parametrize("env_id", [i for i in ALL_IDS if i not in CLASSIC_IDS])
def test_every_ale_game_in_every_mode(env_id: str) -> None:
    """Every ALE game: sync, async and vector_entry_point, both interfaces (-m slow)."""
    for interface, mode in itertools.product(INTERFACES, ("sync", "async", "vector_entry_point")):
        _smoke(gym.make_vec(env_id, num_envs=2, vectorization_mode=mode, interface=interface), 2)


# ---------------------------------------------------------------------------
# Semantics: sub-env i == a single env seeded seed + i
# ---------------------------------------------------------------------------
CARTPOLE_CONFIGS = [
    {"interface": i, "cost_model": c, "reward_mode": r, "cost": 0.5}
    for i, c, r in itertools.product(INTERFACES, COST_MODELS, REWARD_MODES)
] + [
    {"interface": i, **extra}
    for i in INTERFACES
    for extra in (
        {"stale": "zeros"},
        {"stale": "random"},
        {"stale": "noisy", "noise_std": 0.5},
        {"obs_mode": "dict"},
        {"obs_flag": True},
        {"action_encoding": "tuple"},
        {"time_limit": 7, "reward_mode": "defer"},
        {"max_repeat": 5},
        {"sticky_actions": 0.3},
        {"sticky_actions": 0.6, "time_limit": 7, "reward_mode": "defer", "stale": "noisy"},
        {"sticky_actions": 0.4, "action_encoding": "tuple", "max_repeat": 5},
    )
]


@pytest.mark.parametrize("kwargs", CARTPOLE_CONFIGS, ids=lambda kw: "-".join(map(str, kw.values())))
def test_batched_cartpole_sub_envs_equal_single_envs(kwargs: dict[str, Any]) -> None:
    """vector_entry_point CartPole, row by row, equals single envs (autoresets included)."""
    envs = gym.make_vec("ACNOMDP-CartPole-v0", num_envs=3, **kwargs)
    singles = [gym.make("ACNOMDP-CartPole-v0", **kwargs) for _ in range(3)]
    k_max = kwargs.get("max_repeat", 3)
    assert envs.single_observation_space == singles[0].observation_space
    assert envs.single_action_space == singles[0].action_space
    assert compare_with_singles(envs, singles, seed=11, steps=80, k_max=k_max) > 0


@settings(FAST, max_examples=12)
@given(
    interface=st.sampled_from(INTERFACES),
    sticky=st.one_of(st.just(0.0), st.floats(0.0, 0.95)),
    reward_mode=st.sampled_from(REWARD_MODES),
    time_limit=st.one_of(st.none(), st.integers(3, 12)),
    seed=st.integers(0, 2**16),
)
def test_batched_cartpole_equals_single_envs_for_any_sticky_p(
    interface: str, sticky: float, reward_mode: str, time_limit: int | None, seed: int
) -> None:
    """Hypothesis over p, interface, reward mode, time limit and seed: sub-env i of the
    batched CartPole equals a single env seeded seed + i, applied controls included."""
    kwargs = {
        "interface": interface,
        "sticky_actions": sticky,
        "reward_mode": reward_mode,
        "time_limit": time_limit,
    }
    envs = gym.make_vec("ACNOMDP-CartPole-v0", num_envs=3, **kwargs)
    singles = [gym.make("ACNOMDP-CartPole-v0", **kwargs) for _ in range(3)]
    compare_with_singles(envs, singles, seed=seed, steps=30, k_max=3)


def _info_normalised(info: dict[str, Any], k_max: int) -> dict[str, Any]:
    """``step_rewards`` as a tuple per row (sync: object array; batched: padded array)."""
    out = dict(info)
    if "step_rewards" in out:
        sr, mask, steps = out.pop("step_rewards"), info["_step_rewards"], info["env_steps"]
        out["step_rewards"] = [
            (tuple(sr[i]) if sr.dtype == object else tuple(sr[i, : steps[i]])) if mask[i] else None
            for i in range(len(mask))
        ]
    return out


@pytest.mark.parametrize("interface", INTERFACES)
@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"reward_mode": "defer", "stale": "noisy"},
        {"time_limit": 5},
        {"sticky_actions": 0.5, "stale": "random"},
    ],
    ids=str,
)
def test_vector_entry_point_equals_sync_bit_for_bit(interface: str, kwargs: dict[str, Any]) -> None:
    """Same seed, same actions: identical batches, rewards, flags and info layout."""
    a = gym.make_vec(
        "ACNOMDP-CartPole-v0", 4, vectorization_mode="sync", interface=interface, **kwargs
    )
    b = gym.make_vec("ACNOMDP-CartPole-v0", 4, interface=interface, **kwargs)
    for x, y in zip(a.reset(seed=5), b.reset(seed=5), strict=True):
        assert_same(x, y)
    a.action_space.seed(1)
    for _ in range(60):
        actions = a.action_space.sample()
        (oa, ra, ta, tra, ia), (ob, rb, tb, trb, ib) = a.step(actions), b.step(actions)
        for x, y in ((oa, ob), (ra, rb), (ta, tb), (tra, trb)):
            assert_same(x, y)
        na, nb = _info_normalised(ia, 3), _info_normalised(ib, 3)
        assert na.pop("step_rewards", None) == nb.pop("step_rewards", None)
        assert_same(na, nb)
        assert ground_truths(a) == ground_truths(b)


@pytest.mark.parametrize("interface", INTERFACES)
@pytest.mark.parametrize(
    "kwargs",
    [{}, {"time_limit": 30, "reward_mode": "defer"}, {"sticky_actions": 0.5}],
    ids=str,
)
def test_vector_atari_sub_envs_equal_single_envs_of_the_same_protocol(
    interface: str, kwargs: dict[str, Any]
) -> None:
    """Vector Pong (measure: AtariVectorEnv; macro / time limit: lanes) == single lanes."""
    protocol = vector_protocol(TASKS["Pong"].base_kwargs, SHORT_PONG)
    game = protocol.pop("game")
    envs = gym.make_vec("ACNOMDP-Pong-v0", 2, interface=interface, base_kwargs=SHORT_PONG, **kwargs)
    lanes = interface == "macro" or "time_limit" in kwargs
    assert isinstance(envs.unwrapped, AtariBatchVectorEnv if lanes else AtariVectorEnv)
    wrapper = MeasureWrapper if interface == "measure" else MacroWrapper
    singles = [wrapper(LaneEnv(game, **protocol), 0.001, **kwargs) for _ in range(2)]
    assert (
        envs.single_observation_space
        == singles[0].observation_space
        == spaces.Box(0, 255, (4, 85 if interface == "measure" else 84, 84), np.uint8)
    )
    assert compare_with_singles(envs, singles, seed=3, steps=70, k_max=3) > 0


@pytest.mark.parametrize("interface", INTERFACES)
def test_vector_atari_with_sensors_equals_single_envs_of_the_same_protocol(interface: str) -> None:
    """Vector Pong with an exact and a noisy sensor (measure: AtariVectorEnv; macro:
    lanes) == single lanes: one flag column per sensor, noise drawn per sub-env, the
    base info (lives, frame numbers) shown only after the exact sensor's readings."""
    protocol = vector_protocol(TASKS["Pong"].base_kwargs, SHORT_PONG)
    game = protocol.pop("game")
    sensors = [Sensor("exact", 0.001), Sensor("noisy", 0.0002, Gaussian(8.0))]
    envs = gym.make_vec(
        "ACNOMDP-Pong-v0", 2, interface=interface, base_kwargs=SHORT_PONG, sensors=sensors
    )
    assert isinstance(envs, SensorVectorWrapper)
    wrapper = MeasureWrapper if interface == "measure" else MacroWrapper
    singles = [wrapper(LaneEnv(game, **protocol), 0.0, sensors=sensors) for _ in range(2)]
    assert (
        envs.single_observation_space
        == singles[0].observation_space
        == spaces.Box(0, 255, (4, 86 if interface == "measure" else 84, 84), np.uint8)
    )
    assert compare_with_singles(envs, singles, seed=3, steps=70, k_max=3) > 0


def test_atari_lanes_play_like_atari_vector_env() -> None:
    """Lane i seeded s + i plays exactly like sub-env i of AtariVectorEnv seeded s."""
    protocol = {**ATARI_VECTOR_PROTOCOL, **SHORT_PONG, "repeat_action_probability": 0.25}
    raw, lanes = AtariVectorEnv("pong", 3, **protocol), AtariBatchVectorEnv("pong", 3, **protocol)
    for x, y in zip(raw.reset(seed=2), lanes.reset(seed=2), strict=True):
        assert_same(x, y)
    actions = np.random.default_rng(0).integers(0, 6, (80, 3))
    for a in actions:
        for x, y in zip(raw.step(a), lanes.step(a), strict=True):
            assert_same(x, y)


def test_macro_sub_envs_with_different_k_wait() -> None:
    """k = 1, 2, 3 in one batch: each sub-env takes its own k env steps, no more."""
    envs = gym.make_vec("ACNOMDP-CartPole-v0", num_envs=3, interface="macro")
    singles = [gym.make("ACNOMDP-CartPole-v0", interface="macro") for _ in range(3)]
    obs, _ = envs.reset(seed=0)
    for i, s in enumerate(singles):
        s.reset(seed=i)
    actions = np.array([1 + 2 * 0, 1 + 2 * 1, 1 + 2 * 2])  # right, k = 1, 2, 3
    obs, reward, *_, info = envs.step(actions)
    assert info["env_steps"].tolist() == [1, 2, 3] and info["repeat"].tolist() == [1, 2, 3]
    for i, s in enumerate(singles):
        single_obs, single_reward, *_ = s.step(int(actions[i]))
        assert np.array_equal(obs[i], single_obs) and reward[i] == single_reward
    assert info["step_rewards"].tolist() == [[1.0, 0, 0], [1.1, 1.0, 0], [1.1, 1.1, 1.0]]


# ---------------------------------------------------------------------------
# The batched parts equal the core's
# ---------------------------------------------------------------------------
rewards_st = st.one_of(st.integers(-3, 3).map(float), st.floats(-5, 5, allow_nan=False))


@pytest.mark.parametrize(
    ("cost_model", "reward_mode"), list(itertools.product(COST_MODELS, REWARD_MODES))
)
@pytest.mark.parametrize("one_step", [True, False], ids=["pay", "pay_with_active_mask"])
@FAST
@given(data=st.data())
def test_batch_accountant_equals_reward_accountant(
    cost_model: str, reward_mode: str, one_step: bool, data: st.DataObject
) -> None:
    """Random rewards, measurements, endings, activity and resets: identical payments,
    counts and ground truth, sub-env by sub-env."""
    n = data.draw(st.integers(1, 4))
    cost = data.draw(st.floats(0.0, 2.0) if cost_model == "penalty" else st.floats(-2.0, 2.0))
    batch = BatchAccountant(n, cost, cost_model, reward_mode, one_step=one_step)  # type: ignore[arg-type]
    batch.reset()
    cores = [RewardAccountant(cost, cost_model, reward_mode, one_step) for _ in range(n)]  # type: ignore[arg-type]
    ended = np.zeros(n, np.bool_)
    taken = np.zeros(n, np.int64)
    for _ in range(data.draw(st.integers(1, 25))):
        if ended.any():
            batch.start_episodes(ended)
            for i in np.flatnonzero(ended):
                cores[i] = RewardAccountant(cost, cost_model, reward_mode, one_step)  # type: ignore[arg-type]
            taken[ended] = 0
        r = np.array(data.draw(st.lists(rewards_st, min_size=n, max_size=n)))
        measured = np.array(data.draw(st.lists(st.booleans(), min_size=n, max_size=n)))
        done = np.array(data.draw(st.lists(st.booleans(), min_size=n, max_size=n)))
        done &= np.array(data.draw(st.lists(st.booleans(), min_size=n, max_size=n)))
        if one_step:
            active = np.ones(n, np.bool_)
            paid, intrinsic, extrinsic = batch.pay(r.copy(), measured, done)
        else:
            active = np.array(data.draw(st.lists(st.booleans(), min_size=n, max_size=n)))
            measured &= active
            done &= active
            paid, intrinsic, extrinsic = batch.pay(r.copy(), measured, done, active=active)
        for i in range(n):
            if active[i]:
                assert (paid[i], intrinsic[i], extrinsic[i]) == cores[i].pay(
                    float(r[i]), bool(measured[i]), bool(done[i])
                )
                taken[i] += 1
            else:
                assert paid[i] == intrinsic[i] == extrinsic[i] == 0.0
        if not one_step:
            deciding = (done | measured) & (taken > 0)  # a decision ends where it measures
            batch.end_decisions(taken.copy(), deciding)
            for i in np.flatnonzero(deciding):
                cores[i].end_decision(int(taken[i]))
            taken[deciding] = 0
        batch.set_flags(done & r.astype(bool), done & ~r.astype(bool))
        for i in np.flatnonzero(done):
            cores[i].terminated, cores[i].truncated = bool(r[i]), not bool(r[i])
        for i in range(n):
            assert batch.snapshot(i) == cores[i].snapshot(), i
            assert batch.measurements[i] == cores[i].measurements
            assert batch.env_steps[i] == cores[i].env_steps
        ended = done


@FAST
@given(
    n=st.integers(1, 5),
    encoding=st.sampled_from(["flat", "tuple"]),
    box=st.booleans(),
    max_repeat=st.integers(1, 4),
    seed=st.integers(0, 2**16),
)
def test_batch_codecs_equal_the_core_codecs(
    n: int, encoding: str, box: bool, max_repeat: int, seed: int
) -> None:
    """Every row of a batched decode is the core decode of that row's action."""
    control = spaces.Box(-2.0, 2.0, (2,), np.float32) if box else spaces.Discrete(3, start=1)
    cores = [
        MeasureActionCodec(control, encoding),  # type: ignore[arg-type]
        MacroActionCodec(control, encoding, max_repeat),  # type: ignore[arg-type]
    ]
    for core in cores:
        batch = (BatchMeasureCodec if isinstance(core, MeasureActionCodec) else BatchMacroCodec)(
            core,
            n,  # type: ignore[arg-type]
        )
        batch.space.seed(seed)
        actions = batch.space.sample()
        controls, second = batch.decode(actions)
        rows = zip(*actions, strict=True) if encoding == "tuple" else actions
        for i, action in enumerate(rows):
            c, s = core.decode(tuple(action) if encoding == "tuple" else action)
            assert np.array_equal(controls[i], c) and second[i] == s


@pytest.mark.parametrize(
    "bad", [np.array([0, 4, 1]), np.array([-1, 0, 0]), np.array([0, 1]), [0.0, 1.0, 2.0], "x"]
)
def test_invalid_batched_actions_raise(bad: Any) -> None:
    """An action batch outside the batched space names the action and the space."""
    envs = gym.make_vec("ACNOMDP-CartPole-v0", num_envs=3)
    envs.reset(seed=0)
    with pytest.raises(InvalidActionError, match=r"is not in the action space MultiDiscrete"):
        envs.step(bad)


@pytest.mark.parametrize("kind", ["uniform", "normal"])
def test_stream_pool_blocks_equal_sequential_draws(kind: str) -> None:
    """Blocks (with refills mid-stream) hand out exactly the sequential single draws."""

    def draw(rng: np.random.Generator, b: int) -> np.ndarray:
        return rng.random((b, 3)) if kind == "uniform" else rng.normal(0.0, 0.7, (b, 3))

    pool = StreamPool(draw, block=4)
    pool.reset([np.random.default_rng(s) for s in range(3)])
    singles = [np.random.default_rng(s) for s in range(3)]
    masks = np.random.default_rng(9).random((40, 3)) < 0.6
    for mask in masks:
        idx = mask.nonzero()[0]
        got = pool.take_distinct(idx, mask)
        for row, i in zip(got, idx, strict=True):
            expected = singles[i].random(3) if kind == "uniform" else singles[i].normal(0.0, 0.7, 3)
            assert np.array_equal(row, expected)


# ---------------------------------------------------------------------------
# Checker-style properties of the vector envs
# ---------------------------------------------------------------------------
VECTOR_CASES = [
    ("ACNOMDP-CartPole-v0", "measure"),
    ("ACNOMDP-CartPole-v0", "macro"),
    ("ACNOMDP-Pong-v0", "measure"),
    ("ACNOMDP-Pong-v0", "macro"),
]


@pytest.mark.parametrize(("env_id", "interface"), VECTOR_CASES)
def test_vector_env_checker_properties(env_id: str, interface: str) -> None:
    """Spaces, dtypes, seeding, determinism, fresh arrays and infos, as a checker would."""
    make = lambda: gym.make_vec(env_id, num_envs=2, interface=interface)  # noqa: E731
    envs, twin = make(), make()
    single = gym.make(env_id, interface=interface)
    assert envs.single_action_space == single.action_space
    assert envs.action_space == gym.vector.utils.batch_space(single.action_space, 2)
    assert envs.observation_space == gym.vector.utils.batch_space(envs.single_observation_space, 2)
    with pytest.raises(gym.error.ResetNeeded):
        envs.step(envs.action_space.sample())
    obs, info = envs.reset(seed=4)
    twin_obs, _ = twin.reset(seed=4)
    assert np.array_equal(obs, twin_obs) and envs.observation_space.contains(obs)
    if "CartPole" in env_id:  # (Pong's first frames do not depend on the seed)
        other, _ = make().reset(seed=5)
        assert not np.array_equal(obs, other), "the seed changes the reset states"
    envs.action_space.seed(0)
    previous = obs
    for _ in range(12):
        actions = envs.action_space.sample()
        obs, reward, terminated, truncated, info = envs.step(actions)
        twin_step = twin.step(actions)
        assert_same(obs, twin_step[0])
        assert np.array_equal(reward, twin_step[1])
        assert obs is not previous and not np.shares_memory(obs, previous)
        assert envs.observation_space.contains(obs)
        assert reward.dtype == np.float64 and terminated.dtype == truncated.dtype == np.bool_
        for key in info:
            if not key.startswith("_"):
                mask = info[f"_{key}"]
                assert mask.dtype == np.bool_ and mask.shape == (2,), key
        previous = obs
        previous[...] = 0  # the caller may scribble on what it got: the env must not care
    envs.close()


def test_unmeasured_rows_are_neither_observed_nor_copied() -> None:
    """The base is asked only for the measured rows; unmeasured rows keep the old value."""

    class Counting(CartPoleBatchVectorEnv):
        observed = 0

        def observe(self, rows: np.ndarray, out: np.ndarray) -> None:
            Counting.observed += int(rows.sum())
            super().observe(rows, out)

    envs = ACNOMDPVectorWrapper(Counting(4, None), cost=1.1)
    obs, _ = envs.reset(seed=0)
    measure = np.array([True, False, False, False])
    obs, *_, info = envs.step(np.where(measure, 3, 1))  # control 1, measured / not
    assert Counting.observed == 1 and info["measured"].tolist() == measure.tolist()
    envs.step(np.array([1, 1, 1, 1]))
    assert Counting.observed == 1


def test_hidden_base_info_does_not_reach_the_agent() -> None:
    """Vector Pong: base info of unmeasured rows is blanked and masked out."""
    envs = gym.make_vec("ACNOMDP-Pong-v0", num_envs=2)
    envs.reset(seed=0)
    *_, info = envs.step(np.array([6, 0]))  # sub-env 0 measures, sub-env 1 does not
    base = info["base_info"]
    assert info["_base_info"].tolist() == [True, False]
    assert base["_frame_number"].tolist() == [True, False] and base["frame_number"][1] == 0
    assert envs.last_base_info["frame_number"][1] > 0  # env side only


def test_plain_vector_envs_get_the_measure_interface_only() -> None:
    """The layer wraps any NEXT_STEP vector env; macro and time limits need pausing."""
    raw = gym.make_vec("CartPole-v1", num_envs=2, vectorization_mode="sync")
    assert not isinstance(raw, PausableVectorEnv)
    envs = ACNOMDPVectorWrapper(raw, cost=1.1)
    _smoke(envs)
    for kwargs in ({"interface": "macro"}, {"time_limit": 10}):
        with pytest.raises(ValueError, match="PausableVectorEnv"):
            ACNOMDPVectorWrapper(gym.make_vec("CartPole-v1", num_envs=2), cost=1.1, **kwargs)  # type: ignore[arg-type]
    same_step = gym.make_vec(
        "CartPole-v1", 2, vectorization_mode="sync", vector_kwargs={"autoreset_mode": "SameStep"}
    )
    with pytest.raises(ValueError, match="NEXT_STEP"):
        ACNOMDPVectorWrapper(same_step, cost=1.1)


@pytest.mark.parametrize("sticky", [0.0, 0.5])
def test_generic_layer_over_a_sync_env_equals_the_single_envs(sticky: float) -> None:
    """ACNOMDPVectorWrapper over SyncVectorEnv(CartPole-v1) == MeasureWrapper singles."""
    raw = gym.make_vec("CartPole-v1", num_envs=3, vectorization_mode="sync")
    kw: dict[str, Any] = {"reward_mode": "defer", "stale": "zeros", "sticky_actions": sticky}
    envs = ACNOMDPVectorWrapper(raw, cost=1.1, **kw)
    singles = [MeasureWrapper(gym.make("CartPole-v1"), cost=1.1, **kw) for _ in range(3)]
    assert compare_with_singles(envs, singles, seed=2, steps=120, k_max=3) > 0


def test_sticky_box_controls_over_a_sync_env_equal_the_single_envs() -> None:
    """Sticky Box controls (Pendulum): the vector layer repeats whole control rows as the
    single env repeats its control array (applied controls in the truth included)."""
    raw = gym.make_vec("Pendulum-v1", num_envs=2, vectorization_mode="sync")
    envs = ACNOMDPVectorWrapper(raw, cost=-1.0, sticky_actions=0.5)
    singles = [
        MeasureWrapper(gym.make("Pendulum-v1"), cost=-1.0, sticky_actions=0.5) for _ in range(2)
    ]
    assert compare_with_singles(envs, singles, seed=4, steps=210, k_max=3) > 0
    truth = ground_truths(envs)[0]
    assert truth.sticky_repeats > 0 and isinstance(truth.step_control[0], tuple)


def test_bad_vector_configuration_names_the_parameter() -> None:
    """Entry-point errors: a task without a batch, unknown Atari protocol fields, costs."""
    from acnomdp_envs.vector import make_acnomdp_vector

    with pytest.raises(ValueError, match="no batched implementation"):
        make_acnomdp_vector("Acrobot", 2)
    with pytest.raises(ValueError, match="do not apply to the vector Atari protocol"):
        gym.make_vec("ACNOMDP-Pong-v0", 2, base_kwargs={"obs_type": "rgb"})
    with pytest.raises(ValueError, match="reward_mode must be one of"):
        gym.make_vec("ACNOMDP-CartPole-v0", 2, reward_mode="keep")
    with pytest.raises(ValueError, match="reset_mask"):
        gym.make_vec("ACNOMDP-CartPole-v0", 2).reset(options={"reset_mask": np.ones(2, bool)})


def test_render_shows_the_last_measured_frames() -> None:
    """rgb_array: one frame per sub-env, frozen while that sub-env is unmeasured."""
    envs = gym.make_vec("ACNOMDP-CartPole-v0", num_envs=2, render_mode="rgb_array")
    envs.reset(seed=0)
    first = envs.render()
    assert len(first) == 2 and first[0].ndim == 3
    envs.step(np.array([1, 3]))  # sub-env 0 unmeasured, sub-env 1 measured
    frames = envs.render()
    assert np.array_equal(frames[0], first[0]) and not np.array_equal(frames[1], first[1])


@pytest.mark.parametrize("interface", INTERFACES)
def test_logs_stay_bounded_over_many_episodes(interface: str) -> None:
    """The ground-truth log keeps only what live episodes need (flat memory)."""
    envs = gym.make_vec("ACNOMDP-CartPole-v0", num_envs=8, interface=interface, time_limit=20)
    envs.reset(seed=0)
    envs.action_space.seed(0)
    acc = envs._accountant
    sizes = []
    for _ in range(4000):
        envs.step(envs.action_space.sample())
        sizes.append(acc.log_rows)
    assert max(sizes) <= 2 * 1024 + 20
    assert max(sizes[2000:]) <= max(sizes[:2000])


def test_ground_truths_works_in_every_mode() -> None:
    """One harness call gives per-sub-env truth in sync, async and vector_entry_point."""
    for mode in ("sync", "async", "vector_entry_point"):
        envs = gym.make_vec("ACNOMDP-CartPole-v0", num_envs=2, vectorization_mode=mode)
        envs.reset(seed=0)
        envs.step(np.array([0, 3]))
        truths = ground_truths(envs)
        assert [t.env_steps for t in truths] == [1, 1]
        assert [t.measurements for t in truths] == [0, 1]
        envs.close()
    with pytest.raises(TypeError):
        ground_truths(gym.make("CartPole-v1"))


def test_package_import_does_not_import_ale_py() -> None:
    """acnomdp_envs.vector is importable without ale-py; ale-py loads on first make."""
    import subprocess
    import sys

    code = (
        "import sys; import acnomdp_envs.vector, gymnasium as gym; "
        "assert 'ale_py' not in sys.modules, 'imported eagerly'; "
        "gym.make_vec('ACNOMDP-CartPole-v0', 2); assert 'ale_py' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    assert acnomdp_envs.vector.__name__ == "acnomdp_envs.vector"
