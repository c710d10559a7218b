"""Sensors in the wrappers, the multi-agent layer and ``make_vec``: the env side.

The rules alone are tested in ``tests/test_sensor_rules.py``; every id's checker,
determinism and pickling with two sensors in ``tests/test_envs.py``.
"""

from __future__ import annotations

import copy
import pickle
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from hypothesis import given
from hypothesis import strategies as st

from acnomdp_envs import MacroWrapper, MeasureWrapper
from acnomdp_envs.accounting import SensorGroundTruth
from acnomdp_envs.actions import (
    MacroActionCodec,
    MacroSensorCodec,
    MeasureActionCodec,
    MeasureSensorCodec,
)
from acnomdp_envs.rules.sensors import Confusion, Gaussian, Sensor
from acnomdp_envs.vector import (
    ACNOMDPVectorWrapper,
    BatchMacroSensorCodec,
    BatchMeasureSensorCodec,
    CartPoleBatchVectorEnv,
    SensorVectorWrapper,
    ground_truths,
    vector_layer,
)
from tests.utils import (
    CLASSIC_IDS,
    COST_MODELS,
    INTERFACES,
    REWARD_MODES,
    STALE_FILLS,
    assert_same,
    compare_with_singles,
    property_settings,
    row_of,
    task_of,
    two_sensors,
)


def _rollout(env: gym.Env[Any, Any], seed: int, steps: int) -> list[Any]:
    env.action_space.seed(seed)
    out: list[Any] = [env.reset(seed=seed)]
    for _ in range(steps):
        step = env.step(env.action_space.sample())
        out.append(step)
        if step[2] or step[3]:
            out.append(env.get_wrapper_attr("ground_truth"))
            out.append(env.reset())
    out.append(env.get_wrapper_attr("ground_truth"))
    return out


