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
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym

from acnomdp_envs.rules.sensors import Exact, Sensor
from acnomdp_envs.tabular.config import SolverConfig
from acnomdp_envs.tabular.evaluate import evaluate
from acnomdp_envs.tabular.mdp import TabularMDP, tables_from_env
from acnomdp_envs.tabular.sensor_evaluate import evaluate_sensors
from acnomdp_envs.tabular.sensor_macro import solve_macro_sensors
from acnomdp_envs.tabular.sensor_solver import clairvoyant_sensors_value, solve_measure_sensors
from acnomdp_envs.tabular.sensors import sensor_tables
from acnomdp_envs.tabular.solver import Solution, clairvoyant_value, solve_macro, solve_measure

#: The blind-step cap used when neither the caller nor the task gives one.
DEFAULT_HORIZON = 4
ORACLE_AGENT = "acnomdp_envs.tabular.agent:OracleAgent"
MACRO_ORACLE_AGENT = "acnomdp_envs.tabular.agent:MacroOracleAgent"
SENSOR_ORACLE_AGENT = "acnomdp_envs.tabular.sensor_agent:SensorOracleAgent"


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
    env_id: str,
    horizon: int | None = None,
    discount: float | None = None,
    sensors: Sequence[Sensor] | None = None,
    macro_horizon: int = 1,
    **env_kwargs: Any,
) -> tuple[TabularMDP, SolverConfig]:
    """The tables and :class:`SolverConfig` of ``gym.make(env_id, **env_kwargs)``.

    ``sensors`` (a list of :class:`~acnomdp_envs.rules.sensors.Sensor`, ``Exact`` or a
    ``Confusion`` over the states) are passed to ``gym.make`` (so the figures are those
    of the env made with them; ``env_kwargs["sensors"]`` works too) and checked against
    the tables, so a bad list fails at once with the sensor's name; ``macro_horizon``
    caps the macro interface's consecutive noisy decisions.

    Example:
        >>> import acnomdp_envs
        >>> mdp, cfg = solver_config("ACNOMDP-FrozenLake4x4-v0", cost=0.02)
        >>> mdp.n_states, cfg.cost, cfg.cost_model, cfg.time_limit
        (16, 0.02, 'penalty', 100)
        >>> from acnomdp_envs.rules.sensors import Confusion, Sensor
        >>> blur = Sensor("x", 0.1, Confusion(((1.0,),)))
        >>> solver_config("ACNOMDP-TrapChain-v0", sensors=[blur])  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        ValueError: sensor 'x': the Confusion matrix is 1x1, but the observation ...
    """
    env_kwargs.pop("interface", None)
    make_kwargs = env_kwargs if sensors is None else {**env_kwargs, "sensors": list(sensors)}
    env = gym.make(env_id, **make_kwargs)
    try:
        config = env.get_wrapper_attr("config")
        mdp = tables_from_env(env.unwrapped)
    finally:
        env.close()
    if sensors is None:  # the env's own (a track's env_kwargs may name them)
        sensors = getattr(config, "sensors", None)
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
        sensors=None if sensors is None else tuple(sensors),
        macro_horizon=macro_horizon,
    )
    if cfg.sensors is not None:
        sensor_tables(mdp, cfg)  # the named errors, before any solve
    return mdp, cfg


