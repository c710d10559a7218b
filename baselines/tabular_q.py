"""Tabular Q-learning over (last measured state, steps since measurement), AMRL-Q style.

The agent's key is ``(s, j)``: the last measured state (decoded from the one-hot
observation of a tabular id) and the unmeasured env steps since (capped at
``max_blind``: at the cap it must measure). Its actions are the measure interface's
flat ``control + n * measure``. One Q-learning update per env step, epsilon-greedy
while training, greedy when ``train=False``. The key ignores the controls since the
last measurement, which the exact optimum uses: the gap to the solver's optimum is
what this baseline shows.

Train and evaluate (writes ``runs/tabular_q/<task>/q.npz`` and ``eval.json``)::

    python -m baselines.tabular_q --env-id ACNOMDP-FrozenLake4x4-v0 --episodes 20000
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces


@dataclass(frozen=True)
class TabularQConfig:
    """Hyperparameters of :class:`TabularQAgent`.

    ``alpha_power``: the step size of a (key, action) pair's n-th update is
    ``max(alpha, n ** -alpha_power)`` (sample averages early on, which the slippery
    tasks need); ``None``: the constant ``alpha``.

    Example:
        >>> TabularQConfig(alpha=0.0)
        Traceback (most recent call last):
        ...
        ValueError: alpha must be in (0, 1]; got 0.0
    """

    alpha: float = 0.1
    alpha_power: float | None = 0.7
    gamma: float = 1.0
    epsilon_start: float = 1.0
    epsilon_end: float = 0.05
    epsilon_decay_steps: int = 200_000
    max_blind: int = 3
    optimistic_init: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 < self.alpha <= 1.0:
            raise ValueError(f"alpha must be in (0, 1]; got {self.alpha!r}")
        if self.alpha_power is not None and not 0.5 < self.alpha_power <= 1.0:
            raise ValueError(f"alpha_power must be None or in (0.5, 1]; got {self.alpha_power!r}")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"gamma must be in (0, 1]; got {self.gamma!r}")
        for name in ("epsilon_start", "epsilon_end"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1]; got {getattr(self, name)!r}")
        if self.epsilon_decay_steps < 1:
            raise ValueError(f"epsilon_decay_steps must be >= 1; got {self.epsilon_decay_steps!r}")
        if self.max_blind < 0:
            raise ValueError(f"max_blind must be >= 0; got {self.max_blind!r}")


class TabularQAgent:
    """Q-learning on ``(last measured state, steps since)``, leaderboard protocol.

    Args:
        observation_space: A one-hot ``Box`` (with the freshness flag: the measure
            interface's default) of a tabular id.
        action_space: The flat ``Discrete(2n)`` measure action space.
        train: Explore and learn (``False``: greedy and frozen, for evaluation).
        config: A :class:`TabularQConfig`, or its fields as keyword arguments.

    Example:
        >>> import gymnasium as gym
        >>> import acnomdp_envs
        >>> env = gym.make("ACNOMDP-TrapChain-v0")
        >>> agent = TabularQAgent(env.observation_space, env.action_space, max_blind=2)
        >>> agent.q.shape  # (states, 0..max_blind steps since, 2n actions)
        (10, 3, 4)
    """

    interface = "measure"
    action_encoding = "flat"

    def __init__(
        self,
        observation_space: spaces.Space[Any],
        action_space: spaces.Space[Any],
        train: bool = True,
        config: TabularQConfig | None = None,
        **kwargs: Any,
    ) -> None:
        self.config = config or TabularQConfig(**kwargs)
        if not isinstance(action_space, spaces.Discrete) or action_space.n % 2:
            raise ValueError(f"action_space must be a flat Discrete(2n); got {action_space}")
        if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != 1:
            raise ValueError(
                f"observation_space must be a 1-D one-hot Box; got {observation_space}"
            )
        self.n_controls = int(action_space.n) // 2
        # One-hot plus the freshness flag (the measure interface's default array mode).
        self.n_states = int(observation_space.shape[0]) - 1
        cfg = self.config
        self.q = np.full(
            (self.n_states, cfg.max_blind + 1, 2 * self.n_controls), cfg.optimistic_init
        )
        self.visits = np.zeros(self.q.shape, np.int64)
        self.train = train
        self.steps = 0
        self.rng = np.random.default_rng()
        self.reset(None)

    @property
    def epsilon(self) -> float:
        """The current exploration rate (linear decay over env steps)."""
        cfg = self.config
        frac = min(1.0, self.steps / cfg.epsilon_decay_steps)
        return cfg.epsilon_start + frac * (cfg.epsilon_end - cfg.epsilon_start)

    def reset(self, seed: int | None) -> None:
        """Start an episode (the reset observation is measured)."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self._key: tuple[int, int] | None = None
        self._action = -1
        self._pending: tuple[tuple[int, int], int, float] | None = None

    def _next_key(self, observation: Any) -> tuple[int, int]:
        obs = np.asarray(observation)
        fresh = bool(obs[-1] > 0.5)
        if fresh or self._key is None:
            return int(np.argmax(obs[: self.n_states])), 0
        s, j = self._key
        return s, j + 1

    def act(self, observation: Any) -> int:
        """Epsilon-greedy (training) or greedy action; learns from the last step."""
        key = self._next_key(observation)
        q = self.q[key]
        if self._pending is not None and self.train:
            k0, a0, r0 = self._pending
            self._update(k0, a0, r0 + self.config.gamma * float(self._allowed_max(key)))
        self._pending = None
        n = self.n_controls
        must_measure = key[1] >= self.config.max_blind
        if self.train and self.rng.random() < self.epsilon:
            control = int(self.rng.integers(n))
            measure = True if must_measure else bool(self.rng.integers(2))
            action = control + n * int(measure)
        else:
            candidates = q[n:] if must_measure else q
            action = int(np.argmax(candidates)) + (n if must_measure else 0)
        self._key, self._action = key, action
        return action

    def _update(self, key: tuple[int, int], action: int, target: float) -> None:
        cfg = self.config
        self.visits[key][action] += 1
        alpha = cfg.alpha
        if cfg.alpha_power is not None:
            alpha = max(alpha, float(self.visits[key][action]) ** -cfg.alpha_power)
        self.q[key][action] += alpha * (target - self.q[key][action])

    def _allowed_max(self, key: tuple[int, int]) -> float:
        q = self.q[key]
        return float(q[self.n_controls :].max() if key[1] >= self.config.max_blind else q.max())

    def observe(
        self, reward: float, terminated: bool, truncated: bool, info: dict[str, Any]
    ) -> None:
        """Queue the update (done at the next ``act``), or apply it if the episode ended."""
        if not self.train or self._key is None:
            return
        self.steps += 1
        if terminated:
            self._update(self._key, self._action, float(reward))
        elif not truncated:  # (a truncated step has no next key: it is not learned from)
            self._pending = (self._key, self._action, float(reward))

    def save(self, path: str | Path) -> None:
        """Write the Q-table and the config."""
        np.savez(path, q=self.q, config=json.dumps(asdict(self.config)))

    def load(self, path: str) -> None:
        """Load a Q-table written by :meth:`save`; the agent then plays greedily."""
        data = np.load(path)
        if data["q"].shape != self.q.shape:
            raise ValueError(f"Q-table {path} has shape {data['q'].shape}; expected {self.q.shape}")
        self.q = data["q"]
        self.train = False


def run_episodes(
    env: gym.Env[Any, Any], agent: TabularQAgent, episodes: int, seed: int
) -> list[float]:
    """Play ``episodes`` seeded episodes; the costed return of each."""
    returns = []
    for e in range(episodes):
        obs, _ = env.reset(seed=seed + e)
        agent.reset(seed + e)
        done, total = False, 0.0
        while not done:
            obs, reward, term, trunc, info = env.step(agent.act(obs))
            agent.observe(float(reward), bool(term), bool(trunc), info)
            total += float(reward)
            done = bool(term or trunc)
        returns.append(total)
    return returns


def main(argv: list[str] | None = None) -> None:
    """Train on one tabular id, evaluate greedily, compare with the solver's optimum."""
    import acnomdp_envs
    from acnomdp_envs.tabular import reference_values, regret

    p = argparse.ArgumentParser(description="Tabular Q-learning on a tabular ACNOMDP id")
    p.add_argument("--env-id", default="ACNOMDP-FrozenLake4x4-v0")
    p.add_argument("--episodes", type=int, default=20_000)
    p.add_argument("--eval-episodes", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-blind", type=int, default=3)
    p.add_argument("--alpha", type=float, default=0.01, help="the step size's floor")
    p.add_argument("--alpha-power", type=float, default=0.7)
    p.add_argument("--epsilon-decay-steps", type=int, default=200_000)
    p.add_argument("--out", type=Path, default=Path("runs/tabular_q"))
    args = p.parse_args(argv)
    if args.episodes < 1 or args.eval_episodes < 2:
        p.error("--episodes must be >= 1 and --eval-episodes >= 2")
    assert acnomdp_envs.TASKS  # the ids are registered
    env = gym.make(args.env_id)
    cfg = TabularQConfig(
        alpha=args.alpha,
        alpha_power=args.alpha_power,
        max_blind=args.max_blind,
        epsilon_decay_steps=args.epsilon_decay_steps,
    )
    agent = TabularQAgent(env.observation_space, env.action_space, config=cfg)
    start = time.perf_counter()
    run_episodes(env, agent, args.episodes, seed=args.seed * 1_000_000)
    train_s = time.perf_counter() - start
    agent.train = False
    returns = np.array(run_episodes(env, agent, args.eval_episodes, seed=10_000_000))
    ref = reference_values(args.env_id)
    score = float(returns.mean())
    out = args.out / args.env_id
    out.mkdir(parents=True, exist_ok=True)
    agent.save(out / "q.npz")
    result = {
        "env_id": args.env_id,
        "config": asdict(cfg),
        "train_episodes": args.episodes,
        "train_env_steps": agent.steps,
        "train_s": train_s,
        "eval_episodes": args.eval_episodes,
        "mean": score,
        "se": float(returns.std(ddof=1) / np.sqrt(returns.size)),
        "optimum": [ref["measure"]["lower"], ref["measure"]["upper"]],
        "always_measure": ref["always_measure"]["value"],
        "regret": regret(score, ref, "measure", baseline=ref["always_measure"]["value"]),
    }
    (out / "eval.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
