"""Two-player Atari Pong with per-agent observation costs (ale-py's bundled ROM, offline).

Built like PettingZoo's own modules: ``env(**kwargs)`` gives the AEC version and
``parallel_env(**kwargs)`` the Parallel one (also ``pettingzoo.make("aec" | "parallel",
"acnomdp/pong_v0")`` once ``acnomdp_envs.multiagent`` is imported). Keywords: see
:func:`acnomdp_envs.multiagent.tasks.make`; the base env and its protocol:
``TASKS["pong_v0"]`` in :mod:`acnomdp_envs.multiagent.tasks`.

Example:
    >>> from acnomdp_envs.multiagent import pong_v0
    >>> env = pong_v0.parallel_env(cost=0.001, max_cycles=50)
    >>> env.observation_space("first_0").shape  # flag column: 160 -> 161
    (210, 161, 3)
    >>> obs, infos = env.reset(seed=0)
    >>> obs, rewards, *_, infos = env.step({"first_0": 1, "second_0": 1 + 6})
    >>> infos["first_0"]["measured"], infos["second_0"]["measured"]
    (False, True)
"""

from __future__ import annotations

from typing import Any

from acnomdp_envs.multiagent.aec import AECACNOMDPWrapper
from acnomdp_envs.multiagent.parallel import ParallelACNOMDPWrapper
from acnomdp_envs.multiagent.tasks import make_aec, make_parallel

TASK = "pong_v0"


def env(**kwargs: Any) -> AECACNOMDPWrapper:
    """The AEC version (agents act in turn)."""
    return make_aec(TASK, **kwargs)


def parallel_env(**kwargs: Any) -> ParallelACNOMDPWrapper:
    """The Parallel version (all agents act at once)."""
    return make_parallel(TASK, **kwargs)
