"""What the AEC and Parallel wrappers share: per-agent slots, spaces, state and render policy."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from acnomdp_envs.accounting import EpisodeGroundTruth
from acnomdp_envs.config import Interface
from acnomdp_envs.multiagent.agents import AgentSlot, agent_configs
from acnomdp_envs.multiagent.errors import (
    MissingActionError,
    StateWithheldError,
    UnknownAgentError,
)
from acnomdp_envs.wrappers.base import copy_frame

#: The only base-env attributes the wrappers forward (every other name the wrapper does
#: not have itself raises ``AttributeError``): ``state_space`` and ``max_cycles``, static
#: descriptions that carry no state, and the names the wrapper normally answers itself
#: (its own ``metadata``, ``possible_agents`` and ``render_mode``, PettingZoo's
#: ``num_agents``, ``max_num_agents`` and ``unwrapped`` properties), forwarded only
#: where the wrapper cannot answer them (before its set-up has run).
FORWARDED_ATTRIBUTES = frozenset(
    {
        "metadata",
        "possible_agents",
        "render_mode",
        "max_num_agents",
        "num_agents",
        "unwrapped",
        "state_space",
        "max_cycles",
    }
)


class MultiAgentCore:
    """The part of every multi-agent AC-NOMDP wrapper that does not depend on the API.

    Builds one :class:`~acnomdp_envs.multiagent.agents.AgentSlot` per possible agent,
    caches the spaces (``observation_space(agent) is observation_space(agent)``) and
    implements the ``state()`` / ``render()`` policy:

    * ``state()`` returns the base env's global state only while no agent's current
      view is unmeasured; otherwise it raises :class:`StateWithheldError`. With
      ``expose_state=True`` (an explicit opt-in for a centralised critic) it always
      returns the base state.
    * ``render()`` (``rgb_array``/``ansi``) returns the frame cached at the last moment
      the state was available (``expose_state=True``: the live frame); ``"human"``
      mode draws the base env for a person watching.

    PettingZoo's base wrappers forward every public attribute to the base env (an AEC
    env's ``observations``, a game's internal state): these forward only the names in
    :data:`FORWARDED_ATTRIBUTES` and raise ``AttributeError`` for anything else the
    wrapper does not have itself. Env-side code (an evaluation harness) reaches the
    base env through ``env.unwrapped`` or ``env.env``.

    Example:
        >>> issubclass(MultiAgentCore, object)
        True
    """

    interface: ClassVar[Interface]
    env: Any
    _slots: dict[str, AgentSlot]

    def _setup(self, env: Any, cost: Any, expose_state: bool, kwargs: dict[str, Any]) -> None:
        possible = getattr(env, "possible_agents", None)
        if not possible:
            raise ValueError(
                "the multi-agent AC-NOMDP wrappers need an env with a fixed, non-empty "
                "possible_agents list (every agent's cost and spaces are set up front)"
            )
        if not isinstance(expose_state, bool):
            raise ValueError(f"expose_state must be True or False; got {expose_state!r}")
        possible = list(possible)
        configs = agent_configs(possible, self.interface, cost, **kwargs)
        self._slots = {
            agent: AgentSlot(
                agent,
                i,
                configs[agent],
                self.interface,
                env.observation_space(agent),
                env.action_space(agent),
            )
            for i, agent in enumerate(possible)
        }
        #: Each agent's validated :class:`~acnomdp_envs.config.ACNOMDPConfig`.
        self.configs = configs
        self.possible_agents = possible
        self.observation_spaces = {a: s.observation_space for a, s in self._slots.items()}
        self.action_spaces = {a: s.action_space for a, s in self._slots.items()}
        self.expose_state = expose_state
        self.metadata = dict(getattr(env, "metadata", {}) or {})
        self.render_mode = getattr(env, "render_mode", None)
        self._cache_frames = self.render_mode not in (None, "human")
        self._frame: Any = None
        self._needs_reset = True

    def __getattr__(self, name: str) -> Any:
        """Forward only :data:`FORWARDED_ATTRIBUTES` to the base env (no state leaks)."""
        if name in FORWARDED_ATTRIBUTES:
            return getattr(self.env, name)
        raise AttributeError(
            f"{type(self).__name__} has no attribute {name!r}; it does not forward "
            f"attributes to the base env (they may show state an agent did not measure), "
            f"except {sorted(FORWARDED_ATTRIBUTES)}: use env.unwrapped.{name} in env-side "
            f"code"
        )

    # ----------------------------------------------------------------- spaces
    def _slot(self, agent: Any) -> AgentSlot:
        try:
            return self._slots[agent]
        except (KeyError, TypeError):
            raise UnknownAgentError(
                f"unknown agent {agent!r}; the agents are {self.possible_agents}"
            ) from None

    def observation_space(self, agent: Any) -> gym.spaces.Space[Any]:
        """The agent's AC-NOMDP observation space (the same object on every call)."""
        return self._slot(agent).observation_space

    def action_space(self, agent: Any) -> gym.spaces.Space[Any]:
        """The agent's AC-NOMDP action space (the same object on every call)."""
        return self._slot(agent).action_space

    # ------------------------------------------------------------------ truth
    @property
    def ground_truth(self) -> dict[str, EpisodeGroundTruth]:
        """Per agent, the env-side truth of the current episode (for evaluation only)."""
        return {agent: slot.ground_truth for agent, slot in self._slots.items()}

    # ------------------------------------------------------ state and render
    def _state_withheld(self) -> bool:
        raise NotImplementedError

    def state(self) -> np.ndarray:
        """The base env's global state, unless some agent's current view is unmeasured.

        Raises:
            StateWithheldError: While any live agent has not measured the current state
                (build with ``expose_state=True`` to give a centralised critic access).
        """
        if self.expose_state or not self._state_withheld():
            state: np.ndarray = self.env.state()
            return state
        raise StateWithheldError(
            "state() is withheld while an agent has not measured the current state "
            f"(unmeasured now: {self.unmeasured_agents()}); build the wrapper with "
            "expose_state=True to give a centralised critic the global state"
        )

    def unmeasured_agents(self) -> list[str]:
        """The live agents whose view of the current state is unmeasured."""
        raise NotImplementedError

    def _refresh_frame(self) -> None:
        """Cache the frame of a state every agent has measured (rgb_array/ansi only)."""
        if self._cache_frames and not self._state_withheld():
            self._frame = self.env.render()

    def render(self) -> Any:
        """The frame of the last fully measured state (``"human"``: the base env draws)."""
        if not self._cache_frames or self.expose_state:
            return self.env.render()
        return copy_frame(self._frame)

    def _check_agents(self, agents: Any) -> None:
        """Raise :class:`UnknownAgentError` if the base env lists an agent we have no slot for."""
        slots = self._slots
        for agent in agents:
            if agent not in slots:
                raise UnknownAgentError(
                    f"the base env added agent {agent!r}, which is not in possible_agents "
                    f"{self.possible_agents}"
                )

    def close(self) -> None:
        """Close the base env."""
        self.env.close()

    def _check_keys(self, actions: Any, required: Any, allowed: Any, why: str) -> None:
        """Raise a clear error for an action dict with unknown, dead or missing agents."""
        if not isinstance(actions, Mapping):
            raise TypeError(f"step() takes a dict {{agent: action}}; got {type(actions).__name__}")
        unknown = [a for a in actions if a not in self._slots]
        if unknown:
            raise UnknownAgentError(
                f"actions name unknown agents {unknown}; the agents are {self.possible_agents}"
            )
        dead = [a for a in actions if a not in allowed]
        if dead:
            raise UnknownAgentError(
                f"actions name agents {dead} that are no longer live (they terminated or "
                f"were truncated); the live agents are {sorted(allowed)}"
            )
        missing = [a for a in required if a not in actions]
        if missing:
            raise MissingActionError(f"no action for agents {missing}: {why}")
