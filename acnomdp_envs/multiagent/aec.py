"""AC-NOMDP wrappers for PettingZoo AEC environments (agents act in turn).

In an AEC env an agent's *env step* runs from its action to its next turn: the reward
of that step is everything the base env gave the agent in between (PettingZoo's
cumulative reward), and the state it measures, or not, is the one at its next turn.
An agent's observation therefore changes only at its own turns (and when its episode
ends): ``observe(agent)`` between them returns the observation it was last given, so
no other agent's move reveals anything to it. The reward of a decision is paid, as
one amount, in the ``rewards`` of the step at which its next turn comes (PettingZoo's
``last()`` then returns it); rewards an agent receives before its first decision
(its reset observation is free) are paid unchanged, and its ground truth logs them with
its first env step.
"""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
from pettingzoo.utils.wrappers import BaseWrapper  # type: ignore[import-untyped]

from acnomdp_envs.multiagent.agents import AgentSlot, copy_observation
from acnomdp_envs.multiagent.core import MultiAgentCore


def _copy_info(info: Any) -> Any:
    """A private copy of a base info: an AEC env may change its infos in place later."""
    return copy.deepcopy(info) if info else {}


class AECACNOMDPWrapper(MultiAgentCore, BaseWrapper):  # type: ignore[misc]
    """Base class of :class:`AECMeasureWrapper` and :class:`AECMacroWrapper`.

    Takes the same arguments as
    :class:`~acnomdp_envs.multiagent.ParallelACNOMDPWrapper` (``env``, ``cost``,
    ``expose_state`` and the per-agent keywords of
    :data:`~acnomdp_envs.multiagent.agents.PER_AGENT_DEFAULTS`). ``metadata
    ["is_parallelizable"]`` is ``False``: wrap the Parallel env with the Parallel
    wrapper instead of converting this one.

    Example:
        >>> import pettingzoo
        >>> from acnomdp_envs.multiagent import AECACNOMDPWrapper
        >>> issubclass(AECACNOMDPWrapper, pettingzoo.AECEnv)
        True
    """

    def __init__(self, env: Any, cost: Any, *, expose_state: bool = False, **kwargs: Any) -> None:
        BaseWrapper.__init__(self, env)
        self._setup(env, cost, expose_state, kwargs)
        self.metadata["is_parallelizable"] = False
        self.agents: list[str] = []
        self.rewards: dict[str, float] = {}
        self._cumulative_rewards: dict[str, float] = {}
        self.terminations: dict[str, bool] = {}
        self.truncations: dict[str, bool] = {}
        self.infos: dict[str, dict[str, Any]] = {}
        self.agent_selection: Any = None
        self._departed_unmeasured: set[str] = set()

    # ------------------------------------------------------------------ reset
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> None:
        """Reset the base env: every agent's reset observation is measured and free."""
        env = self.env
        env.reset(seed=seed, options=options)
        agents = list(env.agents)
        infos: dict[str, dict[str, Any]] = {}
        for agent in agents:
            slot = self._slot(agent)
            _, infos[agent] = slot.reset(seed, env.observe(agent), _copy_info(env.infos[agent]))
            slot.pre_first = True
        self.agents = agents
        self.infos = infos
        self.rewards = dict.fromkeys(agents, 0.0)
        self._cumulative_rewards = dict.fromkeys(agents, 0.0)
        self.terminations = {a: bool(env.terminations[a]) for a in agents}
        self.truncations = {a: bool(env.truncations[a]) for a in agents}
        self.agent_selection = env.agent_selection
        self._departed_unmeasured = set()
        self._needs_reset = not agents
        self._refresh_frame()

    # -------------------------------------------------------------- observing
    def observe(self, agent: Any) -> Any:
        """The observation ``agent`` was last given (a copy): fresh or its stale fill."""
        return copy_observation(self._slot(agent).obs)

    def _state_withheld(self) -> bool:
        if self._departed_unmeasured:
            return True
        slots = self._slots
        return any(slots[a].stale or slots[a].open_unmeasured for a in self.agents)

    def unmeasured_agents(self) -> list[str]:
        """Agents holding a stale view of the current state, or in an env step that ends
        unmeasured (an agent whose episode ended unmeasured counts until the state moves on).
        """
        slots = self._slots
        live = [a for a in self.agents if slots[a].stale or slots[a].open_unmeasured]
        return sorted(self._departed_unmeasured) + live

    # ------------------------------------------------------------------- step
    def step(self, action: Any) -> None:
        """Apply the selected agent's action (``None`` for an agent that is done)."""
        if self._needs_reset:
            raise gym.error.ResetNeeded(
                "step() called before reset() or after every agent finished; call reset()"
            )
        env = self.env
        agent = self.agent_selection
        if self.terminations[agent] or self.truncations[agent]:
            if action is not None:
                raise ValueError(
                    f"agent {agent!r} is done (terminated or truncated): the only valid "
                    f"action is None; got {action!r}"
                )
            if self._slots[agent].stale:
                self._departed_unmeasured.add(agent)
            env.step(None)
        else:
            slot = self._slots[agent]
            control = slot.decide(action)  # raises for a bad action: nothing changed yet
            # The state moves on: agents that left unmeasured no longer hold it back.
            self._departed_unmeasured.clear()
            if slot.pre_first:
                # The free reset view ends with the first decision: what the agent saw
                # at this turn is its last measured observation.
                slot.pre_first = False
                slot.first_turn(env.observe(agent), None)
            self._cumulative_rewards[agent] = 0.0
            env.step(control)
        self._advance()

    def _close(self, agent: str, slot: AgentSlot, paid: dict[str, float]) -> None:
        """Close ``agent``'s decision: give it its observation, info and reward."""
        env = self.env
        if slot.macro or slot.measure:
            _, reward, info = slot.close(env.observe(agent), _copy_info(env.infos[agent]))
        else:
            _, reward, info = slot.close(None, None)
        paid[agent] += reward
        self.infos[agent] = info

    def _advance(self) -> None:
        """Account the base step(s) just taken and run macro steps until a user's turn.

        After a base step: every agent's base reward goes to its open env step; agents
        whose episode ended close their decision (measured in the macro interface, as
        their measure bit says in the measure interface); the agent whose turn it is
        ends its env step, which closes its decision, or (a macro step with steps left)
        the wrapper applies its control again and repeats.
        """
        env = self.env
        slots = self._slots
        agents = env.agents
        self._check_agents(agents)
        paid = dict.fromkeys(agents, 0.0)
        while True:
            for agent, r in env.rewards.items():
                if r:
                    r = float(r)
                    slot = slots[agent]
                    if slot.pre_first:
                        paid[agent] += r
                        slot.pre_reward += r
                    else:
                        slot.pending += r
            terms, truncs = env.terminations, env.truncations
            for agent in agents:
                if terms[agent] or truncs[agent]:
                    slot = slots[agent]
                    if slot.control is not None:
                        slot.pay(slot.pending, bool(terms[agent]), bool(truncs[agent]))
                        slot.pending = 0.0
                        self._close(agent, slot, paid)
                    elif not slot.done:  # ended before its first decision
                        slot.finish(bool(terms[agent]), bool(truncs[agent]))
                        if "needs_action" in self.infos.get(agent, {}):
                            self.infos[agent]["needs_action"] = False
            selected = env.agent_selection
            if not agents:  # every agent left (the selection may name one that did)
                break
            slot = slots[selected]
            if slot.control is None:
                if slot.pre_first and not (terms[selected] or truncs[selected]):
                    _, self.infos[selected] = slot.first_turn(
                        env.observe(selected), _copy_info(env.infos[selected])
                    )
                break
            r_ext, slot.pending = slot.pending, 0.0
            if slot.pay(r_ext):
                self._close(selected, slot, paid)
                break
            env.step(slot.control)  # the macro step runs on
            self._check_agents(env.agents)
        cumulative = self._cumulative_rewards
        self._cumulative_rewards = {a: cumulative.get(a, 0.0) + paid[a] for a in agents}
        self.rewards = paid
        self.terminations = {a: bool(terms[a]) for a in agents}
        self.truncations = {a: bool(truncs[a]) for a in agents}
        infos = self.infos
        self.infos = {a: infos[a] for a in agents}
        self.agents = list(agents)
        self.agent_selection = selected
        if not agents:
            self._needs_reset = True
        self._refresh_frame()


