"""The sensor rules on their own: validation, the noise models' two forms, the payment.

``acnomdp_envs.rules.sensors`` (Sensor, Exact, Gaussian, Confusion, SensorSuite) and the
sensors' part of ``acnomdp_envs.rules.payment`` (``choice_intrinsic``, ``pay_choice``,
``pay_choice_batch``). The wrappers' use of them is tested in ``tests/test_sensors.py``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from gymnasium import spaces
from hypothesis import given
from hypothesis import strategies as st

from acnomdp_envs.rules.payment import PaymentRule
from acnomdp_envs.rules.sensors import (
    Confusion,
    Exact,
    Gaussian,
    NoiseModel,
    Sensor,
    SensorSuite,
    check_sensors,
)
from tests.utils import COST_MODELS, REWARD_MODES, property_settings

BOX = spaces.Box(-1.0, 1.0, (4,))
INT_BOX = spaces.Box(0, 9, (3,), np.int64)
DISCRETE = spaces.Discrete(3, start=2)
ONE_HOT = spaces.Box(0.0, 1.0, (3,), np.float32)
CONFUSION = Confusion(((0.6, 0.3, 0.1), (0.2, 0.8, 0.0), (0.0, 0.0, 1.0)))


# ---------------------------------------------------------------- named errors
@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: Sensor("", 0.1), "sensor name must be a non-empty string"),
        (lambda: Sensor("s", float("nan")), "sensor 's': price must be a finite"),
        (lambda: Sensor("s", "0.1"), "sensor 's': price must be a finite"),  # type: ignore[arg-type]
        (lambda: Sensor("s", 0.1, noise="gauss"), "sensor 's': noise must be"),  # type: ignore[arg-type]
        (lambda: Sensor("s", 0.1, features=()), "sensor 's': features must be"),
        (lambda: Sensor("s", 0.1, features=(0, 0)), "sensor 's': features must be"),
        (lambda: Sensor("s", 0.1, features=(-1,)), "sensor 's': features must be"),
        (lambda: Sensor("s", 0.1, features="01"), "sensor 's': features must be"),  # type: ignore[arg-type]
        (lambda: Sensor("s", 0.1, reveals_reward=1), "reveals_reward must be True or False"),  # type: ignore[arg-type]
        (lambda: Gaussian(-0.5), "Gaussian std must be >= 0"),
        (lambda: Gaussian((0.1, -0.1)), "Gaussian std must be >= 0"),
        (lambda: Gaussian(float("inf")), "Gaussian std must be a finite"),
        (lambda: Confusion(((0.5, 0.4), (0.0, 1.0))), "row-stochastic; row 0 sums to 0.9"),
        (lambda: Confusion(((1.5, -0.5), (0.0, 1.0))), "negative entry"),
        (lambda: Confusion(((1.0, 0.0),)), "must be square"),
        (lambda: check_sensors([]), r"at least one Sensor \(m >= 1\)"),
        (lambda: check_sensors(Sensor("a", 0.1)), "list of Sensor objects"),
        (lambda: check_sensors([Sensor("a", 0.1), "b"]), "must be Sensor objects"),
        (lambda: check_sensors([Sensor("a", 0.1), Sensor("a", 0.2)]), "distinct names; 'a'"),
        (
            lambda: SensorSuite([Sensor("s", 0.1, features=(4,))], BOX),
            "sensor 's': feature 4 is not a feature of",
        ),
        (lambda: SensorSuite([Sensor("s", 0.1, Gaussian(0.1))], DISCRETE), "needs a Box"),
        (lambda: SensorSuite([Sensor("s", 0.1, CONFUSION)], BOX), "Confusion matrix is 3x3"),
        (
            lambda: SensorSuite([Sensor("s", 0.1, CONFUSION)], spaces.Box(0, 1, (3, 3))),
            "needs a Discrete or a one-hot",
        ),
        (
            lambda: SensorSuite([Sensor("s", 0.1, Gaussian((0.1, 0.2)))], BOX),
            "Gaussian std has 2 entries, but the observation has 4 features",
        ),
        (
            lambda: SensorSuite([Sensor("s", 0.1, Confusion(((1.0,),)))], DISCRETE),
            "the Confusion matrix is 1x1",
        ),
        (
            lambda: PaymentRule(0.0, "penalty", "withhold", prices=[0.1, -0.2]),
            "price must be >= 0 with cost_model='penalty'",
        ),
    ],
)
def test_a_bad_sensor_spec_raises_a_named_error(build: Any, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        build()


def test_a_negative_price_is_the_bonus_models_negative_cost() -> None:
    """Like ``cost``: bonus admits a negative price (Acrobot's -0.85), penalty does not."""
    assert PaymentRule(0.0, "bonus", "withhold", prices=[-0.85]).choice_intrinsic == (-0.85, 0.0)


def test_the_suite_masks_prices_and_layout() -> None:
    suite = SensorSuite(
        [Sensor("exact", 0.5), Sensor("pos", 0.1, Gaussian(0.2), features=[2, 0])], BOX
    )
    assert suite.m == 2 and suite.names == ("exact", "pos") and suite.max_price == 0.5
    assert suite.feature_masks.tolist() == [[True] * 4, [True, False, True, False]]
    assert not suite.full_single and not suite.plain
    assert SensorSuite([Sensor("one", 0.3)], BOX).plain
    assert SensorSuite([Sensor("one", 0.3, Gaussian(0.1))], BOX).full_single
    assert not SensorSuite([Sensor("one", 0.3, Gaussian(0.1))], BOX).plain
    assert not SensorSuite([Sensor("one", 0.3, reveals_reward=False)], BOX).plain


# ---------------------------------------------------------------- noise models
NOISES: list[tuple[NoiseModel, spaces.Space[Any]]] = [
    (Exact(), BOX),
    (Gaussian(0.3), BOX),
    (Gaussian((0.0, 0.5, 2.0, 0.1)), BOX),
    (Gaussian(1.5), INT_BOX),
    (CONFUSION, DISCRETE),
    (CONFUSION, ONE_HOT),
    (Exact(), DISCRETE),
]


@pytest.mark.parametrize(("noise", "space"), NOISES, ids=lambda x: repr(x)[:30])
def test_scalar_and_batched_reads_agree_and_stay_in_the_space(
    noise: NoiseModel, space: spaces.Space[Any]
) -> None:
    space.seed(0)
    true = np.array([space.sample() for _ in range(50)])
    single_rngs = [np.random.default_rng([7, i]) for i in range(50)]
    batch_rngs = [np.random.default_rng([7, i]) for i in range(50)]
    for _ in range(3):  # consecutive reads keep the streams aligned
        single = np.array([noise.read(t, r, space) for t, r in zip(true, single_rngs, strict=True)])
        batch = noise.read_batch(true, batch_rngs, space)
        assert batch.dtype == single.dtype and np.array_equal(batch, single)
        assert all(space.contains(np.asarray(x, space.dtype)) for x in batch)


def test_gaussian_noise_has_the_std_of_each_feature() -> None:
    box = spaces.Box(-100.0, 100.0, (3,), np.float64)
    noise = Gaussian((0.0, 1.0, 3.0))
    rng = np.random.default_rng(0)
    readings = np.array([noise.read(np.zeros(3), rng, box) for _ in range(4000)])
    assert readings[:, 0].tolist() == [0.0] * 4000  # std 0: exact
    assert readings[:, 1:].std(axis=0) == pytest.approx([1.0, 3.0], rel=0.05)


def test_confusion_reads_follow_the_matrix() -> None:
    rng = np.random.default_rng(0)
    reads = [int(CONFUSION.read(np.int64(2), rng, DISCRETE)) for _ in range(6000)]
    freq = np.bincount(np.array(reads) - 2, minlength=3) / len(reads)
    assert freq == pytest.approx([0.6, 0.3, 0.1], abs=0.02)
    assert CONFUSION.likelihood(3).tolist() == [list(r) for r in CONFUSION.matrix]
    assert Exact().likelihood(3).tolist() == np.eye(3).tolist()
    with pytest.raises(ValueError, match="no matrix form"):
        Gaussian(0.1).likelihood(3)


# ---------------------------------------------------------------- the payment
@pytest.mark.parametrize("model", COST_MODELS)
@pytest.mark.parametrize("mode", REWARD_MODES)
def test_one_sensor_at_the_cost_pays_todays_table_bit_for_bit(model: str, mode: str) -> None:
    cost = 0.37
    today = PaymentRule(cost, model, mode)
    sensed = PaymentRule(cost, model, mode, prices=[cost])
    for r_ext in (0.0, 1.0, -2.5, 0.1):
        for done in (False, True):
            for held in (0.0, 0.7):
                for measured in (False, True):
                    assert sensed.pay_choice(r_ext, int(measured), done, held) == today.pay(
                        r_ext, measured, done, held
                    )


@pytest.mark.parametrize("model", COST_MODELS)
def test_a_reading_by_s_costs_its_price_against_no_reading(model: str) -> None:
    prices = [0.5, 0.1, 0.25]
    intrinsic = PaymentRule(0.0, model, "withhold", prices=prices).choice_intrinsic
    assert [intrinsic[0] - intrinsic[s] for s in (1, 2, 3)] == pytest.approx(prices)
    assert intrinsic[0] == (max(prices) if model == "bonus" else 0.0)


CHOICE_STEPS = st.lists(
    st.tuples(st.floats(-10, 10, allow_nan=False), st.integers(0, 3), st.booleans(), st.booleans()),
    min_size=1,
    max_size=30,
)


@pytest.mark.parametrize("model", COST_MODELS)
@pytest.mark.parametrize("mode", REWARD_MODES)
@property_settings(40)
@given(rows=st.lists(CHOICE_STEPS, min_size=1, max_size=5))
def test_scalar_and_batched_choice_payments_agree(
    model: str, mode: str, rows: list[list[tuple[float, int, bool, bool]]]
) -> None:
    """Each row a sub-env stepping its own choices (and idling when its list is over)."""
    rule = PaymentRule(0.0, model, mode, prices=[0.5, 0.1, 0.3], reveals_reward=[True, False, True])
    n, steps = len(rows), max(len(r) for r in rows)
    held_single, held_batch = [0.0] * n, np.zeros(n)
    for t in range(steps):
        active = np.array([t < len(r) for r in rows])
        step = [r[t] if t < len(r) else (0.0, 0, False, False) for r in rows]
        r_ext = np.array([s[0] for s in step])
        choice = np.array([s[1] for s in step])
        done = np.array([s[2] for s in step])
        intrinsic, extrinsic, held_batch = rule.pay_choice_batch(
            r_ext, choice, done, held_batch, active
        )
        for i in range(n):
            if not active[i]:
                assert intrinsic[i] == 0.0 and extrinsic[i] == 0.0
                continue
            i_s, e_s, held_single[i], _ = rule.pay_choice(
                float(r_ext[i]), int(choice[i]), bool(done[i]), held_single[i]
            )
            assert (intrinsic[i], extrinsic[i]) == pytest.approx((i_s, e_s), abs=1e-12)
        assert held_batch == pytest.approx(held_single, abs=1e-12)
        held_batch = np.where(done & active, 0.0, held_batch)
        held_single = [
            0.0 if d and a else h for d, a, h in zip(done, active, held_single, strict=True)
        ]


@pytest.mark.parametrize(
    "sensor",
    [
        Sensor("exact", 0.5),
        Sensor("g", 0.1, Gaussian(0.2), features=(0, 2), reveals_reward=False),
        Sensor("gv", 0.1, Gaussian((0.1, 0.0, 0.3, 1.0))),
        Sensor("c", -0.1, CONFUSION),
    ],
    ids=lambda s: s.name,
)
def test_a_sensor_round_trips_through_its_json_dict(sensor: Sensor) -> None:
    import json

    back = Sensor.from_dict(json.loads(json.dumps(sensor.as_dict())))
    assert back == sensor
    assert check_sensors([sensor.as_dict()]) == (sensor,)


@pytest.mark.parametrize(
    ("value", "match"),
    [
        ({"name": "a"}, "needs 'name' and 'price'"),
        ({"name": "a", "price": 0.1, "std": 0.1}, "unknown keys"),
        ({"name": "a", "price": 0.1, "noise": {"kind": "laplace"}}, "'kind' one of"),
        ({"name": "a", "price": 0.1, "noise": {"kind": "gaussian", "sd": 1}}, "other fields"),
    ],
)
def test_a_bad_sensor_dict_raises_a_named_error(value: Any, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Sensor.from_dict(value)
