"""The belief tree of the measure interface: (last measured state, controls since).

After ``j`` unmeasured steps the agent's belief is fixed by the last measured state
``s0``, the ``j`` controls since and what those steps showed it: that the episode did
not end, and with ``reward_mode="reveal"`` the reward paid (the only reward mode whose
unmeasured, non-ending steps pay a state-dependent amount). A node of the tree stores
that belief *unnormalised*: ``bel[s]`` is the probability, starting measured at ``s0``,
of following the node's controls, seeing its observations and being in ``s``. With
``reward_mode="defer"`` it also stores ``dpos[s]`` / ``dneg[s]``: the expectation of
the positive / negative part of the reward held so far, times the indicator of ``s``
(the held amount enters every payment linearly, so these vectors are all the solver
needs of it).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from acnomdp_envs.tabular.config import SolverConfig
from acnomdp_envs.tabular.mdp import TabularMDP

#: Children reached with less probability than this are dropped (their value is 0).
MIN_MASS = 1e-14


@dataclass(frozen=True)
class BeliefTree:
    """Every node of depth ``0..H``; node ``s < |S|`` is the measured state ``s``.

    Attributes:
        root: Per node, ``s0``.
        depth: Per node, the unmeasured steps since ``s0`` (``j``).
        bel: ``(N, |S|)``, see the module docstring.
        dpos, dneg: ``(N, |S|)`` with ``reward_mode="defer"``, else ``(N, 0)``.
        child: ``(N, |A|, C)``: the node reached by an unmeasured control per
            observation class, ``N`` where there is none (a zero-value slot).
        controls: ``(N, H)``, the control sequence since ``s0`` (``-1`` padded).
        classes: The observation classes of an unmeasured non-ending step: the reward
            values with ``"reveal"``, one class (``nan``) otherwise.
    """

    root: np.ndarray
    depth: np.ndarray
    bel: np.ndarray
    dpos: np.ndarray
    dneg: np.ndarray
    child: np.ndarray
    controls: np.ndarray
    classes: np.ndarray

    @property
    def n_nodes(self) -> int:
        """``N``."""
        return int(self.root.shape[0])

    @property
    def nbytes(self) -> int:
        """Memory held by the tree's arrays."""
        return sum(
            int(a.nbytes)
            for a in (self.root, self.depth, self.bel, self.dpos, self.dneg, self.child)
        )

    def blocks(self) -> list[tuple[int, int, np.ndarray, np.ndarray]]:
        """Per root ``s0`` (nodes other than the measured states): ``(lo, hi, states,
        bel)`` with the nodes ``lo..hi-1`` and their beliefs restricted to the states
        they can put mass on."""
        out = []
        S = int((self.depth == 0).sum())
        roots = self.root[S:]
        starts: list[int] = (
            np.flatnonzero(np.r_[True, roots[1:] != roots[:-1]]).tolist() if roots.size else []
        )
        bounds: list[int] = [*(int(x) for x in starts), int(roots.size)]
        for lo, hi in itertools.pairwise(bounds):
            sub = self.bel[S + lo : S + hi]
            states = np.flatnonzero(sub.any(axis=0))
            out.append((S + int(lo), S + int(hi), states, np.ascontiguousarray(sub[:, states])))
        return out


