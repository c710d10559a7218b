"""The rule objects: every form of a rule agrees, and a new rule is found everywhere.

* The payment rule: :meth:`PaymentRule.pay` (one env step) and
  :meth:`PaymentRule.pay_batch` (a batch, some rows inactive) pay the same, for every
  registered cost model and reward mode, on random sequences (Hypothesis); each reward
  mode's scalar form, batched form and the shares the tabular solver multiplies by
  (``paid_share``, ``held_share``) describe the same split.
* The stale fills: :meth:`StaleFill.fill` and :meth:`StaleFill.fill_batch` give equal
  observations for equal streams.
* The measurement rules: both forms agree.
* A toy reward mode added to the registry is accepted by the settings, paid by the
  single-env wrappers, the vector layer and the multi-agent layer, solved by the exact
  tabular solver and listed in the payment table, with no other edit.
* The wrappers' ``step`` is an ordinary method: a subclass overriding it is called,
  and wrapped envs pickle and deepcopy like any Gymnasium wrapper.
"""

from __future__ import annotations

import copy
import inspect
import pickle
from collections.abc import Iterator
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from hypothesis import given
from hypothesis import strategies as st

from acnomdp_envs import MacroWrapper, MeasureWrapper, rules
from acnomdp_envs.accounting import RewardAccountant
from acnomdp_envs.rules.measurement import MEASUREMENT_RULES
from acnomdp_envs.rules.payment import COST_MODELS, REWARD_MODES, PaymentRule, RewardMode
from acnomdp_envs.rules.stale import STALE_FILLS
from tests.utils import property_settings

SETTINGS = property_settings(60)

rewards = st.floats(-5, 5, allow_nan=False).map(lambda x: round(x, 3))
steps = st.lists(st.tuples(rewards, st.booleans(), st.booleans(), st.booleans()), max_size=30)


@SETTINGS
@given(
    cost_model=st.sampled_from(sorted(COST_MODELS)),
    reward_mode=st.sampled_from(sorted(REWARD_MODES)),
    cost=st.floats(0, 2).map(lambda x: round(x, 3)),
    rows=st.lists(steps, min_size=1, max_size=4),
)
def test_scalar_and_batched_payment_forms_agree(
    cost_model: str, reward_mode: str, cost: float, rows: list[list[tuple[float, bool, bool, bool]]]
) -> None:
    """Each row of a batch (active or not at each step) is paid what one env is paid."""
    rule = PaymentRule(cost, cost_model, reward_mode)
    n, length = len(rows), max(len(r) for r in rows)
    held_batch = np.zeros(n)
    held = [0.0] * n
    for t in range(length):
        r = np.zeros(n)
        measured = np.zeros(n, bool)
        done = np.zeros(n, bool)
        active = np.zeros(n, bool)
        for i, row in enumerate(rows):
            if t < len(row) and row[t][3]:  # the row takes a step at t
                r[i], measured[i], done[i], active[i] = row[t][0], row[t][1], row[t][2], True
        intrinsic, extrinsic, held_batch = rule.pay_batch(r, measured, done, held_batch, active)
        for i in range(n):
            if not active[i]:
                assert intrinsic[i] == 0.0 and extrinsic[i] == 0.0
                assert held_batch[i] == pytest.approx(held[i])
                continue
            one = rule.pay(float(r[i]), bool(measured[i]), bool(done[i]), held[i])
            held[i] = 0.0 if done[i] else one[2]
            assert intrinsic[i] == pytest.approx(one[0])
            assert extrinsic[i] == pytest.approx(one[1])
            if done[i]:
                held_batch[i] = 0.0  # a new episode starts with nothing held (the layers)
            assert held_batch[i] == pytest.approx(held[i])


@pytest.mark.parametrize("mode", sorted(REWARD_MODES))
@pytest.mark.parametrize(("r_ext", "held"), [(1.0, 0.0), (-2.5, 0.5), (0.0, 3.0)])
def test_every_reward_mode_states_one_split_in_its_three_forms(
    mode: str, r_ext: float, held: float
) -> None:
    """Scalar, batched and matrix (shares) forms: paid now, held, withheld."""
    rule = REWARD_MODES[mode]()
    now, held_after, withheld = rule.unmeasured(r_ext, held)
    assert now == pytest.approx(rule.paid_share * r_ext)
    assert held_after == pytest.approx(held + rule.held_share * r_ext)
    assert withheld == pytest.approx((1 - rule.paid_share - rule.held_share) * r_ext)
    batch_now, batch_held = rule.unmeasured_batch(np.array([r_ext]), np.array([held]))
    assert np.broadcast_to(batch_now, (1,))[0] == pytest.approx(now)
    assert batch_held[0] == pytest.approx(held_after)
    assert rule.holds == (rule.held_share != 0) and rule.reveals == (rule.paid_share != 0)