class Secret(gym.Env[np.ndarray, int]):
    """Observation ``[t, secret * t, -t]``; reward ``rewards[t]``; ends after the rewards.

    Two copies with different ``secret`` differ only in feature 1 of each state after
    the reset's.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(self, rewards: list[float], secret: float = 0.0) -> None:
        self.rewards = rewards
        self.secret = secret
        self.observation_space = spaces.Box(-1e6, 1e6, (3,), np.float64)
        self.action_space = spaces.Discrete(2)
        self.t = 0

    def _obs(self) -> np.ndarray:
        return np.array([self.t, self.secret * self.t, -self.t], np.float64)

    def reset(self, *, seed: int | None = None, options: Any = None) -> Any:
        super().reset(seed=seed)
        self.t = 0
        return self._obs(), {}

    def step(self, action: int) -> Any:
        r = self.rewards[self.t]
        self.t += 1
        return self._obs(), r, self.t >= len(self.rewards), False, {"secret": self.secret}


SENSORS = [
    Sensor("exact", 0.5),
    Sensor("pos", 0.125, Gaussian(0.25), features=(0, 2)),
    Sensor("blind", 0.0625, features=(0,), reveals_reward=False),
]


# ---------------------------------------------------------------- bit-identity
@pytest.mark.parametrize("interface", INTERFACES)
@pytest.mark.parametrize("env_id", CLASSIC_IDS)
def test_sensors_omitted_is_one_exact_sensor_at_the_ids_cost_bit_for_bit(
    env_id: str, interface: str
) -> None:
    plain = gym.make(env_id, interface=interface, stale="random")
    cost = plain.get_wrapper_attr("config").cost
    sensed = gym.make(
        env_id, interface=interface, stale="random", cost=123.0, sensors=[Sensor("s", cost)]
    )
    assert plain.observation_space == sensed.observation_space
    assert plain.action_space == sensed.action_space
    a, b = _rollout(plain, 4, 80), _rollout(sensed, 4, 80)
    assert_same(a, b, same_types=True)
    assert [list(x[-1]) for x in a if isinstance(x, tuple) and len(x) == 5] == [
        list(x[-1]) for x in b if isinstance(x, tuple) and len(x) == 5
    ]  # info key order


@pytest.mark.parametrize("wrapper", [MeasureWrapper, MacroWrapper])
def test_one_sensor_codecs_are_todays(wrapper: type[Any]) -> None:
    """m = 1: the sensor codecs' spaces and decodings are the plain codecs'."""
    for control in (spaces.Discrete(3, start=1), spaces.Box(-1.0, 1.0, (2,))):
        for encoding in ("flat", "tuple"):
            if wrapper is MeasureWrapper:
                old: Any = MeasureActionCodec(control, encoding)  # type: ignore[arg-type]
                new: Any = MeasureSensorCodec(control, encoding, 1)  # type: ignore[arg-type]
            else:
                old = MacroActionCodec(control, encoding, 3)  # type: ignore[arg-type]
                new = MacroSensorCodec(control, encoding, 3, 1)  # type: ignore[arg-type]
            assert old.space == new.space
            old.space.seed(0)
            for _ in range(50):
                action = old.space.sample()
                got, want = new.decode(action), old.decode(action)
                assert_same(got[0], want[0])
                assert int(got[1]) == int(want[1])


def test_flat_discrete_sensor_encoding_is_control_plus_n_times_choice() -> None:
    codec = MeasureSensorCodec(spaces.Discrete(3), "flat", 2)
    assert codec.space == spaces.Discrete(9)
    assert [codec.decode(a) for a in range(9)] == [(c, s) for s in range(3) for c in range(3)]
    macro = MacroSensorCodec(spaces.Discrete(2), "flat", 3, 2)
    assert [
        macro.decode(macro.encode(c, k, s)) for s in (1, 2) for k in (1, 2, 3) for c in (0, 1)
    ] == [(c, k, s) for s in (1, 2) for k in (1, 2, 3) for c in (0, 1)]
    box = MeasureSensorCodec(spaces.Box(-1.0, 1.0, (1,)), "flat", 2)
    assert [
        box.decode(np.array([0.0, x], np.float32))[1] for x in (0.0, 0.33, 0.34, 0.67, 1.0)
    ] == [0, 0, 1, 2, 2]


# ---------------------------------------------------------------- what is shown
@pytest.mark.parametrize("stale", STALE_FILLS)
@pytest.mark.parametrize("obs_mode", ["array", "dict"])
def test_a_feature_no_chosen_sensor_reveals_never_leaks(stale: str, obs_mode: str) -> None:
    """Two base envs that differ only in feature 1 look identical to an agent that only
    reads with sensors that do not reveal it (rewards, infos, observations)."""
    outs = []
    for secret in (1.0, 77.0):
        env = MeasureWrapper(
            Secret([1.0] * 30, secret), cost=0.0, sensors=SENSORS, stale=stale, obs_mode=obs_mode
        )
        out: list[Any] = [env.reset(seed=3)]
        for t in range(29):
            out.append(env.step(2 * (0, 2, 3)[t % 3] + t % 2))  # none, pos, blind
        outs.append(out)
    assert_same(outs[0], outs[1])


def test_features_show_their_latest_reading_its_age_and_sensor() -> None:
    env = MeasureWrapper(Secret([0.0] * 10, 5.0), cost=0.0, sensors=SENSORS, obs_mode="dict")
    obs, _ = env.reset(seed=0)
    assert obs["feature_sensor"].tolist() == [0, 0, 0] and obs["measured"] == 1
    obs, *_ = env.step(2 * 2)  # "pos": features 0 and 2, noisy
    noisy = obs["observation"].copy()
    assert obs["feature_age"].tolist() == [0, 1, 0] and obs["feature_sensor"].tolist() == [2, 0, 2]
    assert noisy[1] == 0.0 and noisy[0] != 1.0  # feature 1 is the reset's reading
    obs, *_ = env.step(0)  # no reading: the noisy reading stays, never cleaned
    assert obs["observation"].tolist() == noisy.tolist() and obs["sensor"] == 0
    assert obs["feature_age"].tolist() == [1, 2, 1] and obs["steps_since_measurement"] == [1]
    obs, _, _, _, info = env.step(2 * 1)  # "exact": every feature, exact
    assert obs["observation"].tolist() == [3.0, 15.0, -3.0] and info["sensor"] == "exact"
    assert info["base_info"] == {"secret": 5.0}


def test_array_mode_has_one_freshness_flag_per_sensor() -> None:
    env = MeasureWrapper(Secret([0.0] * 10), cost=0.0, sensors=SENSORS)
    assert env.observation_space.shape == (6,)
    obs, _ = env.reset(seed=0)
    assert obs[3:].tolist() == [1, 1, 1]  # the reset: free and exact
    assert env.step(2 * 3)[0][3:].tolist() == [0, 0, 1]
    assert env.step(0)[0][3:].tolist() == [0, 0, 0]
    *_, info = env.step(2 * 2)
    assert info["base_info"] == {} and info["sensor"] == "pos"  # noisy: no base info


def test_noise_comes_from_the_sensors_own_streams_seeded_by_reset() -> None:
    def readings(seed: int, stale: str) -> list[Any]:
        env = MeasureWrapper(Secret([0.0] * 10), cost=0.0, sensors=SENSORS, stale=stale)
        env.reset(seed=seed)
        return [env.step(2 * 2)[0][:3].tolist() for _ in range(5)]

    assert readings(1, "last") == readings(1, "last")
    assert readings(1, "last") != readings(2, "last")
    revealed = [[r[0], r[2]] for r in readings(1, "last")]
    assert revealed == [[r[0], r[2]] for r in readings(1, "noisy")]  # the fill's own stream


# ---------------------------------------------------------------- the payment
STEPS = st.lists(
    st.tuples(st.integers(0, 3), st.floats(-5, 5, allow_nan=False)), min_size=1, max_size=25
)


def _reference(
    model: str, mode: str, choices: list[int], rewards: list[float], end: int | None = None
) -> list[float]:
    """The payment of each step, from the table written out independently (``end``: the
    index of the step that ends the episode, the last one by default)."""
    prices = [s.price for s in SENSORS]
    top, held, paid = max(prices), 0.0, []
    for t, (s, r) in enumerate(zip(choices, rewards, strict=True)):
        intrinsic = (top if model == "bonus" else 0.0) - (prices[s - 1] if s else 0.0)
        done = t == (len(rewards) - 1 if end is None else end)
        if (s and SENSORS[s - 1].reveals_reward) or done:
            extrinsic, held = r + held, 0.0
        elif mode == "defer":
            extrinsic, held = 0.0, held + r
        else:
            extrinsic = r if mode == "reveal" else 0.0
        paid.append(intrinsic + extrinsic)
    return paid


@pytest.mark.parametrize("model", COST_MODELS)
@pytest.mark.parametrize("mode", REWARD_MODES)
@property_settings(40)
@given(steps=STEPS)
def test_every_step_pays_the_sensor_table_and_the_truth_adds_up(
    model: str, mode: str, steps: list[tuple[int, float]]
) -> None:
    choices, rewards = [s for s, _ in steps], [r for _, r in steps]
    env = MeasureWrapper(
        Secret(rewards), cost=0.0, cost_model=model, reward_mode=mode, sensors=SENSORS
    )
    env.reset(seed=0)
    paid = [env.step(1 + 2 * s)[1] for s in choices]
    assert paid == pytest.approx(_reference(model, mode, choices, rewards), abs=1e-9)
    truth = env.ground_truth
    assert isinstance(truth, SensorGroundTruth)
    assert truth.costed_return == pytest.approx(sum(paid), abs=1e-9)
    assert truth.sensor_readings == tuple(choices.count(s) for s in (1, 2, 3))
    assert truth.sensor_price_paid == pytest.approx(
        [choices.count(s) * SENSORS[s - 1].price for s in (1, 2, 3)]
    )
    assert truth.measurements == sum(1 for s in choices if s) and truth.step_sensor == tuple(
        choices
    )


@pytest.mark.parametrize("mode", REWARD_MODES)
def test_a_macro_decision_reads_its_last_state_with_its_sensor(mode: str) -> None:
    env = MacroWrapper(
        Secret([1.0] * 9),
        cost=0.0,
        cost_model="penalty",
        reward_mode=mode,
        sensors=SENSORS,
        max_repeat=3,
    )
    env.reset(seed=0)
    codec = env.get_wrapper_attr("_codec")
    *_, info = env.step(codec.encode(0, 3, 3))  # k = 3, the last state read by "blind"
    assert info["sensor"] == "blind" and info["env_steps"] == 3
    assert info["step_rewards"][2] == pytest.approx(-0.0625 + (1.0 if mode == "reveal" else 0.0))
    # "blind" hides the reward: the mode decides, as for an unread step
    *_, info = env.step(codec.encode(0, 2, 1))
    assert info["step_rewards"][1] == pytest.approx(-0.5 + 1.0 + (4.0 if mode == "defer" else 0))
    assert env.ground_truth.sensor_readings == (1, 0, 1)


# ---------------------------------------------------------------- named errors
@pytest.mark.parametrize(
    ("sensors", "extra", "match"),
    [
        ([], {}, r"m >= 1"),
        ([Sensor("a", 0.1), Sensor("a", 0.2)], {}, "distinct names"),
        ([Sensor("a", 0.1, features=(9,))], {}, "feature 9 is not a feature"),
        ([Sensor("a", 0.1, Confusion(((1.0,),)))], {}, "Confusion matrix is 1x1"),
        ([Sensor("a", -0.1)], {"cost_model": "penalty"}, "sensor 'a': price must be >= 0"),
        (Sensor("a", 0.1), {}, "list of Sensor objects"),
    ],
)
def test_gym_make_names_the_bad_sensor_setting(sensors: Any, extra: Any, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        gym.make("ACNOMDP-CartPole-v0", sensors=sensors, **extra)


# ---------------------------------------------------------------- the batched vector layer
#: CartPole's sensors: exact; noisy on two features; one feature, the reward hidden.
CARTPOLE_SENSORS = [
    Sensor("exact", 1.1),
    Sensor("pos", 0.3, Gaussian((0.05, 0.0, 0.01, 0.0)), features=(0, 2)),
    Sensor("angle", 0.1, features=(2,), reveals_reward=False),
]
VECTOR_CONFIGS: list[dict[str, Any]] = [
    {},
    {"cost_model": "penalty", "reward_mode": "defer"},
    {"reward_mode": "reveal", "stale": "zeros"},
    {"stale": "random"},
    {"stale": "noisy", "noise_std": 0.3, "reward_mode": "defer"},
    {"obs_mode": "dict"},
    {"obs_flag": False},
    {"action_encoding": "tuple"},
    {"time_limit": 7, "reward_mode": "defer"},
    {"sticky_actions": 0.3, "stale": "noisy"},
    {"sensors": [Sensor("noisy", 0.3, Gaussian(0.05))]},  # one sensor of every feature
    {"sensors": [Sensor("dark", 0.2, reveals_reward=False)], "reward_mode": "defer"},
    {"sensors": [Sensor("half", 0.2, features=(1, 3))], "obs_mode": "dict"},
]


@pytest.mark.parametrize("interface", INTERFACES)
@pytest.mark.parametrize("kwargs", VECTOR_CONFIGS, ids=str)
def test_batched_vector_sensors_equal_single_envs(interface: str, kwargs: dict[str, Any]) -> None:
    """make_vec's batched CartPole with sensors, row by row, equals single envs seeded
    seed + i: observations, rewards, flags, infos (``sensor`` included) and the ground
    truth, step for step, autoresets included."""
    kwargs = {"sensors": CARTPOLE_SENSORS, "interface": interface, **kwargs}
    envs = gym.make_vec("ACNOMDP-CartPole-v0", num_envs=3, **kwargs)
    assert isinstance(envs, SensorVectorWrapper)
    singles = [gym.make("ACNOMDP-CartPole-v0", **kwargs) for _ in range(3)]
    assert envs.single_observation_space == singles[0].observation_space
    assert envs.single_action_space == singles[0].action_space
    assert compare_with_singles(envs, singles, seed=7, steps=90, k_max=3) > 0
    assert isinstance(ground_truths(envs)[0], SensorGroundTruth)


def test_batched_noise_blocks_refill_as_the_single_envs_draw() -> None:
    """Every step reads the noisy sensor, so each sub-env's pre-drawn block of noise
    (64 draws) runs out and refills several times: the rows stay the single envs'."""
    kwargs: dict[str, Any] = {"sensors": CARTPOLE_SENSORS, "time_limit": 500}
    envs = gym.make_vec("ACNOMDP-CartPole-v0", num_envs=2, **kwargs)
    singles = [gym.make("ACNOMDP-CartPole-v0", **kwargs) for _ in range(2)]
    envs.reset(seed=5)
    for i, single in enumerate(singles):
        single.reset(seed=5 + i)
    ended = [False, False]
    for t in range(200):
        actions = np.array([(t + i) % 2 + 2 * 2 for i in range(2)])  # read with "pos"
        obs, reward, terminated, truncated, _ = envs.step(actions)
        for i, single in enumerate(singles):
            if ended[i]:
                want_obs, want_reward = single.reset()[0], 0.0
            else:
                want_obs, want_reward, *_ = single.step(int(actions[i]))
            assert np.array_equal(obs[i], want_obs) and reward[i] == want_reward, (t, i)
        ended = list(terminated | truncated)


