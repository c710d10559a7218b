"""Semantics of the wrappers on concrete cases: encodings, flags, fills, limits, errors."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import acnomdp_envs  # noqa: F401  (registers the ids)
from acnomdp_envs import ACNOMDPWrapper, InvalidActionError, MacroWrapper, MeasureWrapper
from acnomdp_envs.observations import flagged_space


class CountingEnv(gym.Env[np.ndarray, int]):
    """Obs = [t, action]; reward = t + 1 (distinct per step); ends after ``length``."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}  # noqa: RUF012

    def __init__(self, length: int = 5, render_mode: str | None = None) -> None:
        self.observation_space = spaces.Box(0.0, 100.0, (2,), np.float32)
        self.action_space = spaces.Discrete(2)
        self.length = length
        self.render_mode = render_mode
        self.t = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.t = 0
        return np.array([0.0, 0.0], np.float32), {"hidden": 0}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self.t += 1
        obs = np.array([self.t, action], np.float32)
        return obs, float(self.t), self.t >= self.length, False, {"hidden": self.t}

    def render(self) -> np.ndarray:
        return np.full((2, 2, 3), self.t, np.uint8)


def test_reset_is_measured_and_free() -> None:
    """The reset observation is fresh (flag on), costs nothing and counts nothing."""
    env = MeasureWrapper(CountingEnv(), cost=0.5)
    obs, info = env.reset(seed=0)
    assert obs.tolist() == [0.0, 0.0, 1.0]
    assert info["measured"] is True and info["episode_measurements"] == 0
    assert env.ground_truth.costed_return == 0.0


def test_measure_flat_encoding_and_paid_rewards() -> None:
    """a = control + n * measure; an unmeasured step returns the stale obs and pays c."""
    env = MeasureWrapper(CountingEnv(), cost=0.5)
    env.reset(seed=0)
    obs, r, *_, info = env.step(1)  # control 1, no measure
    assert obs.tolist() == [0.0, 0.0, 0.0] and r == 0.5 and "base_info" not in info
    obs, r, *_, info = env.step(2 + 1)  # control 1, measure
    assert obs.tolist() == [2.0, 1.0, 1.0] and r == 2.0 and info["base_info"] == {"hidden": 2}
    assert info["episode_measurements"] == 1 and info["episode_env_steps"] == 2


@pytest.mark.parametrize(
    ("reward_mode", "cost_model", "expected"),
    [
        # steps 1..5 unmeasured except step 3; step 5 ends the episode (unmeasured)
        ("withhold", "bonus", [0.5, 0.5, 3.0, 0.5, 5.5]),
        ("defer", "bonus", [0.5, 0.5, 6.0, 0.5, 9.5]),
        ("reveal", "bonus", [1.5, 2.5, 3.0, 4.5, 5.5]),
        ("withhold", "penalty", [0.0, 0.0, 2.5, 0.0, 5.0]),
        ("defer", "penalty", [0.0, 0.0, 5.5, 0.0, 9.0]),
        ("reveal", "penalty", [1.0, 2.0, 2.5, 4.0, 5.0]),
    ],
)
def test_payment_table(reward_mode: str, cost_model: str, expected: list[float]) -> None:
    """Every row of the payment table, on rewards 1..5 with only step 3 measured."""
    env = MeasureWrapper(CountingEnv(), cost=0.5, cost_model=cost_model, reward_mode=reward_mode)
    env.reset(seed=0)
    paid = [env.step(a)[1] for a in [0, 0, 2, 0, 0]]
    assert paid == pytest.approx(expected)
    truth = env.ground_truth
    assert truth.extrinsic_return == 15.0 and truth.terminated
    assert truth.costed_return == pytest.approx(sum(expected))
    assert truth.withheld == (1.0 + 2.0 + 4.0 if reward_mode == "withhold" else 0.0)


def test_macro_measures_only_the_kth_state_and_reports_step_rewards() -> None:
    """k=3 applies the control 3 times; steps 1-2 pay c, the 3rd is measured."""
    env = MacroWrapper(CountingEnv(length=10), cost=0.5, max_repeat=3)
    env.reset(seed=0)
    obs, r, term, trunc, info = env.step(1 + 2 * 2)  # control 1, k = 3
    assert obs.tolist() == [3.0, 1.0]  # macro default: no flag (always fresh)
    assert info["step_rewards"] == (0.5, 0.5, 3.0) and r == pytest.approx(4.0)
    assert (info["env_steps"], info["repeat"], info["episode_measurements"]) == (3, 3, 1)
    assert info["episode_decisions"] == 1 and info["base_info"] == {"hidden": 3}


