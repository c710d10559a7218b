"""Butterfly cooperative Pong with per-agent observation costs.

Built like PettingZoo's own modules: ``env(**kwargs)`` gives the AEC version and
``parallel_env(**kwargs)`` the Parallel one (also ``pettingzoo.make("aec" | "parallel",
"acnomdp/cooperative_pong_v0")`` once ``acnomdp_envs.multiagent`` is imported). Keywords: see
:func:`acnomdp_envs.multiagent.tasks.make`; the base env and its protocol:
``TASKS["cooperative_pong_v0"]`` in :mod:`acnomdp_envs.multiagent.tasks`.

Example:
    >>> from acnomdp_envs.multiagent import cooperative_pong_v0
    >>> env = cooperative_pong_v0.env(interface="macro")
    >>> env.action_space("paddle_0")  # (move, k): move + 3 * (k - 1)
    Discrete(9)
"""

from __future__ import annotations

from typing import Any

from acnomdp_envs.multiagent.aec import AECACNOMDPWrapper
from acnomdp_envs.multiagent.parallel import ParallelACNOMDPWrapper
from acnomdp_envs.multiagent.tasks import make_aec, make_parallel

TASK = "cooperative_pong_v0"


def env(**kwargs: Any) -> AECACNOMDPWrapper:
    """The AEC version (agents act in turn)."""
    return make_aec(TASK, **kwargs)


def parallel_env(**kwargs: Any) -> ParallelACNOMDPWrapper:
    """The Parallel version (all agents act at once)."""
    return make_parallel(TASK, **kwargs)
