"""The solver's typed configuration: the AC-NOMDP's payment rules, the criterion, the cap."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

from acnomdp_envs.config import CostModel, RewardMode, check_choice
from acnomdp_envs.rules.payment import COST_MODELS, REWARD_MODES, PaymentRule
from acnomdp_envs.rules.payment import RewardMode as RewardModeRule
from acnomdp_envs.rules.sensors import Sensor, check_sensors


def _check_int(name: str, value: Any, low: int, allowed: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{name} must be {allowed}; got {value!r}")
    return value


@dataclass(frozen=True)
class SolverConfig:
    """What the exact solver needs besides the tables.

    Args:
        cost: The measurement cost ``c`` (as in :class:`~acnomdp_envs.ACNOMDPConfig`).
        cost_model: ``"bonus"`` or ``"penalty"``.
        reward_mode: ``"withhold"``, ``"defer"`` or ``"reveal"``.
        discount: ``gamma`` in ``(0, 1]``, per env step (a macro step's i-th env step is
            discounted by ``gamma**i``, as ``info["step_rewards"]`` is meant to be).
        time_limit: The episode's truncation in env steps (the wrapper's
            ``time_limit``); ``None`` only with ``discount < 1`` (then the value is the
            infinite-horizon one, to ``tol``).
        horizon: ``H``, the most consecutive unmeasured env steps of the measure
            interface's capped problem (``0``: always measure).
        max_repeat: ``K`` of the macro interface.
        tol: Convergence tolerance of the infinite-horizon iteration.
        sensors: ``None`` (one exact sensor priced ``cost``: today's problem), or the
            :class:`~acnomdp_envs.rules.sensors.Sensor` list of the env; each priced
            by the payment rule (``cost`` is then not used), its noise ``Exact`` or a
            ``Confusion`` matrix over the states (checked against the tables by the
            solver, :mod:`acnomdp_envs.tabular.sensors`).
        macro_horizon: With sensors, the macro interface's cap on consecutive macro
            decisions read by a noisy sensor (its capped tree, like ``horizon``).

    Example:
        >>> SolverConfig(cost=0.01, cost_model="penalty", time_limit=100).horizon
        2
        >>> SolverConfig(cost=0.01, time_limit=None)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        ValueError: time_limit must be an integer >= 1 when discount is 1 ...
    """

    cost: float
    cost_model: CostModel = "bonus"
    reward_mode: RewardMode = "withhold"
    discount: float = 1.0
    time_limit: int | None = None
    horizon: int = 2
    max_repeat: int = 3
    tol: float = 1e-10
    sensors: tuple[Sensor, ...] | None = None
    macro_horizon: int = 1

    def __post_init__(self) -> None:
        if isinstance(self.cost, bool) or not isinstance(self.cost, (int, float)):
            raise ValueError(f"cost must be a finite real number; got {self.cost!r}")
        if not math.isfinite(float(self.cost)):
            raise ValueError(f"cost must be a finite real number; got {self.cost!r}")
        object.__setattr__(self, "cost", float(self.cost))
        check_choice("cost_model", self.cost_model, tuple(COST_MODELS))
        check_choice("reward_mode", self.reward_mode, tuple(REWARD_MODES))
        COST_MODELS[self.cost_model].check(self.cost)
        d = self.discount
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not 0.0 < float(d) <= 1.0:
            raise ValueError(f"discount must be a number in (0, 1]; got {d!r}")
        object.__setattr__(self, "discount", float(d))
        if self.time_limit is None:
            if self.discount == 1.0:
                raise ValueError(
                    "time_limit must be an integer >= 1 when discount is 1 (the undiscounted "
                    "value of an unlimited episode is not finite); got None"
                )
        else:
            _check_int("time_limit", self.time_limit, 1, "None or an integer >= 1 (env steps)")
        _check_int("horizon", self.horizon, 0, "an integer >= 0 (H, the blind-step cap)")
        _check_int("max_repeat", self.max_repeat, 1, "an integer >= 1 (K)")
        if not 0.0 < float(self.tol) < 1.0:
            raise ValueError(f"tol must be in (0, 1); got {self.tol!r}")
        _check_int(
            "macro_horizon", self.macro_horizon, 0, "an integer >= 0 (noisy macro decisions)"
        )
        if self.sensors is not None:
            sensors = check_sensors(self.sensors)
            for sensor in sensors:
                try:
                    COST_MODELS[self.cost_model].check(sensor.price, "price")
                except ValueError as e:
                    raise ValueError(f"sensor {sensor.name!r}: {e}") from None
            object.__setattr__(self, "sensors", sensors)

    @property
    def payment(self) -> PaymentRule:
        """The payment rule the solver's matrices apply (:mod:`acnomdp_envs.rules`)."""
        if self.sensors is None:
            return PaymentRule(self.cost, self.cost_model, self.reward_mode)
        return PaymentRule(
            self.cost,
            self.cost_model,
            self.reward_mode,
            prices=[s.price for s in self.sensors],
            reveals_reward=[s.reveals_reward for s in self.sensors],
        )

    @property
    def unmeasured_rule(self) -> RewardModeRule:
        """The reward mode's rule: how an unmeasured step's reward is split."""
        return self.payment.reward_mode

    @property
    def bonus(self) -> float:
        """The intrinsic reward of an unmeasured step (the cost model's matrix form)."""
        return self.payment.cost_model.bonus

    @property
    def penalty(self) -> float:
        """The charge of a measured step (the cost model's matrix form)."""
        return self.payment.cost_model.penalty

    def with_changes(self, **changes: Any) -> SolverConfig:
        """A copy with some fields replaced (validated again)."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise ValueError(f"with_changes got unknown fields {sorted(unknown)}")
        return replace(self, **changes)
