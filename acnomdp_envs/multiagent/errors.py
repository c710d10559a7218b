"""The errors of the multi-agent wrappers: each one names the agent it is about."""

from __future__ import annotations

from acnomdp_envs.actions import InvalidActionError


class UnknownAgentError(ValueError):
    """An agent name that the environment does not have (in a per-agent dict or an action).

    Example:
        >>> raise UnknownAgentError("cost names unknown agents ['bob']")
        Traceback (most recent call last):
        ...
        acnomdp_envs.multiagent.errors.UnknownAgentError: cost names unknown agents ['bob']
    """


class MissingActionError(ValueError):
    """A Parallel ``step`` without the action of an agent that must act.

    Example:
        >>> issubclass(MissingActionError, ValueError)
        True
    """


class StateWithheldError(RuntimeError):
    """``state()`` was called while some agent has not measured the current state.

    Build the wrapper with ``expose_state=True`` to give a centralised critic the
    global state at every step (the agents' own observations stay costed).

    Example:
        >>> issubclass(StateWithheldError, RuntimeError)
        True
    """


__all__ = ["InvalidActionError", "MissingActionError", "StateWithheldError", "UnknownAgentError"]
