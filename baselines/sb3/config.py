"""Typed configurations of the Stable-Baselines3 entries: one per method and track.

Three methods play the **measure interface** (flat ``Discrete(2n)`` actions: control +
n x measure; observation: the last measured state and the freshness flag), like any
third-party agent would:

* ``dqn``: Stable-Baselines3's DQN (no memory);
* ``ppo``: Stable-Baselines3's PPO (no memory);
* ``recurrent_ppo``: sb3-contrib's RecurrentPPO (an LSTM: it can count the steps since
  its last measurement and carry what it saw).

A :class:`TrackSettings` copies a leaderboard track's env id and kwargs (the baselines
never import the harness; ``tests/test_sb3.py`` holds the copies equal to
``leaderboard/tracks/*.json``). :data:`CONFIGS` holds one :class:`SB3Config` per
(track, method): the hyperparameters of the published runs.

Example:
    >>> cfg = config_for("cartpole-sticky", "ppo")
    >>> cfg.track.env_id, cfg.total_env_steps, cfg.params.n_envs
    ('ACNOMDP-CartPole-v0', 100000, 8)
    >>> config_for("cartpole-sticky", "a2c")
    Traceback (most recent call last):
    ...
    ValueError: method must be one of ('dqn', 'ppo', 'recurrent_ppo'); got 'a2c'
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Literal

Method = Literal["dqn", "ppo", "recurrent_ppo"]
METHODS: tuple[Method, ...] = ("dqn", "ppo", "recurrent_ppo")


@dataclass(frozen=True)
class TrackSettings:
    """The env a leaderboard track plays: its id and kwargs, interface ``measure``.

    Attributes:
        name: The track's name (``leaderboard/tracks/<name>.json``).
        env_id: The registered id.
        env_kwargs: The track's ``env_kwargs``, as in its json.
    """

    name: str
    env_id: str
    env_kwargs: dict[str, Any]


@dataclass(frozen=True)
class DQNParams:
    """Stable-Baselines3 DQN's arguments (same names; ``net_arch`` of the Q network).

    Attributes:
        learning_rate: Adam learning rate.
        buffer_size: Replay capacity (transitions).
        learning_starts: Env steps before the first update.
        batch_size: Minibatch size.
        gamma: Discount per decision (= per env step on the measure interface).
        train_freq: Env steps between updates.
        gradient_steps: Gradient steps per update.
        target_update_interval: Env steps between target syncs.
        exploration_fraction: Share of the budget over which epsilon decays.
        exploration_final_eps: Final epsilon.
        net_arch: Hidden layer sizes.
        n_envs: Parallel envs (1: DQN's updates count env steps of one env).
    """

    learning_rate: float = 1e-3
    buffer_size: int = 50_000
    learning_starts: int = 1_000
    batch_size: int = 64
    gamma: float = 0.99
    train_freq: int = 4
    gradient_steps: int = 1
    target_update_interval: int = 1_000
    exploration_fraction: float = 0.3
    exploration_final_eps: float = 0.02
    net_arch: tuple[int, ...] = (64, 64)
    n_envs: int = 1


@dataclass(frozen=True)
class PPOParams:
    """PPO's arguments (RecurrentPPO takes the same ones and the LSTM's).

    Attributes:
        n_envs: Parallel envs (one ``DummyVecEnv``, stepped in this process).
        learning_rate: Adam learning rate (decayed linearly to 0 if ``linear_lr``).
        linear_lr: Decay the learning rate linearly over the budget.
        n_steps: Steps per env per rollout.
        batch_size: Minibatch size.
        n_epochs: Passes over each rollout.
        gamma: Discount per decision.
        gae_lambda: GAE lambda.
        clip_range: PPO clip.
        ent_coef: Entropy bonus.
        net_arch: Hidden layer sizes of the policy and the value heads.
        lstm_hidden_size: RecurrentPPO only: the LSTM's width (0 for PPO).
    """

    n_envs: int = 8
    learning_rate: float = 1e-3
    linear_lr: bool = True
    n_steps: int = 32
    batch_size: int = 256
    n_epochs: int = 20
    gamma: float = 0.98
    gae_lambda: float = 0.8
    clip_range: float = 0.2
    ent_coef: float = 0.0
    net_arch: tuple[int, ...] = (64, 64)
    lstm_hidden_size: int = 0


@dataclass(frozen=True)
class SB3Config:
    """One training run's settings.

    Attributes:
        method: ``dqn``, ``ppo`` or ``recurrent_ppo``.
        track: The track's env (train on exactly what the track scores).
        params: The method's hyperparameters.
        total_env_steps: Budget in env steps (= decisions on the measure interface).
        checkpoint_every: Env steps between resume checkpoints.
        seed_offset: Training env ``i`` of run ``seed`` is first reset with
            ``seed_offset + 100 * seed + i`` (small integers; the leaderboard's episodes
            are keyed 63-bit HMAC seeds, so training never sees them).
    """

    method: Method
    track: TrackSettings
    params: DQNParams | PPOParams
    total_env_steps: int
    checkpoint_every: int = 20_000
    seed_offset: int = 0

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}; got {self.method!r}")
        wants = DQNParams if self.method == "dqn" else PPOParams
        if not isinstance(self.params, wants):
            raise ValueError(f"params of method {self.method!r} must be {wants.__name__}")
        if self.method == "recurrent_ppo" and self.lstm_size() < 1:
            raise ValueError("params.lstm_hidden_size must be >= 1 for recurrent_ppo")
        if self.total_env_steps < 1:
            raise ValueError(f"total_env_steps must be >= 1; got {self.total_env_steps}")
        if self.checkpoint_every < 1:
            raise ValueError(f"checkpoint_every must be >= 1; got {self.checkpoint_every}")

    def lstm_size(self) -> int:
        """The LSTM's width (0 without one)."""
        return self.params.lstm_hidden_size if isinstance(self.params, PPOParams) else 0


