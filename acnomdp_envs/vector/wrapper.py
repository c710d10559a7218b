"""The AC-NOMDP layer over a Gymnasium vector env, both interfaces, NEXT_STEP autoreset.

:class:`ACNOMDPVectorWrapper` gives every sub-env of a vector env the semantics of
:class:`~acnomdp_envs.MeasureWrapper` / :class:`~acnomdp_envs.MacroWrapper`: the same
action encodings (batched), payment table, stale fills, flag, counts and info keys,
laid out as ``SyncVectorEnv`` lays out the infos of single envs (``key`` plus a ``_key``
mask). ``gym.make_vec(id, vectorization_mode="sync")`` runs one single-env wrapper per
sub-env; this layer is what ``"vector_entry_point"`` builds over a batched base env,
and it wraps any vector env by hand.

**Autoreset** is Gymnasium's default NEXT_STEP mode. The step after a sub-env's episode
ends resets it: its action is ignored, it returns the reset observation (measured, free:
reward 0, no flags, counts 0) and an info with only the keys a single env's ``reset``
has (``reward_*``, ``env_steps``, ``step_rewards`` and ``repeat`` are masked out). The
accountant's log and the episode counts of that sub-env start afresh.

**Macro steps with different k.** Sub-envs that finish their ``k`` steps (or whose
episode ends first) *wait*: the layer runs ``max(k)`` batched steps and each batched step
advances only the sub-envs still inside their macro action
(:meth:`~acnomdp_envs.vector.PausableVectorEnv.step_active`). A batched numpy step costs
about the same for 1 or 64 active sub-envs, so waiting costs ``max(k)`` batched steps,
where stepping sub-envs individually would cost a Python-level step per sub-env and env
step. The macro interface, and a ``time_limit`` of the layer's own, therefore need a
:class:`~acnomdp_envs.vector.PausableVectorEnv` base (this package's batched CartPole and
Atari envs); over a plain vector env use ``vectorization_mode="sync"``.

**``step_rewards``** (macro) is a float array ``(num_envs, max_repeat)``, row ``i``
zero-padded after its ``env_steps[i]`` entries; ``vectorization_mode="sync"`` gives an
object array of tuples instead (Gymnasium's stacking of the single envs' infos), and
:func:`acnomdp_envs.info.step_rewards_matrix` reads both as the padded array.

**Unmeasured sub-envs copy nothing**: only measured rows are fetched from the base
(``observe``) or copied from its observation batch.

**Sensors** (``sensors=``) are the same steps with other parts: the codecs decode a
choice ``0..m`` (:class:`~acnomdp_envs.vector.actions.BatchMeasureSensorCodec`,
:class:`~acnomdp_envs.vector.actions.BatchMacroSensorCodec`), the accountant pays each
row by its choice (:class:`~acnomdp_envs.vector.accounting.BatchSensorAccountant`) and
the formatter shows each row's readings
(:class:`~acnomdp_envs.vector.sensor_observations.BatchSensorObservationFormatter`).
Without sensors a step's choice is its measured bit; with them
``info["sensor"]`` names each row's sensor (``None``: no reading; absent at a NEXT_STEP
reset and with one sensor of every feature) and ``info["base_info"]`` shows a row's base
info only where its sensor is exact and reveals every feature (and at resets). One exact
sensor of every feature that reveals the reward is the env without sensors at
``cost = price``, bit for bit.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium.vector import AutoresetMode, VectorEnv, VectorWrapper

from acnomdp_envs.accounting import EpisodeGroundTruth
from acnomdp_envs.actions import (
    MacroActionCodec,
    MacroSensorCodec,
    MeasureActionCodec,
    MeasureSensorCodec,
)
from acnomdp_envs.config import (
    ACNOMDPConfig,
    ACNOMDPSettings,
    Interface,
    Unpack,
    with_settings_signature,
)
from acnomdp_envs.envs.protocol import PausableVectorEnv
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
from acnomdp_envs.rules.measurement import MEASUREMENT_RULES
from acnomdp_envs.rules.sensors import SensorSuite
from acnomdp_envs.seeding import STICKY_BLOCK, fill_rng, sensor_rngs, sticky_rng, sub_env_seeds
from acnomdp_envs.streams import StreamPool
from acnomdp_envs.vector.accounting import BatchAccountant, BatchSensorAccountant
from acnomdp_envs.vector.actions import (
    BatchMacroCodec,
    BatchMacroSensorCodec,
    BatchMeasureCodec,
    BatchMeasureSensorCodec,
)
from acnomdp_envs.vector.info import merge_rows, readonly, visible_rows
from acnomdp_envs.vector.observations import BatchObservationFormatter
from acnomdp_envs.vector.sensor_observations import BatchSensorObservationFormatter

BoolArray = npt.NDArray[np.bool_]
FloatArray = npt.NDArray[np.float64]


class ACNOMDPVectorWrapper(VectorWrapper):  # type: ignore[type-arg]
    """Adds the AC-NOMDP layer to every sub-env of a vector env.

    Args:
        env: A vector env in NEXT_STEP autoreset mode. The macro interface and
            ``time_limit`` need a :class:`~acnomdp_envs.vector.PausableVectorEnv`.
        cost: The measurement cost ``c``.
        interface: ``"measure"`` or ``"macro"``.
        **kwargs: Every other :class:`~acnomdp_envs.config.ACNOMDPConfig` field
            (``cost_model``, ``reward_mode``, ``stale``, ``noise_std``, ``obs_flag``,
            ``obs_mode``, ``action_encoding``, ``max_repeat``, ``time_limit``,
            ``sticky_actions``, ``sensors``: see the module's docstring;
            :func:`~acnomdp_envs.vector.vector_layer` and ``make_vec`` name an env with
            sensors :class:`~acnomdp_envs.vector.SensorVectorWrapper`).

    Sub-env ``i`` of ``reset(seed=s)`` draws its stale fills and its sticky-action draws
    from the generators a single env reset with ``s + i`` uses. The env-side truth is
    :attr:`ground_truth` (one :class:`~acnomdp_envs.EpisodeGroundTruth` per sub-env) and
    :attr:`last_base_info`; neither is in what the agent receives.

    Example:
        >>> from acnomdp_envs.vector import CartPoleBatchVectorEnv
        >>> envs = ACNOMDPVectorWrapper(CartPoleBatchVectorEnv(3, None), cost=1.1, time_limit=200)
        >>> envs.action_space, envs.single_observation_space.shape
        (MultiDiscrete([4 4 4]), (5,))
        >>> obs, info = envs.reset(seed=0)
        >>> obs, reward, terminated, truncated, info = envs.step(np.array([0, 2, 3]))
        >>> reward.tolist(), obs[:, -1].tolist(), info["measured"].tolist()
        ([1.1, 1.0, 1.0], [0.0, 1.0, 1.0], [False, True, True])
        >>> envs.ground_truth[0].costed_return
        1.1
    """

    def __init__(
        self,
        env: VectorEnv,  # type: ignore[type-arg]
        cost: float,
        *,
        interface: Interface = "measure",
        **settings: Unpack[ACNOMDPSettings],
    ) -> None:
        super().__init__(env)
        self.config = ACNOMDPConfig(cost=cost, **settings).with_interface_defaults(interface)
        cfg = self.config
        self.interface: Interface = interface
        mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        if AutoresetMode(mode) != AutoresetMode.NEXT_STEP:
            raise ValueError(
                f"the AC-NOMDP vector layer needs a NEXT_STEP autoreset vector env; {env} "
                f"uses {mode!r}"
            )
        self._pausable = isinstance(env, PausableVectorEnv)
        if not self._pausable and (interface == "macro" or cfg.time_limit):
            what = "the macro interface" if interface == "macro" else "time_limit"
            raise ValueError(
                f"{what} needs a base vector env whose sub-envs can wait "
                f"(acnomdp_envs.vector.PausableVectorEnv); {env} is not one. Use "
                f"gym.make_vec(..., vectorization_mode='sync'), one single-env wrapper per "
                f"sub-env, or put the time limit in the base env (it counts env steps)."
            )
        n = self.num_envs
        self._build_parts(cfg)
        self.single_action_space = self._codec.single_space
        self.action_space = self._codec.space
        self.single_observation_space = self._formatter.single_observation_space
        self.observation_space = self._formatter.observation_space
        self.metadata = {**env.metadata, "autoreset_mode": AutoresetMode.NEXT_STEP}
        #: Which env steps of a decision are measured (the interface's rule).
        self._rule = MEASUREMENT_RULES[interface]()
        self._limit = cfg.time_limit or 0
        self._limit_last = np.int64(self._limit - 1)
        # A NEXT_STEP reset step is paid as a measured one (with sensors: read by sensor
        # 1) and must pay nothing; its intrinsic reward is the one payment to undo (no
        # sensors: the penalty model's charge only; sensors: always).
        self._reset_pays = (
            self._suite is not None or self._accountant.rule.measured_intrinsic != 0.0
        )
        self._rngs = [np.random.default_rng() for _ in range(n)]
        # Sticky actions (p > 0 only): one uniform per sub-env and env step, from a
        # stream per sub-env equal to the single env's (seed + i, its own salt).
        self._sticky = cfg.sticky_actions > 0
        self._sticky_p = cfg.sticky_actions
        self._sticky_pool = StreamPool(_uniforms, block=STICKY_BLOCK)
        if self._sticky:
            self._sticky_pool.reset([np.random.default_rng() for _ in range(n)])
        self._prev_control: npt.NDArray[Any] | None = None  # per sub-env, last applied
        self._has_prev: BoolArray = np.zeros(n, np.bool_)  # a control applied this episode
        # The tuple encoding's controls may be the caller's arrays: log a copy of them.
        self._copy_controls = self._codec.kind == "tuple"
        self._prev_done: BoolArray = np.zeros(n, np.bool_)
        self._any_reset = False
        self._no_rows = bytes(n)  # mask.tobytes() of an all-False mask: a cheap any()
        self._all = readonly(np.ones(n, np.bool_))
        self._ones = readonly(np.ones(n, np.int64))
        self._needs_reset = True
        self._cache_frames = env.render_mode not in (None, "human")
        self._frames: list[Any] = [None] * n
        #: The base env's info of the most recent vector step (env-side only).
        self.last_base_info: dict[str, Any] = {}

    def _build_parts(self, cfg: ACNOMDPConfig) -> None:
        """Build the codec, the formatter and the accountant of ``cfg``: the plain ones
        without sensors (and for one exact sensor of every feature: the env at
        ``cost = price``), else the sensors' (choices ``0..m``)."""
        env, n = self.env, self.num_envs
        space = env.single_observation_space
        suite = None if cfg.sensors is None else SensorSuite(cfg.sensors, space)
        if suite is not None and suite.plain:
            cfg = dataclasses.replace(cfg, cost=suite.prices[0], sensors=None)
            suite = None
        #: The sensors (``None``: none; a step's choice is then its measured bit).
        self._suite = suite
        view = (space, cfg.stale, bool(cfg.obs_flag), cfg.obs_mode, cfg.noise_std)
        one_step = self.interface == "measure"
        self._codec: Any
        self._formatter: Any
        self._accountant: BatchAccountant
        #: Per choice ``0..m``: the name ``info["sensor"]`` shows (``None``: no such key).
        self._names: npt.NDArray[Any] | None = None
        #: Per choice ``0..m``: whether a reading shows the base info (``None``: all do).
        self._shows_base_info: BoolArray | None = None
        if suite is None:
            self._codec = (
                BatchMeasureCodec(
                    MeasureActionCodec(env.single_action_space, cfg.action_encoding), n
                )
                if one_step
                else BatchMacroCodec(
                    MacroActionCodec(env.single_action_space, cfg.action_encoding, cfg.max_repeat),
                    n,
                )
            )
            self._formatter = BatchObservationFormatter(*view, n)
            self._accountant = BatchAccountant(
                n, cfg.cost, cfg.cost_model, cfg.reward_mode, one_step=one_step
            )
            self._reset_choice: npt.NDArray[Any] = np.ones(n, np.bool_)
        else:
            self._codec = (
                BatchMeasureSensorCodec(
                    MeasureSensorCodec(env.single_action_space, cfg.action_encoding, suite.m), n
                )
                if one_step
                else BatchMacroSensorCodec(
                    MacroSensorCodec(
                        env.single_action_space, cfg.action_encoding, cfg.max_repeat, suite.m
                    ),
                    n,
                )
            )
            self._formatter = BatchSensorObservationFormatter(view[0], suite, *view[1:], n)
            self._accountant = BatchSensorAccountant(
                n,
                cfg.cost,
                cfg.cost_model,
                cfg.reward_mode,
                suite.names,
                suite.prices,
                suite.reveals_reward,
                one_step=one_step,
            )
            self._reset_choice = np.zeros(n, np.int64)
            if not suite.full_single:
                self._names = np.array([None, *suite.names], dtype=object)
            self._shows_base_info = np.array([False, *suite.shows_base_info], np.bool_)
        #: The keys a step in which no row decided drops (as SyncVectorEnv would).
        self._decision_keys = (*PAID_KEYS, *((SENSOR,) if self._names is not None else ()))

    # ------------------------------------------------------------------ truth
    @property
    def ground_truth(self) -> tuple[EpisodeGroundTruth, ...]:
        """Per sub-env, the truth of its current (or just finished) episode."""
        return tuple(self._accountant.snapshot(i) for i in range(self.num_envs))

    def episode_ground_truth(self, i: int) -> EpisodeGroundTruth:
        """The truth of sub-env ``i``'s current (or just finished) episode."""
        return self._accountant.snapshot(i)

    # ------------------------------------------------------------------ reset
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset every sub-env; every reset observation is measured and free."""
        if options and "reset_mask" in options:
            raise ValueError(
                "the AC-NOMDP vector layer resets every sub-env (NEXT_STEP autoreset does the "
                "rest); options['reset_mask'] is not supported"
            )
        obs, base_info = self.env.reset(seed=seed, options=options)  # type: ignore[arg-type]
        n = self.num_envs
        formatter = self._formatter
        for i, s in enumerate(sub_env_seeds(seed, n)):
            if s is not None:
                self._seed_sub_env(i, s)
        self._has_prev = np.zeros(n, np.bool_)
        formatter.start_episodes(np.ones(n, np.bool_))
        self._accountant.reset()
        everything = np.ones(n, np.bool_)
        self._prev_done = np.zeros(n, np.bool_)
        self._any_reset = False
        self._needs_reset = False
        self.last_base_info = base_info
        self._cache(everything)
        zeros = np.zeros(n, np.int64)
        info = {
            MEASURED: everything,
            MASK[MEASURED]: self._all,
            EPISODE_MEASUREMENTS: zeros,
            MASK[EPISODE_MEASUREMENTS]: self._all,
            EPISODE_DECISIONS: zeros.copy(),
            MASK[EPISODE_DECISIONS]: self._all,
            EPISODE_ENV_STEPS: zeros.copy(),
            MASK[EPISODE_ENV_STEPS]: self._all,
            BASE_INFO: visible_rows(base_info, everything),
            MASK[BASE_INFO]: self._all,
        }
        return self._reset_observation(np.asarray(obs)), info

    def _seed_sub_env(self, i: int, seed: int) -> None:
        """Sub-env ``i`` draws from a single env's streams of ``seed`` from now on."""
        self._rngs[i] = fill_rng(seed)
        self._formatter.set_rng(i, self._rngs[i])
        if self._sticky:
            self._sticky_pool.replace(i, sticky_rng(seed))
        if self._suite is not None:
            self._formatter.set_sensor_rngs(i, sensor_rngs(seed, self._suite.m))

    def _reset_observation(self, obs: npt.NDArray[Any]) -> Any:
        """The batch of a reset's observations (every row measured and exact)."""
        everything = np.ones(self.num_envs, np.bool_)
        self._formatter.write(obs, everything)
        return self._formatter.build(self._reset_choice, everything)

    # ------------------------------------------------------------------- step
    def _sticky_controls(self, control: npt.NDArray[Any], rows: BoolArray) -> npt.NDArray[Any]:
        """The controls applied this env step by the sub-envs ``rows`` (p > 0 only).

        Each sub-env in ``rows`` draws one uniform ``u`` from its sticky stream; where
        ``u < p`` and it applied a control earlier this episode, it applies that again.
        """
        idx = rows.nonzero()[0]
        u = np.ones(self.num_envs)
        u[idx] = self._sticky_pool.take_distinct(idx, rows)
        control = np.asarray(control)
        prev = self._prev_control
        if prev is None or prev.shape != control.shape or prev.dtype != control.dtype:
            prev = self._prev_control = control.copy()
        stuck = rows & self._has_prev & (u < self._sticky_p)
        shape = (self.num_envs,) + (1,) * (control.ndim - 1)
        applied = np.where(stuck.reshape(shape), prev, control)
        np.copyto(prev, applied, where=rows.reshape(shape))
        self._has_prev |= rows
        self._accountant.sticky_repeats += stuck
        return applied

    def step(self, actions: Any) -> tuple[Any, FloatArray, BoolArray, BoolArray, dict[str, Any]]:
        """One decision per sub-env (see the class docstring for autoreset and macro)."""
        if self._needs_reset:
            raise gym.error.ResetNeeded("step() called before reset(); call reset()")
        if self.interface == "measure":
            return self._step_measure(actions)
        return self._step_macro(actions)

    def _step_measure(
        self, actions: Any
    ) -> tuple[Any, FloatArray, BoolArray, BoolArray, dict[str, Any]]:
        # The hot path: kept flat on purpose (see tests/benchmarks/test_vector_speed.py).
        # `choice`: each row's measured bit, or with sensors its choice 0..m.
        control, choice = self._codec.decode(actions)
        any_reset = self._any_reset
        resets = self._prev_done  # all False unless any_reset
        bits = self._suite is None
        if any_reset:  # a reset row is measured (sensors: read by sensor 1), and free
            choice = choice | resets if bits else np.where(resets, 1, choice)
        measured: BoolArray = choice if bits else choice > 0
        env = self.env
        formatter = self._formatter
        if self._sticky:
            if any_reset:
                self._has_prev &= ~resets  # a new episode: no control applied yet
            control = self._sticky_controls(control, ~resets if any_reset else self._all)
        elif self._copy_controls:
            control = np.array(control)
        if self._pausable:
            rew, terminated, truncated, base_info = env.step_active(control, None)  # type: ignore[attr-defined]
            env.observe(measured, formatter.true)  # type: ignore[attr-defined]
        else:
            obs, rew, terminated, truncated, base_info = env.step(control)
            formatter.write(np.asarray(obs), measured)
        r = np.asarray(rew).astype(np.float64)
        accountant = self._accountant
        if any_reset:
            # The reset rows' counts start at -1: this (reset) step brings them to 0.
            accountant.start_episodes(resets, before_reset_step=True)
        if self._limit:
            hit = accountant.env_steps >= self._limit_last  # this step is the limit's last
            if hit.tobytes() != self._no_rows:
                truncated = truncated | hit
                env.end_episodes(hit)  # type: ignore[attr-defined]
        done = terminated | truncated
        paid, intrinsic, extrinsic = accountant.pay(r, choice, done, control)
        if any_reset:
            # A NEXT_STEP reset pays nothing: its reward is 0 and nothing is deferred past
            # an episode's end, so only its intrinsic reward needs undoing.
            if self._reset_pays:
                paid[resets] = 0.0
                intrinsic[resets] = 0.0
            formatter.start_episodes(resets)
            stepped = ~resets
            env_steps = stepped.astype(np.int64)
            stepped_2, stepped_3 = stepped.copy(), stepped.copy()
        else:
            stepped = stepped_2 = stepped_3 = self._all
            env_steps = self._ones
        accountant.terminated = terminated.copy()  # accountant.set_flags, inlined
        accountant.truncated = truncated.copy()
        self._prev_done = done
        self._any_reset = done.tobytes() != self._no_rows
        self.last_base_info = base_info
        all_rows = self._all
        info: dict[str, Any] = {
            MEASURED: measured,
            MASK[MEASURED]: all_rows,
            REWARD_INTRINSIC: intrinsic,
            MASK[REWARD_INTRINSIC]: stepped,
            REWARD_EXTRINSIC: extrinsic,
            MASK[REWARD_EXTRINSIC]: stepped_2,
            ENV_STEPS: env_steps,
            MASK[ENV_STEPS]: stepped_3,
            EPISODE_MEASUREMENTS: accountant.measurements.copy(),
            MASK[EPISODE_MEASUREMENTS]: all_rows,
            EPISODE_DECISIONS: accountant.env_steps.copy(),
            MASK[EPISODE_DECISIONS]: all_rows,
            EPISODE_ENV_STEPS: accountant.env_steps.copy(),
            MASK[EPISODE_ENV_STEPS]: all_rows,
        }
        if self._names is not None:
            self._add_sensor(info, choice, stepped)
        if measured.tobytes() != self._no_rows:  # as SyncVectorEnv: a key no row has is absent
            shown = measured
            if self._shows_base_info is not None:  # sensors: only where the reading shows it
                shown = self._base_info_rows(measured, choice, resets)
            info[BASE_INFO] = visible_rows(base_info, shown) if base_info else {}
            info[MASK[BASE_INFO]] = measured.copy()
        if any_reset and stepped.tobytes() == self._no_rows:
            _drop(info, self._decision_keys)
        if self._cache_frames:
            self._cache(measured)
        return formatter.build(choice, resets), paid, terminated, truncated, info

    def _add_sensor(self, info: dict[str, Any], choice: npt.NDArray[Any], rows: BoolArray) -> None:
        """Name each row's sensor (``rows``: the rows whose single env's info has the key)."""
        assert self._names is not None
        info[SENSOR] = self._names.take(np.where(rows, choice, 0))
        info[MASK[SENSOR]] = rows.copy()

    def _base_info_rows(
        self, read: BoolArray, choice: npt.NDArray[Any], resets: BoolArray
    ) -> BoolArray:
        """With sensors, the rows whose base info is shown: the ``read`` ones whose
        sensor shows it, and the resets."""
        assert self._shows_base_info is not None
        shown: BoolArray = resets | (read & self._shows_base_info[choice])
        return shown

    def _step_macro(
        self, actions: Any
    ) -> tuple[Any, FloatArray, BoolArray, BoolArray, dict[str, Any]]:
        # `sensor`: each row's sensor, reading the decision's last state (None: no sensors)
        if self._suite is None:
            control, k = self._codec.decode(actions)
            sensor = None
        else:
            control, k, sensor = self._codec.decode(actions)
        env: Any = self.env
        accountant = self._accountant
        formatter = self._formatter
        n = self.num_envs
        no_rows = self._no_rows
        any_reset = self._any_reset
        resets = self._prev_done
        if any_reset:
            accountant.start_episodes(resets)  # the reset rows take no env step this decision
            running = ~resets
            self._has_prev &= running
        else:
            running = np.ones(n, np.bool_)
        deciding = running.copy()
        taken = np.zeros(n, np.int64)
        total = np.zeros(n)
        intrinsic_sum = np.zeros(n)
        extrinsic_sum = np.zeros(n)
        step_rewards = np.zeros((n, self.config.max_repeat))
        terminated_out = np.zeros(n, np.bool_)
        truncated_out = np.zeros(n, np.bool_)
        base_info: dict[str, Any] = {}
        limit = self._limit
        sticky = self._sticky
        if self._copy_controls:
            control = np.array(control)
        applied = control
        j = 0
        while True:
            active = running & (k > j)
            first_with_resets = j == 0 and any_reset
            if sticky:  # every env step of a macro step draws
                applied = self._sticky_controls(control, active)
            rew, terminated, truncated, step_info = env.step_active(
                applied, active | resets if first_with_resets else active
            )
            r = np.asarray(rew).astype(np.float64)
            if limit:
                hit = active & (accountant.env_steps >= self._limit_last)
                if hit.tobytes() != no_rows:
                    truncated = truncated | hit
                    env.end_episodes(hit)
            done = (terminated | truncated) & active
            measured = active & self._rule.measures_batch(k, j, done)
            choice = measured if sensor is None else np.where(measured, sensor, 0)
            paid, intrinsic, extrinsic = accountant.pay(r, choice, done, applied, active)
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
            if running.tobytes() == no_rows:
                break
        accountant.end_decisions(taken, deciding)
        done_out = terminated_out | truncated_out
        accountant.set_flags(terminated_out, truncated_out)
        if any_reset:
            formatter.start_episodes(resets)
            k = np.where(resets, 0, k)
        self._prev_done = done_out
        self._any_reset = done_out.tobytes() != no_rows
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
        if self._names is not None:
            assert sensor is not None
            self._add_sensor(info, sensor, deciding)
        visible = everything if sensor is None else self._base_info_rows(deciding, sensor, resets)
        macro = {
            STEP_REWARDS: step_rewards,
            MASK[STEP_REWARDS]: shown,
            REPEAT: k,
            MASK[REPEAT]: shown,
        }
        base = {
            BASE_INFO: visible_rows(base_info, visible) if base_info else {},
            MASK[BASE_INFO]: self._all,
        }
        # The key order of each layout as it always was: the sensors' is the single env's.
        info.update(macro if sensor is None else base)
        info.update(base if sensor is None else macro)
        if any_reset and deciding.tobytes() == no_rows:
            _drop(info, (*self._decision_keys, *MACRO_KEYS))
        if self._cache_frames:
            self._cache(everything)
        shown_choice = everything if sensor is None else np.where(resets, 0, sensor)
        return formatter.build(shown_choice, resets), total, terminated_out, truncated_out, info

    # ----------------------------------------------------------------- render
    def _cache(self, rows: BoolArray) -> None:
        """Keep the frames of the measured sub-envs, so render() can show them later."""
        if not self._cache_frames or rows.tobytes() == self._no_rows:
            return
        frames = self.env.render()
        assert frames is not None
        for i in np.flatnonzero(rows).tolist():
            self._frames[i] = frames[i]

    def render(self) -> tuple[Any, ...] | None:
        """Per sub-env, the frame of its last *measured* state (``rgb_array`` modes)."""
        if not self._cache_frames:
            return self.env.render()
        return tuple(f.copy() if isinstance(f, np.ndarray) else f for f in self._frames)


