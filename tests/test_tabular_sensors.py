"""The exact solver with sensors against brute force, today's solver and its errors.

Random 2-3 state MDPs (both termination styles), withhold / reveal / defer, bonus and
penalty, an exact sensor and a noisy one (a random confusion matrix; revealing the
reward or not), T = 3, gamma 1 and 0.9, H = 1..3: the capped optimum equals an
independent expectimax over observation histories (reading, reward paid) with the same
cap, ``lower <= uncapped <= upper`` with equality when ``H >= T``, the exact forward
evaluation reproduces each value; likewise for the macro interface (K = 2). One exact
sensor priced ``cost`` reproduces today's solver on the registered tabular ids.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import acnomdp_envs  # noqa: F401  (registers the ids)
from acnomdp_envs.rules.sensors import Confusion, Gaussian, Sensor
from acnomdp_envs.tabular import (
    SolverConfig,
    TabularMDP,
    evaluate,
    reference_values,
    solve_macro,
    solve_measure,
    solver_config,
)
from acnomdp_envs.tabular.sensor_evaluate import evaluate_sensors
from acnomdp_envs.tabular.sensor_macro import solve_macro_sensors
from acnomdp_envs.tabular.sensor_solver import clairvoyant_sensors_value, solve_measure_sensors
from acnomdp_envs.tabular.sensors import sensor_tables
from tests.tabular_brute_force import random_mdp, sensor_macro_optimum, sensor_measure_optimum

TOL = 1e-9
MODES = ("withhold", "reveal", "defer")
MODELS = (("penalty", 0.3), ("bonus", 0.3))


def _confusion(rng: np.random.Generator, n: int) -> np.ndarray:
    """A random row-stochastic matrix with some zeros (3 decimals, rows exact)."""
    matrix = np.round(rng.dirichlet(np.full(n, 0.7), size=n), 3)
    matrix[:, -1] = 1.0 - matrix[:, :-1].sum(axis=1)
    return np.clip(matrix, 0.0, 1.0)


def _case(seed: int, mode: str) -> tuple[dict, list[float], TabularMDP, np.ndarray, bool]:  # type: ignore[type-arg]
    rng = np.random.default_rng(seed)
    n = 2 + seed % 2
    P = random_mdp(rng, n, 2, "state" if seed % 2 else "transition")
    initial = rng.dirichlet(np.ones(n)).tolist()
    # defer: a noisy sensor must keep the reward held (the solver refuses otherwise)
    reveals = mode != "defer" and bool(seed % 3)
    return P, initial, TabularMDP.from_transitions(P, initial), _confusion(rng, n), reveals


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize(("model", "cost"), MODELS)
def test_sensor_solver_equals_brute_force(seed: int, mode: str, model: str, cost: float) -> None:
    P, initial, mdp, matrix, reveals = _case(seed, mode)
    sensors = (
        Sensor("exact", 0.3),
        Sensor("noisy", 0.1, Confusion(matrix.tolist()), reveals_reward=reveals),
    )
    specs = [
        {"price": 0.3, "matrix": None, "reveals": True},
        {"price": 0.1, "matrix": matrix, "reveals": reveals},
    ]
    T = 3
    base = {
        "cost": cost,
        "cost_model": model,
        "reward_mode": mode,
        "discount": 1.0 if seed % 2 else 0.9,
        "time_limit": T,
        "max_repeat": 2,
    }
    uncapped = sensor_measure_optimum(P, initial, base, specs, None)
    free = SolverConfig(sensors=sensors, **base)  # type: ignore[arg-type]
    assert clairvoyant_sensors_value(mdp, free) >= uncapped - TOL
    macro_uncapped = (
        None if mode == "defer" else sensor_macro_optimum(P, initial, base, specs, None)
    )
    for H in (1, 2, 3):
        cfg = SolverConfig(horizon=H, macro_horizon=H, sensors=sensors, **base)  # type: ignore[arg-type]
        lower = solve_measure_sensors(mdp, cfg, "lower")
        upper = solve_measure_sensors(mdp, cfg, "upper")
        assert lower.value == pytest.approx(
            sensor_measure_optimum(P, initial, base, specs, H), abs=TOL
        )
        assert lower.value <= uncapped + TOL <= upper.value + 2 * TOL
        if H >= T:  # no run of non-exact steps can be longer: the cap does not bind
            assert upper.value == pytest.approx(uncapped, abs=TOL)
        stats = evaluate_sensors(mdp, cfg, lower.policy)  # type: ignore[arg-type]
        assert stats["value"] == pytest.approx(lower.value, abs=TOL)
        assert stats["measurements"] == pytest.approx(
            stats["readings/exact"] + stats["readings/noisy"]
        )
        if macro_uncapped is None:
            continue
        m_lower = solve_macro_sensors(mdp, cfg, "lower")
        m_upper = solve_macro_sensors(mdp, cfg, "upper")
        assert m_lower.value == pytest.approx(
            sensor_macro_optimum(P, initial, base, specs, H), abs=TOL
        )
        assert m_lower.value <= macro_uncapped + TOL <= m_upper.value + 2 * TOL
        m_stats = evaluate_sensors(mdp, cfg, m_lower.policy)  # type: ignore[arg-type]
        assert m_stats["value"] == pytest.approx(m_lower.value, abs=TOL)


def test_the_noisy_sensor_is_worth_something_in_the_brute_force_cases() -> None:
    """The cases above are not vacuous: in some the noisy sensor is read and raises the
    optimum above the exact sensor's alone."""
    gains, reads = [], []
    for seed in range(6):
        _, _, mdp, matrix, _ = _case(seed, "withhold")
        cfg = SolverConfig(0.3, "penalty", time_limit=3, horizon=3)
        exact = (Sensor("exact", 0.3),)
        both = (*exact, Sensor("noisy", 0.1, Confusion(matrix.tolist())))
        alone = solve_measure_sensors(mdp, cfg.with_changes(sensors=exact)).value
        sol = solve_measure_sensors(mdp, cfg.with_changes(sensors=both))
        gains.append(sol.value - alone)
        reads.append(
            evaluate_sensors(mdp, cfg.with_changes(sensors=both), sol.policy)["readings/noisy"]
        )  # type: ignore[arg-type]
    assert min(gains) >= -TOL
    assert sum(g > 1e-6 for g in gains) >= 2 and sum(r > 0.1 for r in reads) >= 2


