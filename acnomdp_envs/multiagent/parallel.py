"""AC-NOMDP wrappers for PettingZoo Parallel environments (all agents act at once)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
from pettingzoo.utils.wrappers import BaseParallelWrapper  # type: ignore[import-untyped]

from acnomdp_envs.multiagent.core import MultiAgentCore

StepReturn = tuple[
    dict[str, Any], dict[str, float], dict[str, bool], dict[str, bool], dict[str, dict[str, Any]]
]


class ParallelACNOMDPWrapper(MultiAgentCore, BaseParallelWrapper):  # type: ignore[misc]
    """Base class of :class:`ParallelMeasureWrapper` and :class:`ParallelMacroWrapper`.

    Args:
        env: A PettingZoo ``ParallelEnv`` with ``possible_agents``.
        cost: The measurement cost ``c``: one value, or a dict with a value per agent.
        expose_state: Let ``state()`` return the global state even while some agent is
            unmeasured (an explicit opt-in for a centralised critic). Default ``False``:
            ``state()`` raises :class:`~acnomdp_envs.multiagent.StateWithheldError`.
        **kwargs: The per-agent keywords, every field of
            :class:`~acnomdp_envs.config.ACNOMDPConfig` but ``cost`` and ``time_limit``
            (:data:`~acnomdp_envs.multiagent.agents.PER_AGENT_DEFAULTS`: ``cost_model``,
            ``reward_mode``, ``stale``, ``noise_std``, ``obs_flag``, ``obs_mode``,
            ``action_encoding``, ``max_repeat``), each one value for all agents or a
            dict ``{agent: value}`` (agents missing from it take the default). An
            episode's length is the base env's own (``max_cycles``): ``time_limit``
            raises ``ValueError``.

    Example:
        >>> import pettingzoo
        >>> from acnomdp_envs.multiagent import ParallelACNOMDPWrapper
        >>> issubclass(ParallelACNOMDPWrapper, pettingzoo.ParallelEnv)
        True
    """

    def __init__(self, env: Any, cost: Any, *, expose_state: bool = False, **kwargs: Any) -> None:
        BaseParallelWrapper.__init__(self, env)
        self._setup(env, cost, expose_state, kwargs)
        self.agents: list[str] = []
        self._live: set[str] = set()
        self._unmeasured: list[str] = []

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
        """Reset the base env: every agent's reset observation is measured and free."""
        base_obs, base_infos = self.env.reset(seed=seed, options=options)
        agents = list(self.env.agents)
        observations: dict[str, Any] = {}
        infos: dict[str, dict[str, Any]] = {}
        for agent in agents:
            observations[agent], infos[agent] = self._slot(agent).reset(
                seed, base_obs[agent], base_infos.get(agent, {})
            )
        self.agents = agents
        self._live = set(agents)
        self._unmeasured = []
        self._needs_reset = not agents
        self._refresh_frame()
        return observations, infos

    def _check_can_step(self) -> None:
        if self._needs_reset:
            raise gym.error.ResetNeeded(
                "step() called before reset() or after every agent finished; call reset()"
            )

    def _state_withheld(self) -> bool:
        return bool(self._unmeasured)

    def unmeasured_agents(self) -> list[str]:
        """The agents that did not measure the current state (in the last step)."""
        return list(self._unmeasured)

    def _finish_step(self, terminations: dict[str, bool], truncations: dict[str, bool]) -> None:
        # An agent that reported its end leaves, even where a base env keeps it listed
        # (PettingZoo's ParallelAtariEnv does so on truncation).
        self.agents = [
            a
            for a in self.env.agents
            if not (terminations.get(a, False) or truncations.get(a, False))
        ]
        self._live = set(self.agents)
        if not self.agents:
            self._needs_reset = True
        self._check_agents(self.agents)
        self._refresh_frame()


class ParallelMeasureWrapper(ParallelACNOMDPWrapper):
    """Every agent's action is ``(control, measure)``: a Parallel OSMBOA-style AC-NOMDP.

    Each live agent acts every step. An agent that measures gets the true observation
    of the next state (and the base env's info under ``info["base_info"]``); one that
    does not gets its stale fill with the freshness flag off and no base info, and is
    paid by the payment table of :mod:`acnomdp_envs.rules.payment`, each agent with its own
    cost, cost model, reward mode and fill.

    Example:
        >>> import pettingzoo
        >>> from acnomdp_envs.multiagent import ParallelMeasureWrapper
        >>> base = pettingzoo.make("parallel", "classic/rps_v2")
        >>> env = ParallelMeasureWrapper(base, cost={"player_0": 0.1, "player_1": 0.2},
        ...                              obs_mode="dict")
        >>> env.action_space("player_0")  # (move, measure): move + 3 * measure
        Discrete(6)
        >>> obs, infos = env.reset(seed=0)
        >>> obs, rewards, terms, truncs, infos = env.step({"player_0": 0, "player_1": 4})
        >>> infos["player_0"]["measured"], rewards["player_0"]  # unmeasured: paid c
        (False, 0.1)
        >>> infos["player_1"]["measured"], "base_info" in infos["player_1"]
        (True, True)
    """

    interface = "measure"

    def step(self, actions: dict[str, Any]) -> StepReturn:
        """Apply every live agent's control; each observes the next state only if it measures."""
        if self._needs_reset:
            self._check_can_step()
        live = self.agents
        if type(actions) is not dict or actions.keys() != self._live:
            self._check_keys(actions, live, self._live, "every live agent acts every step")
        slots = self._slots
        base_actions = {agent: slots[agent].decide(actions[agent]) for agent in live}
        base_obs, rewards, terms, truncs, base_infos = self.env.step(base_actions)
        observations: dict[str, Any] = {}
        paid: dict[str, float] = {}
        terminations: dict[str, bool] = {}
        truncations: dict[str, bool] = {}
        infos: dict[str, dict[str, Any]] = {}
        unmeasured: list[str] = []
        for agent in live:
            slot = slots[agent]
            term = bool(terms.get(agent, False))
            trunc = bool(truncs.get(agent, False))
            slot.pay(float(rewards.get(agent, 0.0)), term, trunc)
            if slot.measure:
                obs, reward, info = slot.close(base_obs[agent], base_infos.get(agent, {}))
            else:
                unmeasured.append(agent)
                obs, reward, info = slot.close(None, None)
            observations[agent] = obs
            paid[agent] = reward
            terminations[agent] = term
            truncations[agent] = trunc
            infos[agent] = info
        self._unmeasured = unmeasured
        self._finish_step(terminations, truncations)
        return observations, paid, terminations, truncations, infos


