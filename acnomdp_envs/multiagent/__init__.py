"""Multi-agent AC-NOMDPs on PettingZoo: per-agent measurement costs, AEC and Parallel.

Needs the ``multiagent`` extra (PettingZoo); ``import acnomdp_envs`` never imports
this subpackage. Importing it registers the ready-made envs in PettingZoo's registry
(``acnomdp/pong_v0``, ``acnomdp/cooperative_pong_v0``, ``acnomdp/pistonball_v0``,
``acnomdp/rps_v0``, ``acnomdp/pursuit_v0``).

* :class:`ParallelMeasureWrapper`, :class:`ParallelMacroWrapper`: any PettingZoo
  ``ParallelEnv``; :class:`AECMeasureWrapper`, :class:`AECMacroWrapper`: any ``AECEnv``;
  :func:`wrap` picks the class. Every agent gets the single-agent semantics with its
  own cost, cost model, reward mode, stale fill and freshness flag (one value for all
  agents or a dict per agent).
* ``state()`` is withheld (:class:`StateWithheldError`) while any agent's view of the
  current state is unmeasured, unless the wrapper is built with ``expose_state=True``.

Example:
    >>> import pettingzoo
    >>> from acnomdp_envs.multiagent import wrap
    >>> env = wrap(pettingzoo.make("parallel", "classic/rps_v2"), cost=0.1, obs_mode="dict")
    >>> type(env).__name__, env.observation_space("player_0") is env.observation_space("player_0")
    ('ParallelMeasureWrapper', True)
"""

from __future__ import annotations

from typing import Any

import pettingzoo  # type: ignore[import-untyped]

from acnomdp_envs.config import INTERFACES, check_choice
from acnomdp_envs.multiagent import (
    cooperative_pong_v0,
    pistonball_v0,
    pong_v0,
    pursuit_v0,
    rps_v0,
)
from acnomdp_envs.multiagent.aec import AECACNOMDPWrapper, AECMacroWrapper, AECMeasureWrapper
from acnomdp_envs.multiagent.errors import (
    InvalidActionError,
    MissingActionError,
    StateWithheldError,
    UnknownAgentError,
)
from acnomdp_envs.multiagent.parallel import (
    ParallelACNOMDPWrapper,
    ParallelMacroWrapper,
    ParallelMeasureWrapper,
)
from acnomdp_envs.multiagent.tasks import TASKS, MultiAgentTask, make, register_envs


def wrap(
    env: Any, cost: Any, interface: str = "measure", **kwargs: Any
) -> AECACNOMDPWrapper | ParallelACNOMDPWrapper:
    """Wrap a PettingZoo AEC or Parallel env in the AC-NOMDP wrapper of ``interface``.

    Example:
        >>> import pettingzoo
        >>> env = wrap(pettingzoo.make("aec", "classic/rps_v2"), 0.1, "macro", obs_mode="dict")
        >>> type(env).__name__
        'AECMacroWrapper'
    """
    check_choice("interface", interface, INTERFACES)
    macro = interface == "macro"
    if isinstance(env, pettingzoo.AECEnv):
        return (AECMacroWrapper if macro else AECMeasureWrapper)(env, cost, **kwargs)
    if isinstance(env, pettingzoo.ParallelEnv):
        return (ParallelMacroWrapper if macro else ParallelMeasureWrapper)(env, cost, **kwargs)
    raise TypeError(f"wrap() takes a PettingZoo AECEnv or ParallelEnv; got {type(env).__name__}")


register_envs()

__all__ = [
    "TASKS",
    "AECACNOMDPWrapper",
    "AECMacroWrapper",
    "AECMeasureWrapper",
    "InvalidActionError",
    "MissingActionError",
    "MultiAgentTask",
    "ParallelACNOMDPWrapper",
    "ParallelMacroWrapper",
    "ParallelMeasureWrapper",
    "StateWithheldError",
    "UnknownAgentError",
    "cooperative_pong_v0",
    "make",
    "pistonball_v0",
    "pong_v0",
    "pursuit_v0",
    "register_envs",
    "rps_v0",
    "wrap",
]
