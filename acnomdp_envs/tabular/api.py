"""Reference values of a tabular id: what a leaderboard needs to report regret.

:func:`reference_values` makes the id with the given keyword arguments (exactly as a
track does), reads its payment rules from the wrapper's config and its tables from the
base env, and returns the solver's figures as a JSON-serialisable dict.
:func:`regret` turns an agent's mean costed return into a regret interval against the
optimum's ``[lower, upper]`` bounds.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from typing import Any

import gymnasium as gym

from acnomdp_envs.tabular.config import SolverConfig
from acnomdp_envs.tabular.evaluate import evaluate
from acnomdp_envs.tabular.mdp import TabularMDP, tables_from_env
from acnomdp_envs.tabular.solver import Solution, clairvoyant_value, solve_macro, solve_measure

#: The blind-step cap used when neither the caller nor the task gives one.
DEFAULT_HORIZON = 4
ORACLE_AGENT = "acnomdp_envs.tabular.agent:OracleAgent"
MACRO_ORACLE_AGENT = "acnomdp_envs.tabular.agent:MacroOracleAgent"


@dataclass(frozen=True)
class SolvedEnv:
    """A solved id: its tables, the solver config and one interface's solution."""

    mdp: TabularMDP
    cfg: SolverConfig
    solution: Solution
    reveal: bool


def _task_defaults(env_id: str) -> tuple[int, float]:
    """``(horizon, discount)`` of a registered tabular task (else the defaults)."""
    from acnomdp_envs.tabular.tasks import TABULAR_TASKS

    for task in TABULAR_TASKS:
        if task.env_id == env_id:
            return task.horizon, task.discount
    return DEFAULT_HORIZON, 1.0


def solver_config(
    env_id: str, horizon: int | None = None, discount: float | None = None, **env_kwargs: Any
) -> tuple[TabularMDP, SolverConfig]:
    """The tables and :class:`SolverConfig` of ``gym.make(env_id, **env_kwargs)``.

    Example:
        >>> import acnomdp_envs
        >>> mdp, cfg = solver_config("ACNOMDP-FrozenLake4x4-v0", cost=0.02)
        >>> mdp.n_states, cfg.cost, cfg.cost_model, cfg.time_limit
        (16, 0.02, 'penalty', 100)
    """
    env_kwargs.pop("interface", None)
    env = gym.make(env_id, **env_kwargs)
    try:
        config = env.get_wrapper_attr("config")
        mdp = tables_from_env(env.unwrapped)
    finally:
        env.close()
    sticky = float(getattr(config, "sticky_actions", 0.0))
    if sticky:
        raise ValueError(
            f"sticky_actions must be 0 for the exact solver (it models the tables' own "
            f"dynamics only); got {sticky!r}"
        )
    task_h, task_g = _task_defaults(env_id)
    cfg = SolverConfig(
        cost=config.cost,
        cost_model=config.cost_model,
        reward_mode=config.reward_mode,
        discount=task_g if discount is None else discount,
        time_limit=config.time_limit,
        horizon=task_h if horizon is None else horizon,
        max_repeat=config.max_repeat,
    )
    return mdp, cfg


_CACHE: dict[str, SolvedEnv] = {}


def solve_env(
    env_id: str,
    interface: str = "measure",
    horizon: int | None = None,
    discount: float | None = None,
    **env_kwargs: Any,
) -> SolvedEnv:
    """Solve one interface of ``gym.make(env_id, **env_kwargs)`` (cached per arguments).

    The measure interface's solution is the capped problem's (the lower bound's policy).
    """
    if interface not in ("measure", "macro"):
        raise ValueError(f"interface must be 'measure' or 'macro'; got {interface!r}")
    key = json.dumps([env_id, interface, horizon, discount, env_kwargs], sort_keys=True)
    if key not in _CACHE:
        mdp, cfg = solver_config(env_id, horizon, discount, **env_kwargs)
        sol = solve_measure(mdp, cfg) if interface == "measure" else solve_macro(mdp, cfg)
        _CACHE[key] = SolvedEnv(mdp, cfg, sol, cfg.unmeasured_rule.reveals)
    return _CACHE[key]


def _stats(mdp: TabularMDP, cfg: SolverConfig, sol: Solution) -> dict[str, float]:
    stats = evaluate(mdp, cfg, sol.policy)
    return {
        "value": sol.value,
        "expected_return": stats["return"],
        "measurement_rate": stats["measurement_rate"],
        "goal_rate": stats["goal"],
        "env_steps": stats["env_steps"],
        "solve_s": sol.solve_s,
        "nbytes": float(sol.nbytes),
    }


