"""The macro interface with sensors: a capped tree over macro decisions.

A macro decision ``(control, k, c)`` repeats ``control`` for ``k`` env steps; steps
``1..k-1`` read nothing and the ``k``-th (or the one that ends the episode) is read by
sensor ``c`` (payments: :mod:`acnomdp_envs.tabular.sensor_solver`). After an exact
reading the next decision starts from a state, as without sensors; after a noisy one it
starts from a posterior, so the problem is no longer a semi-MDP over states. The
decision points form a tree like the measure interface's: a node is the belief after
``j`` consecutive decisions read by a noisy sensor since the last exact reading, with
a child per (decision, what its steps showed: the reward of each step with
``reward_mode="reveal"``, the last step's reading and, when seen, its reward).

* ``bound="lower"``: at most ``cfg.macro_horizon`` consecutive noisy decisions; the
  capped optimum is a lower bound on the macro interface's optimum.
* ``bound="upper"``: the ``(macro_horizon + 1)``-th noisy decision is allowed and its
  final state is revealed for free: an upper bound (the relaxed agent can imitate any
  policy, drawing the readings it was not shown).

With ``"defer"`` the macro solver needs every sensor exact and revealing the reward.
With exact sensors only the tree is the states alone and both bounds are the exact
semi-MDP optimum (:func:`~acnomdp_envs.tabular.solver.solve_macro` for one sensor).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np

from acnomdp_envs.tabular.beliefs import MIN_MASS
from acnomdp_envs.tabular.config import SolverConfig
from acnomdp_envs.tabular.mdp import TabularMDP
from acnomdp_envs.tabular.sensor_solver import _check_cap
from acnomdp_envs.tabular.sensors import SensorTables, observation_branches, sensor_tables
from acnomdp_envs.tabular.solver import MAX_ITERATIONS, Bound, Solution


@dataclass(frozen=True)
class MacroDecision:
    """One macro decision and, if its sensor is noisy, its observation sequences:
    ``paths[i][s, s']`` is the probability of reaching ``s'`` alive after ``k`` steps
    from ``s`` and showing the ``i``-th sequence."""

    control: int
    k: int
    choice: int
    paths: tuple[np.ndarray, ...]


@dataclass(frozen=True)
class MacroTree:
    """The decision points: nodes ``0..|S|-1`` are the states, the others posteriors.

    Attributes:
        depth: Per node, the consecutive noisy decisions since the last exact reading.
        bel: ``(N, |S|)`` unnormalised beliefs.
        decisions: Every decision, in the flat action order
            ``control + |A| * ((k - 1) + K * (choice - 1))``.
        child: Per noisy decision (index in ``decisions``), ``(N, len(paths))``: the node
            each sequence leads to (``N``: none).
    """

    depth: np.ndarray
    bel: np.ndarray
    decisions: tuple[MacroDecision, ...]
    child: dict[int, np.ndarray]

    @property
    def n_nodes(self) -> int:
        """``N``."""
        return int(self.bel.shape[0])


@dataclass(frozen=True)
class SensorMacroPolicy:
    """``action[t, node]``: the flat action ``control + |A| * ((k - 1) + K * (choice -
    1))`` (with one sensor, today's ``control + |A| * (k - 1)``)."""

    tree: MacroTree
    sensors: SensorTables
    action: np.ndarray
    n_actions: int
    max_repeat: int
    stationary: bool

    def act(self, t: int, node: int) -> int:
        """The flat action at env step ``t`` in ``node``."""
        return int(self.action[0 if self.stationary else t, node])


def macro_payments(
    mdp: TabularMDP, cfg: SolverConfig, st: SensorTables
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(pay, pay_end, reach)``: ``pay[k-1, c, s, a]`` the expected discounted payment of
    ``(a, k, c)`` from state ``s`` (the k-th step read by ``c``), ``pay_end`` the same when
    the k-th step is the episode's last (the time limit), ``reach[k, a, s, s']`` the
    probability of being alive in ``s'`` after ``k`` steps."""
    S, A, K, g = mdp.n_states, mdp.n_actions, cfg.max_repeat, cfg.discount
    M1 = st.m + 1
    tab = mdp.reward_tables()
    alive = mdp.alive
    alive_mass = 1.0 - tab["end"]
    mode = cfg.unmeasured_rule
    reach = np.zeros((K + 1, A, S, S))
    reach[0] = np.eye(S)
    held = np.zeros((A, S, S))  # E[held reward * 1{s_i = s'}] per start state
    pay = np.zeros((K, M1, S, A))
    pay_end = np.zeros((K, M1, S, A))
    blind_sum = np.zeros((M1, S, A))  # discounted payments of the steps before the last
    for i in range(K):
        for a in range(A):
            b, d = reach[i, a], held[a]
            mass = b.sum(axis=1)
            revealed = b @ tab["r_all"][:, a] + d.sum(axis=1)
            hidden = b @ tab["r_end"][:, a] + d @ tab["end"][:, a]
            if mode.reveals:
                hidden = hidden + mode.paid_share * (b @ tab["r_alive"][:, a])
            for c in range(1, M1):
                read = st.intrinsic[c] * mass
                last = read + (revealed if st.reveals[c] else hidden)
                pay[i, c, :, a] = blind_sum[c, :, a] + g**i * last
                pay_end[i, c, :, a] = blind_sum[c, :, a] + g**i * (read + revealed)
                # Step i as a step before the last: ending outcomes are read by c.
                blind = (
                    st.intrinsic[0] * (b @ alive_mass[:, a])
                    + b @ tab["r_end"][:, a]
                    + d @ tab["end"][:, a]
                    + st.intrinsic[c] * (b @ tab["end"][:, a])
                )
                if mode.reveals:
                    blind = blind + mode.paid_share * (b @ tab["r_alive"][:, a])
                blind_sum[c, :, a] += g**i * blind
            reach[i + 1, a] = b @ alive[a]
            if mode.holds:
                new = b @ tab["rpos_alive"][a] + b @ tab["rneg_alive"][a]
                held[a] = d @ alive[a] + mode.held_share * new
    return pay, pay_end, reach


def _decisions(mdp: TabularMDP, cfg: SolverConfig, st: SensorTables) -> list[MacroDecision]:
    """Every decision in the flat order, with the observation sequences of noisy ones."""
    A, K = mdp.n_actions, cfg.max_repeat
    if cfg.unmeasured_rule.reveals:  # each step before the last shows its reward
        values, by_reward = mdp.alive_by_reward()
        steps = list(by_reward) if len(values) else [mdp.alive]
    else:
        steps = [mdp.alive]
    finals = observation_branches(mdp, cfg, st)
    out = []
    for c, k, a in itertools.product(range(1, st.m + 1), range(1, K + 1), range(A)):
        paths: list[np.ndarray] = []
        if not st.exact[c]:
            last = [f.table[a] for f in finals if f.choice == c]
            for seq in itertools.product(*([steps] * (k - 1))):
                prefix = np.eye(mdp.n_states)
                for table in seq:
                    prefix = prefix @ table[a]
                paths.extend(prefix @ f for f in last)
        out.append(MacroDecision(a, k, c, tuple(paths)))
    return out


def build_macro_tree(mdp: TabularMDP, cfg: SolverConfig, st: SensorTables, depth: int) -> MacroTree:
    """Every decision point after ``<= depth`` consecutive noisy decisions.

    Example:
        >>> from acnomdp_envs.rules.sensors import Confusion, Sensor
        >>> from acnomdp_envs.tabular.mdp import TabularMDP
        >>> from acnomdp_envs.tabular.sensors import sensor_tables
        >>> mdp = TabularMDP.from_transitions(
        ...     [[[(0.5, 0, 0.0, False), (0.5, 1, 0.0, False)]], [[(1.0, 1, 1.0, True)]]],
        ...     [1.0, 0.0],
        ... )
        >>> blur = Sensor("blur", 0.01, Confusion(((0.8, 0.2), (0.2, 0.8))))
        >>> cfg = SolverConfig(0.1, time_limit=5, max_repeat=1, sensors=(blur,))
        >>> tree = build_macro_tree(mdp, cfg, sensor_tables(mdp, cfg), depth=1)
        >>> tree.n_nodes, tree.bel[tree.child[0][0]].tolist()
        (4, [[0.4, 0.1], [0.1, 0.4]])
    """
    S = mdp.n_states
    decisions = tuple(_decisions(mdp, cfg, st))
    noisy = [j for j, d in enumerate(decisions) if d.paths]
    bels = [np.eye(S)]
    parts: dict[int, list[np.ndarray]] = {j: [] for j in noisy}
    count = S
    for _ in range(depth):
        bel = bels[-1]
        new: list[np.ndarray] = []
        for j in noisy:
            child = np.full((bel.shape[0], len(decisions[j].paths)), -1, np.int64)
            for i, path in enumerate(decisions[j].paths):
                b2 = bel @ path
                keep = np.flatnonzero(b2.sum(axis=1) >= MIN_MASS)
                child[keep, i] = count + np.arange(keep.size)
                count += keep.size
                new.append(b2[keep])
            parts[j].append(child)
        if not new or count == sum(b.shape[0] for b in bels):
            break
        bels.append(np.concatenate(new))
    n_total = count
    child_all: dict[int, np.ndarray] = {}
    for j in noisy:
        levels = parts[j]
        while len(levels) < len(bels):  # the last level has no children
            levels.append(np.full((bels[len(levels)].shape[0], len(decisions[j].paths)), -1))
        c = np.concatenate(levels).astype(np.int64)
        c[c < 0] = n_total
        child_all[j] = c
    return MacroTree(
        depth=np.concatenate([np.full(b.shape[0], i, np.int64) for i, b in enumerate(bels)]),
        bel=np.concatenate(bels),
        decisions=decisions,
        child=child_all,
    )


def solve_macro_sensors(mdp: TabularMDP, cfg: SolverConfig, bound: Bound = "lower") -> Solution:
    """Optimal value and policy of the macro interface with ``cfg.sensors``.

    Example:
        >>> import gymnasium as gym
        >>> from acnomdp_envs.rules.sensors import Sensor
        >>> from acnomdp_envs.tabular.mdp import tables_from_env
        >>> from acnomdp_envs.tabular.solver import solve_macro
        >>> mdp = tables_from_env(gym.make("FrozenLake-v1"))
        >>> cfg = SolverConfig(0.01, "penalty", discount=0.99, time_limit=100, max_repeat=3)
        >>> one = cfg.with_changes(sensors=(Sensor("exact", 0.01),))
        >>> bool(abs(solve_macro_sensors(mdp, one).value - solve_macro(mdp, cfg).value) < 1e-12)
        True
    """
    if bound not in ("lower", "upper"):
        raise ValueError(f"bound must be 'lower' or 'upper'; got {bound!r}")
    start = time.perf_counter()
    st = sensor_tables(mdp, cfg)
    if cfg.unmeasured_rule.holds and not (st.exact[1:].all() and st.reveals[1:].all()):
        odd = [n for c, n in enumerate(st.names, 1) if not (st.exact[c] and st.reveals[c])]
        raise ValueError(
            f"sensors: with reward_mode={cfg.reward_mode!r} the macro solver needs every "
            f"sensor exact and revealing the reward; {odd} are not"
        )
    H = cfg.macro_horizon
    if bound == "lower":
        _check_cap(cfg, st, H, "macro")
    S, A, K, g = mdp.n_states, mdp.n_actions, cfg.max_repeat, cfg.discount
    pay, pay_end, reach = macro_payments(mdp, cfg, st)
    tree = build_macro_tree(mdp, cfg, st, H)
    N = tree.n_nodes
    bel = tree.bel
    free = np.flatnonzero(tree.depth == H) if bound == "upper" else np.zeros(0, np.int64)
    capped = tree.depth >= H
    T = cfg.time_limit if cfg.time_limit is not None else MAX_ITERATIONS
    stationary = cfg.time_limit is None
    n_dec = len(tree.decisions)
    policy = np.zeros((1 if stationary else T, N), np.int64)
    future = np.zeros((K + 1, N + 1))  # future[k] = V(., t + k); slot N: value 0
    q = np.empty((N, n_dec))
    for it in range(T):
        t = T - 1 - it
        for j, d in enumerate(tree.decisions):
            k, a, c = d.k, d.control, d.choice
            if not stationary and t + k >= T:  # the time limit ends it: no continuation
                q[:, j] = bel @ pay_end[T - t - 1, c, :, a]
            else:
                q[:, j] = bel @ pay[k - 1, c, :, a]
                exact_cont = g**k * (bel @ (reach[k, a] @ future[k][:S]))
                if not d.paths:
                    q[:, j] += exact_cont
                else:
                    q[:, j] += g**k * future[k][tree.child[j]].sum(axis=1)
                    q[free, j] += exact_cont[free]  # (nodes at the cap have no children)
            if d.paths and bound == "lower":
                q[capped, j] = -np.inf
        best = np.argmax(q, axis=1)
        v = np.empty(N + 1)
        v[:N] = q[np.arange(N), best]
        v[N] = 0.0
        policy[0 if stationary else t] = best
        if stationary:
            done = bool(np.max(np.abs(v - future[1])) <= cfg.tol * (1.0 - cfg.discount))
            future[1:] = v
            if done:
                break
        else:
            future[2:] = future[1:-1].copy()
            future[1] = v
    state_values = future[1][:S].copy()
    return Solution(
        value=float(mdp.initial @ state_values),
        state_values=state_values,
        policy=SensorMacroPolicy(tree, st, policy, A, K, stationary),  # type: ignore[arg-type]
        solve_s=time.perf_counter() - start,
        nbytes=int(reach.nbytes + pay.nbytes + bel.nbytes + policy.nbytes),
    )
