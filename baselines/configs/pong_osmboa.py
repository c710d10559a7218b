"""OSMBOA on ACNOMDP-Pong-v0 (c = 0.001, 21 points): the paper's settings (GPU)."""

import dataclasses

from baselines.configs.shared import ATARI, ATARI_RUN

RUN = dataclasses.replace(ATARI_RUN, agent="osmboa")
DQN = ATARI
