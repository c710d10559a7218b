"""The settings several configs share, written once.

The paper used one learner for CartPole and Acrobot, a longer-horizon one for
LunarLander and one for the ALE games, whichever agent plays; each
``<env>_<agent>.py`` picks its budget and these (``RUN`` and ``DQN`` stay one module
per env and agent: ``--config`` variants sit beside them).

Example:
    >>> LUNARLANDER.buffer_size, CLASSIC.buffer_size, ATARI.network
    (30000, 10000, 'cnn')
"""

import dataclasses

from baselines.config import DQNConfig, RunConfig

#: The paper's learner on CartPole and Acrobot (both agents).
CLASSIC = DQNConfig(
    lr=1e-3,
    buffer_size=10_000,
    batch_size=64,
    learning_starts=5_000,
    target_update_interval=100,
    n_step=3,
    eps_decay_steps=369_500,
    eps_final=0.01,
    hidden_sizes=(128,),
)

#: The paper's learner on LunarLander: a larger replay, a longer warm-up and decay
#: (OSMBOA; DMSOA's ``n_step`` is 1, see ``lunarlander_dmsoa.py``).
LUNARLANDER = dataclasses.replace(
    CLASSIC, buffer_size=30_000, learning_starts=10_000, eps_decay_steps=569_500
)

#: The paper's run on Pong (GPU), ``agent`` filled in by each config.
ATARI_RUN = RunConfig(
    env_id="ACNOMDP-Pong-v0",
    agent="dmsoa",
    total_env_steps=1_000_000,
    eval_episodes=3,
    checkpoint_interval=100_000,
    device="cuda",
)

#: The paper's learner on Pong (both agents).
ATARI = DQNConfig(
    lr=1e-4,
    buffer_size=50_000,
    batch_size=32,
    learning_starts=5_000,
    target_update_interval=500,
    n_step=3,
    eps_decay_steps=969_500,
    eps_final=0.005,
    network="cnn",
    frame_stack=4,
)

#: The compute-lean Pong run on the CPU (``--config lean``, docs/PONG.md): one torch
#: thread, cheap greedy validation, frequent checkpoints.
ATARI_LEAN_RUN = dataclasses.replace(
    ATARI_RUN,
    validation_interval=50_000,
    validation_episodes=2,
    checkpoint_interval=25_000,
    log_interval=5_000,
    device="cpu",
    torch_threads=1,
)
