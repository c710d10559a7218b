"""pytest configuration of the baselines' doctests (``pytest baselines``, in the suite).

The DQN agents, their networks and the trainer need the ``baselines`` extra (torch):
without it their doctests are not collected, as ``tests/test_baselines.py`` skips
itself; everything else (configs, replay, reference and tabular agents, success rules,
callbacks) runs on the core install.
"""

import importlib.util

#: The modules whose doctests need torch.
NEEDS_TORCH = ["dmsoa.py", "dqn.py", "networks.py", "osmboa.py", "train.py"]

collect_ignore = [] if importlib.util.find_spec("torch") is not None else NEEDS_TORCH
