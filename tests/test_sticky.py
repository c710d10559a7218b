"""Sticky actions (``sticky_actions=p``) and the base envs' own noise (LunarLander wind).

The rule (``acnomdp_envs.config.ACNOMDPConfig``): on every env step, macro steps
included, one uniform ``u`` is drawn from an env-side generator seeded
``[reset seed, 0x571C]``; if ``u < p`` and a control was applied earlier in the
episode, that previous applied control is applied again, otherwise the chosen one.
The accounting, no-leak and vector-equality properties with sticky actions on are in
``test_accounting_properties.py`` and ``test_vector.py``; here are the rule itself,
its rate, its seeding and isolation, bad input and the registry defaults.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import acnomdp_envs  # noqa: F401  (registers the ids)
from acnomdp_envs import MacroWrapper, MeasureWrapper
from acnomdp_envs.seeding import STICKY_SALT as _STICKY_SALT
from tests.utils import ALL_IDS


class ControlLogEnv(gym.Env[np.ndarray, int]):
    """Obs = [t]; records every control it is given; ends after ``length`` steps."""

    def __init__(self, length: int = 1000) -> None:
        self.observation_space = spaces.Box(0.0, 1e6, (1,), np.float32)
        self.action_space = spaces.Discrete(3)
        self.length = length
        self.t = 0
        self.controls: list[int] = []

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.t, self.controls = 0, []
        return np.zeros(1, np.float32), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self.t += 1
        self.controls.append(int(action))
        return np.array([self.t], np.float32), 1.0, self.t >= self.length, False, {}


def expected_applied(chosen: list[int], p: float, seed: int) -> tuple[list[int], int]:
    """The documented rule, replayed from the documented generator."""
    u = np.random.default_rng([seed, _STICKY_SALT]).random(len(chosen))
    applied: list[int] = []
    repeats = 0
    for t, c in enumerate(chosen):
        if t > 0 and u[t] < p:
            applied.append(applied[-1])
            repeats += 1
        else:
            applied.append(c)
    return applied, repeats


@pytest.mark.parametrize("p", [0.0, 0.3, 0.8])
def test_measure_steps_follow_the_documented_rule(p: float) -> None:
    """Each env step: the previous applied control with probability p, else the chosen."""
    rng = np.random.default_rng(1)
    chosen = rng.integers(0, 3, 200).tolist()
    measure = rng.integers(0, 2, 200).tolist()
    env = MeasureWrapper(ControlLogEnv(), cost=0.5, sticky_actions=p)
    env.reset(seed=42)
    for c, m in zip(chosen, measure, strict=True):
        env.step(c + 3 * m)
    applied, repeats = expected_applied(chosen, p, 42)
    base = env.unwrapped
    assert isinstance(base, ControlLogEnv)
    assert base.controls == applied
    truth = env.ground_truth
    assert list(truth.step_control) == applied and truth.sticky_repeats == repeats
    if p == 0.0:
        assert applied == chosen and repeats == 0


def test_every_env_step_of_a_macro_step_draws() -> None:
    """Inside a macro step each of the k env steps draws: the switch can come late."""
    rng = np.random.default_rng(2)
    controls, ks = rng.integers(0, 3, 80).tolist(), rng.integers(1, 5, 80).tolist()
    decisions = list(zip(controls, ks, strict=True))
    env = MacroWrapper(ControlLogEnv(), cost=0.5, max_repeat=4, sticky_actions=0.5)
    env.reset(seed=9)
    chosen: list[int] = []
    for c, k in decisions:
        env.step(c + 3 * (k - 1))
        chosen += [c] * k
    applied, repeats = expected_applied(chosen, 0.5, 9)
    assert env.unwrapped.controls == applied  # type: ignore[attr-defined]
    assert env.ground_truth.sticky_repeats == repeats > 0
    assert env.ground_truth.decision_env_steps == tuple(k for _, k in decisions)


def test_first_step_of_every_episode_applies_the_chosen_control() -> None:
    """After a reset (seeded or not) there is no previous control: step 1 never sticks."""
    env = MeasureWrapper(ControlLogEnv(length=3), cost=0.5, sticky_actions=0.99)
    env.reset(seed=0)
    for episode in range(30):
        first = episode % 3
        env.step(first)
        env.step((first + 1) % 3)
        env.step((first + 2) % 3)
        assert env.unwrapped.controls[0] == first  # type: ignore[attr-defined]
        env.reset()


def test_sticky_rate_is_p() -> None:
    """Over ~20k CartPole steps (900 episodes) the sticky draw fires on a fraction p of
    the steps, and an alternating control is replaced on p / (1 + p) of them (4 sigma)."""
    p = 0.2
    env = gym.make("ACNOMDP-CartPole-v0", sticky_actions=p, time_limit=500)
    draws = fired = changed = 0
    for seed in range(900):
        env.reset(seed=seed)
        done, t = False, 0
        while not done:
            obs, _, terminated, truncated, _ = env.step(2 + t % 2)  # alternate, measure
            done, t = terminated or truncated, t + 1
        truth = env.get_wrapper_attr("ground_truth")
        chosen = [t % 2 for t in range(truth.env_steps)]
        draws += truth.env_steps - 1  # the first step has no previous control
        fired += truth.sticky_repeats
        changed += sum(a != c for a, c in zip(truth.step_control, chosen, strict=True))
    assert draws > 15_000
    sigma = (p * (1 - p) / draws) ** 0.5
    assert abs(fired / draws - p) < 4 * sigma
    # An alternating control: a repeat differs from the chosen control exactly when the
    # previous step applied its own chosen control, so the change rate q = p * (1 - q).
    assert abs(changed / draws - p / (1 + p)) < 4 * sigma


def test_seeded_reproducible_and_independent_of_other_streams() -> None:
    """Same reset seed, same sticky draws; the base env's RNG (reset states) and the
    stale-fill RNG are exactly those of p = 0."""

    def run(p: float, seed: int) -> tuple[list[Any], list[np.ndarray], np.ndarray]:
        env = gym.make("ACNOMDP-CartPole-v0", sticky_actions=p, stale="random")
        obs, _ = env.reset(seed=seed)
        stale = [env.step(t % 2)[0] for t in range(8)]  # unmeasured: random fills
        return list(env.get_wrapper_attr("ground_truth").step_control), stale, obs

    a, b, c = run(0.5, 3), run(0.5, 3), run(0.5, 4)
    off = run(0.0, 3)
    assert a[0] == b[0] and a[0] != c[0]
    assert a[0] != off[0] == [t % 2 for t in range(8)]
    assert np.array_equal(a[2], off[2])  # the reset state: base RNG untouched
    assert all(np.array_equal(x, y) for x, y in zip(a[1], off[1], strict=True))


def test_agent_sees_nothing_of_the_sticky_draws() -> None:
    """Spaces and info keys are those of p = 0; the applied controls are env-side only."""
    for interface in ("measure", "macro"):
        on = gym.make("ACNOMDP-CartPole-v0", interface=interface, sticky_actions=0.5)
        off = gym.make("ACNOMDP-CartPole-v0", interface=interface)
        assert on.observation_space == off.observation_space
        assert on.action_space == off.action_space
        (_, info_on), (_, info_off) = on.reset(seed=0), off.reset(seed=0)
        assert info_on.keys() == info_off.keys()
        for t in range(200):
            _, _, te_on, tr_on, info_on = on.step(t % 2)
            _, _, te_off, tr_off, info_off = off.step(t % 2)
            assert info_on.keys() == info_off.keys()
            assert not {"step_control", "sticky_repeats", "sticky"} & set(info_on)
            if te_on or tr_on or te_off or tr_off:
                on.reset()
                off.reset()


@pytest.mark.parametrize("bad", [1.0, 1.5, -0.1, float("nan"), "0.1", None, True, [0.1]])
def test_bad_sticky_actions_name_the_parameter(bad: Any) -> None:
    """Outside [0, 1) or not a number: ValueError naming sticky_actions, everywhere."""
    with pytest.raises(ValueError, match="sticky_actions"):
        gym.make("ACNOMDP-CartPole-v0", sticky_actions=bad)
    with pytest.raises(ValueError, match="sticky_actions"):
        MacroWrapper(ControlLogEnv(), cost=0.5, sticky_actions=bad)
    with pytest.raises(ValueError, match="sticky_actions"):
        gym.make_vec("ACNOMDP-CartPole-v0", 2, sticky_actions=bad)


def test_registered_ids_keep_p_zero_and_record_overrides() -> None:
    """Every id defaults to sticky_actions=0.0; an override lands in spec.kwargs."""
    for env_id in ALL_IDS:
        assert gym.spec(env_id).kwargs["sticky_actions"] == 0.0
    env = gym.make("ACNOMDP-Acrobot-v0", sticky_actions=0.1)
    assert env.spec is not None and env.spec.kwargs["sticky_actions"] == 0.1
    assert env.get_wrapper_attr("config").sticky_actions == 0.1


def test_multi_agent_wrappers_reject_sticky_actions() -> None:
    """Not implemented there: p > 0 raises a ValueError that says so; 0 is accepted."""
    pytest.importorskip("pettingzoo")
    from acnomdp_envs.multiagent.agents import agent_configs

    assert agent_configs(["a", "b"], "measure", 1.0, sticky_actions=0.0)["a"].sticky_actions == 0
    with pytest.raises(ValueError, match="sticky_actions > 0 is not implemented"):
        agent_configs(["a", "b"], "macro", 1.0, sticky_actions={"b": 0.2})


def test_lunar_lander_wind_through_base_kwargs() -> None:
    """LunarLander's own wind and turbulence are reachable through base_kwargs, seeded."""
    pytest.importorskip("Box2D")
    wind = {"enable_wind": True, "wind_power": 15.0, "turbulence_power": 1.5}

    def run(base_kwargs: dict[str, Any], seed: int = 0) -> np.ndarray:
        env = gym.make("ACNOMDP-LunarLander-v0", base_kwargs=base_kwargs, reward_mode="defer")
        base = env.unwrapped
        assert all(getattr(base, k) == v for k, v in base_kwargs.items())
        env.reset(seed=seed)
        obs = [env.step(4 + (t % 4))[0] for t in range(40)]  # measure every step
        return np.array(obs)

    windy = run(wind)
    assert np.array_equal(windy, run(wind))  # seeded by the reset seed
    assert not np.array_equal(windy, run({}))  # the wind moves the lander
    assert not np.array_equal(windy, run(wind, seed=1))
