"""Exact backward induction with sensors: the measure interface's capped belief tree.

Each env step the agent chooses a control and a choice ``0..m`` (``0``: no reading;
``c``: a reading by sensor ``c``). Payments are the payment rule's with sensors
(:meth:`~acnomdp_envs.rules.payment.PaymentRule.pay_choice`): the choice's intrinsic
reward (penalty: ``-price_c``, ``0`` for none; bonus: ``P - price_c``, ``P`` for none,
``P`` the dearest price) plus the extrinsic part of the sensor-free table, the step
counting as measured iff the chosen sensor reveals the reward; the step that ends the
episode pays ``r_ext + deferred`` whatever the choice.

* ``bound="lower"``: at most ``H`` consecutive non-exact steps (no reading, or a noisy
  one whose posterior is not certain -- a certain one counts as exact, see
  :mod:`acnomdp_envs.tabular.sensor_tree`); the optimum of that capped problem is a
  lower bound on the uncapped optimum. It needs an exact sensor unless
  ``H >= time_limit`` (the cap then never binds).
* ``bound="upper"``: the same DP where the ``(H+1)``-th non-exact step is allowed, paid
  as chosen, and reveals the state for free; the relaxed agent can imitate any uncapped
  policy (it can draw the noisy reading it was not shown from the state it was), so
  its optimum bounds the uncapped optimum from above. With ``"defer"`` the reward held
  at the free reveal is credited as in :func:`~acnomdp_envs.tabular.solver.solve_measure`.

With one exact sensor priced ``cost`` the tree, the payments and the values are those
of :func:`~acnomdp_envs.tabular.solver.solve_measure` (``tests/test_tabular_sensors.py``).
The macro interface with sensors is :mod:`acnomdp_envs.tabular.sensor_macro`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from acnomdp_envs.tabular.config import SolverConfig
from acnomdp_envs.tabular.mdp import TabularMDP
from acnomdp_envs.tabular.sensor_tree import SensorTree, build_sensor_tree
from acnomdp_envs.tabular.sensors import SensorTables, sensor_tables
from acnomdp_envs.tabular.solver import MAX_ITERATIONS, Bound, Solution


@dataclass(frozen=True)
class SensorMeasurePolicy:
    """An optimal policy of the measure interface with sensors over the belief tree.

    ``action[t, node]`` is the flat action ``control + |A| * choice`` (``choice`` in
    ``0..m``; with one sensor, today's ``control + |A| * measure``).
    """

    tree: SensorTree
    sensors: SensorTables
    action: np.ndarray
    n_actions: int
    stationary: bool

    def act(self, t: int, node: int) -> int:
        """The flat action at env step ``t`` in ``node``."""
        return int(self.action[0 if self.stationary else t, node])


@dataclass(frozen=True)
class StepPayments:
    """Expected payments ``(m + 1, N, |A|)`` of one step per choice: not the last step
    (``pay``) and the episode's last one (``last``); ``held_pos``/``held_neg`` ``(N,
    |A|)``: the reward still held after a non-exact step (``defer``)."""

    pay: np.ndarray
    last: np.ndarray
    held_pos: np.ndarray
    held_neg: np.ndarray


def step_payments(
    mdp: TabularMDP, cfg: SolverConfig, st: SensorTables, tree: SensorTree
) -> StepPayments:
    """The payment rule with sensors, in expectation over each node's belief."""
    tab = mdp.reward_tables()
    bel = tree.bel
    mass = bel.sum(axis=1)
    mode = cfg.unmeasured_rule
    N, A = bel.shape[0], mdp.n_actions
    dtot = tree.dpos + tree.dneg if mode.holds else None
    held = dtot.sum(axis=1) if dtot is not None else np.zeros(N)
    revealed = bel @ tab["r_all"] + held[:, None]  # measured, or the episode's last step
    hidden = bel @ tab["r_end"]
    if dtot is not None:  # the held reward is paid when the episode ends
        hidden = hidden + dtot @ tab["end"]
    if mode.reveals:
        hidden = hidden + mode.paid_share * (bel @ tab["r_alive"])
    M1 = st.m + 1
    pay = np.empty((M1, N, A))
    last = np.empty((M1, N, A))
    for c in range(M1):
        intrinsic = st.intrinsic[c] * mass[:, None]
        pay[c] = intrinsic + (revealed if st.reveals[c] else hidden)
        last[c] = intrinsic + revealed
    held_pos = np.zeros((N, A))
    held_neg = np.zeros((N, A))
    if mode.holds:
        alive_mass = 1.0 - tab["end"]
        share = mode.held_share
        held_pos = tree.dpos @ alive_mass + share * (bel @ tab["rpos_alive"].sum(axis=2).T)
        held_neg = tree.dneg @ alive_mass + share * (bel @ tab["rneg_alive"].sum(axis=2).T)
    return StepPayments(pay, last, held_pos, held_neg)


