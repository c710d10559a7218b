"""Reward accounting: the payment rule applied step by step, and the episode's truth.

The :class:`RewardAccountant` pays each env step by the payment rule
(:class:`acnomdp_envs.rules.PaymentRule`, whose module holds the payment table; a macro
step pays the sum over its steps) and keeps the env-side ground truth (true extrinsic
return, withheld reward, per-step log) for an evaluation harness. None of the ground
truth is part of what an agent receives.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np

from acnomdp_envs.config import CostModel, RewardMode, check_choice
from acnomdp_envs.info import decision_info
from acnomdp_envs.rules.payment import COST_MODELS, REWARD_MODES, PaymentRule


@dataclass(frozen=True)
class EpisodeGroundTruth:
    """A snapshot of the env-side truth of the current (or just finished) episode.

    Attributes:
        extrinsic_return: The true sum of the base env's rewards.
        costed_return: What the agent was paid (the paper's costed reward).
        intrinsic_paid: The intrinsic part of ``costed_return``.
        extrinsic_paid: The extrinsic part of ``costed_return``.
        withheld: Extrinsic reward the agent never received (``reward_mode="withhold"``).
        deferred: Extrinsic reward held for the next measured step (``"defer"``).
        measurements: Env steps whose next state was measured (the reset is free and
            not counted).
        env_steps: Env steps taken.
        decisions: Agent decisions (``step`` calls).
        step_measured: Per env step, whether it was measured.
        step_extrinsic: Per env step, the true extrinsic reward.
        step_paid: Per env step, the reward paid.
        decision_env_steps: Per decision, the env steps it took (its ``k``).
        terminated: Whether the base env terminated.
        truncated: Whether the episode was truncated.
        step_control: Per env step, the control the base env was actually given (after
            ``sticky_actions``), as plain Python values (a Box control as a tuple of
            floats); empty where the wrapper records no controls (multi-agent).
        sticky_repeats: Env steps on which ``sticky_actions`` applied the previous
            control instead of the chosen one (the draw fired; the two may coincide).
    """

    extrinsic_return: float
    costed_return: float
    intrinsic_paid: float
    extrinsic_paid: float
    withheld: float
    deferred: float
    measurements: int
    env_steps: int
    decisions: int
    step_measured: tuple[bool, ...]
    step_extrinsic: tuple[float, ...]
    step_paid: tuple[float, ...]
    decision_env_steps: tuple[int, ...]
    terminated: bool
    truncated: bool
    step_control: tuple[Any, ...] = ()
    sticky_repeats: int = 0

    @property
    def unmeasured_per_measured(self) -> float:
        """Unmeasured env steps per measured one (the paper's Table 1 ratio 1:x)."""
        if self.measurements == 0:
            return float("inf") if self.env_steps else 0.0
        return (self.env_steps - self.measurements) / self.measurements


def plain_control(control: Any) -> Any:
    """A control as a plain, hashable Python value (arrays become tuples of scalars).

    Example:
        >>> plain_control(np.int64(1)), plain_control(np.array([0.5, -1.0], np.float32))
        (1, (0.5, -1.0))
    """
    if isinstance(control, np.ndarray):
        value = control.tolist()
        return tuple(value) if isinstance(value, list) else value
    if isinstance(control, np.generic):
        return control.item()
    if isinstance(control, (tuple, list)):
        return tuple(plain_control(c) for c in control)
    return control


class RewardAccountant:
    """Applies the payment table to one env step at a time and records the truth.

    Only what cannot be derived is accumulated per step (the hot path of every
    wrapper); the snapshot derives the rest: the extrinsic reward paid is always the
    true return minus what was withheld and what is still deferred, and the intrinsic
    reward paid is ``c`` times the unmeasured steps (bonus) or ``-c`` times the
    measured ones (penalty).

    Args:
        cost: The measurement cost ``c``.
        cost_model: ``"bonus"`` or ``"penalty"``.
        reward_mode: ``"withhold"``, ``"defer"`` or ``"reveal"``.
        one_step: Every decision is one env step (the measure interface); otherwise
            the caller records each decision with :meth:`end_decision`.

    Example:
        >>> accountant = RewardAccountant(cost=1.1, cost_model="bonus", reward_mode="defer")
        >>> accountant.pay(1.0, measured=False, done=False)  # (paid, intrinsic, extrinsic)
        (1.1, 1.1, 0.0)
        >>> accountant.pay(1.0, measured=True, done=False)  # the held 1.0 is paid now
        (2.0, 0.0, 2.0)
        >>> accountant.snapshot().extrinsic_return
        2.0
    """

    __slots__ = (
        "cost",
        "cost_model",
        "decision_env_steps",
        "deferred",
        "env_steps",
        "extrinsic_return",
        "measurements",
        "one_step",
        "reward_mode",
        "rule",
        "step_log",
        "sticky_repeats",
        "terminated",
        "truncated",
        "withheld",
    )

    def __init__(
        self,
        cost: float,
        cost_model: CostModel,
        reward_mode: RewardMode,
        one_step: bool = True,
    ) -> None:
        check_choice("cost_model", cost_model, tuple(COST_MODELS))
        check_choice("reward_mode", reward_mode, tuple(REWARD_MODES))
        self.cost = float(cost)
        self.cost_model = cost_model
        self.reward_mode = reward_mode
        self.one_step = one_step
        #: The payment table this accountant applies.
        self.rule = PaymentRule(self.cost, cost_model, reward_mode)
        self.reset()

    def reset(self) -> None:
        """Start a new episode: clear the deferred reward, the counts and the log."""
        self.deferred = 0.0
        self.extrinsic_return = 0.0
        self.withheld = 0.0
        self.measurements = 0
        self.env_steps = 0
        self.terminated = False
        self.truncated = False
        #: Per env step: ``(measured or the choice 0..m, true extrinsic reward, reward
        #: paid, control applied)``.
        self.step_log: list[tuple[bool | int, float, float, Any]] = []
        self.decision_env_steps: list[int] = []
        #: Env steps whose control was the previous one by ``sticky_actions``.
        self.sticky_repeats = 0

    @property
    def decisions(self) -> int:
        """Decisions taken this episode."""
        return self.env_steps if self.one_step else len(self.decision_env_steps)

    def end_decision(self, env_steps: int) -> None:
        """Record that a (macro) decision took ``env_steps`` env steps."""
        self.decision_env_steps.append(env_steps)

    def step_info(
        self, measured: bool, intrinsic: float, extrinsic: float, env_steps: int
    ) -> dict[str, Any]:
        """The agent-visible info of a decision: what it paid and the episode's counts.

        The counts are the running ones (call after the decision's :meth:`pay` and
        :meth:`end_decision`); the wrappers add the base env's info (measured steps only)
        and their own keys. Nothing of the ground truth is in it.

        Example:
            >>> accountant = RewardAccountant(cost=0.5, cost_model="bonus", reward_mode="withhold")
            >>> paid, intrinsic, extrinsic = accountant.pay(2.0, measured=False, done=False)
            >>> accountant.step_info(False, intrinsic, extrinsic, 1)["episode_env_steps"]
            1
        """
        return decision_info(
            measured,
            intrinsic,
            extrinsic,
            env_steps,
            self.measurements,
            self.decisions,
            self.env_steps,
        )

    def pay(
        self, r_ext: float, measured: bool | int, done: bool, control: Any = None
    ) -> tuple[float, float, float]:
        """Account one env step; return ``(paid, intrinsic_paid, extrinsic_paid)``.

        Args:
            r_ext: The base env's (true) reward for the step.
            measured: Whether the step's next state is measured; with sensors, the
                choice that read it (0: none, ``s``: sensor ``s``).
            done: Whether the step ended the episode (terminated or truncated).
            control: The control the base env was given (for ``step_control``; ``None``
                where the caller records no controls).
        """
        self.env_steps += 1
        self.extrinsic_return += r_ext
        if measured:
            self.measurements += 1
        intrinsic, extrinsic, self.deferred, withheld = self.rule.pay(
            r_ext, measured, done, self.deferred
        )
        if withheld:
            self.withheld += withheld
        paid = intrinsic + extrinsic
        self.step_log.append((measured, r_ext, paid, control))
        return paid, intrinsic, extrinsic

    def fresh(self) -> RewardAccountant:
        """A new accountant of the same table and interface, at the start of an episode.

        Example:
            >>> accountant = RewardAccountant(cost=0.5, cost_model="bonus", reward_mode="defer")
            >>> _ = accountant.pay(1.0, measured=True, done=False)
            >>> accountant.fresh().env_steps, accountant.fresh().rule is accountant.rule
            (0, True)
        """
        new = copy.copy(self)
        new.reset()
        return new

    def snapshot(self) -> EpisodeGroundTruth:
        """The ground truth of the current episode, as an immutable record."""
        unmeasured = self.env_steps - self.measurements
        intrinsic = self.rule.cost_model.intrinsic_total(self.measurements, unmeasured)
        extrinsic = self.extrinsic_return - self.withheld - self.deferred
        log = self.step_log
        return EpisodeGroundTruth(
            extrinsic_return=self.extrinsic_return,
            costed_return=intrinsic + extrinsic,
            intrinsic_paid=intrinsic,
            extrinsic_paid=extrinsic,
            withheld=self.withheld,
            deferred=self.deferred,
            measurements=self.measurements,
            env_steps=self.env_steps,
            decisions=self.decisions,
            step_measured=tuple(bool(s[0]) for s in log),
            step_extrinsic=tuple(s[1] for s in log),
            step_paid=tuple(s[2] for s in log),
            decision_env_steps=(
                (1,) * self.env_steps if self.one_step else tuple(self.decision_env_steps)
            ),
            terminated=self.terminated,
            truncated=self.truncated,
            step_control=(
                tuple(plain_control(s[3]) for s in log) if log and log[0][3] is not None else ()
            ),
            sticky_repeats=self.sticky_repeats,
        )


# ------------------------------------------------------------------ with sensors
@dataclass(frozen=True)
class SensorGroundTruth(EpisodeGroundTruth):
    """The ground truth of an env with sensors: :class:`EpisodeGroundTruth` plus the
    readings and the price paid per sensor.

    ``measurements`` counts the env steps read by any sensor; ``step_measured`` marks
    them.

    Attributes:
        sensor_names: The sensors, in choice order (sensor ``s`` is choice ``s``).
        sensor_readings: Per sensor, the env steps it read.
        sensor_price_paid: Per sensor, its readings times its price.
        step_sensor: Per env step, the choice that read its state (0: none).
    """

    sensor_names: tuple[str, ...] = ()
    sensor_readings: tuple[int, ...] = ()
    sensor_price_paid: tuple[float, ...] = ()
    step_sensor: tuple[int, ...] = ()


class SensorAccountant(RewardAccountant):
    """The :class:`RewardAccountant` of an env with sensors: :meth:`pay` takes each env
    step's choice ``0..m`` (its rule is the sensors'
    :class:`~acnomdp_envs.rules.payment.PaymentRule`) and the snapshot adds the readings
    and the price paid per sensor.

    Args:
        cost: The config's ``cost`` (unused by the payment: the prices replace it).
        cost_model: ``"bonus"`` or ``"penalty"``.
        reward_mode: ``"withhold"``, ``"defer"`` or ``"reveal"``.
        names: The sensors' names.
        prices: The sensors' prices.
        reveals_reward: Per sensor, whether its reading counts as measured for the
            reward mode.
        one_step: As for :class:`RewardAccountant`.

    Example:
        >>> accountant = SensorAccountant(
        ...     0.0, "penalty", "withhold", ("exact", "cheap"), (0.5, 0.125), (True, True)
        ... )
        >>> accountant.pay(1.0, 2, done=False)  # (paid, intrinsic, extrinsic)
        (0.875, -0.125, 1.0)
        >>> truth = accountant.snapshot()
        >>> truth.sensor_readings, truth.sensor_price_paid, truth.costed_return
        ((0, 1), (0.0, 0.125), 0.875)
    """

    __slots__ = ("names", "prices")

    def __init__(
        self,
        cost: float,
        cost_model: CostModel,
        reward_mode: RewardMode,
        names: tuple[str, ...],
        prices: tuple[float, ...],
        reveals_reward: tuple[bool, ...],
        one_step: bool = True,
    ) -> None:
        self.names = tuple(names)
        self.prices = tuple(prices)
        super().__init__(cost, cost_model, reward_mode, one_step)
        self.rule = PaymentRule(
            self.cost, cost_model, reward_mode, prices=self.prices, reveals_reward=reveals_reward
        )

    def pay_choice(
        self, r_ext: float, choice: int, done: bool, control: Any = None
    ) -> tuple[float, float, float]:
        """Account one env step read by ``choice`` (0: none): :meth:`pay`."""
        return self.pay(r_ext, choice, done, control)

    def snapshot(self) -> SensorGroundTruth:
        """The ground truth of the current episode, with the per-sensor counts."""
        base = super().snapshot()
        counts = [0] * (len(self.prices) + 1)
        for step in self.step_log:
            counts[step[0]] += 1
        table = self.rule.choice_intrinsic
        intrinsic = sum((n * table[c] for c, n in enumerate(counts) if n), 0.0)
        readings = tuple(counts[1:])
        fields = {**base.__dict__, "intrinsic_paid": intrinsic}
        fields["costed_return"] = intrinsic + base.extrinsic_paid
        return SensorGroundTruth(
            **fields,
            sensor_names=self.names,
            sensor_readings=readings,
            sensor_price_paid=tuple(n * p for n, p in zip(readings, self.prices, strict=True)),
            step_sensor=tuple(s[0] for s in self.step_log),
        )