def _plain(cfg: SolverConfig) -> bool:
    """One exact sensor of the state, revealing the reward, priced ``cost``: today's."""
    if cfg.sensors is None or len(cfg.sensors) != 1:
        return False
    sensor = cfg.sensors[0]
    return (
        isinstance(sensor.noise, Exact)
        and sensor.reveals_reward
        and sensor.features in (None, (0,))
        and sensor.price == cfg.cost
    )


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
    env_id: str,
    horizon: int | None = None,
    discount: float | None = None,
    sensors: Sequence[Sensor] | None = None,
    macro_horizon: int = 1,
    **env_kwargs: Any,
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

    With ``sensors`` (see :func:`reference_values_with_sensors`) the figures are the
    sensors' problem's; one exact sensor priced at the id's ``cost`` gives exactly the
    figures above, plus the per-sensor ``sensors`` block.
    """
    env_kwargs.pop("interface", None)
    mdp, cfg = solver_config(env_id, horizon, discount, sensors, macro_horizon, **env_kwargs)
    if cfg.sensors is not None and not _plain(cfg):
        return reference_values_with_sensors(mdp, cfg, env_id, env_kwargs)
    plain = cfg.sensors
    cfg = cfg.with_changes(sensors=None)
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
    out = {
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
    if plain is not None:  # one exact sensor: its readings are the measurements
        sensor = plain[0]
        out["sensors"] = _describe(plain)
        for key in ("measure", "macro", "always_measure"):
            n = out[key]["measurement_rate"] * out[key]["env_steps"]  # type: ignore[index]
            out[key]["readings"] = {sensor.name: n}  # type: ignore[index]
            out[key]["price_paid"] = {sensor.name: n * sensor.price}  # type: ignore[index]
    return out


def _describe(sensors: Sequence[Sensor]) -> list[dict[str, Any]]:
    return [
        {
            "name": s.name,
            "price": s.price,
            "noise": s.noise.kind,
            "reveals_reward": s.reveals_reward,
        }
        for s in sensors
    ]


def _sensor_stats(mdp: TabularMDP, cfg: SolverConfig, sol: Solution) -> dict[str, Any]:
    stats = evaluate_sensors(mdp, cfg, sol.policy)  # type: ignore[arg-type]
    names = [s.name for s in cfg.sensors or ()]
    return {
        "value": sol.value,
        "expected_return": stats["return"],
        "measurement_rate": stats["measurement_rate"],
        "goal_rate": stats["goal"],
        "env_steps": stats["env_steps"],
        "readings": {n: stats[f"readings/{n}"] for n in names},
        "price_paid": {n: stats[f"price_paid/{n}"] for n in names},
        "solve_s": sol.solve_s,
        "nbytes": float(sol.nbytes),
    }


def _gap(lower: float, upper: float) -> float:
    return (upper - lower) / abs(upper) if upper else 0.0


def reference_values_with_sensors(
    mdp: TabularMDP, cfg: SolverConfig, env_id: str = "", env_kwargs: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The solver's figures with ``cfg.sensors`` (JSON-serialisable).

    * ``measure``: ``lower`` / ``upper`` / ``gap`` of the measure interface (cap
      ``horizon`` on consecutive non-exact steps) and the lower policy's exact
      statistics, with ``readings`` and ``price_paid`` per sensor (expected per episode);
    * ``macro``: the same for the macro interface (cap ``macro_horizon`` on consecutive
      noisy decisions; ``value`` is its ``lower``; with exact sensors only both are the
      exact semi-MDP optimum);
    * ``always_measure`` (with an exact sensor): the optimum reading every step exactly;
    * ``sensors``: each sensor's name, price, noise kind and ``reveals_reward``;
    * ``clairvoyant.measure``: the optimum when the state is free every step (each
      step still chooses and pays a choice);
    * ``oracle.measure``: the agent that plays the measure lower policy
      (:class:`~acnomdp_envs.tabular.sensor_agent.SensorOracleAgent`) and its kwargs.

    No macro oracle and no macro clairvoyant bound yet with sensors.

    Example:
        >>> import acnomdp_envs
        >>> from acnomdp_envs.rules.sensors import Sensor
        >>> mdp, cfg = solver_config(
        ...     "ACNOMDP-TrapChain-v0", horizon=2,
        ...     sensors=[Sensor("dear", 0.05), Sensor("cheap", 0.02, reveals_reward=False)],
        ... )
        >>> ref = reference_values_with_sensors(mdp, cfg)
        >>> ref["measure"]["lower"] <= ref["measure"]["upper"]
        True
        >>> ref["measure"]["readings"]["dear"]  # the goal's step ends the episode: always paid
        0.0
    """
    start = time.perf_counter()
    st = sensor_tables(mdp, cfg)
    lower = solve_measure_sensors(mdp, cfg, "lower")
    upper = solve_measure_sensors(mdp, cfg, "upper")
    macro_lower = solve_macro_sensors(mdp, cfg, "lower")
    macro_upper = solve_macro_sensors(mdp, cfg, "upper")
    measure = _sensor_stats(mdp, cfg, lower)
    measure.update(
        lower=lower.value,
        upper=upper.value,
        gap=_gap(lower.value, upper.value),
        nodes=float(lower.policy.tree.n_nodes),  # type: ignore[union-attr]
    )
    macro = _sensor_stats(mdp, cfg, macro_lower)
    macro.update(
        lower=macro_lower.value,
        upper=macro_upper.value,
        gap=_gap(macro_lower.value, macro_upper.value),
        nodes=float(macro_lower.policy.tree.n_nodes),  # type: ignore[union-attr]
    )
    agent_kwargs = {
        "env_id": env_id,
        "env_kwargs": {**(env_kwargs or {}), "sensors": [s.as_dict() for s in cfg.sensors or ()]},
        "horizon": cfg.horizon,
    }
    out: dict[str, Any] = {
        "env_id": env_id,
        "env_kwargs": env_kwargs or {},
        "cost_model": cfg.cost_model,
        "reward_mode": cfg.reward_mode,
        "time_limit": cfg.time_limit,
        "discount": cfg.discount,
        "horizon": cfg.horizon,
        "macro_horizon": cfg.macro_horizon,
        "max_repeat": cfg.max_repeat,
        "sensors": _describe(cfg.sensors or ()),
        "measure": measure,
        "macro": macro,
        "clairvoyant": {"measure": clairvoyant_sensors_value(mdp, cfg)},
        "oracle": {"measure": {"agent": SENSOR_ORACLE_AGENT, "agent_kwargs": agent_kwargs}},
    }
    if st.exact_choices:
        always_cfg = cfg.with_changes(horizon=0)
        always = solve_measure_sensors(mdp, always_cfg, "lower")
        out["always_measure"] = _sensor_stats(mdp, always_cfg, always)
    out["total_solve_s"] = time.perf_counter() - start
    return out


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
