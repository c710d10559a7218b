"""The tabular ids and the oracle: rollouts through the public wrappers match the solver.

The solver's optimal policy, played by :class:`OracleAgent` from exactly what the agent
receives, must earn the solver's expected costed return (within 4 standard errors of
the mean over seeded episodes), measure at its rate and reach the goal at its rate; in
the registered ids with their defaults, with other cost models and reward modes, and
in :class:`MeasureWrapper` / :class:`MacroWrapper` applied by hand with other
observation formats.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import acnomdp_envs
from acnomdp_envs import MacroWrapper, MeasureWrapper
from acnomdp_envs.tabular import (
    TABULAR_TASKS,
    OracleAgent,
    SolverConfig,
    TabularEnv,
    evaluate,
    reference_values,
    regret,
    solve_env,
    solve_macro,
    solve_measure,
    tables_from_env,
)


def _play(env: gym.Env[Any, Any], agent: OracleAgent, episodes: int, seed: int) -> dict[str, Any]:
    returns, rates, goals = [], [], []
    for e in range(episodes):
        obs, info = env.reset(seed=seed + e)
        agent.reset(seed + e)
        total, done = 0.0, False
        while not done:
            obs, reward, term, trunc, info = env.step(agent.act(obs))
            agent.observe(reward, term, trunc, info)
            total += reward
            done = term or trunc
        truth = env.get_wrapper_attr("ground_truth")
        assert truth.costed_return == pytest.approx(total, abs=1e-9)
        returns.append(total)
        rates.append((truth.measurements, truth.env_steps))
        goals.append(bool(term and env.unwrapped.s in env.unwrapped.goal_states))
    r = np.array(returns)
    m, n = np.array(rates).sum(axis=0)
    return {
        "mean": r.mean(),
        "se": r.std(ddof=1) / np.sqrt(len(r)),
        "rate": m / n,
        "goal": float(np.mean(goals)),
    }


CASES = [
    ("ACNOMDP-FrozenLake4x4-v0", {}, 400),
    ("ACNOMDP-TrapChain-v0", {}, 400),
    ("ACNOMDP-CliffWalking-v0", {}, 200),  # reveal: the oracle reads rewards from observe
    ("ACNOMDP-CliffWalking-v0", {"reward_mode": "defer", "cost_model": "bonus", "cost": 0.5}, 200),
    ("ACNOMDP-TrapChain-v0", {"reward_mode": "defer", "cost_model": "bonus", "cost": -0.02}, 300),
]


@pytest.mark.parametrize("interface", ["measure", "macro"])
@pytest.mark.parametrize(("env_id", "kwargs", "episodes"), CASES)
def test_oracle_rollouts_match_the_solver(
    env_id: str, kwargs: dict[str, Any], episodes: int, interface: str
) -> None:
    horizon = 2 if "CliffWalking" in env_id else None
    solved = solve_env(env_id, interface=interface, horizon=horizon, **kwargs)
    exact = evaluate(solved.mdp, solved.cfg, solved.solution.policy)
    env = gym.make(env_id, interface=interface, **kwargs)
    agent = OracleAgent(
        env.observation_space,
        env.action_space,
        env_id=env_id,
        env_kwargs=kwargs,
        interface=interface,
        horizon=horizon,
    )
    got = _play(env, agent, episodes, seed=1000)
    assert abs(got["mean"] - exact["return"]) <= 4 * got["se"] + 1e-9, (got, exact)
    assert got["rate"] == pytest.approx(exact["measurement_rate"], abs=0.05)
    assert got["goal"] == pytest.approx(exact["goal"], abs=0.1)


@pytest.mark.parametrize("wrapper", [MeasureWrapper, MacroWrapper])
def test_oracle_in_hand_wrapped_env_with_other_observation_formats(wrapper: Any) -> None:
    """MeasureWrapper / MacroWrapper over TabularEnv, dict observations, zeros fill."""
    base = TabularEnv("TrapChain")
    env = wrapper(base, 0.05, cost_model="penalty", stale="zeros", obs_mode="dict", time_limit=40)
    mdp = tables_from_env(base)
    cfg = SolverConfig(0.05, "penalty", "withhold", time_limit=40, horizon=6)
    sol = solve_measure(mdp, cfg) if wrapper is MeasureWrapper else solve_macro(mdp, cfg)
    agent = OracleAgent(
        env.observation_space, env.action_space, solution=sol, interface=wrapper.interface
    )
    got = _play(env, agent, 300, seed=7)
    exact = evaluate(mdp, cfg, sol.policy)
    assert abs(got["mean"] - exact["return"]) <= 4 * got["se"] + 1e-9, (got, exact)


@pytest.mark.parametrize("task", TABULAR_TASKS, ids=lambda t: t.name)
def test_task_defaults_give_a_meaningful_optimum(task: Any) -> None:
    """The acceptance criteria the defaults were chosen for, re-derived by the solver."""
    ref = reference_values(task.env_id)
    m = ref["measure"]
    assert m["lower"] <= m["upper"] <= ref["clairvoyant"]["measure"] + 1e-9
    assert m["gap"] < 0.02
    assert 0.0 < m["measurement_rate"] < 1.0
    assert m["goal_rate"] > 0.7
    assert ref["always_measure"]["value"] < m["lower"]
    assert ref["macro"]["value"] <= ref["clairvoyant"]["macro"] + 1e-9
    assert m["lower"] == pytest.approx(m["value"])


def test_registered_ids_expose_their_tables_and_defaults() -> None:
    for task in TABULAR_TASKS:
        spec = gym.spec(task.env_id)
        assert spec.kwargs["cost_model"] == task.cost_model
        assert spec.kwargs["reward_mode"] == task.reward_mode
        env = gym.make(task.env_id)
        mdp = tables_from_env(env.unwrapped)
        assert env.observation_space.shape == (mdp.n_states + 1,)  # one-hot + flag
        assert task.name in acnomdp_envs.TASKS


def test_oracle_classes_declare_their_interface() -> None:
    from acnomdp_envs.tabular import MacroOracleAgent

    assert (OracleAgent.interface, MacroOracleAgent.interface) == ("measure", "macro")
    ref = reference_values("ACNOMDP-TrapChain-v0", cost=0.04)
    for interface in ("measure", "macro"):
        entry = ref["oracle"][interface]
        module, name = entry["agent"].split(":")
        cls = getattr(__import__(module, fromlist=[name]), name)
        env = gym.make(
            "ACNOMDP-TrapChain-v0", interface=interface, **entry["agent_kwargs"]["env_kwargs"]
        )
        agent = cls(env.observation_space, env.action_space, **entry["agent_kwargs"])
        assert agent.interface == interface and agent.action_encoding == "flat"
        got = _play(env, agent, 200, seed=3)
        exact = ref["measure"] if interface == "measure" else ref["macro"]
        assert abs(got["mean"] - exact["expected_return"]) <= 4 * got["se"] + 1e-9


def test_regret_helper() -> None:
    ref = {"measure": {"lower": 1.0, "upper": 1.2}, "macro": {"value": 0.9}}
    out = regret(0.5, ref, baseline=0.0)
    assert out["low"] == pytest.approx(0.5) and out["high"] == pytest.approx(0.7)
    assert out["normalized_low"] == pytest.approx(0.5)
    assert regret(0.9, ref, "macro")["low"] == pytest.approx(0.0)
    with pytest.raises(ValueError, match="baseline"):
        regret(0.5, ref, baseline=2.0)
    with pytest.raises(ValueError, match="interface"):
        regret(0.5, ref, "tuple")


def test_bad_inputs_name_the_parameter() -> None:
    with pytest.raises(ValueError, match="source"):
        TabularEnv("Taxi-v3")
    with pytest.raises(ValueError, match="env_id"):
        OracleAgent(gym.spaces.Box(0, 1, (3,)), gym.spaces.Discrete(4))
    with pytest.raises(ValueError, match="horizon"):
        reference_values("ACNOMDP-TrapChain-v0", horizon=-1)
    with pytest.raises(ValueError, match="discount"):
        reference_values("ACNOMDP-TrapChain-v0", discount=0.0)
    with pytest.raises(ValueError, match="time_limit"):
        reference_values("ACNOMDP-TrapChain-v0", time_limit=None)
    with pytest.raises(ValueError, match="env must be tabular"):
        reference_values("ACNOMDP-CartPole-v0")
    with pytest.raises(ValueError, match="sticky_actions"):
        reference_values("ACNOMDP-TrapChain-v0", sticky_actions=0.25)