def _folded(tree: SensorTree, A: int) -> dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per noisy choice, its collapsed readings: ``(node * A + control, state, mass)``."""
    col = tree.collapsed
    out = {}
    for c in np.unique(col["choice"]).tolist():
        sel = col["choice"] == c
        out[int(c)] = (
            col["node"][sel] * A + col["control"][sel],
            col["state"][sel],
            col["mass"][sel],
        )
    return out


def _check_cap(cfg: SolverConfig, st: SensorTables, horizon: int, what: str) -> None:
    if st.exact_choices or (cfg.time_limit is not None and horizon >= cfg.time_limit):
        return
    raise ValueError(
        f"sensors must include an exact sensor for the {what} lower bound (its cap "
        f"ends a run of noisy readings with an exact one), or {what}_horizon must be "
        f">= time_limit; got no exact sensor, horizon {horizon}, time_limit "
        f"{cfg.time_limit}"
    )


def solve_measure_sensors(mdp: TabularMDP, cfg: SolverConfig, bound: Bound = "lower") -> Solution:
    """Optimal value and policy of the measure interface with ``cfg.sensors``.

    Example:
        >>> import gymnasium as gym
        >>> from acnomdp_envs.rules.sensors import Confusion, Sensor
        >>> from acnomdp_envs.tabular.mdp import tables_from_env
        >>> from acnomdp_envs.tabular.solver import solve_measure
        >>> mdp = tables_from_env(gym.make("FrozenLake-v1"))
        >>> cfg = SolverConfig(0.01, "penalty", discount=0.99, time_limit=100, horizon=1)
        >>> one = cfg.with_changes(sensors=(Sensor("exact", 0.01),))
        >>> bool(abs(solve_measure_sensors(mdp, one).value - solve_measure(mdp, cfg).value) < 1e-12)
        True
    """
    if bound not in ("lower", "upper"):
        raise ValueError(f"bound must be 'lower' or 'upper'; got {bound!r}")
    start = time.perf_counter()
    st = sensor_tables(mdp, cfg)
    H = cfg.horizon
    if bound == "lower":
        _check_cap(cfg, st, H, "measure")
    S, A, g = mdp.n_states, mdp.n_actions, cfg.discount
    tree = build_sensor_tree(mdp, cfg, st, H)
    N = tree.n_nodes
    pays = step_payments(mdp, cfg, st, tree)
    alive = mdp.alive
    bel = tree.bel
    M1 = st.m + 1
    blind_ok = tree.depth < H if bound == "lower" else tree.depth <= H
    at_cap = np.flatnonzero(tree.depth == H) if bound == "upper" else np.zeros(0, np.int64)
    kids = {c: tree.child[:, :, tree.branch_choice == c] for c in st.blind_choices}
    folded = _folded(tree, A)
    T = cfg.time_limit if cfg.time_limit is not None else MAX_ITERATIONS
    stationary = cfg.time_limit is None
    policy = np.zeros((1 if stationary else T, N), np.int16 if M1 * A < 2**15 else np.int64)
    v_next = np.zeros(N + 1)  # slot N: "no such child", value 0
    q = np.empty((M1, N, A))
    for it in range(T):
        t = T - 1 - it
        last = not stationary and t == T - 1
        cont_exact = g * (bel @ np.einsum("ast,t->sa", alive, v_next[:S]))  # (N, A)
        for c in range(M1):
            if last:
                q[c] = pays.last[c]
            elif st.exact[c]:
                q[c] = pays.pay[c] + cont_exact
            else:
                q[c] = pays.pay[c] + g * v_next[kids[c]].sum(axis=2)
                if c in folded:  # noisy readings that left no doubt: the state's future
                    cell, state, mass = folded[c]
                    q[c] += g * np.bincount(cell, mass * v_next[state], N * A).reshape(N, A)
                if at_cap.size:  # the upper bound's free reveal after the step
                    late = 1.0 if g == 1.0 else (0.0 if stationary else g ** (T - 2 - t))
                    reveal = g * (pays.held_pos[at_cap] + late * pays.held_neg[at_cap])
                    q[c, at_cap] = pays.pay[c, at_cap] + cont_exact[at_cap] + reveal
            if not st.exact[c]:
                q[c, ~blind_ok] = -np.inf
        flat = q.transpose(1, 0, 2).reshape(N, M1 * A)  # column choice * A + control
        best = np.argmax(flat, axis=1)  # ties: the first (no reading, then sensor order)
        v = np.empty(N + 1)
        v[:N] = flat[np.arange(N), best]
        v[N] = 0.0
        policy[0 if stationary else t] = best
        done = stationary and bool(np.max(np.abs(v - v_next)) <= cfg.tol * (1.0 - cfg.discount))
        v_next = v
        if done:
            break
    state_values = v_next[:S].copy()
    return Solution(
        value=float(mdp.initial @ state_values),
        state_values=state_values,
        policy=SensorMeasurePolicy(tree, st, policy, A, stationary),  # type: ignore[arg-type]
        solve_s=time.perf_counter() - start,
        nbytes=tree.nbytes + policy.nbytes + 8 * 3 * M1 * N * A,
    )


def clairvoyant_sensors_value(mdp: TabularMDP, cfg: SolverConfig) -> float:
    """The measure interface's optimum with sensors when the state is shown for free at
    every step; each step still chooses, and pays for, a choice ``0..m`` (which decides
    how its reward is paid). An upper bound on the measure interface's optimum. With
    ``"defer"`` a held reward is credited as in
    :func:`~acnomdp_envs.tabular.solver.clairvoyant_value` (exact when ``gamma = 1``).

    Example:
        >>> import gymnasium as gym
        >>> from acnomdp_envs.rules.sensors import Sensor
        >>> from acnomdp_envs.tabular.mdp import tables_from_env
        >>> from acnomdp_envs.tabular.solver import clairvoyant_value
        >>> mdp = tables_from_env(gym.make("FrozenLake-v1"))
        >>> cfg = SolverConfig(0.01, "penalty", discount=0.99, time_limit=100)
        >>> one = cfg.with_changes(sensors=(Sensor("exact", 0.01),))
        >>> bool(abs(clairvoyant_sensors_value(mdp, one) - clairvoyant_value(mdp, cfg)) < 1e-12)
        True
    """
    st = sensor_tables(mdp, cfg)
    S, g = mdp.n_states, cfg.discount
    tab = mdp.reward_tables()
    alive = mdp.alive
    mode = cfg.unmeasured_rule
    T = cfg.time_limit if cfg.time_limit is not None else MAX_ITERATIONS
    stationary = cfg.time_limit is None
    rpos = tab["rpos_alive"].sum(axis=2).T
    rneg = tab["rneg_alive"].sum(axis=2).T
    hidden = tab["r_end"] + (mode.paid_share * tab["r_alive"] if mode.reveals else 0.0)
    v = np.zeros(S)
    for it in range(T):
        t = T - 1 - it
        if not stationary and t == T - 1:
            v_new = (st.intrinsic.max() + tab["r_all"]).max(axis=1)
        else:
            cont = g * np.einsum("ast,t->sa", alive, v)
            held = 0.0
            if mode.holds:
                late = 1.0 if g == 1.0 else (0.0 if stationary else g ** (T - 1 - t))
                held = mode.held_share * (g * rpos + late * rneg)
            best = np.full((S, mdp.n_actions), -np.inf)
            for c in range(st.m + 1):
                paid = tab["r_all"] if st.reveals[c] else hidden + held
                best = np.maximum(best, st.intrinsic[c] + paid + cont)
            v_new = best.max(axis=1)
        done = stationary and bool(np.max(np.abs(v_new - v)) <= cfg.tol * (1.0 - cfg.discount))
        v = v_new
        if done:
            break
    return float(mdp.initial @ v)
