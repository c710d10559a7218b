"""Butterfly pistonball (20 pistons, continuous) with per-agent observation costs.

Built like PettingZoo's own modules: ``env(**kwargs)`` gives the AEC version and
``parallel_env(**kwargs)`` the Parallel one (also ``pettingzoo.make("aec" | "parallel",
"acnomdp/pistonball_v0")`` once ``acnomdp_envs.multiagent`` is imported). Keywords: see
:func:`acnomdp_envs.multiagent.tasks.make`; the base env and its protocol:
``TASKS["pistonball_v0"]`` in :mod:`acnomdp_envs.multiagent.tasks`.

Example:
    >>> from acnomdp_envs.multiagent import pistonball_v0
    >>> env = pistonball_v0.parallel_env(max_cycles=5)
    >>> env.action_space("piston_0")  # (push, measure): measure when the last entry > 0.5
    Box([-1.  0.], 1.0, (2,), float32)
"""

from __future__ import annotations

from typing import Any

from acnomdp_envs.multiagent.aec import AECACNOMDPWrapper
from acnomdp_envs.multiagent.parallel import ParallelACNOMDPWrapper
from acnomdp_envs.multiagent.tasks import make_aec, make_parallel

TASK = "pistonball_v0"


def env(**kwargs: Any) -> AECACNOMDPWrapper:
    """The AEC version (agents act in turn)."""
    return make_aec(TASK, **kwargs)


def parallel_env(**kwargs: Any) -> ParallelACNOMDPWrapper:
    """The Parallel version (all agents act at once)."""
    return make_parallel(TASK, **kwargs)
