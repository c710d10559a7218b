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

**Sensors** (``sensors=``) are the same four calls: the decision's choice is ``0..m``
(0: no reading) where an env without sensors has its measure bit (``False``/``True``:
choice 0 or 1), and the parts are the sensors' -- the codecs
:class:`~acnomdp_envs.actions.MeasureSensorCodec` and
:class:`~acnomdp_envs.actions.MacroSensorCodec` (a macro decision's steps ``1..k-1``
are read by none, its last by the chosen sensor), the
:class:`~acnomdp_envs.accounting.SensorAccountant`, and, for sensors that reveal only
some features or are more than one, the
:class:`~acnomdp_envs.sensor_observations.SensorObservationFormatter`. A read state goes
through the sensor's noise, drawn from the sensor's own stream
(:func:`~acnomdp_envs.seeding.sensor_rngs`, seeded by ``reset(seed)``);
``info["sensor"]`` names the sensor that read the decision's last state (``None``:
none), except with one sensor of every feature (today's layout); ``info["base_info"]``
of a reading is the base env's info only if the sensor is exact and reveals every
feature (else ``{}``: the base info could tell what the reading hides).

:func:`build_layer` gives the layer of a config: one exact sensor of every feature that
reveals the reward, priced ``p``, is exactly the env without sensors at ``cost = p``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from acnomdp_envs.accounting import RewardAccountant, SensorAccountant
from acnomdp_envs.actions import MacroSensorCodec, MeasureActionCodec, MeasureSensorCodec
from acnomdp_envs.config import ACNOMDPConfig, Interface
from acnomdp_envs.info import (
    BASE_INFO,
    REPEAT,
    SENSOR,
    STEP_REWARDS,
    decision_info,
    reset_info,
)
from acnomdp_envs.observations import ObservationFormatter
from acnomdp_envs.rules.measurement import MEASUREMENT_RULES
from acnomdp_envs.rules.sensors import SensorSuite
from acnomdp_envs.seeding import STICKY_BLOCK
from acnomdp_envs.sensor_observations import SensorObservationFormatter


def reset_needed() -> gym.error.ResetNeeded:
    """The error of a step before ``reset()`` or after the episode ended."""
    return gym.error.ResetNeeded(
        "step() called before reset() or after the episode ended; call reset()"
    )


#: "No control applied yet this episode" (the first step never sticks).
NO_CONTROL: Any = object()


def build_layer(
    config: ACNOMDPConfig,
    interface: Interface,
    observation_space: spaces.Space[Any],
    action_space: spaces.Space[Any],
) -> AgentLayer:
    """The layer of ``config``: with its sensors if they change anything; one exact
    sensor of every feature that reveals the reward is the env without sensors at
    ``cost = price``.

    Example:
        >>> from acnomdp_envs.rules.sensors import Gaussian, Sensor
        >>> box, two = spaces.Box(-1.0, 1.0, (2,)), spaces.Discrete(2)
        >>> cfg = ACNOMDPConfig(cost=1.0, sensors=[Sensor("one", 0.5)])
        >>> layer = build_layer(cfg.with_interface_defaults("measure"), "measure", box, two)
        >>> layer.suite, layer.accountant.cost  # one exact sensor: cost = its price
        (None, 0.5)
        >>> two_sensors = [Sensor("a", 0.5), Sensor("b", 0.1, Gaussian(0.2))]
        >>> cfg = ACNOMDPConfig(cost=1.0, sensors=two_sensors)
        >>> layer = build_layer(cfg.with_interface_defaults("measure"), "measure", box, two)
        >>> layer.suite.names, layer.codec.space
        (('a', 'b'), Discrete(6))
    """
    if config.sensors is None:
        return AgentLayer(config, interface, observation_space, action_space)
    suite = SensorSuite(config.sensors, observation_space)
    if suite.plain:
        plain = dataclasses.replace(config, cost=suite.prices[0], sensors=None)
        return AgentLayer(plain, interface, observation_space, action_space)
    return AgentLayer(config, interface, observation_space, action_space, suite)


class AgentLayer:
    """One agent's AC-NOMDP: its accountant, formatter, codec, rule and open decision.

    Args:
        config: The validated config, ``obs_flag`` resolved for ``interface``.
        interface: ``"measure"`` or ``"macro"``.
        observation_space: The base env's observation space.
        action_space: The base env's action space.
        suite: The config's sensors, validated against ``observation_space``
            (``None``: none; see the module's docstring and :func:`build_layer`).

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

    With two sensors, the second reading feature 0 only:

        >>> from acnomdp_envs.rules.sensors import Sensor
        >>> sensors = [Sensor("all", 0.5), Sensor("first", 0.1, features=[0])]
        >>> cfg = ACNOMDPConfig(cost=0.0, cost_model="penalty", sensors=sensors)
        >>> box = spaces.Box(-9.0, 9.0, (2,))
        >>> layer = AgentLayer(cfg.with_interface_defaults("measure"), "measure", box,
        ...                    spaces.Discrete(2), SensorSuite(sensors, box))
        >>> obs, info = layer.reset(np.random.default_rng(0), np.array([1.0, 2.0], np.float32))
        >>> layer.decide(1 + 2 * 2)  # control 1, read with sensor 2 ("first")
        1
        >>> layer.pay(3.0)
        True
        >>> obs, reward, info = layer.close(np.array([4.0, 5.0], np.float32), {})
        >>> obs, reward, info["sensor"]  # feature 1 stays stale; flags per sensor
        (array([4., 2., 0., 1.], dtype=float32), 2.9, 'first')
    """

    __slots__ = (
        "accountant",
        "base_info_shown",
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
        "sensor",
        "sensor_names",
        "sensor_rngs",
        "step_rewards",
        "steps_since",
        "sticky_draws",
        "sticky_next",
        "sticky_rng",
        "suite",
        "taken",
    )

    def __init__(
        self,
        config: ACNOMDPConfig,
        interface: Interface,
        observation_space: spaces.Space[Any],
        action_space: spaces.Space[Any],
        suite: SensorSuite | None = None,
    ) -> None:
        self.config = config
        self.macro = interface == "macro"
        #: The sensors (``None``: none, a decision's choice is its measure bit).
        self.suite = suite
        m = 1 if suite is None else suite.m
        self.accountant: RewardAccountant
        view = (observation_space, config.stale, bool(config.obs_flag), config.obs_mode)
        self.formatter: ObservationFormatter
        if suite is None:
            self.accountant = RewardAccountant(
                config.cost, config.cost_model, config.reward_mode, one_step=not self.macro
            )
            self.formatter = ObservationFormatter(*view, config.noise_std)
        else:
            self.accountant = SensorAccountant(
                config.cost,
                config.cost_model,
                config.reward_mode,
                suite.names,
                suite.prices,
                suite.reveals_reward,
                one_step=not self.macro,
            )
            self.formatter = (
                ObservationFormatter(*view, config.noise_std)
                if suite.full_single  # one sensor of every feature: today's layout
                else SensorObservationFormatter(view[0], suite, *view[1:], config.noise_std)
            )
        self.codec: MeasureActionCodec | MacroSensorCodec = (
            MacroSensorCodec(action_space, config.action_encoding, config.max_repeat, m)
            if self.macro
            else MeasureActionCodec(action_space, config.action_encoding)
            if suite is None
            else MeasureSensorCodec(action_space, config.action_encoding, m)
        )
        #: Per choice ``0..m``: whether a reading shows the base env's info.
        self.base_info_shown = (False, *(suite.shows_base_info if suite else (True,)))
        #: Per choice ``0..m``: the name ``info["sensor"]`` shows (``None``: no such key,
        #: as without sensors and with one sensor of every feature).
        self.sensor_names: tuple[str | None, ...] | None = (
            None if suite is None or suite.full_single else (None, *suite.names)
        )
        self.sensor_rngs = [np.random.default_rng() for _ in range(m if suite else 0)]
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
        #: The open decision's sensor choice: what reads its last state (0: none; without
        #: sensors the measure bit, or 1 for a macro decision).
        self.sensor: bool | int = 1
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

    def seed_sensors(self, rngs: list[np.random.Generator]) -> None:
        """Draw each sensor's noise from ``rngs`` from now on (a seeded reset)."""
        self.sensor_rngs = list(rngs)

    # --------------------------------------------------------------- decision
    def decide(self, action: Any) -> Any:
        """Open a decision: decode and validate ``action``; return the base control."""
        decoded = self.codec.decoded
        if type(action) is int and 0 <= action < len(decoded):
            parts: Any = decoded[action]  # a flat Discrete action: looked up
        else:
            parts = self.codec.decode(action)
        if self.macro:
            control, k, self.sensor = parts
            self.k = self.choice = int(k)
            self.step_rewards = []  # a macro decision sums its steps' payments
            self.paid = self.intrinsic = self.extrinsic = 0.0
        else:
            control, self.sensor = parts
            self.measure = self.choice = self.sensor > 0
        self.control = control
        self.taken = 0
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
        paid, intrinsic, extrinsic = self.accountant.pay(
            r_ext, self.sensor if measured else 0, done, control
        )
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
        sensor = self.sensor if measured else 0
        if measured:
            self.steps_since = 0
            if self.suite is not None:  # the sensor's reading of the true state
                obs = self.suite.read(sensor, obs, self.sensor_rngs[sensor - 1])
            out = self.formatter.read(obs, sensor)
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
        if self.sensor_names is not None:
            info[SENSOR] = self.sensor_names[sensor]
        if measured:
            info[BASE_INFO] = base_info if self.base_info_shown[sensor] else {}
        if self.macro:
            info[STEP_REWARDS] = tuple(self.step_rewards)
            info[REPEAT] = self.k
        self.control = None
        return out, self.paid, info


#: The layer with sensors is the one layer (the name of an earlier release).
SensorLayer = AgentLayer
