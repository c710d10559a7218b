"""pytest configuration shared by the whole repository.

The multi-agent subpackage needs the ``multiagent`` extra (PettingZoo): without it its
doctests are not collected (``tests/test_multiagent.py`` skips itself).
"""

import importlib.util

collect_ignore_glob = (
    [] if importlib.util.find_spec("pettingzoo") is not None else ["acnomdp_envs/multiagent/*"]
)
