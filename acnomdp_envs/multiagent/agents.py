"""Per-agent configuration and the per-agent AC-NOMDP layer (:class:`AgentSlot`).

Every keyword of :class:`~acnomdp_envs.config.ACNOMDPConfig` except ``time_limit``
(multi-agent time limits are the base env's own ``max_cycles``) takes either one value
for all agents or a dict ``{agent: value}``. Each agent's values are validated by
``ACNOMDPConfig`` and drive that agent's own
:class:`~acnomdp_envs.accounting.RewardAccountant`,
:class:`~acnomdp_envs.observations.ObservationFormatter` and action codec: the
multi-agent wrappers only route each agent's steps through them.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from acnomdp_envs.accounting import EpisodeGroundTruth
from acnomdp_envs.actions import InvalidActionError
from acnomdp_envs.config import (
    INTERFACES,
    ACNOMDPConfig,
    Interface,
    check_choice,
    check_probability,
)
from acnomdp_envs.info import BASE_INFO, reset_info
from acnomdp_envs.layer import build_layer
from acnomdp_envs.multiagent.errors import UnknownAgentError
from acnomdp_envs.seeding import agent_rng, sensor_rngs

#: The macro interface's extra multi-agent info key: whether the agent must act now.
NEEDS_ACTION = "needs_action"

#: The per-agent keyword arguments and their defaults: every field of
#: :class:`~acnomdp_envs.config.ACNOMDPConfig` but ``cost`` (required, no default) and
#: ``time_limit`` (a multi-agent episode lasts the base env's own ``max_cycles``).
PER_AGENT_DEFAULTS: dict[str, Any] = {
    f.name: f.default
    for f in dataclasses.fields(ACNOMDPConfig)
    if f.name not in ("cost", "time_limit")
}

#: Why ``time_limit`` is refused (the wrappers and ``make`` raise ``ValueError``).
TIME_LIMIT_MESSAGE = (
    "time_limit does not apply to the multi-agent wrappers: an episode lasts as long as "
    "the base env's own max_cycles; pass max_cycles=N (make(..., max_cycles=N) or "
    "pong_v0.env(max_cycles=N) for the ready-made envs, the base env's own keyword "
    "otherwise)"
)

_REQUIRED = object()


def per_agent(
    name: str, value: Any, agents: Sequence[str], default: Any = _REQUIRED
) -> dict[str, Any]:
    """Expand one value, or a dict ``{agent: value}``, to a value per agent.

    Agents missing from a dict take ``default``; without a default every agent needs
    a value. A name that is not one of ``agents`` raises :class:`UnknownAgentError`.

    Example:
        >>> per_agent("cost", 0.5, ["a_0", "b_0"])
        {'a_0': 0.5, 'b_0': 0.5}
        >>> per_agent("reward_mode", {"b_0": "defer"}, ["a_0", "b_0"], "withhold")
        {'a_0': 'withhold', 'b_0': 'defer'}
        >>> try:
        ...     per_agent("cost", {"c_0": 1.0}, ["a_0", "b_0"])
        ... except UnknownAgentError as e:
        ...     print(e)
        cost names unknown agents ['c_0']; the agents are ['a_0', 'b_0']
    """
    if not isinstance(value, Mapping):
        return dict.fromkeys(agents, value)
    unknown = [a for a in value if a not in agents]
    if unknown:
        raise UnknownAgentError(
            f"{name} names unknown agents {unknown}; the agents are {list(agents)}"
        )
    missing = [a for a in agents if a not in value]
    if missing and default is _REQUIRED:
        raise ValueError(
            f"{name} has no value for agents {missing}: give a value for every agent, "
            f"or one value for all"
        )
    return {a: value.get(a, default) for a in agents}


def agent_configs(
    agents: Sequence[str],
    interface: Interface,
    cost: Any,
    **kwargs: Any,
) -> dict[str, ACNOMDPConfig]:
    """One validated :class:`ACNOMDPConfig` per agent, ``obs_flag`` resolved for ``interface``.

    Args:
        agents: The agent names (``possible_agents``).
        interface: ``"measure"`` or ``"macro"``.
        cost: One cost, or a dict with a cost for every agent.
        **kwargs: The other per-agent fields (:data:`PER_AGENT_DEFAULTS`), each one value
            or a dict (agents missing from it take the default).

    Example:
        >>> cfgs = agent_configs(["a_0", "b_0"], "measure", 1.0, reward_mode={"a_0": "defer"})
        >>> cfgs["a_0"].reward_mode, cfgs["b_0"].reward_mode, cfgs["b_0"].obs_flag
        ('defer', 'withhold', True)
        >>> sorted(PER_AGENT_DEFAULTS)[:3]
        ['action_encoding', 'cost_model', 'max_repeat']
    """
    check_choice("interface", interface, INTERFACES)
    if "time_limit" in kwargs:
        raise ValueError(TIME_LIMIT_MESSAGE)
    if "sticky_actions" in kwargs:
        # Validated like the single-agent option, but only 0 (off) is implemented here.
        for agent, p in per_agent("sticky_actions", kwargs["sticky_actions"], agents, 0.0).items():
            if check_probability(p) != 0.0:
                raise ValueError(
                    f"agent {agent!r}: sticky_actions > 0 is not implemented for the "
                    f"multi-agent wrappers (single-agent and vector envs only); got {p!r}"
                )
    unknown = sorted(set(kwargs) - set(PER_AGENT_DEFAULTS))
    if unknown:
        raise TypeError(f"unexpected keyword arguments {unknown}")
    values = {"cost": per_agent("cost", cost, agents)}
    for name, default in PER_AGENT_DEFAULTS.items():
        values[name] = per_agent(name, kwargs.get(name, default), agents, default)
    configs: dict[str, ACNOMDPConfig] = {}
    for agent in agents:
        try:
            cfg = ACNOMDPConfig(**{name: v[agent] for name, v in values.items()})
        except ValueError as e:
            raise ValueError(f"agent {agent!r}: {e}") from None
        configs[agent] = cfg.with_interface_defaults(interface)
    return configs


def copy_observation(obs: Any) -> Any:
    """A copy of an observation that shares no mutable array with ``obs``."""
    if isinstance(obs, np.ndarray):
        return obs.copy()
    if isinstance(obs, (int, float, np.generic)):
        return obs
    return copy.deepcopy(obs)


class AgentSlot:
    """One agent's AC-NOMDP layer inside a multi-agent wrapper.

    Holds the agent's :class:`~acnomdp_envs.layer.AgentLayer` (config, accountant,
    observation formatter, codec, measurement rule and the open decision) and adds what
    a multi-agent env needs: the agent's name in errors, its RNG stream, the
    observation last delivered, the AEC bookkeeping and ``info["needs_action"]``
    (macro). The wrappers call :meth:`reset`, :meth:`decide`, :meth:`pay` and
    :meth:`close`; the semantics of one agent are exactly those of
    :class:`~acnomdp_envs.MeasureWrapper` / :class:`~acnomdp_envs.MacroWrapper`.

    Args:
        agent: The agent's name (used in error messages).
        index: The agent's index in ``possible_agents`` (mixed into its RNG seed).
        config: The agent's validated config, ``obs_flag`` resolved.
        interface: ``"measure"`` or ``"macro"``.
        observation_space: The base env's observation space for the agent.
        action_space: The base env's action space for the agent.

    Example:
        >>> cfg = ACNOMDPConfig(cost=0.5).with_interface_defaults("measure")
        >>> slot = AgentSlot("a_0", 0, cfg, "measure", spaces.Box(0.0, 9.0, (1,)),
        ...                  spaces.Discrete(2))
        >>> obs, info = slot.reset(0, np.array([1.0], np.float32), {})
        >>> slot.decide(1)  # control 1, don't measure
        1
        >>> slot.pay(3.0)  # not the episode's end: the base reward is withheld, c is paid
        True
        >>> obs, reward, info = slot.close(None, None)
        >>> obs, reward, info["measured"]
        (array([1., 0.], dtype=float32), 0.5, False)
    """

    def __init__(
        self,
        agent: str,
        index: int,
        config: ACNOMDPConfig,
        interface: Interface,
        observation_space: spaces.Space[Any],
        action_space: spaces.Space[Any],
    ) -> None:
        try:
            self.layer = build_layer(config, interface, observation_space, action_space)
        except ValueError as e:
            raise ValueError(f"agent {agent!r}: {e}") from None
        self.agent = agent
        self.index = index
        self.config = config
        self.macro = self.layer.macro
        #: The spaces the agent sees (cached: ``observation_space(agent)`` is this object).
        self.observation_space = self.layer.formatter.observation_space
        self.action_space = self.layer.codec.space
        self.pending = 0.0  # AEC: base reward since the last env step of this agent
        self.pre_first = False  # AEC: no decision yet this episode
        self.pre_reward = 0.0  # AEC: reward received before the first decision
        self.obs: Any = None  # the observation last delivered
        self.stale = False  # whether the agent's current observation is stale

    # ------------------------------------------------------- the open decision
    @property
    def control(self) -> Any:
        """The control of the open decision (``None`` between decisions)."""
        return self.layer.control

    @property
    def measure(self) -> bool:
        """The open decision's measure bit (measure interface)."""
        return self.layer.measure

    @property
    def done(self) -> bool:
        """Whether the agent's episode has ended."""
        return self.layer.done

    @property
    def open_unmeasured(self) -> bool:
        """Whether the env step the decision is now in will end unmeasured (if not done)."""
        return self.layer.open_unmeasured

    def finish(self, terminated: bool, truncated: bool) -> None:
        """Record that the agent's episode ended (its ground truth's two flags)."""
        self.layer.finish(terminated, truncated)

    # ---------------------------------------------------------------- episode
    def reset(self, seed: int | None, obs: Any, base_info: Any) -> tuple[Any, dict[str, Any]]:
        """Start an episode; return the measured, free reset observation and its info."""
        self.layer.reset(None if seed is None else agent_rng(seed, self.index), obs)
        if seed is not None and self.layer.suite is not None:
            self.layer.seed_sensors(sensor_rngs(seed, self.layer.suite.m, self.index))
        self.pending = self.pre_reward = 0.0
        self.stale = False
        return self.first_turn(obs, base_info)

    def first_turn(self, obs: Any, base_info: Any) -> tuple[Any, dict[str, Any]]:
        """The free, measured observation before the agent's first decision, and its info.

        The reset observation; an AEC agent gets it again, fresh, at its first turn.
        """
        self.obs = self.layer.formatter.fresh(obs)
        info = reset_info(base_info)
        if self.macro:
            del info[BASE_INFO]
            info[NEEDS_ACTION] = True
            info[BASE_INFO] = base_info
        return self.obs, info

    @property
    def ground_truth(self) -> EpisodeGroundTruth:
        """The agent's env-side truth, reward received before its first AEC turn included.

        Such a reward is paid unchanged (the agent holds its free, measured reset view),
        and logged with the agent's first env step (``step_extrinsic[0]``,
        ``step_paid[0]``), so the per-step log always sums to ``extrinsic_return`` and
        ``costed_return``. Until that step is logged (or if the agent's episode ends
        before its first decision) the log holds it as one entry of its own, measured.
        """
        truth = self.layer.accountant.snapshot()
        pre = self.pre_reward
        if not pre:
            return truth
        if truth.step_paid:
            step_measured = truth.step_measured
            step_extrinsic = (truth.step_extrinsic[0] + pre, *truth.step_extrinsic[1:])
            step_paid = (truth.step_paid[0] + pre, *truth.step_paid[1:])
        else:
            step_measured, step_extrinsic, step_paid = (True,), (pre,), (pre,)
        return dataclasses.replace(
            truth,
            extrinsic_return=truth.extrinsic_return + pre,
            costed_return=truth.costed_return + pre,
            extrinsic_paid=truth.extrinsic_paid + pre,
            step_measured=step_measured,
            step_extrinsic=step_extrinsic,
            step_paid=step_paid,
        )

    # --------------------------------------------------------------- decision
    def decide(self, action: Any) -> Any:
        """Open a decision: decode and validate ``action``; return the base control."""
        try:
            return self.layer.decide(action)
        except InvalidActionError as e:
            raise InvalidActionError(f"agent {self.agent!r}: {e}") from None

    def validate(self, action: Any) -> None:
        """Raise :class:`InvalidActionError` unless ``action`` is in the action space."""
        try:
            self.layer.codec.decode(action)
        except InvalidActionError as e:
            raise InvalidActionError(f"agent {self.agent!r}: {e}") from None

    def pay(self, r_ext: float, terminated: bool = False, truncated: bool = False) -> bool:
        """Account one env step of the open decision; return whether the decision closes.

        ``terminated`` / ``truncated``: the step ended the agent's episode (recorded in
        its ground truth, as the single-agent wrappers do).
        """
        if not self.layer.measures(terminated or truncated):
            self.stale = True  # the state this step ends in is one the agent does not see
        return self.layer.pay(r_ext, terminated, truncated)

    def close(self, obs: Any, base_info: Any) -> tuple[Any, float, dict[str, Any]]:
        """Close the decision: the observation, the reward paid and the info the agent gets.

        ``obs`` and ``base_info`` are the base env's for the agent; they are used only if
        the decision's last step was measured (pass ``None`` otherwise). A macro agent
        whose episode has ended gets ``info["needs_action"] is False``.
        """
        out, paid, info = self.layer.close(obs, base_info)
        self.obs = out
        self.stale = not (self.macro or self.layer.measure)
        if self.macro:
            base = info.pop(BASE_INFO)
            info[NEEDS_ACTION] = not self.layer.done
            info[BASE_INFO] = base
        return out, paid, info

    def running(self) -> tuple[Any, dict[str, Any]]:
        """The observation and info of an agent whose macro step is still running.

        The current state is unmeasured for it: the stale fill, flag off; reward 0.
        """
        self.stale = True
        obs = self.layer.formatter.stale(self.layer.taken)
        info = self.layer.accountant.step_info(False, 0.0, 0.0, 0)
        info[NEEDS_ACTION] = False
        return obs, info