class AECMeasureWrapper(AECACNOMDPWrapper):
    """Every agent's action is ``(control, measure)``: an AEC OSMBOA-style AC-NOMDP.

    The measure bit given with an agent's action decides whether it observes the state
    at its next turn (see :mod:`acnomdp_envs.multiagent.aec` for what an env step of an
    AEC agent is).

    Example:
        >>> import pettingzoo
        >>> from acnomdp_envs.multiagent import AECMeasureWrapper
        >>> env = AECMeasureWrapper(pettingzoo.make("aec", "classic/rps_v2"), cost=0.1,
        ...                         obs_mode="dict")
        >>> env.reset(seed=0)
        >>> env.step(0)      # player_0: rock, don't measure
        >>> env.step(1 + 3)  # player_1: paper, measure
        >>> obs, reward, terminated, truncated, info = env.last()  # player_0's turn
        >>> int(obs["measured"]), reward, info["measured"]  # withheld -1, paid c
        (0, 0.1, False)
    """

    interface = "measure"


class AECMacroWrapper(AECACNOMDPWrapper):
    """Every agent's action is ``(control, k)``: an AEC DMSOA-style AC-NOMDP.

    The wrapper applies the agent's control at its next ``k`` turns by itself (the
    agent is not selected in between) and the agent next sees the state at the k-th,
    measured; an episode ending first ends the macro step at once, measured.

    Example:
        >>> import pettingzoo
        >>> from acnomdp_envs.multiagent import AECMacroWrapper
        >>> env = AECMacroWrapper(pettingzoo.make("aec", "classic/rps_v2"), cost=0.1,
        ...                       obs_mode="dict")
        >>> env.reset(seed=0)
        >>> env.step(0 + 3 * 2)  # player_0: rock at its next k = 3 turns
        >>> for _ in range(3):  # player_1 plays paper; the wrapper plays player_0's turns
        ...     env.step(1)
        >>> env.agent_selection
        'player_0'
        >>> obs, reward, terminated, truncated, info = env.last()
        >>> info["step_rewards"], info["env_steps"]
        ((0.1, 0.1, -1.0), 3)
    """

    interface = "macro"