@property_settings(10)
@given(
    interface=st.sampled_from(INTERFACES),
    model=st.sampled_from(COST_MODELS),
    mode=st.sampled_from(REWARD_MODES),
    stale=st.sampled_from(STALE_FILLS),
    chosen=st.lists(st.integers(0, 2), min_size=1, max_size=3, unique=True),
    seed=st.integers(0, 2**16),
)
def test_batched_vector_sensors_equal_single_envs_for_any_setting(
    interface: str, model: str, mode: str, stale: str, chosen: list[int], seed: int
) -> None:
    """Hypothesis over the interface, payment, fill, a subset of the sensors and the seed."""
    sensors = [CARTPOLE_SENSORS[j] for j in chosen]
    kwargs = {
        "sensors": sensors,
        "interface": interface,
        "cost_model": model,
        "reward_mode": mode,
        "stale": stale,
    }
    envs = gym.make_vec("ACNOMDP-CartPole-v0", num_envs=3, **kwargs)
    singles = [gym.make("ACNOMDP-CartPole-v0", **kwargs) for _ in range(3)]
    compare_with_singles(envs, singles, seed=seed, steps=30, k_max=3)


def test_make_vec_batched_sensors_equal_sync_bit_for_bit() -> None:
    """The batched layer and ``vectorization_mode="sync"``: the same batches and infos
    (the ``sensor`` key as SyncVectorEnv stacks it: an object array and its mask)."""
    kwargs: dict[str, Any] = {"sensors": CARTPOLE_SENSORS, "reward_mode": "defer"}
    a = gym.make_vec("ACNOMDP-CartPole-v0", 4, vectorization_mode="sync", **kwargs)
    b = gym.make_vec("ACNOMDP-CartPole-v0", 4, **kwargs)
    for x, y in zip(a.reset(seed=5), b.reset(seed=5), strict=True):
        assert_same(x, y)
    a.action_space.seed(1)
    for _ in range(60):
        actions = a.action_space.sample()
        for x, y in zip(a.step(actions), b.step(actions), strict=True):
            assert_same(x, y)
        assert ground_truths(a) == ground_truths(b)


