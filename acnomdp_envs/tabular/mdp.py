"""A tabular MDP as dense numpy tables, read from a Gymnasium toy-text style env.

Gymnasium's toy-text envs (FrozenLake, CliffWalking, Taxi, ...) expose their dynamics as
``P[s][a] = [(prob, next_s, reward, terminated), ...]`` and their reset distribution as
``initial_state_distrib``; :func:`tables_from_env` turns those into a
:class:`TabularMDP`: the outcome list flattened into arrays, plus the dense matrices the
solver needs. Termination is per transition (the fourth entry), which covers terminal
states too (every transition into them terminates).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: Rewards closer than this are one observation (``reward_mode="reveal"`` branches on it).
REWARD_ATOL = 1e-9


@dataclass(frozen=True)
class TabularMDP:
    """Finite MDP tables: one row per outcome ``(s, a) -> (prob, s', r, terminated)``.

    Attributes:
        n_states: ``|S|``.
        n_actions: ``|A|`` (controls).
        src, act, dst: Per outcome, the state, the control and the next state.
        prob, reward: Per outcome, its probability and reward.
        terminated: Per outcome, whether it ends the episode.
        initial: The reset distribution over states, shape ``(|S|,)``.
        goal_states: States whose entry counts as reaching the task's goal.

    Example:
        >>> mdp = TabularMDP.from_transitions(
        ...     {0: {0: [(1.0, 1, 0.0, False)]}, 1: {0: [(1.0, 1, 1.0, True)]}}, [1.0, 0.0]
        ... )
        >>> mdp.n_states, mdp.n_actions, mdp.alive[0].tolist()
        (2, 1, [[0.0, 1.0], [0.0, 0.0]])
    """

    n_states: int
    n_actions: int
    src: np.ndarray
    act: np.ndarray
    dst: np.ndarray
    prob: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    initial: np.ndarray
    goal_states: frozenset[int] = field(default_factory=frozenset)

    @classmethod
    def from_transitions(
        cls,
        P: Any,
        initial: Any,
        goal_states: Any = (),
    ) -> TabularMDP:
        """Build from ``P[s][a] = [(prob, next_s, reward, terminated), ...]``.

        ``P`` may be a dict or a list indexed by state, then by control. Every state
        needs the same number of controls and outcome probabilities summing to 1.
        """
        states = sorted(P) if isinstance(P, dict) else list(range(len(P)))
        if not states or states != list(range(len(states))):
            raise ValueError(f"P must be indexed by states 0..n-1; got keys {states[:5]}...")
        n = len(states)
        n_actions = len(P[0])
        rows: list[tuple[int, int, int, float, float, bool]] = []
        for s in states:
            if len(P[s]) != n_actions:
                raise ValueError(f"P[{s}] has {len(P[s])} controls; P[0] has {n_actions}")
            for a in range(n_actions):
                outcomes = P[s][a]
                total = 0.0
                for p, s2, r, term in outcomes:
                    if not 0 <= int(s2) < n:
                        raise ValueError(f"P[{s}][{a}] leads to state {s2} outside 0..{n - 1}")
                    rows.append((s, a, int(s2), float(p), float(r), bool(term)))
                    total += float(p)
                if abs(total - 1.0) > 1e-6:
                    raise ValueError(f"P[{s}][{a}] probabilities sum to {total}, not 1")
        src, act, dst, prob, reward, term = (np.array(col) for col in zip(*rows, strict=True))
        init = np.asarray(initial, dtype=np.float64)
        if init.shape != (n,) or abs(init.sum() - 1.0) > 1e-6 or (init < 0).any():
            raise ValueError(f"initial must be a distribution over {n} states; got {init}")
        return cls(
            n_states=n,
            n_actions=n_actions,
            src=src.astype(np.int64),
            act=act.astype(np.int64),
            dst=dst.astype(np.int64),
            prob=prob.astype(np.float64),
            reward=reward.astype(np.float64),
            terminated=term.astype(bool),
            initial=init,
            goal_states=frozenset(int(g) for g in goal_states),
        )

    # ------------------------------------------------------------ dense tables
    def _dense(self, mask: np.ndarray, weight: np.ndarray) -> np.ndarray:
        """``out[a, s, s'] = sum of weight over the masked outcomes (s, a) -> s'``."""
        out = np.zeros((self.n_actions, self.n_states, self.n_states))
        np.add.at(out, (self.act[mask], self.src[mask], self.dst[mask]), weight[mask])
        return out

    def _per_sa(self, mask: np.ndarray, weight: np.ndarray) -> np.ndarray:
        """``out[s, a] = sum of weight over the masked outcomes of (s, a)``."""
        out = np.zeros((self.n_states, self.n_actions))
        np.add.at(out, (self.src[mask], self.act[mask]), weight[mask])
        return out

    @property
    def alive(self) -> np.ndarray:
        """``alive[a, s, s']``: probability of ``s -> s'`` under ``a`` without ending."""
        return self._dense(~self.terminated, self.prob)

    def alive_by_reward(self) -> tuple[np.ndarray, np.ndarray]:
        """The non-ending outcomes split by their (distinct) reward values.

        Returns ``(values, tables)``: ``values[k]`` is a reward value and
        ``tables[k, a, s, s']`` the probability of a non-ending ``s -> s'`` paying it.
        """
        live = ~self.terminated
        values: list[float] = []
        for r in np.sort(self.reward[live]):
            if not values or r - values[-1] > REWARD_ATOL:
                values.append(float(r))
        tables = (
            np.stack(
                [
                    self._dense(live & (np.abs(self.reward - v) <= REWARD_ATOL), self.prob)
                    for v in values
                ]
            )
            if values
            else np.zeros((0, self.n_actions, self.n_states, self.n_states))
        )
        return np.array(values), tables

    def reward_tables(self) -> dict[str, np.ndarray]:
        """Per ``(s, a)`` sums of the outcome table, and per ``(a, s, s')`` reward flows.

        Keys: ``r_all`` (expected reward), ``r_alive`` / ``r_end`` (the parts from
        non-ending / ending outcomes), ``end`` (probability of ending), ``rpos_alive`` /
        ``rneg_alive`` (``[a, s, s']``: probability times the positive / negative part
        of the reward, non-ending outcomes), ``goal`` (probability of ending in a goal
        state).
        """
        pr = self.prob * self.reward
        live = ~self.terminated
        everything = np.ones_like(live)
        goal = np.isin(self.dst, list(self.goal_states)) & self.terminated
        return {
            "r_all": self._per_sa(everything, pr),
            "r_alive": self._per_sa(live, pr),
            "r_end": self._per_sa(self.terminated, pr),
            "end": self._per_sa(self.terminated, self.prob),
            "rpos_alive": self._dense(live, self.prob * np.maximum(self.reward, 0.0)),
            "rneg_alive": self._dense(live, self.prob * np.minimum(self.reward, 0.0)),
            "goal": self._per_sa(goal, self.prob),
        }


def tables_from_env(env: Any, goal_states: Any = None) -> TabularMDP:
    """The :class:`TabularMDP` of a tabular env (a toy-text env, or one wrapping it).

    The env (or its ``unwrapped``) must expose ``P`` and ``initial_state_distrib``.
    ``goal_states`` defaults to the env's own ``goal_states`` attribute if it has one,
    else the states entered by a transition that ends the episode with a positive
    reward, else (no such transition, e.g. CliffWalking) every state entered by a
    transition that ends the episode.

    Example:
        >>> import gymnasium as gym
        >>> mdp = tables_from_env(gym.make("FrozenLake-v1"))
        >>> mdp.n_states, mdp.n_actions, sorted(mdp.goal_states)
        (16, 4, [15])
    """
    base = getattr(env, "unwrapped", env)
    P = getattr(base, "P", None)
    initial = getattr(base, "initial_state_distrib", None)
    if P is None or initial is None:
        raise ValueError(
            f"env must be tabular: expose P[s][a] = [(prob, next_s, reward, terminated)] "
            f"and initial_state_distrib (Gymnasium's toy-text envs do); "
            f"{type(base).__name__} does not"
        )
    mdp = TabularMDP.from_transitions(P, initial)
    if goal_states is None:
        goal_states = getattr(base, "goal_states", None)
    if goal_states is None:
        ends = mdp.terminated & (mdp.prob > 0) & (mdp.src != mdp.dst)
        rewarded = ends & (mdp.reward > 0)
        goal_states = set(mdp.dst[rewarded if rewarded.any() else ends].tolist())
    return TabularMDP(**{**mdp.__dict__, "goal_states": frozenset(int(g) for g in goal_states)})
