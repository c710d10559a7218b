"""OSMBOA on ACNOMDP-Acrobot-v0 (c = -0.85, 200 env steps): the paper's settings."""

from baselines.config import RunConfig
from baselines.configs.shared import CLASSIC

RUN = RunConfig(env_id="ACNOMDP-Acrobot-v0", agent="osmboa", total_env_steps=500_000)
DQN = CLASSIC