def test_make_vec_one_exact_sensor_is_the_plain_batched_layer_at_its_price() -> None:
    plain = gym.make_vec("ACNOMDP-CartPole-v0", 2, cost=0.7)
    sensed = gym.make_vec("ACNOMDP-CartPole-v0", 2, sensors=[Sensor("only", 0.7)])
    assert type(sensed) is ACNOMDPVectorWrapper
    for x, y in zip(plain.reset(seed=3), sensed.reset(seed=3), strict=True):
        assert_same(x, y)
    plain.action_space.seed(0)
    for _ in range(40):
        actions = plain.action_space.sample()
        for x, y in zip(plain.step(actions), sensed.step(actions), strict=True):
            assert_same(x, y)
    assert ground_truths(plain) == ground_truths(sensed)


def test_the_one_vector_layer_takes_sensors_under_either_name() -> None:
    """ACNOMDPVectorWrapper's steps are the sensors' steps: SensorVectorWrapper is the
    same layer under the name vector_layer gives it, which insists on sensors."""
    plain_named = ACNOMDPVectorWrapper(
        CartPoleBatchVectorEnv(2, None), 1.0, sensors=CARTPOLE_SENSORS
    )
    named = SensorVectorWrapper(CartPoleBatchVectorEnv(2, None), 1.0, sensors=CARTPOLE_SENSORS)
    assert plain_named.single_action_space == named.single_action_space == spaces.Discrete(8)
    assert_same(plain_named.reset(seed=1), named.reset(seed=1))
    actions = np.array([1 + 2 * 2, 2 * 3])
    assert_same(plain_named.step(actions), named.step(actions))
    with pytest.raises(ValueError, match="ACNOMDPVectorWrapper"):
        SensorVectorWrapper(CartPoleBatchVectorEnv(2, None), 1.0, sensors=[Sensor("x", 0.5)])
    with pytest.raises(ValueError, match="needs sensors"):
        SensorVectorWrapper(CartPoleBatchVectorEnv(2, None), 1.0)


