"""The exact solver against brute force on tiny AC-NOMDPs, and its bad-input errors.

Random 2-3 state MDPs (both termination styles), every reward mode and cost model,
H = 1..3, short time limits, discounted and undiscounted: the capped optimum equals
the expectimax over observation histories with the same cap, and brackets the
uncapped one with the upper bound; the macro optimum equals an enumeration of every
k-step path; the clairvoyant value bounds both; the exact forward evaluation of each
optimal policy reproduces its value.
"""

from __future__ import annotations

import itertools

import gymnasium as gym
import numpy as np
import pytest

from acnomdp_envs.tabular import (
    SolverConfig,
    TabularMDP,
    clairvoyant_value,
    evaluate,
    solve_macro,
    solve_measure,
    tables_from_env,
)
from tests.tabular_brute_force import (
    enumerate_measure_policies,
    macro_optimum,
    measure_optimum,
    random_mdp,
)

MODES = ("withhold", "defer", "reveal")
MODELS = (("bonus", 0.3), ("bonus", -0.4), ("penalty", 0.3))
TOL = 1e-9


def _case(seed: int, style: str, n_states: int) -> tuple[dict, list[float], TabularMDP]:  # type: ignore[type-arg]
    rng = np.random.default_rng(seed)
    P = random_mdp(rng, n_states, 2, style)
    initial = rng.dirichlet(np.ones(n_states)).tolist()
    return P, initial, TabularMDP.from_transitions(P, initial)


@pytest.mark.parametrize("style", ["state", "transition"])
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize(("model", "cost"), MODELS)
def test_measure_and_macro_equal_brute_force(
    style: str, mode: str, model: str, cost: float
) -> None:
    seed = MODES.index(mode) * 10 + MODELS.index((model, cost)) + (100 if style == "state" else 0)
    for n_states, T, discount in ((2, 4, 1.0), (3, 3, 0.9)):
        P, initial, mdp = _case(seed + n_states, style, n_states)
        base = {
            "cost": cost,
            "cost_model": model,
            "reward_mode": mode,
            "discount": discount,
            "time_limit": T,
            "max_repeat": 3,
        }
        uncapped = measure_optimum(P, initial, base, None)
        for H in (1, 2, 3):
            cfg = SolverConfig(horizon=H, **base)  # type: ignore[arg-type]
            lower = solve_measure(mdp, cfg, "lower")
            upper = solve_measure(mdp, cfg, "upper")
            assert lower.value == pytest.approx(measure_optimum(P, initial, base, H), abs=TOL)
            assert lower.value <= uncapped + TOL <= upper.value + 2 * TOL, (
                H,
                lower.value,
                upper.value,
            )
            if H >= T:  # no blind run can be longer: the cap does not bind
                assert lower.value == pytest.approx(uncapped, abs=TOL)
            assert evaluate(mdp, cfg, lower.policy)["value"] == pytest.approx(lower.value, abs=TOL)
        cfg = SolverConfig(horizon=1, **base)  # type: ignore[arg-type]
        macro = solve_macro(mdp, cfg)
        assert macro.value == pytest.approx(macro_optimum(P, initial, base), abs=TOL)
        assert evaluate(mdp, cfg, macro.policy)["value"] == pytest.approx(macro.value, abs=TOL)
        assert clairvoyant_value(mdp, cfg, "measure") >= uncapped - TOL
        assert clairvoyant_value(mdp, cfg, "macro") >= macro.value - TOL
        always = solve_measure(mdp, cfg.with_changes(horizon=0))
        assert always.value == pytest.approx(measure_optimum(P, initial, base, 0), abs=TOL)


