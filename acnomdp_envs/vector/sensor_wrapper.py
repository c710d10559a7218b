"""The batched AC-NOMDP vector layer with sensors: :class:`SensorVectorWrapper`.

:class:`SensorVectorWrapper` is :class:`~acnomdp_envs.vector.ACNOMDPVectorWrapper` for a
``sensors`` setting that changes anything (more than one sensor, or one that is noisy,
reveals only some features or hides the reward); :func:`vector_layer` picks the class.
Every sub-env plays exactly like a single env with the same sensors
(:class:`~acnomdp_envs.sensor_layer.SensorLayer`), sub-env ``i`` of ``reset(seed=s)``
drawing from the streams of a single env reset with ``s + i`` (sensor ``j``'s noise
from :func:`~acnomdp_envs.seeding.sensor_rngs`). The parts are the batched forms of the
single env's:

* the codecs :class:`~acnomdp_envs.vector.actions.BatchMeasureSensorCodec` (choice
  ``0..m``) and :class:`~acnomdp_envs.vector.actions.BatchMacroSensorCodec`
  (``(control, k, sensor)``);
* the formatter :class:`~acnomdp_envs.vector.sensor_observations.BatchSensorObservationFormatter`;
* the accountant :class:`~acnomdp_envs.vector.accounting.BatchSensorAccountant` (the
  ground truth is a :class:`~acnomdp_envs.accounting.SensorGroundTruth` per sub-env).

``info["sensor"]`` is an object array of the sensor names (``None``: no reading), masked
as ``SyncVectorEnv`` masks the single envs' key (absent at a NEXT_STEP reset and with
one sensor of every feature); ``info["base_info"]`` shows a row's base info only where
its sensor is exact and reveals every feature (and at resets).

Without sensors nothing here runs: ``ACNOMDPVectorWrapper``'s steps are untouched.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium.vector import VectorEnv

from acnomdp_envs.actions import MacroSensorCodec, MeasureSensorCodec
from acnomdp_envs.config import ACNOMDPConfig, ACNOMDPSettings, Interface, Unpack
from acnomdp_envs.info import (
    BASE_INFO,
    ENV_STEPS,
    EPISODE_DECISIONS,
    EPISODE_ENV_STEPS,
    EPISODE_MEASUREMENTS,
    MACRO_KEYS,
    MASK,
    MEASURED,
    PAID_KEYS,
    REPEAT,
    REWARD_EXTRINSIC,
    REWARD_INTRINSIC,
    SENSOR,
    STEP_REWARDS,
)
from acnomdp_envs.rules.sensors import Exact, SensorSuite
from acnomdp_envs.seeding import sensor_rngs
from acnomdp_envs.vector.accounting import BatchSensorAccountant
from acnomdp_envs.vector.actions import BatchMacroSensorCodec, BatchMeasureSensorCodec
from acnomdp_envs.vector.info import merge_rows, readonly, visible_rows
from acnomdp_envs.vector.sensor_observations import BatchSensorObservationFormatter
from acnomdp_envs.vector.wrapper import ACNOMDPVectorWrapper, _drop

BoolArray = npt.NDArray[np.bool_]
FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def vector_layer(
    env: VectorEnv,  # type: ignore[type-arg]
    cost: float,
    *,
    interface: Interface = "measure",
    **settings: Unpack[ACNOMDPSettings],
) -> ACNOMDPVectorWrapper:
    """The AC-NOMDP vector layer of these settings over ``env``: a
    :class:`SensorVectorWrapper` for sensors that change anything, else an
    :class:`~acnomdp_envs.vector.ACNOMDPVectorWrapper` (as ``build_layer`` picks).

    Example:
        >>> from acnomdp_envs.rules.sensors import Gaussian, Sensor
        >>> from acnomdp_envs.vector import CartPoleBatchVectorEnv
        >>> sensors = [Sensor("exact", 1.1), Sensor("cheap", 0.2, Gaussian(0.1), features=[0])]
        >>> envs = vector_layer(CartPoleBatchVectorEnv(2, None), 0.0, sensors=sensors)
        >>> type(envs).__name__, envs.single_action_space, envs.single_observation_space.shape
        ('SensorVectorWrapper', Discrete(6), (6,))
        >>> type(vector_layer(CartPoleBatchVectorEnv(2, None), 0.0, sensors=sensors[:1])).__name__
        'ACNOMDPVectorWrapper'
    """
    sensors = settings.get("sensors")
    if sensors is not None:
        config = ACNOMDPConfig(cost=cost, **settings)
        assert config.sensors is not None
        if not SensorSuite(config.sensors, env.single_observation_space).plain:
            return SensorVectorWrapper(env, cost, interface=interface, **settings)
    return ACNOMDPVectorWrapper(env, cost, interface=interface, **settings)


class SensorVectorWrapper(ACNOMDPVectorWrapper):
    """The AC-NOMDP layer with sensors over every sub-env of a vector env.

    Args:
        env: As for :class:`~acnomdp_envs.vector.ACNOMDPVectorWrapper`.
        cost: The config's ``cost`` (the sensors' prices replace it in the payment).
        interface: ``"measure"`` or ``"macro"``.
        **settings: Every other :class:`~acnomdp_envs.config.ACNOMDPConfig` field;
            ``sensors`` is required and must not be one exact sensor of every feature
            (that env is :class:`~acnomdp_envs.vector.ACNOMDPVectorWrapper` at
            ``cost = price``; :func:`vector_layer` picks for you).

    Example:
        >>> from acnomdp_envs.rules.sensors import Gaussian, Sensor
        >>> from acnomdp_envs.vector import CartPoleBatchVectorEnv
        >>> sensors = [Sensor("exact", 1.1), Sensor("cheap", 0.2, Gaussian(0.1), features=[0])]
        >>> envs = SensorVectorWrapper(CartPoleBatchVectorEnv(3, None), 0.0, sensors=sensors)
        >>> obs, info = envs.reset(seed=0)
        >>> obs, reward, terminated, truncated, info = envs.step(np.array([0, 2, 1 + 2 * 2]))
        >>> info["sensor"].tolist(), obs[:, 4:].tolist()  # one flag per sensor
        ([None, 'exact', 'cheap'], [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
        >>> [round(float(r), 6) for r in reward]  # bonus: P - price_s (P = 1.1) + r_ext if read
        [1.1, 1.0, 1.9]
        >>> envs.ground_truth[2].sensor_readings
        (0, 1)
    """

    _accountant: BatchSensorAccountant
    _formatter: BatchSensorObservationFormatter

    def _build_parts(self, cfg: ACNOMDPConfig) -> None:
        env, n = self.env, self.num_envs
        if cfg.sensors is None:
            raise ValueError("SensorVectorWrapper needs sensors=[...]; got sensors=None")
        suite = SensorSuite(cfg.sensors, env.single_observation_space)
        if suite.plain:
            raise ValueError(
                "one exact sensor of every feature is the env at cost = its price: use "
                "ACNOMDPVectorWrapper (acnomdp_envs.vector.sensor_wrapper.vector_layer picks)"
            )
        self.suite = suite
        macro = self.interface == "macro"
        self._codec = (
            BatchMacroSensorCodec(
                MacroSensorCodec(
                    env.single_action_space, cfg.action_encoding, cfg.max_repeat, suite.m
                ),
                n,
            )
            if macro
            else BatchMeasureSensorCodec(
                MeasureSensorCodec(env.single_action_space, cfg.action_encoding, suite.m), n
            )
        )
        self._formatter = BatchSensorObservationFormatter(
            env.single_observation_space,
            suite,
            cfg.stale,
            bool(cfg.obs_flag),
            cfg.obs_mode,
            cfg.noise_std,
            n,
        )
        self._accountant = BatchSensorAccountant(
            n,
            cfg.cost,
            cfg.cost_model,
            cfg.reward_mode,
            suite.names,
            suite.prices,
            suite.reveals_reward,
            one_step=not macro,
        )
        #: Whether infos name the sensor (not with one sensor of every feature).
        self._layout = not suite.full_single
        #: Per choice ``0..m``: the name ``info["sensor"]`` shows (``None``: none).
        self._names = np.array([None, *suite.names], dtype=object)
        #: Per choice ``0..m``: whether a reading shows the base env's info.
        self._shows_base_info = np.array(
            [False]
            + [
                isinstance(s.noise, Exact) and bool(mask.all())
                for s, mask in zip(suite.sensors, suite.feature_masks, strict=True)
            ],
            np.bool_,
        )

    # ------------------------------------------------------------------ reset
    def _seed_sub_env(self, i: int, seed: int) -> None:
        super()._seed_sub_env(i, seed)
        self._formatter.set_sensor_rngs(i, sensor_rngs(seed, self.suite.m))

    def _reset_observation(self, obs: npt.NDArray[Any]) -> Any:
        everything = np.ones(self.num_envs, np.bool_)
        self._formatter.write(obs, everything)
        return self._formatter.build(np.zeros(self.num_envs, np.int64), everything)

    def _add_sensor(self, info: dict[str, Any], choice: IntArray, rows: BoolArray) -> None:
        """Name each row's sensor (``rows``: the rows whose single env's info has the key)."""
        if self._layout:
            info[SENSOR] = self._names.take(np.where(rows, choice, 0))
            info[MASK[SENSOR]] = rows.copy()

    # ------------------------------------------------------------------- step
    def _step_measure(
        self, actions: Any
    ) -> tuple[Any, FloatArray, BoolArray, BoolArray, dict[str, Any]]:
        control, choice = self._codec.decode(actions)
        n = self.num_envs
        any_reset = self._any_reset
        resets = self._prev_done if any_reset else np.zeros(n, np.bool_)
        stepped = ~resets
        measured = (choice > 0) | resets
        env: Any = self.env
        formatter = self._formatter
        if self._sticky:
            self._has_prev &= stepped  # a new episode: no control applied yet
            control = self._sticky_controls(control, stepped)
        elif self._copy_controls:
            control = np.array(control)
        if self._pausable:
            rew, terminated, truncated, base_info = env.step_active(control, None)
            env.observe(measured, formatter.true)
        else:
            obs, rew, terminated, truncated, base_info = env.step(control)
            formatter.write(np.asarray(obs), measured)
        r = np.asarray(rew).astype(np.float64)
        accountant = self._accountant
        if any_reset:
            # The reset rows' counts start at -1: this (reset) step, counted as a reading
            # (any choice > 0), brings them to 0 and is not part of the new episode.
            accountant.start_episodes(resets, before_reset_step=True)
        if self._limit:
            hit = accountant.env_steps >= self._limit_last  # this step is the limit's last
            if hit.any():
                truncated = truncated | hit
                env.end_episodes(hit)
        done = terminated | truncated
        paid, intrinsic, extrinsic = accountant.pay_choice(
            r, np.where(resets, 1, choice), done, control
        )
        if any_reset:  # a NEXT_STEP reset pays nothing (its reward is 0, nothing is held)
            paid[resets] = 0.0
            intrinsic[resets] = 0.0
            formatter.start_episodes(resets)
        accountant.set_flags(terminated, truncated)
        self._prev_done = done
        self._any_reset = bool(done.any())
        self.last_base_info = base_info
        all_rows = self._all
        info: dict[str, Any] = {
            MEASURED: measured,
            MASK[MEASURED]: all_rows,
            REWARD_INTRINSIC: intrinsic,
            MASK[REWARD_INTRINSIC]: stepped,
            REWARD_EXTRINSIC: extrinsic,
            MASK[REWARD_EXTRINSIC]: stepped.copy(),
            ENV_STEPS: stepped.astype(np.int64),
            MASK[ENV_STEPS]: stepped.copy(),
            EPISODE_MEASUREMENTS: accountant.measurements.copy(),
            MASK[EPISODE_MEASUREMENTS]: all_rows,
            EPISODE_DECISIONS: accountant.env_steps.copy(),
            MASK[EPISODE_DECISIONS]: all_rows,
            EPISODE_ENV_STEPS: accountant.env_steps.copy(),
            MASK[EPISODE_ENV_STEPS]: all_rows,
        }
        self._add_sensor(info, choice, stepped)
        if measured.any():  # as SyncVectorEnv: a key no row has is absent
            shown = resets | (measured & self._shows_base_info[choice])
            info[BASE_INFO] = visible_rows(base_info, shown) if base_info else {}
            info[MASK[BASE_INFO]] = measured.copy()
        if not stepped.any():
            _drop(info, PAID_KEYS)
            if self._layout:
                _drop(info, (SENSOR,))
        if self._cache_frames:
            self._cache(measured)
        return formatter.build(choice, resets), paid, terminated, truncated, info

    def _step_macro(
        self, actions: Any
    ) -> tuple[Any, FloatArray, BoolArray, BoolArray, dict[str, Any]]:
        control, k, sensor = self._codec.decode(actions)
        env: Any = self.env
        accountant = self._accountant
        formatter = self._formatter
        n = self.num_envs
        any_reset = self._any_reset
        resets = self._prev_done if any_reset else np.zeros(n, np.bool_)
        if any_reset:
            accountant.start_episodes(resets)  # the reset rows take no env step this decision
            self._has_prev &= ~resets
        running = ~resets
        deciding = running.copy()
        taken = np.zeros(n, np.int64)
        total = np.zeros(n)
        intrinsic_sum = np.zeros(n)
        extrinsic_sum = np.zeros(n)
        step_rewards = np.zeros((n, self.config.max_repeat))
        terminated_out = np.zeros(n, np.bool_)
        truncated_out = np.zeros(n, np.bool_)
        base_info: dict[str, Any] = {}
        if self._copy_controls:
            control = np.array(control)
        applied = control
        j = 0
        while True:
            active = running & (k > j)
            first_with_resets = j == 0 and any_reset
            if self._sticky:  # every env step of a macro step draws
                applied = self._sticky_controls(control, active)
            rew, terminated, truncated, step_info = env.step_active(
                applied, active | resets if first_with_resets else active
            )
            r = np.asarray(rew).astype(np.float64)
            if self._limit:
                hit = active & (accountant.env_steps >= self._limit_last)
                if hit.any():
                    truncated = truncated | hit
                    env.end_episodes(hit)
            done = (terminated | truncated) & active
            measured = active & self._rule.measures_batch(k, j, done)
            paid, intrinsic, extrinsic = accountant.pay_choice(
                r, np.where(measured, sensor, 0), done, applied, active
            )
            step_rewards[:, j] = paid
            total += paid
            intrinsic_sum += intrinsic
            extrinsic_sum += extrinsic
            taken += active
            seen = measured | resets if first_with_resets else measured
            env.observe(seen, formatter.true)
            if step_info:
                base_info = merge_rows(base_info, step_info, seen)
            terminated_out |= terminated & active
            truncated_out |= truncated & active
            j += 1
            running = running & ~done & (k > j)
            if not running.any():
                break
        accountant.end_decisions(taken, deciding)
        accountant.set_flags(terminated_out, truncated_out)
        if any_reset:
            formatter.start_episodes(resets)
            k = np.where(resets, 0, k)
        self._prev_done = terminated_out | truncated_out
        self._any_reset = bool(self._prev_done.any())
        self.last_base_info = base_info
        everything = np.ones(n, np.bool_)
        shown = readonly(deciding)
        info: dict[str, Any] = {
            MEASURED: everything,
            MASK[MEASURED]: self._all,
            REWARD_INTRINSIC: intrinsic_sum,
            MASK[REWARD_INTRINSIC]: shown,
            REWARD_EXTRINSIC: extrinsic_sum,
            MASK[REWARD_EXTRINSIC]: shown,
            ENV_STEPS: taken,
            MASK[ENV_STEPS]: shown,
            EPISODE_MEASUREMENTS: accountant.measurements.copy(),
            MASK[EPISODE_MEASUREMENTS]: self._all,
            EPISODE_DECISIONS: accountant.decisions.copy(),
            MASK[EPISODE_DECISIONS]: self._all,
            EPISODE_ENV_STEPS: accountant.env_steps.copy(),
            MASK[EPISODE_ENV_STEPS]: self._all,
        }
        self._add_sensor(info, sensor, deciding)
        visible = resets | (deciding & self._shows_base_info[sensor])
        info[BASE_INFO] = visible_rows(base_info, visible) if base_info else {}
        info[MASK[BASE_INFO]] = self._all
        info[STEP_REWARDS] = step_rewards
        info[MASK[STEP_REWARDS]] = shown
        info[REPEAT] = k
        info[MASK[REPEAT]] = shown
        if not deciding.any():
            _drop(info, (*PAID_KEYS, *MACRO_KEYS, *((SENSOR,) if self._layout else ())))
        if self._cache_frames:
            self._cache(everything)
        return (
            formatter.build(np.where(resets, 0, sensor), resets),
            total,
            terminated_out,
            truncated_out,
            info,
        )
