"""Reference baselines for acnomdp-envs: OSMBOA and DMSOA on one double-DQN core.

Modules: :mod:`~baselines.config` (typed configs), :mod:`~baselines.replay` (sum tree,
prioritized and uniform n-step replay), :mod:`~baselines.networks` (MLP, Nature CNN,
Atari preprocessing), :mod:`~baselines.dqn` (the shared double-DQN core),
:mod:`~baselines.osmboa`, :mod:`~baselines.dmsoa`, :mod:`~baselines.reference_agents`
(untrained leaderboard agents), :mod:`~baselines.train` (CLI) and
:mod:`~baselines.plot`. Needs the ``baselines`` extra (torch; tqdm, matplotlib).
"""
