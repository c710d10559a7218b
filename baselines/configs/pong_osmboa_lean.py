"""OSMBOA on ACNOMDP-Pong-v0, compute-lean for CPU: ``--config lean`` (docs/PONG.md).

The paper's settings (``pong_osmboa.py``) with one gradient step every 8 decisions
instead of every decision, on the CPU (one torch thread) with cheap greedy validation.
OSMBOA decides every env step, so this is one update per 8 env steps: the rate the lean
DMSOA gets from one update per 4 decisions at its measured ~2 env steps per decision.
OSMBOA has one network already.
"""

import dataclasses

from baselines.configs.pong_osmboa import DQN as PAPER
from baselines.configs.shared import ATARI_LEAN_RUN

RUN = dataclasses.replace(ATARI_LEAN_RUN, agent="osmboa")
DQN = dataclasses.replace(PAPER, train_freq=8)
