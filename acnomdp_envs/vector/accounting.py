"""Batched reward accounting: the core payment table over a batch of sub-envs.

:class:`BatchAccountant` pays one env step of every (or every active) sub-env with a
handful of numpy operations: the batched form of the payment rule
(:meth:`acnomdp_envs.rules.PaymentRule.pay_batch`); ``tests/test_vector.py`` checks it
equal to the core :class:`~acnomdp_envs.accounting.RewardAccountant` on random
sequences (Hypothesis).

The env-side ground truth is *not* a choice implementation: the accountant keeps only
a compact per-step log (measured bits and true rewards, by reference, one row per vector
step) and :meth:`BatchAccountant.snapshot` replays a sub-env's episode through the core
``RewardAccountant``. Rows no live episode needs are dropped as episodes end, so memory
stays bounded by the longest live episode, not by the run.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from acnomdp_envs.accounting import (
    EpisodeGroundTruth,
    RewardAccountant,
    SensorAccountant,
    SensorGroundTruth,
)
from acnomdp_envs.config import CostModel, RewardMode
from acnomdp_envs.rules.payment import PaymentRule

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]

#: Log rows kept before the accountant first tries to drop finished episodes' rows.
_TRIM_START = 1024


class BatchAccountant:
    """The payment table and the episode counters of ``num_envs`` sub-envs at once.

    Args:
        num_envs: Number of sub-envs.
        cost: The measurement cost ``c``.
        cost_model: ``"bonus"`` or ``"penalty"``.
        reward_mode: ``"withhold"``, ``"defer"`` or ``"reveal"``.
        one_step: Every decision is one env step (measure interface); otherwise
            decisions are recorded with :meth:`end_decisions`.

    The arrays ``measurements``, ``env_steps`` and ``decisions`` are the running counts
    of the current episode of each sub-env; ``terminated``/``truncated`` say how a
    finished episode ended. ``pay`` keeps a reference to ``r``: pass an array you own.

    Example:
        >>> accountant = BatchAccountant(2, cost=1.1, cost_model="bonus", reward_mode="defer")
        >>> r, ongoing = np.array([1.0, 1.0]), np.zeros(2, bool)
        >>> paid, intrinsic, extrinsic = accountant.pay(r, np.array([False, True]), ongoing)
        >>> paid.tolist()
        [1.1, 1.0]
        >>> paid, *_ = accountant.pay(r.copy(), np.array([True, True]), np.zeros(2, bool))
        >>> paid.tolist()  # sub-env 0 is paid the reward it deferred
        [2.0, 1.0]
        >>> accountant.snapshot(0).costed_return, accountant.snapshot(0).measurements
        (3.1, 1)
    """

    def __init__(
        self,
        num_envs: int,
        cost: float,
        cost_model: CostModel,
        reward_mode: RewardMode,
        one_step: bool = True,
    ) -> None:
        #: The core accountant an episode is replayed through (it checks the settings;
        #: its table is :attr:`rule`).
        self.core = RewardAccountant(cost, cost_model, reward_mode, one_step)
        self.num_envs = int(num_envs)
        self.cost = self.core.cost
        self.cost_model: CostModel = cost_model
        self.reward_mode: RewardMode = reward_mode
        self.one_step = one_step
        #: The payment table this accountant applies, in its batched form.
        self.rule: PaymentRule = self.core.rule
        #: Whether a step is paid by its measured bit (else by a sensor's choice ``0..m``)
        #: and the rule's batched form that pays it.
        self._bits = True
        self._pay_rule: Callable[..., tuple[FloatArray, FloatArray, FloatArray]]
        self._pay_rule = self.rule.pay_batch
        n = self.num_envs
        self.deferred: FloatArray = np.zeros(n)
        # One int64 array for every per-episode count, so a reset zeroes them in one
        # operation: rows measurements, env_steps, decisions, first log row (global),
        # sticky repeats.
        self._counts: IntArray = np.zeros((5, n), np.int64)
        self._fresh = np.zeros((5, 1), np.int64)  # the column a new episode starts with
        #: Per sub-env, the running counts of its current episode (views).
        self.measurements: IntArray = self._counts[0]
        self.env_steps: IntArray = self._counts[1]
        self.decisions: IntArray = self._counts[2]
        self._start: IntArray = self._counts[3]
        #: Per sub-env, env steps whose control was repeated by ``sticky_actions``.
        self.sticky_repeats: IntArray = self._counts[4]
        #: How each sub-env's latest step (or decision) ended its episode, if it did.
        self.terminated: BoolArray = np.zeros(n, np.bool_)
        self.truncated: BoolArray = np.zeros(n, np.bool_)
        # The log: one row per (inner) vector step; `_base` is the global index of the
        # first kept row, `_start[i]` the global row where sub-env i's episode began.
        self._log_measured: list[BoolArray] = []
        self._log_reward: list[FloatArray] = []
        self._log_active: list[BoolArray | None] = []
        self._log_control: list[npt.NDArray[Any] | None] = []
        self._decision_row: list[int] = []
        self._decision_taken: list[IntArray] = []
        self._base = 0
        self._trim_at = _TRIM_START

    # ------------------------------------------------------------------ paying
    @property
    def log_rows(self) -> int:
        """Log rows currently kept (bounded by the longest live episode)."""
        return len(self._log_measured)

    def pay(
        self,
        r: FloatArray,
        measured: npt.NDArray[Any],
        done: BoolArray,
        control: npt.NDArray[Any] | None = None,
        active: BoolArray | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """One env step of every sub-env, or of the ``active`` ones; ``(paid, intrinsic,
        extrinsic)``.

        Args:
            r: The true extrinsic rewards (float64; kept by reference in the log).
            measured: Whether each step's next state is measured (booleans); with
                sensors, each step's choice ``0..m`` (integers, 0: no reading).
            done: Whether each step ended its episode.
            control: The controls applied, one row per sub-env (kept by reference:
                pass an array nobody changes), for the ground truth's ``step_control``.
            active: The sub-envs that take a step (``None``: every one). The others pay
                0 and keep their state; ``measured`` and ``done`` must be False (0) there.
        """
        if active is None:
            self.env_steps += 1
        else:
            self.env_steps += active
            r = np.where(active, r, 0.0)
        self.measurements += measured if self._bits else measured > 0
        intrinsic, extrinsic, self.deferred = self._pay_rule(
            r, measured, done, self.deferred, active
        )
        self._log_measured.append(measured.copy())
        self._log_reward.append(r)
        self._log_active.append(None if active is None else active.copy())
        self._log_control.append(control)
        return intrinsic + extrinsic, intrinsic, extrinsic

    def end_decisions(self, taken: IntArray, deciding: BoolArray) -> None:
        """Record one macro decision (after its steps were paid): ``taken[i]`` env steps."""
        self.decisions += deciding
        self._decision_row.append(self._base + len(self._log_measured))
        self._decision_taken.append(np.where(deciding, taken, 0))

    def set_flags(self, terminated: BoolArray, truncated: BoolArray) -> None:
        """Record how the latest step (or decision) ended each sub-env's episode, if it did.

        Called every step: a sub-env whose episode ended keeps its flags until the
        NEXT_STEP reset, whose step has both flags False.
        """
        self.terminated = terminated.copy()
        self.truncated = truncated.copy()

    # ---------------------------------------------------------------- episodes
    def start_episodes(self, rows: BoolArray, before_reset_step: bool = False) -> None:
        """New episodes for ``rows``: zero their counts, forget their logged steps.

        With ``before_reset_step`` the rows' counts start at -1 and their log after the
        next row: the NEXT_STEP reset step about to be paid (measured, reward 0) brings
        the counts to 0 and is not part of the new episode.
        """
        fresh = self._fresh
        fresh[3, 0] = self._base + len(self._log_measured) + before_reset_step
        fresh[:2, 0] = -1 if before_reset_step else 0
        np.copyto(self._counts, fresh, where=rows)
        if self.rule.reward_mode.holds:
            np.copyto(self.deferred, 0.0, where=rows)
        if len(self._log_measured) >= self._trim_at:
            self._trim()

    def reset(self) -> None:
        """New episodes for every sub-env, and an empty log."""
        self._log_measured.clear()
        self._log_reward.clear()
        self._log_active.clear()
        self._log_control.clear()
        self._decision_row.clear()
        self._decision_taken.clear()
        self._base = 0
        self._trim_at = _TRIM_START
        self.terminated = np.zeros(self.num_envs, np.bool_)
        self.truncated = np.zeros(self.num_envs, np.bool_)
        self.start_episodes(np.ones(self.num_envs, np.bool_))

    def _trim(self) -> None:
        """Drop the log rows that no live episode needs any more."""
        cut = int(self._start.min()) - self._base
        if cut > 0:
            del self._log_measured[:cut], self._log_reward[:cut], self._log_active[:cut]
            del self._log_control[:cut]
            self._base += cut
            first = self._base
            keep = next(
                (j for j, row in enumerate(self._decision_row) if row > first),
                len(self._decision_row),
            )
            del self._decision_row[:keep], self._decision_taken[:keep]
        self._trim_at = max(_TRIM_START, 2 * len(self._log_measured))

    # ------------------------------------------------------------------ truth
    def episode_steps(self, i: int) -> tuple[list[Any], list[float]]:
        """Sub-env ``i``'s logged steps this episode: ``(measured, true reward)`` lists."""
        measured, rewards, _ = self._episode_log(i)
        return measured, rewards

    def _episode_log(self, i: int) -> tuple[list[bool], list[float], list[Any]]:
        first = int(self._start[i]) - self._base
        measured: list[Any] = []  # a bool per step (with sensors: its choice, an int)
        rewards: list[float] = []
        controls: list[Any] = []
        for m, r, a, c in zip(
            self._log_measured[first:],
            self._log_reward[first:],
            self._log_active[first:],
            self._log_control[first:],
            strict=True,
        ):
            if a is None or a[i]:
                measured.append(m[i].item())
                rewards.append(float(r[i]))
                if c is not None:
                    controls.append(c[i])
        return measured, rewards, controls

    def snapshot(self, i: int) -> EpisodeGroundTruth:
        """The ground truth of sub-env ``i``'s current (or just finished) episode.

        Replays the logged steps through a fresh copy of the core accountant
        (:attr:`core`), so the truth follows the core's payment table by construction.
        """
        accountant = self.core.fresh()
        measured, rewards, controls = self._episode_log(i)
        ended = bool(self.terminated[i] or self.truncated[i])
        last = len(rewards) - 1
        steps = zip(measured, rewards, controls or [None] * len(rewards), strict=True)
        for t, (m, r, c) in enumerate(steps):
            accountant.pay(r, m, ended and t == last, c)
        if not self.one_step:
            start = int(self._start[i])
            for row, taken in zip(self._decision_row, self._decision_taken, strict=True):
                if row > start and taken[i] > 0:  # decisions that ended in this episode
                    accountant.end_decision(int(taken[i]))
        accountant.terminated = bool(self.terminated[i])
        accountant.truncated = bool(self.truncated[i])
        accountant.sticky_repeats = int(self.sticky_repeats[i])
        return accountant.snapshot()