def test_macro_episode_ending_inside_the_step_measures_the_final_state() -> None:
    """If the episode ends after j < k steps the macro returns at once, measured."""
    env = MacroWrapper(CountingEnv(length=4), cost=0.5, max_repeat=3, reward_mode="defer")
    env.reset(seed=0)
    env.step(2 * 2)  # k=3: steps 1-3
    obs, r, term, trunc, info = env.step(2 * 2)  # k=3 but the episode ends at step 4
    assert term and info["env_steps"] == 1 and info["step_rewards"] == (4.0,)
    truth = env.ground_truth
    assert truth.measurements == truth.decisions == 2
    assert truth.env_steps == 4 and truth.decision_env_steps == (3, 1)
    assert truth.extrinsic_paid == truth.extrinsic_return == 10.0


def test_time_limit_counts_env_steps_not_decisions() -> None:
    """CartPole's 200-step limit ends a macro episode after 200 env steps."""
    env = gym.make("ACNOMDP-CartPole-v0", interface="macro")
    env.reset(seed=0)
    env_steps, decisions, truncated = 0, 0, False
    cartpole = env.unwrapped
    while not truncated:
        cartpole.state = np.zeros(4)  # keep the pole up: only the time limit ends it
        _, _, term, truncated, info = env.step(2 * 2)  # k = 3
        assert not term
        env_steps += info["env_steps"]
        decisions += 1
    assert env_steps == 200 and decisions == math.ceil(200 / 3)


def test_step_before_reset_and_after_the_end_raises() -> None:
    """Stepping without a live episode is an error, not silent extra accounting."""
    env = MeasureWrapper(CountingEnv(length=1), cost=0.5)
    with pytest.raises(gym.error.ResetNeeded):
        env.step(0)
    env.reset(seed=0)
    env.step(0)
    with pytest.raises(gym.error.ResetNeeded):
        env.step(0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"cost_model": "tax"}, "cost_model must be one of 'bonus', 'penalty'"),
        ({"reward_mode": "keep"}, "reward_mode must be one of"),
        ({"stale": "old"}, "stale must be one of 'last', 'zeros', 'random', 'noisy'"),
        ({"obs_mode": "tuple"}, "obs_mode must be one of"),
        ({"action_encoding": "onehot"}, "action_encoding must be one of"),
        ({"cost": float("nan")}, "cost must be a finite real number"),
        ({"cost": float("inf")}, "cost must be a finite real number"),
        ({"cost": "cheap"}, "cost must be a finite real number"),
        ({"cost": -1.0, "cost_model": "penalty"}, "cost must be >= 0 with cost_model='penalty'"),
        ({"max_repeat": 0}, "max_repeat must be an integer >= 1"),
        ({"max_repeat": 2.5}, "max_repeat must be an integer >= 1"),
        ({"noise_std": -0.1}, "noise_std must be >= 0"),
        ({"time_limit": 0}, "time_limit must be None or an integer >= 1"),
        ({"obs_flag": True, "obs_mode": "dict"}, "obs_flag=True applies to obs_mode='array'"),
        ({"interface": "both"}, "interface must be one of 'measure', 'macro'"),
    ],
)
def test_bad_configuration_names_the_parameter(kwargs: dict[str, Any], match: str) -> None:
    """A bad configuration raises ValueError naming the parameter and what is allowed."""
    with pytest.raises(ValueError, match=match):
        gym.make("ACNOMDP-CartPole-v0", **kwargs)


def test_flag_on_a_space_that_cannot_carry_one_is_rejected() -> None:
    """Discrete observations cannot carry a flag: the error says what to use instead."""
    with pytest.raises(ValueError, match="obs_flag=True needs a Box"):
        MeasureWrapper(gym.make("FrozenLake-v1"), cost=0.1)
    env = MeasureWrapper(gym.make("FrozenLake-v1"), cost=0.1, obs_mode="dict")
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize("interface", ["measure", "macro"])
@pytest.mark.parametrize("action", [7, -1, 1.0, "1", None, np.array([1, 2])])
def test_invalid_action_names_the_action_and_the_space(interface: str, action: Any) -> None:
    """An action outside the space raises InvalidActionError, not a numpy traceback."""
    env = gym.make("ACNOMDP-CartPole-v0", interface=interface)
    env.reset(seed=0)
    with pytest.raises(InvalidActionError, match=r"action .* is not in the action space"):
        env.step(action)