def test_generic_sensor_layer_over_a_sync_env_equals_the_single_envs() -> None:
    """A Discrete observation read through a confusion matrix, over a plain vector env
    (the base's observation batch, not ``observe``): each row is a single env's.

    (Not slippery: SyncVectorEnv types a step's ``prob`` by its first row, and a reset
    row's ``prob`` is the int 1, which would round a slippery step's 1/3 to 0.)"""
    blurry = Confusion(0.7 * np.eye(16) + 0.3 * np.roll(np.eye(16), 1, axis=1))
    sensors = [Sensor("exact", 0.1), Sensor("blurry", 0.02, blurry)]

    def lake() -> gym.Env[Any, Any]:
        return gym.make("FrozenLake-v1", is_slippery=False)

    base = gym.vector.SyncVectorEnv([lake for _ in range(3)])
    envs = vector_layer(base, 0.0, sensors=sensors, obs_mode="dict")
    singles = [MeasureWrapper(lake(), 0.0, sensors=sensors, obs_mode="dict") for _ in range(3)]
    assert compare_with_singles(envs, singles, seed=2, steps=120, k_max=1) > 0


@property_settings(40)
@given(
    m=st.integers(1, 3),
    control=st.sampled_from([spaces.Discrete(3), spaces.Box(-1.0, 1.0, (2,))]),
    encoding=st.sampled_from(["flat", "tuple"]),
    seed=st.integers(0, 2**16),
)
def test_batched_sensor_codecs_equal_the_core_codecs(
    m: int, control: spaces.Space[Any], encoding: str, seed: int
) -> None:
    """Every row of a batched decode is the core codec's decode of that row's action."""
    measure = MeasureSensorCodec(control, encoding, m)  # type: ignore[arg-type]
    macro = MacroSensorCodec(control, encoding, 3, m)  # type: ignore[arg-type]
    for core, batched in (
        (measure, BatchMeasureSensorCodec(measure, 4)),
        (macro, BatchMacroSensorCodec(macro, 4)),
    ):
        batched.space.seed(seed)
        actions = batched.space.sample()
        parts = batched.decode(actions)
        for i in range(4):
            expected = core.decode(row_of(actions, i))
            for got, want in zip(parts, expected, strict=True):
                assert np.array_equal(np.asarray(got[i]), np.asarray(want)), (i, got, want)