class BatchSensorAccountant(BatchAccountant):
    """The :class:`BatchAccountant` of an env with sensors: :meth:`pay` takes each env
    step's choice ``0..m``; the core it replays through is a
    :class:`~acnomdp_envs.accounting.SensorAccountant`, so the truth (per-sensor
    readings and price paid included) is the single env's by construction.

    Args:
        num_envs, cost, cost_model, reward_mode, one_step: As for :class:`BatchAccountant`.
        names: The sensors' names.
        prices: The sensors' prices.
        reveals_reward: Per sensor, whether its reading counts as measured for the
            reward mode.

    Example:
        >>> accountant = BatchSensorAccountant(
        ...     2, 0.0, "penalty", "withhold", ("exact", "cheap"), (0.5, 0.125), (True, True)
        ... )
        >>> paid, *_ = accountant.pay(np.ones(2), np.array([0, 2]), np.zeros(2, bool))
        >>> paid.tolist()
        [0.0, 0.875]
        >>> truth = accountant.snapshot(1)
        >>> truth.sensor_readings, truth.sensor_price_paid, truth.step_sensor
        ((0, 1), (0.0, 0.125), (2,))
    """

    def __init__(
        self,
        num_envs: int,
        cost: float,
        cost_model: CostModel,
        reward_mode: RewardMode,
        names: tuple[str, ...],
        prices: tuple[float, ...],
        reveals_reward: tuple[bool, ...],
        one_step: bool = True,
    ) -> None:
        super().__init__(num_envs, cost, cost_model, reward_mode, one_step)
        self.core = SensorAccountant(
            self.cost, cost_model, reward_mode, names, prices, reveals_reward, one_step
        )
        self.rule = self.core.rule
        self._bits = False
        self._pay_rule = self.rule.pay_choice_batch

    def pay_choice(
        self,
        r: FloatArray,
        choice: IntArray,
        done: BoolArray,
        control: npt.NDArray[Any] | None = None,
        active: BoolArray | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """One env step of every (or every ``active``) sub-env by its ``choice``: :meth:`pay`."""
        return self.pay(r, choice, done, control, active)

    def snapshot(self, i: int) -> SensorGroundTruth:
        """The ground truth of sub-env ``i``'s episode, per-sensor counts included."""
        truth = super().snapshot(i)
        assert isinstance(truth, SensorGroundTruth)
        return truth