@pytest.mark.parametrize("model", sorted(COST_MODELS))
def test_every_cost_model_states_its_intrinsic_reward_in_each_form(model: str) -> None:
    """Per step, per batch, per episode (the ground truth) and as the solver's matrices."""
    rule = COST_MODELS[model](0.7)
    # an inactive row takes no step: it is never measured (the batched form's contract)
    measured = np.array([True, False, False, True])
    active = np.array([True, True, False, True])
    batch = rule.intrinsic_batch(measured, active)
    expected = [
        rule.intrinsic(bool(m)) if a else 0.0 for m, a in zip(measured, active, strict=True)
    ]
    assert batch.tolist() == pytest.approx(expected)
    assert rule.intrinsic_total(3, 4) == pytest.approx(
        3 * rule.measured_intrinsic + 4 * rule.unmeasured_intrinsic
    )
    assert rule.bonus == rule.unmeasured_intrinsic and rule.penalty == -rule.measured_intrinsic


def test_penalty_refuses_a_negative_cost_naming_it() -> None:
    with pytest.raises(ValueError, match="cost must be >= 0 with cost_model='penalty'"):
        PaymentRule(-1.0, "penalty", "withhold")


FILL_SPACES = [
    spaces.Box(-2.0, 2.0, (3,), np.float32),
    spaces.Box(0, 9, (2,), np.int64),
    spaces.Discrete(5, start=1),
    spaces.MultiBinary(3),
]


@pytest.mark.parametrize("name", sorted(STALE_FILLS))
@pytest.mark.parametrize("space", FILL_SPACES, ids=str)
def test_scalar_and_batched_fills_agree(name: str, space: spaces.Space[Any]) -> None:
    """Sub-env i of a batched fill shows what one env with the same stream shows."""
    fill_class = STALE_FILLS[name]
    try:
        singles = [fill_class(space, 0.3) for _ in range(3)]
    except ValueError as e:  # the fill does not apply to this space: both forms refuse
        with pytest.raises(ValueError, match=str(e)[:20]):
            fill_class(space, 0.3, num_envs=3)
        return
    batch = fill_class(space, 0.3, num_envs=3)
    for i, single in enumerate(singles):
        single.set_rng(0, np.random.default_rng(10 + i))
        batch.set_rng(i, np.random.default_rng(10 + i))
        single.start_episode(0)
        batch.start_episode(i)
    space.seed(0)
    last = np.stack([np.asarray(space.sample()) for _ in range(3)])
    mask_rng = np.random.default_rng(1)
    for _ in range(20):
        measured = mask_rng.random(3) < 0.4
        out = batch.fill_batch(last, measured)
        for i, single in enumerate(singles):
            if measured[i]:
                assert np.array_equal(out[i], last[i])  # measured rows are left as they are
            else:
                assert np.array_equal(out[i], single.fill(last[i]))
            assert space.contains(np.asarray(out[i]).astype(space.dtype))


@pytest.mark.parametrize("interface", sorted(MEASUREMENT_RULES))
def test_scalar_and_batched_measurement_rules_agree(interface: str) -> None:
    rule = MEASUREMENT_RULES[interface]()
    # measure bits, or repeat counts k in 1..3
    choices = (
        np.array([0, 1, 0, 1, 1, 0]) if interface == "measure" else np.array([1, 2, 3, 3, 1, 2])
    )
    for taken in range(3):
        done = np.array([False, True, False, False, True, False])
        batch = rule.measures_batch(choices, taken, done)
        for c, d, b in zip(choices, done, batch, strict=True):
            assert bool(b) == rule.measures(int(c), taken, bool(d))


def test_rules_are_source_code_the_tools_can_read() -> None:
    """No generated functions: every method that pays or fills has a real source file."""
    for function in (RewardAccountant.pay, PaymentRule.pay, MeasureWrapper.step, MacroWrapper.step):
        assert inspect.getsourcefile(function).endswith(".py")  # type: ignore[union-attr]


# ------------------------------------------------------------------ a toy reward mode
class HalfPaid(RewardMode):
    """A toy mode: half of an unmeasured step's reward is paid, half withheld."""

    name = "half"
    summary = "half paid at once, half withheld (a test's toy mode)"
    paid_share = 0.5
    held_share = 0.0

    def unmeasured(self, r_ext: float, held: float) -> tuple[float, float, float]:
        return 0.5 * r_ext, held, 0.5 * r_ext

    def unmeasured_batch(self, r_ext: Any, held: Any) -> tuple[Any, Any]:
        return 0.5 * r_ext, held


