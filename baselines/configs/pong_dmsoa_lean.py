"""DMSOA on ACNOMDP-Pong-v0, compute-lean for CPU: ``--config lean`` (docs/PONG.md).

The paper's settings (``pong_dmsoa.py``) with three deviations, chosen by measurement
so that 1M env steps fit in a CPU run of a few hours: one gradient step every 4
decisions (the Nature-DQN / SB3 Atari default) instead of every decision, one shared
CNN torso for ``Q_c`` and ``Q_m`` instead of two networks, and the CPU (one torch
thread) with cheap greedy validation.
"""

import dataclasses

from baselines.config import RunConfig
from baselines.configs.pong_dmsoa import DQN as PAPER

RUN = RunConfig(
    env_id="ACNOMDP-Pong-v0",
    agent="dmsoa",
    total_env_steps=1_000_000,
    eval_episodes=3,
    validation_interval=50_000,
    validation_episodes=2,
    checkpoint_interval=25_000,
    log_interval=5_000,
    device="cpu",
    torch_threads=1,
)
DQN = dataclasses.replace(PAPER, train_freq=4, shared_torso=True)
