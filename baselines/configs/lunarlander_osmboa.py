"""OSMBOA on ACNOMDP-LunarLander-v0 (c = 0.1, 400 env steps): the paper's settings."""

from baselines.config import RunConfig
from baselines.configs.shared import LUNARLANDER

RUN = RunConfig(env_id="ACNOMDP-LunarLander-v0", agent="osmboa", total_env_steps=750_000)
DQN = LUNARLANDER