@pytest.mark.parametrize(("mode", "style"), list(itertools.product(MODES, ["state", "transition"])))
def test_expectimax_is_the_best_of_every_deterministic_policy(mode: str, style: str) -> None:
    """On the smallest cases the solver's value is the max over an explicit list of every
    deterministic observation-history policy (which the expectimax decomposes)."""
    P, initial, mdp = _case(7 + MODES.index(mode), style, 2)
    # (reveal branches on rewards too: its 3-step policy list is ~10x longer)
    for T, H in ((2, 1), (2, 2)) if mode == "reveal" else ((2, 1), (2, 2), (3, 1)):
        base = {
            "cost": 0.3,
            "cost_model": "penalty",
            "reward_mode": mode,
            "discount": 1.0,
            "time_limit": T,
            "max_repeat": 2,
        }
        values = enumerate_measure_policies(P, initial, base, H)
        assert len(values) > 4
        lower = solve_measure(mdp, SolverConfig(horizon=H, **base))  # type: ignore[arg-type]
        assert lower.value == pytest.approx(max(values), abs=TOL)


def test_infinite_horizon_is_the_limit_of_long_time_limits() -> None:
    P, initial, mdp = _case(3, "transition", 3)
    cfg = SolverConfig(0.2, "penalty", "defer", discount=0.8, time_limit=None, horizon=2)
    stationary = solve_measure(mdp, cfg).value
    long = solve_measure(mdp, cfg.with_changes(time_limit=200)).value
    assert stationary == pytest.approx(long, abs=1e-8)
    assert solve_macro(mdp, cfg).value == pytest.approx(
        solve_macro(mdp, cfg.with_changes(time_limit=200)).value, abs=1e-8
    )


def test_hand_figures_frozenlake_penalty() -> None:
    """Figures computed by hand: FrozenLake 4x4, c = 0.01, penalty, gamma 0.99, 100 steps."""
    mdp = tables_from_env(gym.make("FrozenLake-v1"))
    cfg = SolverConfig(0.01, "penalty", discount=0.99, time_limit=100, horizon=1)
    assert round(solve_measure(mdp, cfg).value, 3) == 0.270
    assert round(solve_measure(mdp, cfg.with_changes(horizon=0)).value, 3) == 0.202


def test_bonus_farming_is_the_predicted_optimum() -> None:
    """Bonus c = 0.05 on slippery FrozenLake: farming c blind along the top row beats
    playing; with H = T it is worth exactly c (1 - gamma^T) / (1 - gamma)."""
    mdp = tables_from_env(gym.make("FrozenLake-v1"))
    T = 5  # short: H = T makes the cap irrelevant (and the tree small)
    cfg = SolverConfig(0.05, "bonus", discount=0.99, time_limit=T, horizon=T)
    sol = solve_measure(mdp, cfg)
    assert sol.value == pytest.approx(0.05 * (1 - 0.99**T) / (1 - 0.99), rel=1e-9)
    assert evaluate(mdp, cfg, sol.policy)["goal"] == 0.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"horizon": -1}, "horizon"),
        ({"discount": 0.0}, "discount"),
        ({"discount": 1.5}, "discount"),
        ({"time_limit": None}, "time_limit"),
        ({"time_limit": 0}, "time_limit"),
        ({"cost_model": "nope"}, "cost_model"),
        ({"reward_mode": "nope"}, "reward_mode"),
        ({"cost": -1.0, "cost_model": "penalty"}, "cost"),
        ({"max_repeat": 0}, "max_repeat"),
    ],
)
def test_bad_settings_name_the_parameter(kwargs: dict, match: str) -> None:  # type: ignore[type-arg]
    settings = {"cost": 0.1, "time_limit": 10, **kwargs}
    with pytest.raises(ValueError, match=match):
        SolverConfig(**settings)


def test_env_without_tables_is_rejected() -> None:
    with pytest.raises(ValueError, match="env must be tabular"):
        tables_from_env(gym.make("CartPole-v1"))
    with pytest.raises(ValueError, match="initial"):
        TabularMDP.from_transitions({0: {0: [(1.0, 0, 0.0, True)]}}, [0.5, 0.5])