class ParallelMacroWrapper(ParallelACNOMDPWrapper):
    """Every agent's action is ``(control, k)``: a Parallel DMSOA-style AC-NOMDP.

    An agent applies its control for its next ``k`` env steps and measures only the
    state after the k-th (the episode ending first ends it at once, measured). Agents
    run their macro steps side by side, each on its own clock:

    * **The action dict.** Agents whose macro step has ended (all of them after
      ``reset``) *must* give an action; they have ``info["needs_action"] is True``. An
      agent whose macro step is still running keeps applying its control: an entry for
      it may be left out or given, and a given one is checked against its action space
      and otherwise ignored (so loops that send an action for every live agent, like
      PettingZoo's own tests, work unchanged).
    * **One call** advances the base env until at least one agent's macro step ends
      (or an agent's episode ends); ``info["env_steps"]`` of that agent counts its
      steps. An agent still mid-macro gets its stale fill (its view of the current
      state is unmeasured), reward ``0.0`` and ``info["needs_action"] is False``; its
      reward, the sum over its steps (``info["step_rewards"]``), arrives with the call
      that ends its macro step. An agent whose episode ends gets
      ``info["needs_action"] is False`` too (it leaves ``agents``).

    Example:
        >>> import pettingzoo
        >>> from acnomdp_envs.multiagent import ParallelMacroWrapper
        >>> base = pettingzoo.make("parallel", "classic/rps_v2")
        >>> env = ParallelMacroWrapper(base, cost=0.1, obs_mode="dict")
        >>> env.action_space("player_0")  # (move, k): move + 3 * (k - 1), k in 1..3
        Discrete(9)
        >>> obs, infos = env.reset(seed=0)
        >>> obs, rewards, *_, infos = env.step({"player_0": 0 + 3 * 2, "player_1": 1})
        >>> infos["player_1"]["needs_action"], infos["player_0"]["needs_action"]
        (True, False)
        >>> obs, rewards, *_, infos = env.step({"player_1": 1})  # player_0 runs on
        >>> obs, rewards, *_, infos = env.step({"player_1": 1})
        >>> infos["player_0"]["env_steps"], infos["player_0"]["step_rewards"]
        (3, (0.1, 0.1, -1.0))
    """

    interface = "macro"

    def __init__(self, env: Any, cost: Any, **kwargs: Any) -> None:
        super().__init__(env, cost, **kwargs)
        self._deciding: set[str] = set()

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
        """Reset the base env; every agent starts with a decision to make."""
        out = super().reset(seed=seed, options=options)
        self._deciding = set(self.agents)
        return out

    def step(self, actions: dict[str, Any]) -> StepReturn:
        """Start the macro steps of the agents that decide; run until one of them ends."""
        if self._needs_reset:
            self._check_can_step()
        live = self.agents
        slots = self._slots
        deciding = self._deciding
        if type(actions) is not dict or actions.keys() != deciding:
            self._check_keys(
                actions, deciding, self._live, "an agent whose macro step ended must act"
            )
        for agent in live:
            slot = slots[agent]
            if agent in deciding:
                slot.decide(actions[agent])
            elif agent in actions:
                slot.validate(actions[agent])
        base_actions = {agent: slots[agent].control for agent in live}
        env_step = self.env.step
        while True:
            base_obs, rewards, terms, truncs, base_infos = env_step(base_actions)
            closed: set[str] = set()
            for agent in live:
                term = bool(terms.get(agent, False))
                trunc = bool(truncs.get(agent, False))
                if slots[agent].pay(float(rewards.get(agent, 0.0)), term, trunc):
                    closed.add(agent)
            if closed:
                break
        observations: dict[str, Any] = {}
        paid: dict[str, float] = {}
        infos: dict[str, dict[str, Any]] = {}
        unmeasured: list[str] = []
        for agent in live:
            slot = slots[agent]
            if agent in closed:
                observations[agent], paid[agent], infos[agent] = slot.close(
                    base_obs[agent], base_infos.get(agent, {})
                )
            else:
                unmeasured.append(agent)
                observations[agent], infos[agent] = slot.running()
                paid[agent] = 0.0
        terminations = {agent: bool(terms.get(agent, False)) for agent in live}
        truncations = {agent: bool(truncs.get(agent, False)) for agent in live}
        self._unmeasured = unmeasured
        self._finish_step(terminations, truncations)
        self._deciding = closed & self._live
        return observations, paid, terminations, truncations, infos
