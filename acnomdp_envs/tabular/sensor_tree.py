"""The belief tree of the measure interface with sensors.

A node is the agent's belief after ``j`` non-exact steps (no reading, or a noisy
reading) since its last exact reading of state ``s0`` (the reset state counts as one):
``bel[s]`` is the probability, starting at ``s0``, of following the node's controls,
seeing its observations and being in ``s`` (unnormalised, as in
:mod:`acnomdp_envs.tabular.beliefs`). A child per (control, branch) of
:func:`~acnomdp_envs.tabular.sensors.observation_branches` holds ``bel @ table`` --
for a noisy reading ``o`` the prior propagated through ``P`` times the confusion column
``M[:, o]``, i.e. the Bayesian posterior up to its normalisation, which is the
probability of the observation. With a reward mode that holds the reward (``defer``,
noisy sensors keeping it held) nodes also carry ``dpos`` / ``dneg`` as in the
sensor-free tree. With one exact sensor the branches are the sensor-free tree's
observation classes, in the same order, and the nodes are the same beliefs.

A noisy reading whose posterior is certain (one state) is as good as an exact one: it
becomes no node but a *collapsed* entry (the node, control, choice, the state and the
observation's probability), whose future is the state's (not with a reward mode that
holds the reward: the held amount would be lost).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from acnomdp_envs.tabular.beliefs import MIN_MASS
from acnomdp_envs.tabular.config import SolverConfig
from acnomdp_envs.tabular.mdp import TabularMDP
from acnomdp_envs.tabular.sensors import Branch, SensorTables, observation_branches


@dataclass(frozen=True)
class SensorTree:
    """Every node of depth ``0..H``; node ``s < |S|`` is the exactly read state ``s``.

    Attributes:
        root: Per node, ``s0``.
        depth: Per node, the non-exact steps since ``s0``.
        bel, dpos, dneg: ``(N, |S|)`` (``dpos``/``dneg``: ``(N, 0)`` unless held).
        child: ``(N, |A|, B)``: the node reached by a control and a branch, ``N`` where
            there is none (a zero-value slot).
        branches: The ``B`` branches (grouped by choice, choice 0 first).
        branch_choice: ``(B,)``, each branch's choice.
        collapsed: Noisy readings with a certain posterior: ``node``, ``control``,
            ``choice``, ``branch``, ``state`` and ``mass`` (its probability), each
            ``(n,)``.
    """

    root: np.ndarray
    depth: np.ndarray
    bel: np.ndarray
    dpos: np.ndarray
    dneg: np.ndarray
    child: np.ndarray
    branches: tuple[Branch, ...]
    branch_choice: np.ndarray
    collapsed: dict[str, np.ndarray]

    @property
    def n_nodes(self) -> int:
        """``N``."""
        return int(self.root.shape[0])

    @property
    def nbytes(self) -> int:
        """Memory held by the tree's arrays."""
        arrays = (self.root, self.depth, self.bel, self.dpos, self.dneg, self.child)
        return sum(int(a.nbytes) for a in arrays)

    def branch_of(self, choice: int, reading: int, reward: float) -> int:
        """The branch index of an observation (``reward`` matched to the nearest class)."""
        candidates = [
            i for i, b in enumerate(self.branches) if b.choice == choice and b.reading == reading
        ]
        if not candidates:
            raise ValueError(f"no branch for choice {choice}, reading {reading}")
        if len(candidates) == 1:
            return candidates[0]
        return min(candidates, key=lambda i: abs(self.branches[i].reward - reward))