with_settings_signature(ACNOMDPVectorWrapper.__init__, "env")


def _uniforms(rng: np.random.Generator, b: int) -> npt.NDArray[np.float64]:
    """``b`` sticky draws: what the single env's ``rng.random(block)`` gives."""
    return rng.random(b)


def _drop(info: dict[str, Any], keys: tuple[str, ...]) -> None:
    """Remove keys (and their masks) that no sub-env has this step, as SyncVectorEnv does."""
    for key in keys:
        del info[key], info[MASK[key]]


def ground_truths(envs: Any) -> tuple[EpisodeGroundTruth, ...]:
    """The per-sub-env ground truth of any AC-NOMDP vector env, whatever its mode.

    Works on an :class:`ACNOMDPVectorWrapper` (or a vector wrapper around one) and on
    ``SyncVectorEnv``/``AsyncVectorEnv`` of single AC-NOMDP envs (``sync``/``async``).

    Example:
        >>> import gymnasium as gym, acnomdp_envs
        >>> envs = gym.make_vec("ACNOMDP-CartPole-v0", num_envs=2, vectorization_mode="sync")
        >>> _ = envs.reset(seed=0)
        >>> [t.env_steps for t in ground_truths(envs)]
        [0, 0]
    """
    layer = envs
    while layer is not None:
        if isinstance(layer, ACNOMDPVectorWrapper):
            return layer.ground_truth
        layer = getattr(layer, "env", None)
    if hasattr(envs, "get_attr"):
        return tuple(envs.get_attr("ground_truth"))
    raise TypeError(f"{envs} is not an AC-NOMDP vector env")
