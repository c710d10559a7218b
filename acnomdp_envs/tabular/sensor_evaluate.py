"""Exact statistics of a policy solved with sensors, per sensor: forward propagation.

:func:`evaluate_sensors` plays a
:class:`~acnomdp_envs.tabular.sensor_solver.SensorMeasurePolicy` or
:class:`~acnomdp_envs.tabular.sensor_macro.SensorMacroPolicy` against the tables
without sampling. Besides :func:`~acnomdp_envs.tabular.evaluate.evaluate`'s keys
(``value``, ``return``, ``env_steps``, ``measurements`` -- here every reading --,
``measurement_rate``, ``goal``) it returns, per sensor name, ``readings/<name>`` (the
expected readings per episode) and ``price_paid/<name>`` (those times its price).
It plays real policies: the lower bounds' (an upper bound's free reveals are not moves
of the env).
"""

from __future__ import annotations

import numpy as np

from acnomdp_envs.tabular.config import SolverConfig
from acnomdp_envs.tabular.evaluate import MAX_EVAL_STEPS, MIN_LIVE_MASS, _finish
from acnomdp_envs.tabular.mdp import TabularMDP
from acnomdp_envs.tabular.sensor_macro import SensorMacroPolicy, macro_payments
from acnomdp_envs.tabular.sensor_solver import SensorMeasurePolicy, step_payments
from acnomdp_envs.tabular.sensors import SensorTables


def _per_sensor(out: dict[str, float], st: SensorTables, readings: np.ndarray) -> None:
    for c, (name, price) in enumerate(zip(st.names, st.prices, strict=True), start=1):
        out[f"readings/{name}"] = float(readings[c])
        out[f"price_paid/{name}"] = float(readings[c]) * price
    out["measurements"] = float(readings[1:].sum())


def evaluate_sensors(
    mdp: TabularMDP, cfg: SolverConfig, policy: SensorMeasurePolicy | SensorMacroPolicy
) -> dict[str, float]:
    """The policy's exact expectations under ``cfg`` (see the module docstring).

    Example:
        >>> import gymnasium as gym
        >>> from acnomdp_envs.rules.sensors import Sensor
        >>> from acnomdp_envs.tabular.mdp import tables_from_env
        >>> from acnomdp_envs.tabular.sensor_solver import solve_measure_sensors
        >>> mdp = tables_from_env(gym.make("FrozenLake-v1"))
        >>> sensors = (Sensor("dear", 0.02), Sensor("cheap", 0.01))
        >>> cfg = SolverConfig(0.0, "penalty", time_limit=50, horizon=1, sensors=sensors)
        >>> sol = solve_measure_sensors(mdp, cfg)
        >>> stats = evaluate_sensors(mdp, cfg, sol.policy)
        >>> bool(abs(stats["value"] - sol.value) < 1e-9), stats["readings/dear"]
        (True, 0.0)
    """
    if isinstance(policy, SensorMacroPolicy):
        return _evaluate_macro(mdp, cfg, policy)
    return _evaluate_measure(mdp, cfg, policy)


