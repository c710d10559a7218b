"""OSMBOA on ACNOMDP-Pong-v0, compute-lean for CPU: ``--config lean`` (docs/PONG.md).

The paper's settings (``pong_osmboa.py``) with one gradient step every 8 decisions
instead of every decision, on the CPU (one torch thread) with cheap greedy validation.
OSMBOA decides every env step, so this is one update per 8 env steps: the rate the lean
DMSOA gets from one update per 4 decisions at its measured ~2 env steps per decision.
OSMBOA has one network already.
"""

import dataclasses

from baselines.config import RunConfig
from baselines.configs.pong_osmboa import DQN as PAPER

RUN = RunConfig(
    env_id="ACNOMDP-Pong-v0",
    agent="osmboa",
    total_env_steps=1_000_000,
    eval_episodes=3,
    validation_interval=50_000,
    validation_episodes=2,
    checkpoint_interval=25_000,
    log_interval=5_000,
    device="cpu",
    torch_threads=1,
)
DQN = dataclasses.replace(PAPER, train_freq=8)
