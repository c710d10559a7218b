"""One agent's AC-NOMDP layer with sensors: :class:`SensorLayer`, and :func:`build_layer`.

:class:`SensorLayer` is the :class:`~acnomdp_envs.layer.AgentLayer` of an env whose
``sensors`` setting is given. The caller drives it exactly as the plain layer
(``decide``, ``measures``, ``pay``, ``close``); what differs:

* the codec decodes a sensor choice (:class:`~acnomdp_envs.actions.MeasureSensorCodec`,
  :class:`~acnomdp_envs.actions.MacroSensorCodec`);
* each env step is paid by its choice ``0..m`` (:class:`~acnomdp_envs.accounting.SensorAccountant`):
  the measure interface's step by the chosen sensor or none, a macro decision's
  steps ``1..k-1`` by none and its last by the chosen sensor;
* a read state goes through the sensor's noise, drawn from the sensor's own stream
  (:func:`~acnomdp_envs.seeding.sensor_rngs`, seeded by ``reset(seed)``), and is shown
  by the :class:`~acnomdp_envs.sensor_observations.SensorObservationFormatter` (or,
  for one sensor of every feature, by the plain formatter: today's layout);
* ``info["sensor"]`` names the sensor that read the decision's last state (``None``:
  none), except in the one-sensor-of-every-feature layout; ``info["base_info"]`` of a
  reading is the base env's info only if the sensor is exact and reveals every feature
  (else ``{}``: the base info could tell what the reading hides).

:func:`build_layer` picks the layer: the plain one without sensors, and also for one
exact sensor of every feature that reveals the reward, priced ``p`` (exactly the env
without sensors at ``cost = p``, bit for bit).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from gymnasium import spaces

from acnomdp_envs.accounting import SensorAccountant
from acnomdp_envs.actions import MacroSensorCodec, MeasureSensorCodec
from acnomdp_envs.config import ACNOMDPConfig, Interface
from acnomdp_envs.info import BASE_INFO, REPEAT, SENSOR, STEP_REWARDS, decision_info
from acnomdp_envs.layer import AgentLayer
from acnomdp_envs.rules.sensors import Exact, SensorSuite
from acnomdp_envs.sensor_observations import SensorObservationFormatter


def build_layer(
    config: ACNOMDPConfig,
    interface: Interface,
    observation_space: spaces.Space[Any],
    action_space: spaces.Space[Any],
) -> AgentLayer:
    """The layer of ``config``: a :class:`SensorLayer` if it has sensors that change
    anything, else the plain :class:`~acnomdp_envs.layer.AgentLayer`.

    Example:
        >>> from acnomdp_envs.rules.sensors import Gaussian, Sensor
        >>> box, two = spaces.Box(-1.0, 1.0, (2,)), spaces.Discrete(2)
        >>> cfg = ACNOMDPConfig(cost=1.0, sensors=[Sensor("one", 0.5)])
        >>> layer = build_layer(cfg.with_interface_defaults("measure"), "measure", box, two)
        >>> type(layer).__name__, layer.accountant.cost  # one exact sensor: cost = its price
        ('AgentLayer', 0.5)
        >>> two_sensors = [Sensor("a", 0.5), Sensor("b", 0.1, Gaussian(0.2))]
        >>> cfg = ACNOMDPConfig(cost=1.0, sensors=two_sensors)
        >>> layer = build_layer(cfg.with_interface_defaults("measure"), "measure", box, two)
        >>> type(layer).__name__, layer.codec.space
        ('SensorLayer', Discrete(6))
    """
    if config.sensors is None:
        return AgentLayer(config, interface, observation_space, action_space)
    suite = SensorSuite(config.sensors, observation_space)
    if suite.plain:
        plain = dataclasses.replace(config, cost=suite.prices[0], sensors=None)
        return AgentLayer(plain, interface, observation_space, action_space)
    return SensorLayer(config, interface, observation_space, action_space, suite)


class SensorLayer(AgentLayer):
    """One agent's AC-NOMDP with ``m`` sensors (see the module's docstring).

    Args:
        config: The validated config, ``obs_flag`` resolved, ``sensors`` given.
        interface: ``"measure"`` or ``"macro"``.
        observation_space: The base env's observation space.
        action_space: The base env's action space.
        suite: The config's sensors, validated against ``observation_space``.

    Example:
        >>> from acnomdp_envs.rules.sensors import Sensor
        >>> sensors = [Sensor("all", 0.5), Sensor("first", 0.1, features=[0])]
        >>> cfg = ACNOMDPConfig(cost=0.0, cost_model="penalty", sensors=sensors)
        >>> box = spaces.Box(-9.0, 9.0, (2,))
        >>> layer = SensorLayer(cfg.with_interface_defaults("measure"), "measure", box,
        ...                     spaces.Discrete(2), SensorSuite(sensors, box))
        >>> obs, info = layer.reset(np.random.default_rng(0), np.array([1.0, 2.0], np.float32))
        >>> layer.decide(1 + 2 * 2)  # control 1, read with sensor 2 ("first")
        1
        >>> layer.pay(3.0)
        True
        >>> obs, reward, info = layer.close(np.array([4.0, 5.0], np.float32), {})
        >>> obs, reward, info["sensor"]  # feature 1 stays stale; flags per sensor
        (array([4., 2., 0., 1.], dtype=float32), 2.9, 'first')
    """

    __slots__ = ("base_info_shown", "layout", "readings", "sensor", "sensor_rngs", "suite")

    def __init__(
        self,
        config: ACNOMDPConfig,
        interface: Interface,
        observation_space: spaces.Space[Any],
        action_space: spaces.Space[Any],
        suite: SensorSuite,
    ) -> None:
        super().__init__(config, interface, observation_space, action_space)
        self.suite = suite
        self.accountant = SensorAccountant(
            config.cost,
            config.cost_model,
            config.reward_mode,
            suite.names,
            suite.prices,
            suite.reveals_reward,
            one_step=not self.macro,
        )
        self.codec = (
            MacroSensorCodec(action_space, config.action_encoding, config.max_repeat, suite.m)
            if self.macro
            else MeasureSensorCodec(action_space, config.action_encoding, suite.m)
        )
        #: Whether the observation has the sensors' layout (else today's: one sensor of
        #: every feature).
        self.layout = not suite.full_single
        #: The sensors' formatter (the sensors' layout), else ``None`` (``formatter``).
        self.readings: SensorObservationFormatter | None = None
        if self.layout:
            self.readings = SensorObservationFormatter(
                observation_space,
                suite,
                config.stale,
                bool(config.obs_flag),
                config.obs_mode,
                config.noise_std,
            )
            self.formatter = self.readings  # type: ignore[assignment]
        #: Per sensor: whether its reading shows the base env's info.
        self.base_info_shown = tuple(
            isinstance(s.noise, Exact) and bool(mask.all())
            for s, mask in zip(suite.sensors, suite.feature_masks, strict=True)
        )
        self.sensor = 1  # the open decision's sensor choice (0: none)
        self.sensor_rngs = [np.random.default_rng() for _ in range(suite.m)]

    def seed_sensors(self, rngs: list[np.random.Generator]) -> None:
        """Draw each sensor's noise from ``rngs`` from now on (a seeded reset)."""
        self.sensor_rngs = list(rngs)

    def decide(self, action: Any) -> Any:
        """Open a decision: decode ``action`` into its control and sensor choice."""
        decoded = self.codec.decoded
        if type(action) is int and 0 <= action < len(decoded):
            parts: Any = decoded[action]
        else:
            parts = self.codec.decode(action)
        if self.macro:
            control, k, sensor = parts
            self.k = self.choice = int(k)
            self.sensor = int(sensor)
            self.step_rewards = []
            self.paid = self.intrinsic = self.extrinsic = 0.0
        else:
            control, sensor = parts
            self.sensor = int(sensor)
            self.measure = self.choice = self.sensor > 0
        self.control = control
        self.taken = 0
        return control

    def pay(
        self, r_ext: float, terminated: bool = False, truncated: bool = False, control: Any = None
    ) -> bool:
        """Account one env step by its choice; return whether the decision closes."""
        done = terminated or truncated
        measured = self.rule.measures(self.choice, self.taken, done)
        accountant: SensorAccountant = self.accountant  # type: ignore[assignment]
        paid, intrinsic, extrinsic = accountant.pay_choice(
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

    def close(self, obs: Any, base_info: Any) -> tuple[Any, float, dict[str, Any]]:
        """Close the decision: the reading (or the stale fill), the reward and the info."""
        accountant = self.accountant
        measured = self.macro or self.measure
        sensor = self.sensor if measured else 0
        if measured:
            self.steps_since = 0
            reading = self.suite.read(sensor, obs, self.sensor_rngs[sensor - 1])
            if self.readings is not None:
                out = self.readings.read(sensor, reading)
            else:
                out = self.formatter.fresh(reading)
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
        if self.layout:
            info[SENSOR] = self.suite.names[sensor - 1] if sensor else None
        if measured:
            info[BASE_INFO] = base_info if self.base_info_shown[sensor - 1] else {}
        if self.macro:
            info[STEP_REWARDS] = tuple(self.step_rewards)
            info[REPEAT] = self.k
        self.control = None
        return out, self.paid, info