def reference_values(
    env_id: str, horizon: int | None = None, discount: float | None = None, **env_kwargs: Any
) -> dict[str, Any]:
    """The solver's figures for ``gym.make(env_id, **env_kwargs)``.

    Returns a JSON-serialisable dict: the settings (``cost``, ``cost_model``,
    ``reward_mode``, ``time_limit``, ``discount``, ``horizon``, ``max_repeat``) and

    * ``measure``: ``lower`` (the optimum with blind runs capped at ``horizon``, played
      by the oracle), ``upper`` (an upper bound on the uncapped optimum), ``gap``
      (``(upper - lower) / |upper|``), and the oracle's exact ``measurement_rate``,
      ``goal_rate``, ``env_steps``, ``solve_s``;
    * ``macro``: the exact optimum with ``K = max_repeat`` and the same statistics;
    * ``always_measure``: the optimum when every step is measured;
    * ``clairvoyant``: per interface, the optimum when the state is free every step;
    * ``oracle``: per interface, the ``agent`` name and ``agent_kwargs`` that play the
      optimal policy (``OracleAgent`` declares the measure interface,
      ``MacroOracleAgent`` the macro one).

    With ``discount=1`` (the tasks' default) every value is an expected costed return,
    the leaderboard's score. Example:

        >>> import acnomdp_envs
        >>> ref = reference_values("ACNOMDP-FrozenLake4x4-v0")
        >>> ref["measure"]["lower"] <= ref["measure"]["upper"] <= ref["clairvoyant"]["measure"]
        True
        >>> ref["always_measure"]["value"] <= ref["measure"]["lower"]
        True
    """
    env_kwargs.pop("interface", None)
    mdp, cfg = solver_config(env_id, horizon, discount, **env_kwargs)
    start = time.perf_counter()
    lower = solve_measure(mdp, cfg, "lower")
    upper = solve_measure(mdp, cfg, "upper")
    macro = solve_macro(mdp, cfg)
    always = solve_measure(mdp, cfg.with_changes(horizon=0), "lower")
    measure = _stats(mdp, cfg, lower)
    measure.update(
        lower=lower.value,
        upper=upper.value,
        gap=(upper.value - lower.value) / abs(upper.value) if upper.value else 0.0,
        nodes=float(lower.policy.tree.n_nodes),  # type: ignore[union-attr]
    )
    agent_kwargs = {"env_id": env_id, "env_kwargs": env_kwargs, "horizon": cfg.horizon}
    return {
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "cost": cfg.cost,
        "cost_model": cfg.cost_model,
        "reward_mode": cfg.reward_mode,
        "time_limit": cfg.time_limit,
        "discount": cfg.discount,
        "horizon": cfg.horizon,
        "max_repeat": cfg.max_repeat,
        "measure": measure,
        "macro": _stats(mdp, cfg, macro),
        "always_measure": _stats(mdp, cfg.with_changes(horizon=0), always),
        "clairvoyant": {
            "measure": clairvoyant_value(mdp, cfg, "measure"),
            "macro": clairvoyant_value(mdp, cfg, "macro"),
        },
        "oracle": {
            "measure": {"agent": ORACLE_AGENT, "agent_kwargs": agent_kwargs},
            "macro": {"agent": MACRO_ORACLE_AGENT, "agent_kwargs": agent_kwargs},
        },
        "total_solve_s": time.perf_counter() - start,
    }


def regret(
    score: float,
    reference: dict[str, Any],
    interface: str = "measure",
    baseline: float | None = None,
) -> dict[str, float]:
    """An agent's regret interval from its mean costed return ``score``.

    ``low``/``high`` bound the regret against the true optimum of ``interface``
    (measure: ``[lower - score, upper - score]``; macro: exact). With ``baseline`` (a
    no-training reference's score), ``normalized_low``/``normalized_high`` divide them
    by ``optimum - baseline`` (1: no better than the baseline; 0: optimal).

    Example:
        >>> ref = {"measure": {"lower": 0.5, "upper": 0.51}}
        >>> round(regret(0.4, ref, baseline=0.3)["normalized_low"], 6)
        0.5
    """
    if interface == "measure":
        lo, hi = reference["measure"]["lower"], reference["measure"]["upper"]
    elif interface == "macro":
        lo = hi = reference["macro"]["value"]
    else:
        raise ValueError(f"interface must be 'measure' or 'macro'; got {interface!r}")
    out = {"low": lo - score, "high": hi - score}
    if baseline is not None:
        if lo - baseline <= 0:
            raise ValueError(f"baseline must be below the optimum {lo}; got {baseline!r}")
        out["normalized_low"] = (lo - score) / (lo - baseline)
        out["normalized_high"] = (hi - score) / (hi - baseline)
    return out