@pytest.mark.parametrize(
    ("env_id", "horizon"),
    [("ACNOMDP-FrozenLake4x4-v0", 2), ("ACNOMDP-TrapChain-v0", 6), ("ACNOMDP-CliffWalking-v0", 1)],
)
@pytest.mark.parametrize("mode", MODES)
def test_one_exact_sensor_is_todays_solver(env_id: str, horizon: int, mode: str) -> None:
    """The general code with one exact sensor priced ``cost`` gives today's figures."""
    for model in ("penalty", "bonus"):
        mdp, cfg = solver_config(env_id, horizon=horizon, reward_mode=mode, cost_model=model)
        one = cfg.with_changes(sensors=(Sensor("exact", cfg.cost),))
        for bound in ("lower", "upper"):
            today = solve_measure(mdp, cfg, bound)  # type: ignore[arg-type]
            general = solve_measure_sensors(mdp, one, bound)  # type: ignore[arg-type]
            assert general.value == pytest.approx(today.value, abs=1e-12)
        general_stats = evaluate_sensors(mdp, one, solve_measure_sensors(mdp, one).policy)  # type: ignore[arg-type]
        today_lower = evaluate(mdp, cfg, solve_measure(mdp, cfg).policy)
        for key in ("value", "return", "env_steps", "measurements", "goal"):
            assert general_stats[key] == pytest.approx(today_lower[key], abs=1e-9), key
        assert general_stats["readings/exact"] == pytest.approx(today_lower["measurements"])
        for bound in ("lower", "upper"):
            macro = solve_macro_sensors(mdp, one, bound)  # type: ignore[arg-type]
            assert macro.value == pytest.approx(solve_macro(mdp, cfg).value, abs=1e-12)