CARTPOLE_STICKY = TrackSettings(
    "cartpole-sticky",
    "ACNOMDP-CartPole-v0",
    {
        "cost": 2.0,
        "cost_model": "bonus",
        "reward_mode": "withhold",
        "time_limit": 200,
        "sticky_actions": 0.1,
    },
)
TRAPCHAIN = TrackSettings(
    "trapchain-regret",
    "ACNOMDP-TrapChain-v0",
    {"cost": 0.05, "cost_model": "penalty", "reward_mode": "withhold", "time_limit": 40},
)
LUNARLANDER_WIND = TrackSettings(
    "lunarlander-wind-defer",
    "ACNOMDP-LunarLander-v0",
    {
        "cost": 0.1,
        "cost_model": "bonus",
        "reward_mode": "defer",
        "time_limit": 400,
        "sticky_actions": 0.0,
        "base_kwargs": {"enable_wind": True, "wind_power": 10.0, "turbulence_power": 1.0},
    },
)
TRACKS: dict[str, TrackSettings] = {
    t.name: t for t in (CARTPOLE_STICKY, TRAPCHAIN, LUNARLANDER_WIND)
}

# RL Zoo's CartPole settings (DQN: its tuned CartPole-v1 entry; PPO and RecurrentPPO:
# its CartPole / CartPoleNoVel entries), at the budget stated per track.
_CARTPOLE_DQN = DQNParams(
    learning_rate=2.3e-3,
    buffer_size=100_000,
    learning_starts=1_000,
    batch_size=64,
    gamma=0.99,
    train_freq=256,
    gradient_steps=128,
    target_update_interval=10,
    exploration_fraction=0.16,
    exploration_final_eps=0.04,
    net_arch=(256, 256),
)
_CARTPOLE_PPO = PPOParams()
# RecurrentPPO: 5 epochs, not 20 (an LSTM pass over each sequence costs 4x a PPO one:
# 20 epochs ran 124 env steps/s here, 5 epochs 307).
_CARTPOLE_RPPO = PPOParams(n_epochs=5, net_arch=(64,), lstm_hidden_size=64)
# TrapChain: one-hot cells, a goal reward at the end of a ~6-step walk, some entropy.
_TABULAR_DQN = DQNParams(
    buffer_size=30_000,
    target_update_interval=500,
    exploration_fraction=0.4,
    exploration_final_eps=0.05,
)
_TABULAR_PPO = PPOParams(n_steps=64, n_epochs=10, gamma=0.99, gae_lambda=0.95, ent_coef=0.01)
_TABULAR_RPPO = replace(_TABULAR_PPO, n_epochs=4, net_arch=(64,), lstm_hidden_size=64)
# LunarLander: RL Zoo's LunarLander PPO settings, 1M env steps (about 27 min per run at
# the 622 env steps/s measured here); one run was trained, to 311k (baselines/README.md).
_LUNAR_PPO = PPOParams(
    n_envs=16,
    learning_rate=3e-4,
    linear_lr=False,
    n_steps=1024,
    batch_size=64,
    n_epochs=4,
    gamma=0.999,
    gae_lambda=0.98,
    ent_coef=0.01,
)


def _configs() -> dict[tuple[str, Method], SB3Config]:
    table: dict[tuple[str, Method], SB3Config] = {}
    for track, steps, dqn, ppo, rppo in (
        # budgets (DQN, PPO, RecurrentPPO) in env steps, cut to the CPU time there was:
        # DQN on CartPole at RL Zoo's 50k, RecurrentPPO at PPO's 100k
        (CARTPOLE_STICKY, (50_000, 100_000, 100_000), _CARTPOLE_DQN, _CARTPOLE_PPO, _CARTPOLE_RPPO),
        (TRAPCHAIN, (20_000, 20_000, 20_000), _TABULAR_DQN, _TABULAR_PPO, _TABULAR_RPPO),
        (
            LUNARLANDER_WIND,
            (1_000_000, 1_000_000, 1_000_000),
            DQNParams(),
            _LUNAR_PPO,
            replace(_LUNAR_PPO, net_arch=(64,), lstm_hidden_size=128),
        ),
    ):
        table[(track.name, "dqn")] = SB3Config("dqn", track, dqn, steps[0])
        table[(track.name, "ppo")] = SB3Config("ppo", track, ppo, steps[1])
        table[(track.name, "recurrent_ppo")] = SB3Config("recurrent_ppo", track, rppo, steps[2])
    return table


CONFIGS: dict[tuple[str, Method], SB3Config] = _configs()


def config_for(track: str, method: str) -> SB3Config:
    """The published run's config of ``method`` on ``track`` (a clear error otherwise)."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}; got {method!r}")
    if track not in TRACKS:
        raise ValueError(f"track must be one of {tuple(TRACKS)}; got {track!r}")
    return CONFIGS[(track, method)]  # type: ignore[index]
