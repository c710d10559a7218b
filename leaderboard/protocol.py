"""The plug-in protocol every scored agent implements, reference baselines included.

An agent is a class constructed as ``Agent(observation_space, action_space, **kwargs)``
that declares the AC-NOMDP interface it plays and answers observations with actions::

    class MyAgent:
        interface = "measure"        # or "macro"
        action_encoding = "flat"     # or "tuple"

        def __init__(self, observation_space, action_space, **kwargs): ...
        def reset(self, seed: int | None) -> None: ...          # start of an episode
        def act(self, observation): ...                         # -> an action
        # optional:
        def observe(self, reward, terminated, truncated, info) -> None: ...
        def load(self, path: str) -> None: ...                  # weights

The harness calls ``reset`` before every episode, then ``act`` / ``observe`` once per
decision with exactly what the AC-NOMDP gives the agent (the observation, the reward
paid and the agent-visible info), never the env or its ground truth. Agents are named
``"package.module:ClassName"`` or ``"path/to/file.py:ClassName"``.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path
from typing import Any, Literal, Protocol, runtime_checkable

from gymnasium import spaces

Interface = Literal["measure", "macro"]
Encoding = Literal["flat", "tuple"]


@runtime_checkable
class Agent(Protocol):
    """What the harness needs of an agent (see the module docstring)."""

    interface: Interface
    action_encoding: Encoding

    def reset(self, seed: int | None) -> None:
        """Start an episode."""

    def act(self, observation: Any) -> Any:
        """The action for ``observation``."""


def load_agent_class(name: str) -> type[Any]:
    """Import ``"package.module:Class"`` or ``"path/file.py:Class"``.

    Example:
        >>> load_agent_class("leaderboard.protocol:Agent").__name__
        'Agent'
    """
    module_name, sep, attr = name.rpartition(":")
    if not sep or not module_name or not attr:
        raise ValueError(
            f"agent must be 'package.module:ClassName' or 'path/to/file.py:ClassName'; got {name!r}"
        )
    if module_name.endswith(".py"):
        path = Path(module_name)
        if not path.is_file():
            raise ValueError(f"agent file {path} does not exist")
        spec = importlib.util.spec_from_file_location(f"_agent_{path.stem}", path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module
        spec.loader.exec_module(module)
    else:
        module = importlib.import_module(module_name)
    try:
        cls: type[Any] = getattr(module, attr)
    except AttributeError:
        raise ValueError(f"{module_name} has no attribute {attr!r}") from None
    return cls


def build_agent(
    name: str,
    observation_space: spaces.Space[Any],
    action_space: spaces.Space[Any],
    weights: str | None = None,
    **kwargs: Any,
) -> Any:
    """Construct the agent ``name`` for the given spaces, load ``weights`` if given."""
    cls = load_agent_class(name)
    agent = cls(observation_space, action_space, **kwargs)
    for attr, allowed in (
        ("interface", ("measure", "macro")),
        ("action_encoding", ("flat", "tuple")),
    ):
        value = getattr(agent, attr, None)
        if value not in allowed:
            raise ValueError(f"agent {name} must declare {attr} in {allowed}; got {value!r}")
    if weights is not None:
        if not hasattr(agent, "load"):
            raise ValueError(f"agent {name} takes no weights (it has no load method)")
        agent.load(weights)
    return agent