def test_reference_values_with_one_exact_sensor_at_the_cost_are_todays() -> None:
    env_id = "ACNOMDP-FrozenLake4x4-v0"
    today = reference_values(env_id, horizon=2)
    cost = today["cost"]
    ref = reference_values(env_id, horizon=2, sensors=[Sensor("eye", cost)])
    for key in ("measure", "macro", "always_measure"):
        for stat, value in today[key].items():
            if stat not in ("solve_s", "nbytes"):
                assert ref[key][stat] == value, (key, stat)
        n = today[key]["measurement_rate"] * today[key]["env_steps"]
        assert ref[key]["readings"] == {"eye": n}
        assert ref[key]["price_paid"] == {"eye": n * cost}
    assert ref["clairvoyant"] == today["clairvoyant"]
    assert ref["sensors"] == [
        {"name": "eye", "price": cost, "noise": "exact", "reveals_reward": True}
    ]


def test_reference_values_with_a_cheap_noisy_sensor() -> None:
    """FrozenLake 4x4 with a dear exact sensor and a cheap one that confuses a cell with
    its row neighbours: the bounds bracket, a mixed policy reads both, and a cheaper
    reading can only help (the exact sensor alone is a special case)."""
    env_id = "ACNOMDP-FrozenLake4x4-v0"
    n = 16
    matrix = np.zeros((n, n))
    for s in range(n):
        row, col = divmod(s, 4)
        near = [s] + [row * 4 + c for c in (col - 1, col + 1) if 0 <= c < 4]
        matrix[s, near] = 0.2
        matrix[s, s] += 1.0 - 0.2 * len(near)
    sensors = [Sensor("exact", 0.02), Sensor("blurry", 0.002, Confusion(matrix.tolist()))]
    ref = reference_values(env_id, horizon=2, sensors=sensors)
    m = ref["measure"]
    assert m["lower"] <= m["upper"]
    assert m["readings"]["exact"] > 0 and m["readings"]["blurry"] > 0
    assert m["price_paid"]["blurry"] == pytest.approx(0.002 * m["readings"]["blurry"])
    alone = reference_values(env_id, horizon=2, sensors=sensors[:1])
    assert m["lower"] > alone["measure"]["lower"] + 1e-6
    assert ref["macro"]["lower"] <= ref["macro"]["upper"]
    assert ref["always_measure"]["value"] <= m["lower"]
    assert m["upper"] <= ref["clairvoyant"]["measure"]


# ----------------------------------------------------------------- properties
@st.composite
def small_cases(draw: st.DrawFn) -> tuple[TabularMDP, np.ndarray, str]:
    seed = draw(st.integers(0, 10_000))
    rng = np.random.default_rng(seed)
    n = draw(st.integers(2, 3))
    P = random_mdp(rng, n, 2, draw(st.sampled_from(["state", "transition"])))
    mdp = TabularMDP.from_transitions(P, rng.dirichlet(np.ones(n)).tolist())
    return mdp, _confusion(rng, n), draw(st.sampled_from(["withhold", "reveal"]))


@settings(max_examples=25, deadline=None)
@given(case=small_cases(), price=st.floats(0.0, 0.5))
def test_identity_confusion_is_exact_and_a_garbled_sensor_is_worth_less(
    case: tuple[TabularMDP, np.ndarray, str], price: float
) -> None:
    """With H >= T (the exact optimum): an identity confusion matrix is worth what an
    exact sensor is; garbling a sensor's readings (``M @ G``) never raises the optimum;
    adding a sensor never lowers it."""
    mdp, matrix, mode = case
    n = mdp.n_states
    cfg = SolverConfig(0.0, "penalty", mode, time_limit=2, horizon=2)  # type: ignore[arg-type]

    def value(*sensors: Sensor) -> float:
        return solve_measure_sensors(mdp, cfg.with_changes(sensors=sensors)).value

    exact = Sensor("exact", price)
    identity = Sensor("exact", price, Confusion(np.eye(n).tolist()))
    assert value(identity) == pytest.approx(value(exact), abs=TOL)
    garble = np.full((n, n), 1.0 / n) * 0.5 + np.eye(n) * 0.5
    noisy = Sensor("noisy", price / 2, Confusion(matrix.tolist()))
    garbled = Sensor("noisy", price / 2, Confusion((matrix @ garble).tolist()))
    assert value(garbled) <= value(noisy) + TOL
    assert value(exact, noisy) >= max(value(exact), value(noisy)) - TOL


# ----------------------------------------------------------------- bad input
def _tiny() -> TabularMDP:
    return TabularMDP.from_transitions([[[(1.0, 1, 0.0, False)]]] * 2, [1.0, 0.0])