def test_multiagent_sensors_per_agent() -> None:
    from acnomdp_envs.multiagent import rps_v0

    blurry = Confusion(0.7 * np.eye(4) + 0.1 * (1 - np.eye(4)))
    sensors = {"player_0": [Sensor("exact", 0.1), Sensor("blurry", 0.02, blurry)]}
    env = rps_v0.parallel_env(cost=0.1, sensors=sensors)
    assert env.action_space("player_0") == spaces.Discrete(9)
    assert env.action_space("player_1") == spaces.Discrete(6)
    traces = []
    for _ in range(2):
        env = rps_v0.parallel_env(cost=0.1, sensors=sensors)
        out = [env.reset(seed=2)]
        for t in range(10):
            out.append(env.step({"player_0": (3 + 3 * t) % 9, "player_1": t % 6}))
        out.append(env.ground_truth["player_0"])
        traces.append(out)
    assert_same(traces[0], traces[1])
    truth = traces[0][-1]
    assert isinstance(truth, SensorGroundTruth) and sum(truth.sensor_readings) > 0
    aec = rps_v0.env(cost=0.1, sensors=sensors, interface="macro")
    aec.reset(seed=1)
    assert aec.action_space("player_0") == spaces.Discrete(3 * 3 * 2)
    for agent in aec.agent_iter(max_iter=12):
        *_, terminated, truncated, info = aec.last()
        action = 1 + 9 * (agent == "player_0")  # control 1, k = 1; player_0 reads "blurry"
        aec.step(None if terminated or truncated else action)
    assert aec.ground_truth["player_0"].sensor_readings[1] > 0