def _evaluate_measure(
    mdp: TabularMDP, cfg: SolverConfig, policy: SensorMeasurePolicy
) -> dict[str, float]:
    tree, st = policy.tree, policy.sensors
    S, A, N, g = mdp.n_states, mdp.n_actions, tree.n_nodes, cfg.discount
    tab = mdp.reward_tables()
    alive = mdp.alive
    bel = tree.bel
    mass = bel.sum(axis=1)
    pays = step_payments(mdp, cfg, st, tree)
    goal = bel @ tab["goal"]
    T = cfg.time_limit if cfg.time_limit is not None else MAX_EVAL_STEPS
    w = np.zeros(N + 1)
    w[:S] = mdp.initial
    out = {"value": 0.0, "return": 0.0, "env_steps": 0.0, "goal": 0.0}
    readings = np.zeros(st.m + 1)
    col = tree.collapsed
    for t in range(T):
        live = np.flatnonzero(w[:N] > 0)
        if live.size == 0 or (cfg.time_limit is None and w[live] @ mass[live] < MIN_LIVE_MASS):
            break
        wl = w[live]
        act = policy.action[0 if policy.stationary else t, live].astype(np.int64)
        ctrl, choice = act % A, act // A
        last = cfg.time_limit is not None and t == T - 1
        pay = (pays.last if last else pays.pay)[choice, live, ctrl]
        out["value"] += g**t * float(wl @ pay)
        out["return"] += float(wl @ pay)
        out["env_steps"] += float(wl @ mass[live])
        np.add.at(readings, choice, wl * mass[live])
        out["goal"] += float(wl @ goal[live, ctrl])
        if last:
            break
        nxt = np.zeros(N + 1)
        exact = st.exact[choice]
        for a in range(A):
            sel = exact & (ctrl == a)
            if sel.any():
                nxt[:S] += (wl[sel] @ bel[live[sel]]) @ alive[a]
        for c in st.blind_choices:
            sel = choice == c
            if sel.any():
                kids = tree.child[live[sel], ctrl[sel]][:, tree.branch_choice == c]
                nxt += np.bincount(kids.ravel(), np.repeat(wl[sel], kids.shape[1]), minlength=N + 1)
        if col["node"].size:  # noisy readings that left no doubt: to their state
            chosen = np.full(N, -1, np.int64)
            chosen[live] = act
            hit = chosen[col["node"]] == col["control"] + A * col["choice"]
            nxt[:S] += np.bincount(col["state"][hit], w[col["node"][hit]] * col["mass"][hit], S)
        nxt[N] = 0.0
        w = nxt
    _per_sensor(out, st, readings)
    return _finish(out)


def _evaluate_macro(
    mdp: TabularMDP, cfg: SolverConfig, policy: SensorMacroPolicy
) -> dict[str, float]:
    tree, st = policy.tree, policy.sensors
    S, N, g = mdp.n_states, tree.n_nodes, cfg.discount
    tab = mdp.reward_tables()
    pay, pay_end, reach = macro_payments(mdp, cfg, st)
    undiscounted = cfg.with_changes(discount=1.0, time_limit=cfg.time_limit or 1)
    pay1, pay_end1, _ = macro_payments(mdp, undiscounted, st)
    T = cfg.time_limit if cfg.time_limit is not None else MAX_EVAL_STEPS
    K = cfg.max_repeat
    occ = np.zeros((T + K + 1, N + 1))
    occ[0, :S] = mdp.initial
    out = {"value": 0.0, "return": 0.0, "env_steps": 0.0, "goal": 0.0}
    readings = np.zeros(st.m + 1)
    bel = tree.bel
    for t in range(T):
        w = occ[t, :N]
        live = np.flatnonzero(w > 0)
        if live.size == 0:
            if cfg.time_limit is None and occ[t:].sum() < MIN_LIVE_MASS:
                break
            continue
        acts = policy.action[0 if policy.stationary else t, live]
        for j in np.unique(acts):
            d = tree.decisions[int(j)]
            nodes = live[acts == j]
            wn, bn = w[nodes], bel[nodes]
            k, a, c = d.k, d.control, d.choice
            ends = cfg.time_limit is not None and t + k >= T
            k_eff = T - t if ends else k
            table, table1 = (pay_end, pay_end1) if ends else (pay, pay1)
            out["value"] += g**t * float(wn @ (bn @ table[k_eff - 1, c, :, a]))
            out["return"] += float(wn @ (bn @ table1[k_eff - 1, c, :, a]))
            readings[c] += float(wn @ bn.sum(axis=1))  # one reading per decision
            for i in range(k_eff):
                b = bn @ reach[i, a]
                out["env_steps"] += float(wn @ b.sum(axis=1))
                out["goal"] += float(wn @ (b @ tab["goal"][:, a]))
            if ends:
                continue
            if d.paths:
                kids = tree.child[int(j)][nodes]
                np.add.at(occ[t + k], kids.ravel(), np.repeat(wn, kids.shape[1]))
            else:
                occ[t + k, :S] += (wn @ bn) @ reach[k, a]
        occ[t + 1 :, N] = 0.0
    _per_sensor(out, st, readings)
    return _finish(out)