def build_tree(mdp: TabularMDP, cfg: SolverConfig, depth: int) -> BeliefTree:
    """All nodes of depth ``<= depth`` reachable with probability ``>= MIN_MASS``.

    Example:
        >>> from acnomdp_envs.tabular.mdp import TabularMDP
        >>> mdp = TabularMDP.from_transitions(
        ...     [[[(0.5, 0, 0.0, False), (0.5, 1, 0.0, False)]], [[(1.0, 1, 1.0, True)]]],
        ...     [1.0, 0.0],
        ... )
        >>> tree = build_tree(mdp, SolverConfig(cost=0.1, time_limit=5), depth=2)
        >>> tree.n_nodes, tree.bel[tree.child[0, 0, 0]].tolist()
        (4, [0.5, 0.5])
    """
    S, A = mdp.n_states, mdp.n_actions
    mode = cfg.unmeasured_rule
    if mode.reveals and mode.holds:
        raise ValueError(
            f"reward_mode={cfg.reward_mode!r} both pays and holds part of an unmeasured "
            f"step's reward; the exact solver supports modes that do one or the other"
        )
    if mode.reveals:  # the reward paid shows which class of outcome happened
        classes, tables = mdp.alive_by_reward()
        if len(classes) == 0:
            classes, tables = np.array([np.nan]), mdp.alive[None]
    else:
        classes, tables = np.array([np.nan]), mdp.alive[None]
    C = len(classes)
    defer = mode.holds
    tab = mdp.reward_tables()
    rpos, rneg = mode.held_share * tab["rpos_alive"], mode.held_share * tab["rneg_alive"]

    bels = [np.eye(S)]
    dposs = [np.zeros((S, S))]
    dnegs = [np.zeros((S, S))]
    roots = [np.arange(S)]
    ctrls = [np.full((S, depth), -1, np.int64)]
    children: list[np.ndarray] = []
    offset = 0
    for j in range(depth):
        bel, dp, dn, root, ctrl = bels[-1], dposs[-1], dnegs[-1], roots[-1], ctrls[-1]
        n = bel.shape[0]
        next_offset = offset + n
        child = np.full((n, A, C), -1, np.int64)
        new_bel, new_dp, new_dn, new_root, new_ctrl = [], [], [], [], []
        count = next_offset
        for a in range(A):
            for c in range(C):
                b2 = bel @ tables[c, a]
                keep = np.flatnonzero(b2.sum(axis=1) >= MIN_MASS)
                if keep.size == 0:
                    continue
                child[keep, a, c] = count + np.arange(keep.size)
                count += keep.size
                new_bel.append(b2[keep])
                if defer:  # C == 1: every non-ending outcome is in class 0
                    new_dp.append(dp[keep] @ tables[c, a] + bel[keep] @ rpos[a])
                    new_dn.append(dn[keep] @ tables[c, a] + bel[keep] @ rneg[a])
                new_root.append(root[keep])
                cc = ctrl[keep].copy()
                cc[:, j] = a
                new_ctrl.append(cc)
        children.append(child)
        offset = next_offset
        if not new_bel:
            break
        bels.append(np.concatenate(new_bel))
        if defer:
            dposs.append(np.concatenate(new_dp))
            dnegs.append(np.concatenate(new_dn))
        roots.append(np.concatenate(new_root))
        ctrls.append(np.concatenate(new_ctrl))
    n_total = sum(b.shape[0] for b in bels)
    # Nodes of the last level (and levels with no children) have no children.
    while len(children) < len(bels):
        children.append(np.full((bels[len(children)].shape[0], A, C), -1, np.int64))
    child_all = np.concatenate(children)
    child_all[child_all < 0] = n_total
    depths = np.concatenate([np.full(b.shape[0], j, np.int64) for j, b in enumerate(bels)])
    root_all = np.concatenate(roots)
    # Order the nodes by (root, depth): the measured states stay nodes 0..|S|-1, and
    # each root's nodes are contiguous (the solver multiplies them block by block).
    order = np.lexsort((depths, root_all))
    order = np.concatenate([np.arange(S), order[~np.isin(order, np.arange(S))]])
    rank = np.empty(n_total + 1, np.int64)
    rank[order] = np.arange(n_total)
    rank[n_total] = n_total
    return BeliefTree(
        root=root_all[order],
        depth=depths[order],
        bel=np.concatenate(bels)[order],
        dpos=np.concatenate(dposs)[order] if defer else np.zeros((n_total, 0)),
        dneg=np.concatenate(dnegs)[order] if defer else np.zeros((n_total, 0)),
        child=rank[child_all[order]],
        controls=np.concatenate(ctrls)[order],
        classes=classes,
    )