def build_sensor_tree(
    mdp: TabularMDP, cfg: SolverConfig, st: SensorTables, depth: int
) -> SensorTree:
    """All nodes of depth ``<= depth`` reachable with probability ``>= MIN_MASS``.

    Example:
        >>> from acnomdp_envs.rules.sensors import Confusion, Sensor
        >>> from acnomdp_envs.tabular.mdp import TabularMDP
        >>> from acnomdp_envs.tabular.sensors import sensor_tables
        >>> mdp = TabularMDP.from_transitions(
        ...     [[[(0.5, 0, 0.0, False), (0.5, 1, 0.0, False)]], [[(1.0, 1, 1.0, True)]]],
        ...     [1.0, 0.0],
        ... )
        >>> blur = Sensor("blur", 0.01, Confusion(((0.8, 0.2), (0.2, 0.8))))
        >>> cfg = SolverConfig(0.1, time_limit=5, sensors=(Sensor("eye", 0.1), blur))
        >>> tree = build_sensor_tree(mdp, cfg, sensor_tables(mdp, cfg), depth=1)
        >>> [tree.bel[tree.child[0, 0, b]].tolist() for b in range(3)]
        [[0.5, 0.5], [0.4, 0.1], [0.1, 0.4]]
    """
    S, A = mdp.n_states, mdp.n_actions
    branches = tuple(observation_branches(mdp, cfg, st))
    B = len(branches)
    defer = cfg.unmeasured_rule.holds
    bels = [np.eye(S)]
    dposs = [np.zeros((S, S))]
    dnegs = [np.zeros((S, S))]
    roots = [np.arange(S)]
    children: list[np.ndarray] = []
    count = S
    level_start = 0
    folded: list[tuple[np.ndarray, int, int, int, np.ndarray, np.ndarray]] = []
    for _ in range(depth):
        bel, dp, dn, root = bels[-1], dposs[-1], dnegs[-1], roots[-1]
        child = np.full((bel.shape[0], A, B), -1, np.int64)
        new_bel, new_dp, new_dn, new_root = [], [], [], []
        for a in range(A):
            for b, branch in enumerate(branches):
                b2 = bel @ branch.table[a]
                keep = np.flatnonzero(b2.sum(axis=1) >= MIN_MASS)
                if branch.choice > 0 and not defer and keep.size:
                    certain = (b2[keep] > 0).sum(axis=1) == 1
                    rows = keep[certain]
                    folded.append(
                        (
                            level_start + rows,
                            a,
                            branch.choice,
                            b,
                            np.argmax(b2[rows], axis=1),
                            b2[rows].sum(axis=1),
                        )
                    )
                    keep = keep[~certain]
                if keep.size == 0:
                    continue
                child[keep, a, b] = count + np.arange(keep.size)
                count += keep.size
                new_bel.append(b2[keep])
                if defer:  # the held reward flows on, weighted by the observation
                    new_dp.append(dp[keep] @ branch.table[a] + bel[keep] @ branch.rpos[a])
                    new_dn.append(dn[keep] @ branch.table[a] + bel[keep] @ branch.rneg[a])
                new_root.append(root[keep])
        children.append(child)
        level_start += bel.shape[0]
        if not new_bel:
            break
        bels.append(np.concatenate(new_bel))
        if defer:
            dposs.append(np.concatenate(new_dp))
            dnegs.append(np.concatenate(new_dn))
        roots.append(np.concatenate(new_root))
    while len(children) < len(bels):  # the last level has no children
        children.append(np.full((bels[len(children)].shape[0], A, B), -1, np.int64))
    n_total = count
    child_all = np.concatenate(children)
    child_all[child_all < 0] = n_total
    return SensorTree(
        root=np.concatenate(roots),
        depth=np.concatenate([np.full(b.shape[0], j, np.int64) for j, b in enumerate(bels)]),
        bel=np.concatenate(bels),
        dpos=np.concatenate(dposs) if defer else np.zeros((n_total, 0)),
        dneg=np.concatenate(dnegs) if defer else np.zeros((n_total, 0)),
        child=child_all,
        branches=branches,
        branch_choice=np.array([b.choice for b in branches], np.int64),
        collapsed=_collapsed(folded),
    )


def _collapsed(
    folded: list[tuple[np.ndarray, int, int, int, np.ndarray, np.ndarray]],
) -> dict[str, np.ndarray]:
    """The collapsed entries as flat arrays (see :class:`SensorTree`)."""
    parts = [f for f in folded if f[0].size]
    names = ("node", "control", "choice", "branch", "state", "mass")
    if not parts:
        return {n: np.zeros(0, np.float64 if n == "mass" else np.int64) for n in names}
    return {
        "node": np.concatenate([f[0] for f in parts]).astype(np.int64),
        "control": np.concatenate([np.full(f[0].size, f[1], np.int64) for f in parts]),
        "choice": np.concatenate([np.full(f[0].size, f[2], np.int64) for f in parts]),
        "branch": np.concatenate([np.full(f[0].size, f[3], np.int64) for f in parts]),
        "state": np.concatenate([f[4] for f in parts]).astype(np.int64),
        "mass": np.concatenate([f[5] for f in parts]),
    }
