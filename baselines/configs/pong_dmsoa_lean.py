"""DMSOA on ACNOMDP-Pong-v0, compute-lean for CPU: ``--config lean`` (docs/PONG.md).

The paper's settings (``pong_dmsoa.py``) with three deviations, chosen by measurement
so that 1M env steps fit in a CPU run of a few hours: one gradient step every 4
decisions (the Nature-DQN / SB3 Atari default) instead of every decision, one shared
CNN torso for ``Q_c`` and ``Q_m`` instead of two networks, and the CPU (one torch
thread) with cheap greedy validation.
"""

import dataclasses

from baselines.configs.pong_dmsoa import DQN as PAPER
from baselines.configs.shared import ATARI_LEAN_RUN

RUN = dataclasses.replace(ATARI_LEAN_RUN, agent="dmsoa")
DQN = dataclasses.replace(PAPER, train_freq=4, shared_torso=True)
