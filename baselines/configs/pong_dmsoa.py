"""DMSOA on ACNOMDP-Pong-v0 (c = 0.001, 21 points): the paper's settings (GPU)."""

from baselines.config import DQNConfig, RunConfig

RUN = RunConfig(
    env_id="ACNOMDP-Pong-v0",
    agent="dmsoa",
    total_env_steps=1_000_000,
    eval_episodes=3,
    checkpoint_interval=100_000,
    device="cuda",
)
DQN = DQNConfig(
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
