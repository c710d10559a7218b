"""OSMBOA on ACNOMDP-LunarLander-v0 (c = 0.1, 400 env steps): the paper's settings."""

from baselines.config import DQNConfig, RunConfig

RUN = RunConfig(env_id="ACNOMDP-LunarLander-v0", agent="osmboa", total_env_steps=750_000)
DQN = DQNConfig(
    lr=1e-3,
    buffer_size=30_000,
    batch_size=64,
    learning_starts=10_000,
    target_update_interval=100,
    n_step=3,
    eps_decay_steps=569_500,
    eps_final=0.01,
    hidden_sizes=(128,),
)
