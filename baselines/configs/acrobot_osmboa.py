"""OSMBOA on ACNOMDP-Acrobot-v0 (c = -0.85, 200 env steps): the paper's settings."""

from baselines.config import DQNConfig, RunConfig

RUN = RunConfig(env_id="ACNOMDP-Acrobot-v0", agent="osmboa", total_env_steps=500_000)
DQN = DQNConfig(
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