@pytest.mark.parametrize("interface", ["measure", "macro"])
def test_numpy_integer_actions_decode_as_the_same_python_int(interface: str) -> None:
    """Agents that emit numpy integers (most of them) need no cast: each decodes exactly
    as the Python int, step for step (observation, reward, flags, info, truth)."""
    ints = gym.make("ACNOMDP-CartPole-v0", interface=interface)
    numpys = gym.make("ACNOMDP-CartPole-v0", interface=interface)
    decisions = 0
    for seed, a in enumerate((3, 1, 2, 0, 5 if interface == "macro" else 3)):
        ints.reset(seed=seed)
        numpys.reset(seed=seed)
        for numpy_action in (np.int64(a), np.int32(a), np.array(a), np.uint8(a)):
            expected, got = ints.step(a), numpys.step(numpy_action)
            decisions += 1
            assert np.array_equal(got[0], expected[0]) and got[1:4] == expected[1:4]
            assert got[4] == expected[4]
            if expected[2] or expected[3]:
                break
        assert numpys.get_wrapper_attr("ground_truth") == ints.get_wrapper_attr("ground_truth")
    assert decisions >= 15


def test_tuple_encoding_on_both_interfaces() -> None:
    """Tuple(control, Discrete(2)) and Tuple(control, Discrete(K, start=1))."""
    env = gym.make("ACNOMDP-CartPole-v0", action_encoding="tuple")
    assert env.action_space == spaces.Tuple((spaces.Discrete(2), spaces.Discrete(2)))
    env.reset(seed=0)
    assert env.step((1, 0))[4]["measured"] is False
    macro = gym.make("ACNOMDP-CartPole-v0", interface="macro", action_encoding="tuple")
    assert macro.action_space[1] == spaces.Discrete(3, start=1)
    macro.reset(seed=0)
    assert macro.step((0, 2))[4]["env_steps"] == 2
    with pytest.raises(InvalidActionError):
        macro.step((0, 0))


def test_box_control_gets_a_trailing_measure_or_k_dimension() -> None:
    """Pendulum: flat Box actions get one extra dimension in [0, 1]."""
    env = gym.make("ACNOMDP-Pendulum-v0")
    assert env.action_space.shape == (2,)
    assert env.action_space.low.tolist() == [-2.0, 0.0]
    assert env.action_space.high.tolist() == [2.0, 1.0]
    env.reset(seed=0)
    assert env.step(np.array([0.5, 0.9], np.float32))[4]["measured"] is True
    assert env.step(np.array([0.5, 0.1], np.float32))[4]["measured"] is False
    with pytest.raises(InvalidActionError):
        env.step(np.array([5.0, 0.9], np.float32))
    macro = gym.make("ACNOMDP-Pendulum-v0", interface="macro", max_repeat=4)
    macro.reset(seed=0)
    ks = [macro.step(np.array([0.0, x], np.float32))[4]["env_steps"] for x in (0, 0.3, 0.6, 1)]
    assert ks == [1, 2, 3, 4]


def test_image_flag_is_an_extra_column_of_0_or_255() -> None:
    """Pong (210, 160, 3) becomes (210, 161, 3); the column is 255 fresh, 0 stale."""
    env = gym.make("ACNOMDP-Pong-v0", cost=0.001)
    assert env.observation_space.shape == (210, 161, 3)
    assert env.observation_space.dtype == np.uint8
    obs, _ = env.reset(seed=0)
    assert (obs[:, -1, :] == 255).all()
    stale, *_ = env.step(0)
    assert (stale[:, -1, :] == 0).all() and np.array_equal(stale[:, :-1], obs[:, :-1])
    fresh, *_ = env.step(6)
    assert (fresh[:, -1, :] == 255).all()


def test_flagged_space_keeps_bounds_and_dtype() -> None:
    """The flag adds [0, 1] bounds (float) and leaves the base bounds untouched."""
    base = spaces.Box(np.array([-1.0, -np.inf]), np.array([1.0, np.inf]), dtype=np.float64)
    flagged = flagged_space(base)
    assert flagged.dtype == np.float64
    assert flagged.low.tolist() == [-1.0, -np.inf, 0.0]
    assert flagged.high.tolist() == [1.0, np.inf, 1.0]


