"""One agent's AC-NOMDP layer: turns its decisions into env steps, payments and observations.

An :class:`AgentLayer` holds what one agent's AC-NOMDP needs -- the accountant (the
payment rule and the ground truth), the observation formatter (flag and stale fill),
the action codec and the measurement rule -- and the decision the agent has open. A
caller drives it in four calls per decision:

1. :meth:`AgentLayer.decide` decodes the action (control, and the measure bit or the
   repeat count ``k``);
2. the caller steps its base env, asking :meth:`AgentLayer.measures` whether the state
   the step ends in will be observed (an unmeasured step need not build it);
3. :meth:`AgentLayer.pay` accounts each env step and says whether the decision closes;
4. :meth:`AgentLayer.close` returns the observation (fresh or the stale fill), the
   reward paid and the info of :mod:`acnomdp_envs.info`.

The single-env wrappers (:mod:`acnomdp_envs.wrappers`) and the multi-agent slots
(:class:`~acnomdp_envs.multiagent.agents.AgentSlot`) both drive it this way.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from acnomdp_envs.accounting import RewardAccountant
from acnomdp_envs.actions import MacroActionCodec, MeasureActionCodec
from acnomdp_envs.config import ACNOMDPConfig, Interface
from acnomdp_envs.info import BASE_INFO, REPEAT, STEP_REWARDS, decision_info, reset_info
from acnomdp_envs.observations import ObservationFormatter
from acnomdp_envs.rules.measurement import MEASUREMENT_RULES
from acnomdp_envs.seeding import STICKY_BLOCK


def reset_needed() -> gym.error.ResetNeeded:
    """The error of a step before ``reset()`` or after the episode ended."""
    return gym.error.ResetNeeded(
        "step() called before reset() or after the episode ended; call reset()"
    )


#: "No control applied yet this episode" (the first step never sticks).
NO_CONTROL: Any = object()


class AgentLayer:
    """One agent's AC-NOMDP: its accountant, formatter, codec, rule and open decision.

    Args:
        config: The validated config, ``obs_flag`` resolved for ``interface``.
        interface: ``"measure"`` or ``"macro"``.
        observation_space: The base env's observation space.
        action_space: The base env's action space.

    Example:
        >>> cfg = ACNOMDPConfig(cost=0.5).with_interface_defaults("macro")
        >>> layer = AgentLayer(cfg, "macro", spaces.Box(0.0, 9.0, (1,)), spaces.Discrete(2))
        >>> obs, info = layer.reset(np.random.default_rng(0), np.array([1.0], np.float32))
        >>> layer.decide(1 + 2 * 1)  # control 1, k = 2
        1
        >>> layer.pay(3.0), layer.pay(4.0)  # the decision closes after its 2nd env step
        (False, True)
        >>> obs, reward, info = layer.close(np.array([2.0], np.float32), {})
        >>> reward, info["step_rewards"], info["measured"]
        (4.5, (0.5, 4.0), True)
    """

    __slots__ = (
        "accountant",
        "choice",
        "codec",
        "config",
        "control",
        "done",
        "extrinsic",
        "formatter",
        "intrinsic",
        "k",
        "last_base_info",
        "macro",
        "measure",
        "needs_reset",
        "paid",
        "previous_control",
        "rng",
        "rule",
        "step_rewards",
        "steps_since",
        "sticky_draws",
        "sticky_next",
        "sticky_rng",
        "taken",
    )

    def __init__(
        self,
        config: ACNOMDPConfig,
        interface: Interface,
        observation_space: spaces.Space[Any],
        action_space: spaces.Space[Any],
    ) -> None:
        self.config = config
        self.macro = interface == "macro"
        self.accountant = RewardAccountant(
            config.cost, config.cost_model, config.reward_mode, one_step=not self.macro
        )
        self.formatter = ObservationFormatter(
            observation_space,
            config.stale,
            bool(config.obs_flag),
            config.obs_mode,
            config.noise_std,
        )
        self.codec: MeasureActionCodec | MacroActionCodec = (
            MacroActionCodec(action_space, config.action_encoding, config.max_repeat)
            if self.macro
            else MeasureActionCodec(action_space, config.action_encoding)
        )
        #: Which env steps of a decision are measured (the interface's rule).
        self.rule = MEASUREMENT_RULES[interface]()
        self.rng = np.random.default_rng()
        self.sticky_rng = np.random.default_rng()
        self.sticky_draws: list[float] = []
        self.sticky_next = 0
        self.previous_control: Any = NO_CONTROL
        self.control: Any = None
        #: The open decision's measure bit (measure interface) or repeat count ``k``
        #: (macro), as the codec decoded it: what the measurement rule reads.
        self.choice: Any = 1
        self.measure = True  # the open decision's measure bit (measure interface)
        self.k = 1  # the open decision's repeat count (macro interface)
        self.taken = 0  # env steps the open decision has taken
        self.done = False  # whether the episode has ended
        self.step_rewards: list[float] = []
        self.paid = self.intrinsic = self.extrinsic = 0.0
        self.steps_since = 0
        self.needs_reset = True  # step() before reset() or after the episode's end
        #: The base env's info of the most recent env step (env-side only).
        self.last_base_info: Any = {}

    # ---------------------------------------------------------------- episode
    def reset(self, rng: np.random.Generator | None, obs: Any) -> tuple[Any, dict[str, Any]]:
        """Start an episode (``rng``: the fill stream of a seeded reset, else kept).

        Returns the measured, free reset observation and the reset's info (without
        ``base_info``, which the caller adds).
        """
        if rng is not None:
            self.rng = rng
        self.accountant.reset()
        self.formatter.reset(self.rng)
        self.control = None
        self.previous_control = NO_CONTROL
        self.taken = 0
        self.done = False
        self.needs_reset = False
        self.steps_since = 0
        info = reset_info(None)
        del info[BASE_INFO]
        return self.formatter.fresh(obs), info

    def seed_sticky(self, rng: np.random.Generator) -> None:
        """Draw sticky actions from ``rng`` from now on (a seeded reset)."""
        self.sticky_rng = rng
        self.sticky_draws, self.sticky_next = [], 0

    # --------------------------------------------------------------- decision
    def decide(self, action: Any) -> Any:
        """Open a decision: decode and validate ``action``; return the base control."""
        decoded = self.codec.decoded
        if type(action) is int and 0 <= action < len(decoded):
            control, choice = decoded[action]  # a flat Discrete action: looked up
        else:
            control, choice = self.codec.decode(action)
        if self.macro:
            self.k = self.choice = int(choice)
        else:
            self.measure = self.choice = bool(choice)
        self.control = control
        self.taken = 0
        if self.macro:  # a macro decision sums its steps' payments
            self.step_rewards = []
            self.paid = self.intrinsic = self.extrinsic = 0.0
        return control

    def sticky_control(self, control: Any, p: float) -> Any:
        """The control to apply this env step under ``sticky_actions=p`` (p > 0 only).

        One uniform ``u`` from the sticky stream per env step; if ``u < p`` and a
        control was applied earlier this episode, that control is applied again.
        """
        i = self.sticky_next
        if i == len(self.sticky_draws):
            self.sticky_draws, i = self.sticky_rng.random(STICKY_BLOCK).tolist(), 0
        self.sticky_next = i + 1
        previous = self.previous_control
        if self.sticky_draws[i] < p and previous is not NO_CONTROL:
            self.accountant.sticky_repeats += 1
            return previous
        self.previous_control = control
        return control

    @property
    def open_unmeasured(self) -> bool:
        """Whether the env step the decision is now in will end unmeasured (if not done)."""
        if self.control is None:
            return False
        return not self.rule.measures(self.choice, self.taken, False)

    def measures(self, done: bool) -> bool:
        """Whether the env step the decision is taking now is measured (the rule)."""
        return self.rule.measures(self.choice, self.taken, done)

    def pay(
        self, r_ext: float, terminated: bool = False, truncated: bool = False, control: Any = None
    ) -> bool:
        """Account one env step of the open decision; return whether the decision closes."""
        done = terminated or truncated
        measured = self.rule.measures(self.choice, self.taken, done)
        paid, intrinsic, extrinsic = self.accountant.pay(r_ext, measured, done, control)
        if done:
            self.finish(terminated, truncated)
        self.taken += 1
        if self.macro:
            self.paid += paid
            self.intrinsic += intrinsic
            self.extrinsic += extrinsic
            self.step_rewards.append(paid)
            return measured
        self.paid, self.intrinsic, self.extrinsic = paid, intrinsic, extrinsic
        return True

    def finish(self, terminated: bool, truncated: bool) -> None:
        """Record that the episode ended (the ground truth's two flags)."""
        self.accountant.terminated = terminated
        self.accountant.truncated = truncated
        self.done = True
        self.needs_reset = True

    def close(self, obs: Any, base_info: Any) -> tuple[Any, float, dict[str, Any]]:
        """Close the decision: the observation, the reward paid and the info.

        ``obs`` and ``base_info`` are the base env's; they are used only if the
        decision's last step was measured (pass ``None`` otherwise).
        """
        accountant = self.accountant
        measured = self.macro or self.measure
        if measured:
            self.steps_since = 0
            out = self.formatter.fresh(obs)
        else:
            self.steps_since += 1
            out = self.formatter.stale(self.steps_since)
        if self.macro:
            accountant.end_decision(self.taken)
        info = decision_info(
            measured,
            self.intrinsic,
            self.extrinsic,
            self.taken,
            accountant.measurements,
            accountant.decisions,
            accountant.env_steps,
        )
        if measured:
            info[BASE_INFO] = base_info
        if self.macro:
            info[STEP_REWARDS] = tuple(self.step_rewards)
            info[REPEAT] = self.k
        self.control = None
        return out, self.paid, info
