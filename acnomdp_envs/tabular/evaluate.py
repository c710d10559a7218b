"""Exact statistics of a solved policy: forward propagation of its occupancy.

:func:`evaluate` plays a :class:`~acnomdp_envs.tabular.solver.MeasurePolicy` or
:class:`~acnomdp_envs.tabular.solver.MacroPolicy` against the tables without sampling
and returns its expected discounted value (which must equal the solver's value: a
check of the backward pass), its expected undiscounted costed return, env steps,
measurements, the measurement rate (expected measurements over expected env steps)
and the probability of reaching a goal state.
"""

from __future__ import annotations

import numpy as np

from acnomdp_envs.tabular.config import SolverConfig
from acnomdp_envs.tabular.mdp import TabularMDP
from acnomdp_envs.tabular.solver import MacroPolicy, MeasurePolicy, _macro_tables

#: Without a time limit, propagate until this little probability is left in play.
MIN_LIVE_MASS = 1e-12
MAX_EVAL_STEPS = 100_000


def _finish(stats: dict[str, float]) -> dict[str, float]:
    steps = stats["env_steps"]
    stats["measurement_rate"] = stats["measurements"] / steps if steps > 0 else 0.0
    return stats


def evaluate(
    mdp: TabularMDP, cfg: SolverConfig, policy: MeasurePolicy | MacroPolicy
) -> dict[str, float]:
    """The policy's exact expectations under ``cfg`` (see the module docstring).

    Example:
        >>> import gymnasium as gym
        >>> from acnomdp_envs.tabular.mdp import tables_from_env
        >>> from acnomdp_envs.tabular.solver import solve_measure
        >>> mdp = tables_from_env(gym.make("FrozenLake-v1"))
        >>> cfg = SolverConfig(0.01, "penalty", discount=0.99, time_limit=100, horizon=1)
        >>> sol = solve_measure(mdp, cfg)
        >>> stats = evaluate(mdp, cfg, sol.policy)
        >>> bool(abs(stats["value"] - sol.value) < 1e-9), 0 < stats["measurement_rate"] < 1
        (True, True)
    """
    if isinstance(policy, MacroPolicy):
        return _evaluate_macro(mdp, cfg, policy)
    return _evaluate_measure(mdp, cfg, policy)


def _horizon(cfg: SolverConfig) -> int:
    return cfg.time_limit if cfg.time_limit is not None else MAX_EVAL_STEPS


def _evaluate_measure(
    mdp: TabularMDP, cfg: SolverConfig, policy: MeasurePolicy
) -> dict[str, float]:
    tree = policy.tree
    S, A, N, g = mdp.n_states, mdp.n_actions, tree.n_nodes, cfg.discount
    tab = mdp.reward_tables()
    alive = mdp.alive
    bel = tree.bel
    mass = bel.sum(axis=1)
    mode = cfg.unmeasured_rule  # the payment rule's shares of an unmeasured step's reward
    defer = mode.holds
    dtot = tree.dpos + tree.dneg if defer else None
    held = dtot.sum(axis=1) if dtot is not None else np.zeros(N)
    pay_meas = bel @ tab["r_all"] + (held - cfg.penalty * mass)[:, None]
    pay_blind = cfg.bonus * mass[:, None] + bel @ tab["r_end"]
    if dtot is not None:
        pay_blind = pay_blind + dtot @ tab["end"]
    if mode.reveals:
        pay_blind = pay_blind + mode.paid_share * (bel @ tab["r_alive"])
    pay_last = (cfg.bonus * mass + held)[:, None] + bel @ tab["r_all"]
    goal = bel @ tab["goal"]
    T = _horizon(cfg)
    w = np.zeros(N + 1)
    w[:S] = mdp.initial
    out = {"value": 0.0, "return": 0.0, "env_steps": 0.0, "measurements": 0.0, "goal": 0.0}
    for t in range(T):
        # A deterministic policy keeps few nodes in play: work on those only.
        live = np.flatnonzero(w[:N] > 0)
        if live.size == 0 or (cfg.time_limit is None and w[live] @ mass[live] < MIN_LIVE_MASS):
            break
        wl = w[live]
        act = policy.action[0 if policy.stationary else t, live].astype(np.int64)
        ctrl, meas = act % A, act >= A
        last = cfg.time_limit is not None and t == T - 1
        blind = pay_last if last else pay_blind
        pay = np.where(meas, pay_meas[live, ctrl], blind[live, ctrl])
        out["value"] += g**t * float(wl @ pay)
        out["return"] += float(wl @ pay)
        out["env_steps"] += float(wl @ mass[live])
        out["measurements"] += float(wl[meas] @ mass[live[meas]])
        out["goal"] += float(wl @ goal[live, ctrl])
        if last:
            break
        nxt = np.zeros(N + 1)
        for a in range(A):
            sel = meas & (ctrl == a)
            if sel.any():
                nxt[:S] += (wl[sel] @ bel[live[sel]]) @ alive[a]
        blind_nodes = ~meas
        if blind_nodes.any():
            kids = tree.child[live[blind_nodes], ctrl[blind_nodes]]  # (n, C)
            nxt += np.bincount(
                kids.ravel(), np.repeat(wl[blind_nodes], kids.shape[1]), minlength=N + 1
            )
        nxt[N] = 0.0
        w = nxt
    return _finish(out)


def _evaluate_macro(mdp: TabularMDP, cfg: SolverConfig, policy: MacroPolicy) -> dict[str, float]:
    S, A, g = mdp.n_states, mdp.n_actions, cfg.discount
    tab = mdp.reward_tables()
    pay, reach = _macro_tables(mdp, cfg)
    # The undiscounted payments, for the costed return.
    pay1, _ = _macro_tables(mdp, cfg.with_changes(discount=1.0, time_limit=cfg.time_limit or 1))
    T = _horizon(cfg)
    q = np.zeros((T + cfg.max_repeat + 1, S))
    q[0] = mdp.initial
    out = {"value": 0.0, "return": 0.0, "env_steps": 0.0, "measurements": 0.0, "goal": 0.0}
    states = np.arange(S)
    for t in range(T):
        w = q[t]
        if not (w > 0).any():
            if cfg.time_limit is None and q[t:].sum() < MIN_LIVE_MASS:
                break
            continue
        act = policy.action[0 if policy.stationary else t].astype(np.int64)
        ctrl, k = act % A, act // A + 1
        k_eff = k if cfg.time_limit is None else np.minimum(k, T - t)
        out["value"] += g**t * float(w @ pay[k_eff - 1, states, ctrl])
        out["return"] += float(w @ pay1[k_eff - 1, states, ctrl])
        out["measurements"] += float(w.sum())  # one measured step per decision
        for i in range(int(k_eff.max())):
            on = (i < k_eff) & (w > 0)
            if not on.any():
                continue
            b = reach[i, ctrl[on], states[on]]  # (n, S): alive in s' before step i
            out["env_steps"] += float(w[on] @ b.sum(axis=1))
            out["goal"] += float(w[on] @ (b * tab["goal"][:, ctrl[on]].T).sum(axis=1))
        for s in np.flatnonzero(w > 0):
            kk = int(k_eff[s])
            if t + kk < T + (0 if cfg.time_limit is not None else cfg.max_repeat + 1):
                q[t + kk] += w[s] * reach[kk, ctrl[s], s]
        if cfg.time_limit is None:
            q[t] = 0.0
    return _finish(out)