@pytest.mark.parametrize(
    ("sensors", "mode", "match"),
    [
        ([Sensor("big", 0.1, Confusion(np.eye(3).tolist()))], "withhold", "'big'.*3x3.*Discrete"),
        (
            [Sensor("gauss", 0.1, Gaussian(0.5))],
            "withhold",
            "'gauss'.*must be Exact\\(\\) or a Confusion",
        ),
        ([Sensor("f", 0.1, features=(1,))], "withhold", "'f'.*feature 1"),
        (
            [Sensor("e", 0.1), Sensor("n", 0.05, Confusion(((0.9, 0.1), (0.1, 0.9))))],
            "defer",
            "'n'.*reveals_reward=False",
        ),
        ([Sensor("e", 0.1, reveals_reward=False)], "defer", "'e'.*reveals_reward=True"),
    ],
)
def test_bad_sensors_are_named(sensors: list[Sensor], mode: str, match: str) -> None:
    cfg = SolverConfig(0.1, "bonus", mode, time_limit=3, sensors=tuple(sensors))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=match):
        sensor_tables(_tiny(), cfg)


def test_bad_sensor_settings_are_named() -> None:
    with pytest.raises(ValueError, match="sensor 'x': price must be >= 0"):
        SolverConfig(0.1, "penalty", time_limit=3, sensors=(Sensor("x", -0.1),))
    with pytest.raises(ValueError, match="sensors must list at least one"):
        SolverConfig(0.1, time_limit=3, sensors=())
    with pytest.raises(ValueError, match="distinct names"):
        SolverConfig(0.1, time_limit=3, sensors=(Sensor("a", 0.1), Sensor("a", 0.2)))
    with pytest.raises(ValueError, match="macro_horizon"):
        SolverConfig(0.1, time_limit=3, macro_horizon=-1)
    noisy_only = (Sensor("n", 0.05, Confusion(((0.9, 0.1), (0.1, 0.9)))),)
    cfg = SolverConfig(0.1, time_limit=3, horizon=1, sensors=noisy_only)
    with pytest.raises(ValueError, match="must include an exact sensor"):
        solve_measure_sensors(_tiny(), cfg)
    assert solve_measure_sensors(_tiny(), cfg, "upper").value >= 0.0  # the bound is fine
    assert solve_measure_sensors(_tiny(), cfg.with_changes(horizon=3)).value >= 0.0
    hiding = Sensor("n", 0.05, Confusion(((0.9, 0.1), (0.1, 0.9))), reveals_reward=False)
    defer = SolverConfig(0.1, "bonus", "defer", time_limit=3, sensors=(Sensor("e", 0.1), hiding))
    assert solve_measure_sensors(_tiny(), defer).value > 0.0  # the measure solver takes it
    with pytest.raises(ValueError, match="macro solver needs every sensor exact"):
        solve_macro_sensors(_tiny(), defer)
    with pytest.raises(ValueError, match="sensor 'x': the Confusion matrix is 1x1"):
        solver_config("ACNOMDP-FrozenLake4x4-v0", sensors=[Sensor("x", 0.1, Confusion(((1.0,),)))])


# ----------------------------------------------------------------- the probe script
def test_probe_script_figures_are_consistent() -> None:
    """``scripts/probe_tabular_sensors.py``: its no-training reference equals the solver
    on the uniform-control MDP, and one setting's figures are ordered as they must be."""
    from types import SimpleNamespace

    from tests.utils import load_script

    probe = load_script("probe_tabular_sensors")
    mdp, cfg = solver_config(probe.ENV_ID)
    assert cfg.time_limit is not None
    uniform = TabularMDP(
        **{
            **mdp.__dict__,
            "n_actions": 1,
            "act": np.zeros_like(mdp.act),
            "prob": mdp.prob / mdp.n_actions,
        }
    )
    free = SolverConfig(0.0, "penalty", time_limit=cfg.time_limit, horizon=0)
    assert probe.random_control_value(mdp, cfg.time_limit) == pytest.approx(
        solve_measure(uniform, free).value, abs=1e-12
    )
    matrix = probe.blurry_matrix("grid", 0.4)
    assert np.allclose(matrix.sum(axis=1), 1.0) and matrix[5, 5] == pytest.approx(0.6)
    with pytest.raises(ValueError, match="kind"):
        probe.blurry_matrix("ring", 0.1)
    row = probe.probe("pair", 0.2, 0.02, 0.002, SimpleNamespace(horizon=1, exact_horizon=2))
    assert row["always_exact"] <= row["exact_lower"] <= row["exact_upper"]
    assert row["exact_lower"] <= row["mixed_lower"] <= row["mixed_upper"]
    assert row["readings_exact"] > 0 and row["readings_blurry"] > 0
    assert row["passes"] == (row["margin_share"] >= probe.PASS_SHARE)


