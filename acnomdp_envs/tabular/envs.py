"""Tabular base envs: a Gymnasium env played from its tables, one-hot observations.

:class:`TabularEnv` steps a :class:`~acnomdp_envs.tabular.mdp.TabularMDP` and observes
the state one-hot (``Box(0, 1, (|S|,), float32)``), so the AC-NOMDP wrappers can append
their freshness flag and every stale fill works, and network agents get the one-hot
input the papers on tabular AC-NOMDPs use. It exposes ``P``,
``initial_state_distrib`` and ``goal_states`` like a toy-text env, so the solver reads
the very tables the env samples from.

Sources (``source=``): ``"FrozenLake-v1"``, ``"FrozenLake8x8-v1"``, ``"CliffWalking-v1"``
(Gymnasium's toy-text envs, ``source_kwargs`` passed to them, rendered by them) and
``"TrapChain"`` (:func:`trap_chain`, designed here).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from acnomdp_envs.tabular.mdp import TabularMDP, tables_from_env

TOY_TEXT_SOURCES = ("FrozenLake-v1", "FrozenLake8x8-v1", "CliffWalking-v1")
SOURCES = (*TOY_TEXT_SOURCES, "TrapChain")


def trap_chain(
    length: int = 10,
    trap: int = 6,
    slip: float = 0.2,
    goal_reward: float = 1.0,
    step_reward: float = 0.0,
) -> tuple[dict[int, dict[int, list[tuple[float, int, float, bool]]]], np.ndarray, set[int]]:
    """A corridor ``0..length-1`` with a pit at ``trap`` that only a jump crosses.

    Controls: ``0`` walk (to ``s+1`` with probability ``1 - slip``, else stay), ``1``
    jump (to ``s+2`` with probability ``1 - slip``, else stay). Entering ``trap`` ends
    the episode with reward 0; entering the last cell (the goal) ends it with
    ``goal_reward``; every other step pays ``step_reward``. Each control is safe
    everywhere but one cell: a walk from ``trap - 1`` and a jump from ``trap - 2`` fall
    into the pit. The agent can move blind most of the way, but must know which of
    those two cells it is in before it passes the pit: the measurement pays off only
    at the goal, many steps later.

    Example:
        >>> P, initial, goals = trap_chain(length=5, trap=3)
        >>> P[2][0]  # just before the pit: walking falls in,
        [(0.8, 3, 0.0, True), (0.2, 2, 0.0, False)]
        >>> P[2][1]  # jumping crosses it
        [(0.8, 4, 1.0, True), (0.2, 2, 0.0, False)]
    """
    if not 1 < trap < length - 1:
        raise ValueError(f"trap must be in 2..length-2; got trap={trap}, length={length}")
    if not 0.0 <= slip < 1.0:
        raise ValueError(f"slip must be in [0, 1); got {slip!r}")
    goal = length - 1

    def to(s2: int) -> tuple[int, float, bool]:
        s2 = min(s2, goal)
        if s2 == trap:
            return s2, 0.0, True
        if s2 == goal:
            return s2, goal_reward, True
        return s2, step_reward, False

    P: dict[int, dict[int, list[tuple[float, int, float, bool]]]] = {}
    for s in range(length):
        if s in (trap, goal):
            P[s] = {a: [(1.0, s, 0.0, True)] for a in range(2)}
            continue
        P[s] = {
            a: [(p, *to(s2)) for p, s2 in ((1 - slip, s + 1 + a), (slip, s)) if p > 0]
            for a in (0, 1)
        }
    initial = np.zeros(length)
    initial[0] = 1.0
    return P, initial, {goal}


class TabularEnv(gym.Env[np.ndarray, np.int64]):
    """A tabular MDP as a Gymnasium env with one-hot observations.

    Args:
        source: One of :data:`SOURCES`.
        render_mode: ``"rgb_array"`` or ``"ansi"`` (or ``None``).
        source_kwargs: Keyword arguments of the source (e.g. ``is_slippery``).

    Example:
        >>> env = TabularEnv("FrozenLake-v1")
        >>> obs, info = env.reset(seed=0)
        >>> env.observation_space.shape, int(obs.argmax()), info["state"]
        ((16,), 0, 0)
    """

    metadata = {"render_modes": ["rgb_array", "ansi"], "render_fps": 4}  # noqa: RUF012

    def __init__(
        self,
        source: str = "FrozenLake-v1",
        render_mode: str | None = None,
        source_kwargs: dict[str, Any] | None = None,
    ) -> None:
        if source not in SOURCES:
            raise ValueError(f"source must be one of {SOURCES}; got {source!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}; "
                f"got {render_mode!r}"
            )
        self.source = source
        self.render_mode = render_mode
        kwargs = dict(source_kwargs or {})
        self._toy: Any = None
        if source in TOY_TEXT_SOURCES:
            self._toy = gym.make(source, render_mode=render_mode, **kwargs).unwrapped
            self.mdp = tables_from_env(self._toy)
            self.P: Any = self._toy.P
        else:
            P, initial, goals = trap_chain(**kwargs)
            self.mdp = TabularMDP.from_transitions(P, initial, goals)
            self.P = P
        self.initial_state_distrib = self.mdp.initial
        self.goal_states = set(self.mdp.goal_states)
        n, self._n_actions = self.mdp.n_states, self.mdp.n_actions
        self.observation_space = spaces.Box(0.0, 1.0, (n,), np.float32)
        self.action_space = spaces.Discrete(self._n_actions)
        self._eye = np.eye(n, dtype=np.float32)
        # Per (s, a): the outcome rows and their cumulative probabilities.
        order = np.lexsort((np.arange(self.mdp.src.size), self.mdp.act, self.mdp.src))
        self._rows = order
        keys = self.mdp.src[order] * self._n_actions + self.mdp.act[order]
        self._starts = np.searchsorted(keys, np.arange(n * self._n_actions + 1))
        self._cum = np.cumsum(self.mdp.prob[order])
        self.s = 0
        self.lastaction: int | None = None

    def _sample_row(self, s: int, a: int) -> int:
        lo, hi = self._starts[s * self._n_actions + a], self._starts[s * self._n_actions + a + 1]
        base = self._cum[lo - 1] if lo > 0 else 0.0
        u = base + self.np_random.random() * (self._cum[hi - 1] - base)
        i = min(int(np.searchsorted(self._cum[lo:hi], u, side="right")), hi - lo - 1)
        return int(self._rows[lo + i])

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw the start state from ``initial_state_distrib``."""
        super().reset(seed=seed)
        init = self.mdp.initial
        first = int(np.searchsorted(np.cumsum(init), self.np_random.random(), "right"))
        self.s = min(first, init.size - 1)
        self.lastaction = None
        return self._eye[self.s].copy(), {"state": self.s}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Sample one outcome of the tables."""
        a = int(action)
        if not 0 <= a < self._n_actions:
            raise ValueError(f"action must be in 0..{self._n_actions - 1}; got {action!r}")
        row = self._sample_row(self.s, a)
        self.s = int(self.mdp.dst[row])
        self.lastaction = a
        reward = float(self.mdp.reward[row])
        terminated = bool(self.mdp.terminated[row])
        info = {"state": self.s, "goal": terminated and self.s in self.goal_states}
        return self._eye[self.s].copy(), reward, terminated, False, info

    def render(self) -> Any:
        """The source's own frame (toy-text sources), or a drawn corridor (TrapChain)."""
        if self.render_mode is None:
            return None
        if self._toy is not None:
            self._toy.s = self.s
            self._toy.lastaction = self.lastaction
            return self._toy.render()
        n = self.mdp.n_states
        goal = next(iter(self.goal_states))
        ends = [s for s in range(n) if self.P[s][0] == [(1.0, s, 0.0, True)]]
        trap = next(s for s in ends if s != goal)
        if self.render_mode == "ansi":
            cells = ["G" if s == goal else "^" if s == trap else "." for s in range(n)]
            cells[self.s] = "A"
            return "".join(cells) + "\n"
        frame = np.full((16, 16 * n, 3), 230, np.uint8)
        frame[:, 16 * trap : 16 * (trap + 1)] = (60, 60, 60)
        frame[:, 16 * goal : 16 * (goal + 1)] = (80, 200, 80)
        frame[4:12, 16 * self.s + 4 : 16 * self.s + 12] = (200, 60, 60)
        return frame

    def close(self) -> None:
        """Close the source env (its pygame window, if any)."""
        if self._toy is not None:
            self._toy.close()
