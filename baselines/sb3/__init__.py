"""Stable-Baselines3 entries on the measure interface: DQN, PPO and sb3-contrib's
RecurrentPPO, trained on the leaderboard tracks' envs like any third-party agent.

Modules: :mod:`~baselines.sb3.config` (one typed config per method and track),
:mod:`~baselines.sb3.train` (CLI, resumable), :mod:`~baselines.sb3.agent` (the
leaderboard entry that plays a saved ``policy.pt``). Needs the ``baselines`` extra
(stable-baselines3, sb3-contrib).
"""
