"""Exact backward induction for tabular AC-NOMDPs, both interfaces.

Payments follow :mod:`acnomdp_envs.rules.payment` exactly: a measured step pays
``r + deferred (- c with "penalty")``; an unmeasured step pays ``c`` ("bonus") and,
with ``"reveal"``, ``r``; an unmeasured step that ends the episode (termination, or the
time limit) pays ``c (bonus) + r + deferred``; the reset state is free. A macro step
pays its steps ``1..k-1`` as unmeasured and its last step (the k-th, or the one that
ended the episode) as measured. Values are expected discounted sums of the reward paid,
``sum_t gamma**t paid_t`` over env steps.

* :func:`solve_measure` -- the measure interface with at most ``H`` consecutive
  unmeasured steps (``bound="lower"``: the capped problem, whose optimum is a lower
  bound on the uncapped one; ``bound="upper"``: the same DP where the ``(H+1)``-th
  unmeasured step is allowed, paid as unmeasured, and reveals the state for free -- an
  upper bound on the uncapped optimum). With ``"defer"`` the reward still held at such
  a free reveal is credited at once if positive and at the latest possible step if
  negative, which keeps it an upper bound (exact when ``gamma = 1``).
* :func:`solve_macro` -- the macro interface: decisions only at measured states, so
  it is an exact semi-MDP over ``(state, time)``.
* :func:`clairvoyant_value` -- the state is shown for free at every step; the
  measurement choice is still made and paid for (an upper bound on both interfaces).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from acnomdp_envs.tabular.beliefs import BeliefTree, build_tree
from acnomdp_envs.tabular.config import SolverConfig
from acnomdp_envs.tabular.mdp import TabularMDP

Bound = Literal["lower", "upper"]

#: Iterations of the infinite-horizon (``time_limit=None``) value iteration, at most.
MAX_ITERATIONS = 1_000_000


@dataclass(frozen=True)
class MeasurePolicy:
    """An optimal policy of the measure interface over the belief tree.

    ``action[t, node]`` is the flat action ``control + |A| * measure`` at env step
    ``t`` (one row, used at every step, when the problem has no time limit).
    """

    tree: BeliefTree
    action: np.ndarray
    n_actions: int
    stationary: bool

    def act(self, t: int, node: int) -> int:
        """The flat action at env step ``t`` in ``node``."""
        return int(self.action[0 if self.stationary else t, node])


@dataclass(frozen=True)
class MacroPolicy:
    """An optimal policy of the macro interface: ``action[t, s]`` is the flat action
    ``control + |A| * (k - 1)`` at env step ``t`` in measured state ``s``."""

    action: np.ndarray
    n_actions: int
    stationary: bool

    def act(self, t: int, state: int) -> int:
        """The flat action at env step ``t`` in measured state ``state``."""
        return int(self.action[0 if self.stationary else t, state])


@dataclass(frozen=True)
class Solution:
    """An optimal value and policy, with the exact statistics of playing that policy.

    Attributes:
        value: ``sum_s initial[s] V(s, 0)``.
        state_values: ``V(s, 0)`` per measured reset state.
        policy: A :class:`MeasurePolicy` or :class:`MacroPolicy`.
        stats: The policy's exact expectations (:func:`evaluate`): value,
            env steps, measurements, measurement rate, goal probability.
        solve_s: Wall time of the DP (excluding the statistics).
        nbytes: Memory held by the DP's tables (tree, policy, values).
    """

    value: float
    state_values: np.ndarray
    policy: MeasurePolicy | MacroPolicy
    stats: dict[str, float] = field(default_factory=dict)
    solve_s: float = 0.0
    nbytes: int = 0


def _steps(cfg: SolverConfig) -> int:
    return cfg.time_limit if cfg.time_limit is not None else MAX_ITERATIONS


def _converged(cfg: SolverConfig, new: np.ndarray, old: np.ndarray) -> bool:
    return bool(np.max(np.abs(new - old)) <= cfg.tol * (1.0 - cfg.discount))


# --------------------------------------------------------------------- measure
def solve_measure(mdp: TabularMDP, cfg: SolverConfig, bound: Bound = "lower") -> Solution:
    """Optimal value and policy of the measure interface with blind runs capped at H.

    Example:
        >>> import gymnasium as gym
        >>> from acnomdp_envs.tabular.mdp import tables_from_env
        >>> mdp = tables_from_env(gym.make("FrozenLake-v1"))
        >>> cfg = SolverConfig(0.01, "penalty", discount=0.99, time_limit=100, horizon=1)
        >>> round(solve_measure(mdp, cfg).value, 3)
        0.27
    """
    if bound not in ("lower", "upper"):
        raise ValueError(f"bound must be 'lower' or 'upper'; got {bound!r}")
    start = time.perf_counter()
    S, A, H, g = mdp.n_states, mdp.n_actions, cfg.horizon, cfg.discount
    tree = build_tree(mdp, cfg, H)
    N = tree.n_nodes
    tab = mdp.reward_tables()
    alive = mdp.alive
    bel = tree.bel
    mass = bel.sum(axis=1)
    mode = cfg.unmeasured_rule  # the payment rule's shares of an unmeasured step's reward
    defer = mode.holds
    dtot = tree.dpos + tree.dneg if defer else None
    held = dtot.sum(axis=1) if dtot is not None else np.zeros(N)
    # Immediate payments (N, A): measured; unmeasured; unmeasured on the last step.
    pay_meas = bel @ tab["r_all"] + (held - cfg.penalty * mass)[:, None]
    pay_blind = cfg.bonus * mass[:, None] + bel @ tab["r_end"]
    if dtot is not None:  # the held reward is paid when the episode ends
        pay_blind = pay_blind + dtot @ tab["end"]
    if mode.reveals:
        pay_blind = pay_blind + mode.paid_share * (bel @ tab["r_alive"])
    pay_blind_last = (cfg.bonus * mass + held)[:, None] + bel @ tab["r_all"]
    capped = tree.depth == H
    # The upper bound's free reveal: the reward held after the step, positive / negative.
    alive_mass = 1.0 - tab["end"]
    held_pos = np.zeros((N, A))
    held_neg = np.zeros((N, A))
    if defer:
        share = mode.held_share
        held_pos = tree.dpos @ alive_mass + share * (bel @ tab["rpos_alive"].sum(axis=2).T)
        held_neg = tree.dneg @ alive_mass + share * (bel @ tab["rneg_alive"].sum(axis=2).T)
    child = tree.child
    T = _steps(cfg)
    stationary = cfg.time_limit is None
    policy = np.zeros((1 if stationary else T, N), np.int16 if 2 * A < 2**15 else np.int64)
    blind_ok = np.flatnonzero(tree.depth < H if bound == "lower" else tree.depth <= H)
    at_cap = np.flatnonzero(capped) if bound == "upper" else np.zeros(0, np.int64)
    kids = child[blind_ok]
    one_class = kids.shape[2] == 1
    if one_class:
        kids = kids[:, :, 0]
    pay_blind_ok, pay_blind_last_ok = pay_blind[blind_ok], pay_blind_last[blind_ok]
    rows_ok = np.arange(blind_ok.size)
    rows = np.arange(N)
    blocks = tree.blocks()
    dense = sum(b.size for *_, b in blocks) > 0.5 * bel[S:].size
    v_next = np.zeros(N + 1)  # slot N: "no such child", value 0
    cont_meas = np.empty((N, A))
    for it in range(T):
        t = T - 1 - it  # (the infinite-horizon iteration never reaches a last step)
        last = not stationary and t == T - 1
        if last:
            q_meas = pay_meas
            q_blind = pay_blind_last_ok.copy()
        else:
            w = g * np.einsum("ast,t->sa", alive, v_next[:S])  # (S, A)
            if dense:
                cont_meas = bel @ w
            else:
                cont_meas[:S] = w
                for lo, hi, states, sub in blocks:
                    cont_meas[lo:hi] = sub @ w[states]
            q_meas = pay_meas + cont_meas
            after = v_next[kids] if one_class else v_next[kids].sum(axis=2)
            q_blind = pay_blind_ok + g * after
            if at_cap.size:
                late = 1.0 if g == 1.0 else (0.0 if stationary else g ** (T - 2 - t))
                reveal = g * (held_pos[at_cap] + late * held_neg[at_cap])
                q_cap = pay_blind[at_cap] + cont_meas[at_cap] + reveal
                q_blind[np.searchsorted(blind_ok, at_cap)] = q_cap
        best = np.argmax(q_meas, axis=1) + A
        v = np.empty(N + 1)
        v[:N] = q_meas[rows, best - A]
        if blind_ok.size:
            b_best = np.argmax(q_blind, axis=1)
            b_val = q_blind[rows_ok, b_best]
            better = b_val >= v[blind_ok]  # ties: do not measure
            v[blind_ok[better]] = b_val[better]
            best[blind_ok[better]] = b_best[better]
        v[N] = 0.0
        policy[0 if stationary else t] = best
        done = stationary and _converged(cfg, v, v_next)
        v_next = v
        if done:
            break
    state_values = v_next[:S].copy()
    sol_policy = MeasurePolicy(tree, policy, A, stationary)
    nbytes = tree.nbytes + policy.nbytes + 8 * 6 * N * A
    return Solution(
        value=float(mdp.initial @ state_values),
        state_values=state_values,
        policy=sol_policy,
        solve_s=time.perf_counter() - start,
        nbytes=nbytes,
    )


# ----------------------------------------------------------------------- macro
def _macro_tables(mdp: TabularMDP, cfg: SolverConfig) -> tuple[np.ndarray, np.ndarray]:
    """``pay[k-1, s, a]``: expected discounted payment of the macro step ``(a, k)`` from
    ``s``, its last step measured (k-th, or the one that ended the episode); and
    ``reach[k, a, s, s']``: probability of being alive in ``s'`` after ``k`` steps."""
    S, A, K, g = mdp.n_states, mdp.n_actions, cfg.max_repeat, cfg.discount
    tab = mdp.reward_tables()
    alive = mdp.alive
    alive_mass = 1.0 - tab["end"]
    mode = cfg.unmeasured_rule  # the payment rule's shares of an unmeasured step's reward
    defer = mode.holds
    reach = np.zeros((K + 1, A, S, S))
    reach[0] = np.eye(S)
    held = np.zeros((A, S, S))  # E[held reward * 1{s_i = s'}] per start state
    pay = np.zeros((K, S, A))
    blind_sum = np.zeros((S, A))  # discounted payments of the steps before the last
    for i in range(K):
        for a in range(A):
            b, d = reach[i, a], held[a]
            measured_last = b @ tab["r_all"][:, a] + d.sum(axis=1) - cfg.penalty * b.sum(axis=1)
            pay[i, :, a] = blind_sum[:, a] + g**i * measured_last
            # Step i paid as a non-last step: non-ending outcomes unmeasured, ending
            # outcomes measured (the macro step ends there, its final state observed).
            blind = (
                cfg.bonus * (b @ alive_mass[:, a])
                + b @ tab["r_end"][:, a]
                + d @ tab["end"][:, a]
                - cfg.penalty * (b @ tab["end"][:, a])
            )
            if mode.reveals:
                blind = blind + mode.paid_share * (b @ tab["r_alive"][:, a])
            blind_sum[:, a] += g**i * blind
            reach[i + 1, a] = b @ alive[a]
            if defer:
                new = b @ tab["rpos_alive"][a] + b @ tab["rneg_alive"][a]
                held[a] = d @ alive[a] + mode.held_share * new
    return pay, reach


def solve_macro(mdp: TabularMDP, cfg: SolverConfig) -> Solution:
    """Optimal value and policy of the macro interface (``K = cfg.max_repeat``).

    Example:
        >>> import gymnasium as gym
        >>> from acnomdp_envs.tabular.mdp import tables_from_env
        >>> mdp = tables_from_env(gym.make("FrozenLake-v1"))
        >>> cfg = SolverConfig(0.01, "penalty", discount=0.99, time_limit=100, max_repeat=1)
        >>> measure0 = solve_measure(mdp, cfg.with_changes(horizon=0)).value
        >>> bool(abs(solve_macro(mdp, cfg).value - measure0) < 1e-12)  # k = 1: measure all
        True
    """
    start = time.perf_counter()
    S, A, K, g = mdp.n_states, mdp.n_actions, cfg.max_repeat, cfg.discount
    pay, reach = _macro_tables(mdp, cfg)
    T = _steps(cfg)
    stationary = cfg.time_limit is None
    policy = np.zeros((1 if stationary else T, S), np.int64)
    # values[t'] for t' = t+1 .. t+K (time-limited) or the last iterate (stationary).
    future = np.zeros((K + 1, S))  # future[k] = V(., t + k); future[0] unused
    q = np.empty((S, K * A))
    for it in range(T):
        t = T - 1 - it
        for k in range(1, K + 1):
            k_eff = k if stationary else min(k, T - t)
            cont = 0.0
            if k_eff == k and (stationary or t + k < T):
                cont = g**k * np.einsum("ast,t->sa", reach[k], future[k])
            q[:, (k - 1) * A : k * A] = pay[k_eff - 1] + cont
        best = np.argmax(q, axis=1)
        v = q[np.arange(S), best]
        policy[0 if stationary else t] = best
        if stationary:
            done = _converged(cfg, v, future[1])
            future[1:] = v
            if done:
                break
        else:
            future[2:] = future[1:-1].copy()
            future[1] = v
    state_values = future[1].copy()
    return Solution(
        value=float(mdp.initial @ state_values),
        state_values=state_values,
        policy=MacroPolicy(policy, A, stationary),
        solve_s=time.perf_counter() - start,
        nbytes=int(reach.nbytes + pay.nbytes + policy.nbytes),
    )


# ---------------------------------------------------------------- clairvoyant
def clairvoyant_value(mdp: TabularMDP, cfg: SolverConfig, interface: str = "measure") -> float:
    """The optimum when the state is shown for free at every step.

    The agent still chooses, and pays for, measuring each step under the interface's
    rule for an ending step (``"macro"``: it ends measured; the macro's ``K`` cap is
    dropped). With ``"defer"`` a held reward is credited at the earliest step it could
    be paid if positive and at the latest if negative (exact when ``gamma = 1``). An
    upper bound on the optimum of either interface.

    Example:
        >>> import gymnasium as gym
        >>> from acnomdp_envs.tabular.mdp import tables_from_env
        >>> mdp = tables_from_env(gym.make("FrozenLake-v1"))
        >>> cfg = SolverConfig(0.01, "penalty", discount=0.99, time_limit=100, horizon=1)
        >>> bool(clairvoyant_value(mdp, cfg) >= solve_measure(mdp, cfg, "upper").value)
        True
    """
    if interface not in ("measure", "macro"):
        raise ValueError(f"interface must be 'measure' or 'macro'; got {interface!r}")
    S, g = mdp.n_states, cfg.discount
    tab = mdp.reward_tables()
    alive = mdp.alive
    mode = cfg.unmeasured_rule  # the payment rule's shares of an unmeasured step's reward
    T = _steps(cfg)
    stationary = cfg.time_limit is None
    pay_meas = tab["r_all"] - cfg.penalty
    if interface == "measure":
        pay_blind = cfg.bonus + tab["r_end"]
    else:
        pay_blind = cfg.bonus * (1.0 - tab["end"]) + tab["r_end"] - cfg.penalty * tab["end"]
    rpos = tab["rpos_alive"].sum(axis=2).T
    rneg = tab["rneg_alive"].sum(axis=2).T
    v = np.zeros(S)
    for it in range(T):
        t = T - 1 - it
        if not stationary and t == T - 1:
            last_blind = cfg.bonus + tab["r_all"] if interface == "measure" else pay_meas
            v_new = np.maximum(pay_meas, last_blind).max(axis=1)
        else:
            cont = g * np.einsum("ast,t->sa", alive, v)
            blind = pay_blind
            if mode.reveals:
                blind = blind + mode.paid_share * tab["r_alive"]
            if mode.holds:
                late = 1.0 if g == 1.0 else (0.0 if stationary else g ** (T - 1 - t))
                blind = blind + mode.held_share * (g * rpos + late * rneg)
            v_new = np.maximum(pay_meas + cont, blind + cont).max(axis=1)
        done = stationary and _converged(cfg, v_new, v)
        v = v_new
        if done:
            break
    return float(mdp.initial @ v)
