"""Classic rock-paper-scissors with per-agent observation costs.

Built like PettingZoo's own modules: ``env(**kwargs)`` gives the AEC version and
``parallel_env(**kwargs)`` the Parallel one (also ``pettingzoo.make("aec" | "parallel",
"acnomdp/rps_v0")`` once ``acnomdp_envs.multiagent`` is imported). Keywords: see
:func:`acnomdp_envs.multiagent.tasks.make`; the base env and its protocol:
``TASKS["rps_v0"]`` in :mod:`acnomdp_envs.multiagent.tasks`.

Example:
    >>> from acnomdp_envs.multiagent import rps_v0
    >>> env = rps_v0.env(cost={"player_0": 0.2})  # player_1 keeps the default
    >>> env.configs["player_0"].cost, env.observation_space("player_0")["measured"]
    (0.2, Discrete(2))
"""

from __future__ import annotations

from typing import Any

from acnomdp_envs.multiagent.aec import AECACNOMDPWrapper
from acnomdp_envs.multiagent.parallel import ParallelACNOMDPWrapper
from acnomdp_envs.multiagent.tasks import make_aec, make_parallel

TASK = "rps_v0"


def env(**kwargs: Any) -> AECACNOMDPWrapper:
    """The AEC version (agents act in turn)."""
    return make_aec(TASK, **kwargs)


def parallel_env(**kwargs: Any) -> ParallelACNOMDPWrapper:
    """The Parallel version (all agents act at once)."""
    return make_parallel(TASK, **kwargs)