def _docs_extension() -> Any:
    """The docs' Sphinx extension (``docs/_ext/acnomdp_docs.py``), which renders the table."""
    pytest.importorskip("sphinx")
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "docs" / "_ext" / "acnomdp_docs.py"
    spec = importlib.util.spec_from_file_location("acnomdp_docs", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def half_mode() -> Iterator[str]:
    """The toy mode, registered with one line and removed afterwards."""
    REWARD_MODES["half"] = HalfPaid
    try:
        yield "half"
    finally:
        del REWARD_MODES["half"]


def test_a_new_reward_mode_is_one_class_and_one_registry_line(half_mode: str) -> None:
    """Validation, both single-env wrappers, the vector layer, the multi-agent layer, the
    payment table and the exact solver all take the toy mode without another edit."""
    assert any("``half``" in row[0] for row in rules.payment_table())
    # single env: an unmeasured CartPole step pays c + r/2 under bonus
    env = gym.make("ACNOMDP-CartPole-v0", cost=0.25, reward_mode=half_mode)
    env.reset(seed=0)
    _, reward, *_ = env.step(0)  # push left, do not measure
    assert reward == pytest.approx(0.25 + 0.5)
    assert env.get_wrapper_attr("ground_truth").withheld == pytest.approx(0.5)
    macro = gym.make("ACNOMDP-CartPole-v0", interface="macro", cost=0.25, reward_mode=half_mode)
    macro.reset(seed=0)
    assert macro.step(0 + 2 * 2)[4]["step_rewards"] == pytest.approx((0.75, 0.75, 1.0))
    # vector layer (the batched form)
    envs = gym.make_vec("ACNOMDP-CartPole-v0", num_envs=2, cost=0.25, reward_mode=half_mode)
    envs.reset(seed=0)
    assert envs.step(np.array([0, 2]))[1].tolist() == pytest.approx([0.75, 1.0])
    # the exact tabular solver, macro interface (observations do not depend on the mode,
    # so a policy's value is linear in the paid share): the withhold optimum's policy is
    # worth, under the toy mode, the mean of its values under withhold and reveal, and
    # the toy mode's own optimum is at least that
    from acnomdp_envs.tabular import evaluate, solve_env

    task = "ACNOMDP-CliffWalking-v0"
    withhold = solve_env(task, "macro", reward_mode="withhold")
    half = solve_env(task, "macro", reward_mode=half_mode)
    policy = withhold.solution.policy
    value = {
        mode: evaluate(withhold.mdp, withhold.cfg.with_changes(reward_mode=mode), policy)["value"]
        for mode in ("withhold", half_mode, "reveal")
    }
    assert value[half_mode] == pytest.approx((value["withhold"] + value["reveal"]) / 2)
    assert value["withhold"] != pytest.approx(value["reveal"])  # the shares matter here
    assert half.solution.value >= value[half_mode] - 1e-9
    # and an unknown name is still refused, naming the setting and the choices
    with pytest.raises(ValueError, match=r"reward_mode must be one of .*'half'"):
        gym.make("ACNOMDP-CartPole-v0", reward_mode="quarter")


def test_a_new_reward_mode_reaches_the_docs_table(half_mode: str) -> None:
    assert f"reward_mode='{half_mode}'" in _docs_extension().rules_rst("payment")


def test_a_new_reward_mode_reaches_the_multiagent_layer(half_mode: str) -> None:
    """Each agent of a Parallel env is paid by the toy mode (RPS: reward only at the end
    of a round, so an unmeasured agent is paid c + half of that round's reward)."""
    pytest.importorskip("pettingzoo")
    from acnomdp_envs.multiagent import rps_v0

    env = rps_v0.parallel_env(cost=0.25, reward_mode=half_mode)
    env.reset(seed=0)
    # rock against paper, neither measures: rewards -1 and +1 on a step that does not end
    first, second = env.possible_agents
    _, rewards, terminations, truncations, _ = env.step({first: 0, second: 1})
    assert not any(terminations.values()) and not any(truncations.values())
    truths = env.ground_truth
    for agent, reward in rewards.items():
        r_ext = truths[agent].step_extrinsic[-1]
        assert r_ext != 0.0
        assert reward == pytest.approx(0.25 + 0.5 * r_ext)
        assert truths[agent].withheld == pytest.approx(0.5 * r_ext)


# ------------------------------------------------------------ ordinary Gymnasium wrappers
class CountingMeasure(MeasureWrapper):
    calls: ClassVar[list[int]] = []

    def step(self, action: Any) -> Any:
        self.calls.append(int(action))
        return super().step(action)


def test_a_subclass_that_overrides_step_is_called() -> None:
    env = CountingMeasure(gym.make("CartPole-v1"), cost=1.1)
    env.reset(seed=0)
    for a in (0, 1, 2, 3):
        env.step(a)
    assert CountingMeasure.calls == [0, 1, 2, 3]


@pytest.mark.parametrize("wrapper", [MeasureWrapper, MacroWrapper])
def test_wrapped_envs_pickle_and_deepcopy_mid_episode(wrapper: type[Any]) -> None:
    """A copy taken mid-episode continues exactly as the original (stale fills too)."""
    env = wrapper(gym.make("CartPole-v1"), cost=1.1, stale="noisy")
    env.reset(seed=3)
    env.step(0)
    copies = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]
    for a in (1, 0, 1, 1):
        expected = env.step(a)
        for other in copies:
            got = other.step(a)
            assert np.array_equal(got[0], expected[0]) and got[1:4] == expected[1:4]
    for other in copies:
        assert other.get_wrapper_attr("ground_truth") == env.get_wrapper_attr("ground_truth")