@pytest.mark.parametrize("stale", ["zeros", "random", "noisy"])
def test_stale_fills_stay_in_the_space_and_are_seeded(stale: str) -> None:
    """zeros/random/noisy fills lie in the observation space and repeat under a seed."""
    outs = []
    for _ in range(2):
        env = gym.make("ACNOMDP-CartPole-v0", stale=stale, noise_std=0.5)
        env.reset(seed=7)
        run = [env.step(0)[0] for _ in range(5)]
        assert all(env.observation_space.contains(o) and o[-1] == 0 for o in run)
        outs.append(run)
    assert all(np.array_equal(a, b) for a, b in zip(*outs, strict=True))
    if stale == "zeros":
        assert all(not o.any() for o in outs[0])


def test_dict_observation_mode() -> None:
    """obs_mode='dict' gives the observation, the measured bit and the staleness count."""
    env = gym.make("ACNOMDP-CartPole-v0", obs_mode="dict")
    obs, _ = env.reset(seed=0)
    assert obs["measured"] == 1 and obs["steps_since_measurement"].tolist() == [0]
    for n in (1, 2):
        obs, *_ = env.step(0)
        assert env.observation_space.contains(obs)
        assert obs["measured"] == 0 and obs["steps_since_measurement"].tolist() == [n]
    obs, *_ = env.step(2)
    assert obs["measured"] == 1 and obs["steps_since_measurement"].tolist() == [0]


def test_wrapping_any_env_records_a_spec_that_remakes_it() -> None:
    """A hand-wrapped env's spec lists the wrapper, so spec.make() rebuilds it."""
    env = MacroWrapper(gym.make("MountainCar-v0"), cost=-0.9, max_repeat=4)
    spec = env.spec
    assert spec is not None and spec.additional_wrappers[-1].name == "MacroWrapper"
    remade = spec.make()
    assert remade.action_space == spaces.Discrete(12)
    assert remade.get_wrapper_attr("config").max_repeat == 4


def test_ground_truth_is_not_in_what_the_agent_receives() -> None:
    """Info of an unmeasured step has only the documented, paid-for keys."""
    env = gym.make("ACNOMDP-CartPole-v0")
    env.reset(seed=0)
    *_, info = env.step(0)
    assert set(info) == {
        "measured",
        "reward_intrinsic",
        "reward_extrinsic",
        "env_steps",
        "episode_measurements",
        "episode_decisions",
        "episode_env_steps",
    }


@pytest.mark.parametrize("interface", ["measure", "macro"])
def test_ale_unmeasured_steps_skip_the_screen_and_change_nothing(interface: str) -> None:
    """Blind ALE steps (no screen fetch) give exactly what full steps give."""
    blind = gym.make("ACNOMDP-Pong-v0", interface=interface)
    full = gym.make("ACNOMDP-Pong-v0", interface=interface)
    assert blind.get_wrapper_attr("_observe_now") is not None  # Pong is stepped blind
    wrapper = full
    while not isinstance(wrapper, ACNOMDPWrapper):  # down to the AC-NOMDP wrapper
        wrapper = wrapper.env
    wrapper._blind_step = wrapper.env.step  # force full steps on the reference env
    wrapper._observe_now = None
    rng = np.random.default_rng(0)
    for env in (blind, full):
        env.reset(seed=3)
    for a in rng.integers(0, blind.action_space.n, 150).tolist():
        out_blind, out_full = blind.step(a), full.step(a)
        assert np.array_equal(out_blind[0], out_full[0])
        assert out_blind[1:4] == out_full[1:4]
        if out_blind[2] or out_blind[3]:
            break
    assert blind.get_wrapper_attr("ground_truth") == full.get_wrapper_attr("ground_truth")


def test_macro_episode_end_inside_blind_steps_observes_the_final_state() -> None:
    """If a blind (unobserved) step ends the episode, its final state is fetched."""
    env = MacroWrapper(CountingEnv(length=2), cost=0.5, max_repeat=3)
    base = env.env
    env._blind_step = lambda a: (None, *base.step(a)[1:])
    env._observe_now = lambda: np.array([base.t, -1], np.float32)
    env.reset(seed=0)
    obs, _, terminated, _, info = env.step(2 * 2)  # k=3, but the episode ends at step 2
    assert terminated and info["env_steps"] == 2
    assert obs.tolist() == [2.0, -1.0]  # from observe(), the state the episode ended in