def test_a_sensor_env_pickles_and_copies_mid_episode() -> None:
    env = gym.make("ACNOMDP-CartPole-v0", sensors=two_sensors("ACNOMDP-CartPole-v0"))
    env.reset(seed=0)
    env.step(5)
    for clone_of in (lambda e: pickle.loads(pickle.dumps(e)), copy.deepcopy):
        clone = clone_of(env)
        assert_same(clone.step(4), env.step(4))
        assert_same(clone.get_wrapper_attr("ground_truth"), env.get_wrapper_attr("ground_truth"))


@pytest.mark.parametrize("env_id", CLASSIC_IDS)
def test_every_classic_id_takes_two_sensors(env_id: str) -> None:
    env = gym.make(env_id, sensors=two_sensors(env_id))
    assert task_of(env_id).env_id == env_id
    trace = _rollout(env, 1, 40)
    assert isinstance(trace[-1], SensorGroundTruth) and sum(trace[-1].sensor_readings) >= 0


def test_sensors_given_as_dicts_survive_the_specs_json() -> None:
    from gymnasium.envs.registration import EnvSpec

    sensors = [s.as_dict() for s in two_sensors("ACNOMDP-CartPole-v0")]
    env = gym.make("ACNOMDP-CartPole-v0", sensors=sensors)
    assert env.spec is not None
    remade = gym.make(EnvSpec.from_json(env.spec.to_json()))
    assert remade.get_wrapper_attr("config") == env.get_wrapper_attr("config")
    assert_same(_rollout(remade, 2, 30), _rollout(env, 2, 30))


@pytest.mark.parametrize("interface", INTERFACES)
@pytest.mark.parametrize("env_id", CLASSIC_IDS)
def test_one_noisy_sensor_keeps_todays_spaces(env_id: str, interface: str) -> None:
    """m = 1 of every feature (here noisy, hiding the reward): today's spaces and info keys."""
    noisy = two_sensors(env_id)[1]
    one = Sensor("one", noisy.price, noisy.noise, reveals_reward=False)
    plain = gym.make(env_id, interface=interface)
    sensed = gym.make(env_id, interface=interface, sensors=[one])
    assert sensed.observation_space == plain.observation_space
    assert sensed.action_space == plain.action_space
    plain.reset(seed=0)
    sensed.reset(seed=0)
    action = plain.action_space.sample()
    assert list(sensed.step(action)[4]) == list(plain.step(action)[4])


MACRO_STEPS = st.lists(st.tuples(st.integers(1, 3), st.integers(1, 3)), min_size=1, max_size=12)


@pytest.mark.parametrize("model", COST_MODELS)
@pytest.mark.parametrize("mode", REWARD_MODES)
@property_settings(30)
@given(
    decisions=MACRO_STEPS,
    rewards=st.lists(st.floats(-5, 5, allow_nan=False), min_size=1, max_size=30),
)
def test_every_macro_step_pays_the_sensor_table(
    model: str, mode: str, decisions: list[tuple[int, int]], rewards: list[float]
) -> None:
    """A macro decision (k, s): its steps 1..k-1 read nothing, its last (the k-th or the
    episode's end) is read by s; each env step pays the table's amount."""
    env = MacroWrapper(
        Secret(rewards), cost=0.0, cost_model=model, reward_mode=mode, sensors=SENSORS, max_repeat=3
    )
    env.reset(seed=0)
    codec = env.get_wrapper_attr("_codec")
    paid: list[float] = []
    choices: list[int] = []
    for k, s in decisions:
        *_, terminated, truncated, info = env.step(codec.encode(1, k, s))
        taken = info["env_steps"]
        choices += [0] * (taken - 1) + [s]
        paid += list(info["step_rewards"])
        assert info["sensor"] == SENSORS[s - 1].name
        if terminated or truncated:
            break
    expected = _reference(model, mode, choices, rewards[: len(choices)], end=len(rewards) - 1)
    assert paid == pytest.approx(expected, abs=1e-9)
    truth = env.ground_truth
    assert truth.step_sensor == tuple(choices)
    assert truth.sensor_readings == tuple(choices.count(s) for s in (1, 2, 3))
    assert truth.costed_return == pytest.approx(sum(paid), abs=1e-9)