# ----------------------------------------------------------------- end to end
@pytest.mark.parametrize(
    ("reward_mode", "cost_model", "reveals"),
    [("withhold", "penalty", True), ("reveal", "bonus", False)],
)
def test_the_solved_policy_through_the_wrappers_earns_the_exact_value(
    reward_mode: str, cost_model: str, reveals: bool
) -> None:
    """``gym.make(..., sensors=...)`` (the wrapper's noise, payments and observations)
    played by the solver's policy: the mean costed return and the readings per sensor
    match the exact figures (4 standard errors)."""
    import gymnasium as gym

    from acnomdp_envs.tabular.sensor_agent import SensorOracleAgent

    env_id = "ACNOMDP-TrapChain-v0"
    near = np.eye(10) * 0.6 + np.eye(10, k=1) * 0.2 + np.eye(10, k=-1) * 0.2
    near[0, 0] = near[-1, -1] = 0.8
    sensors = [
        Sensor("exact", 0.05),
        Sensor("blurry", 0.01, Confusion(near.tolist()), reveals_reward=reveals),
    ]
    kwargs = {"reward_mode": reward_mode, "cost_model": cost_model, "cost": 0.05}
    mdp, cfg = solver_config(env_id, horizon=2, sensors=sensors, **kwargs)
    solution = solve_measure_sensors(mdp, cfg)
    stats = evaluate_sensors(mdp, cfg, solution.policy)  # type: ignore[arg-type]
    assert stats["readings/blurry"] > 0.5  # the noisy sensor is used
    env = gym.make(env_id, sensors=sensors, **kwargs)
    agent = SensorOracleAgent(solution)
    returns, blurry = [], []
    for seed in range(800):
        obs, info = env.reset(seed=seed)
        agent.reset(seed)
        total, reads, done = 0.0, 0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(agent.act(obs))
            agent.observe(float(reward), terminated, truncated, info)
            total += float(reward)
            reads += info.get("sensor") == "blurry"
            done = terminated or truncated
        returns.append(total)
        blurry.append(reads)
    se = np.std(returns, ddof=1) / np.sqrt(len(returns))
    assert abs(np.mean(returns) - solution.value) <= 4 * se + 1e-9
    se_reads = np.std(blurry, ddof=1) / np.sqrt(len(blurry))
    assert abs(np.mean(blurry) - stats["readings/blurry"]) <= 4 * se_reads + 1e-9


def test_reference_values_name_an_oracle_that_plays_the_same_policy() -> None:
    """The ``oracle`` entry is JSON and builds (by the agent protocol's kwargs) an agent
    playing exactly the solved lower policy."""
    import json

    import gymnasium as gym

    from acnomdp_envs.tabular.sensor_agent import SensorOracleAgent

    env_id = "ACNOMDP-TrapChain-v0"
    sensors = [Sensor("exact", 0.05), Sensor("cheap", 0.02, reveals_reward=False)]
    ref = json.loads(json.dumps(reference_values(env_id, horizon=2, sensors=sensors)))
    oracle = ref["oracle"]["measure"]
    assert oracle["agent"] == "acnomdp_envs.tabular.sensor_agent:SensorOracleAgent"
    env = gym.make(env_id, **oracle["agent_kwargs"]["env_kwargs"])
    agent = SensorOracleAgent(env.observation_space, env.action_space, **oracle["agent_kwargs"])
    mdp, cfg = solver_config(env_id, horizon=2, sensors=sensors)
    solved = solve_measure_sensors(mdp, cfg)
    assert np.array_equal(agent.policy.action, solved.policy.action)  # type: ignore[union-attr]
    assert ref["measure"]["lower"] == solved.value
