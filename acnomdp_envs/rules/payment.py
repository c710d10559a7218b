"""The payment rule: what an AC-NOMDP pays for one env step, in every form it is used.

The reward paid for one env step is an intrinsic part (the **cost model**: who pays for
a measurement) plus an extrinsic part (the **reward mode**: what becomes of the base
env's reward ``r_ext`` while the agent does not look):

======================================  =========================  ======================
step                                    ``cost_model="bonus"``     ``cost_model="penalty"``
======================================  =========================  ======================
measured                                r_ext + deferred           r_ext + deferred - c
unmeasured, ``withhold``                c                          0
unmeasured, ``defer``                   c (r_ext is held)          0 (r_ext is held)
unmeasured, ``reveal``                  c + r_ext                  r_ext
unmeasured, and it ends the episode     c + r_ext + deferred       r_ext + deferred
======================================  =========================  ======================

Three rules are mode-independent and live in :class:`PaymentRule`: a measured step pays
``r_ext`` plus whatever is held; so does the step that ends the episode (nothing is held
past an episode's end); the intrinsic reward depends only on whether the step is
measured. A reward mode decides one thing: what an unmeasured step that does not end the
episode does with ``r_ext``. Each mode states it three times, side by side: for one env
step (:meth:`RewardMode.unmeasured`), for a batch of sub-envs
(:meth:`RewardMode.unmeasured_batch`), and as the shares the exact tabular solver
multiplies its reward matrices by (:attr:`RewardMode.paid_share`,
:attr:`RewardMode.held_share`). ``tests/test_rules.py`` holds the three forms equal.

Adding a reward mode is one subclass here and one line in :data:`REWARD_MODES`: the
settings' validation, the docs' table and the tests read the registry.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


# ------------------------------------------------------------------ cost models
class CostModel:
    """Who pays for a measurement: the intrinsic reward of a measured and an unmeasured step.

    Args:
        cost: The measurement cost ``c``.
    """

    #: The setting's value (``cost_model="..."``).
    name: ClassVar[str]
    #: One line for the docs' table of cost models.
    summary: ClassVar[str]

    def __init__(self, cost: float) -> None:
        self.cost = float(cost)
        self.check(self.cost)

    @classmethod
    def check(cls, cost: float, name: str = "cost") -> None:
        """Raise ``ValueError`` naming ``name`` if this model does not admit ``cost``."""

    @property
    def measured_intrinsic(self) -> float:
        """The intrinsic reward of a measured env step."""
        raise NotImplementedError

    @property
    def unmeasured_intrinsic(self) -> float:
        """The intrinsic reward of an unmeasured env step."""
        raise NotImplementedError

    def intrinsic(self, measured: bool) -> float:
        """The intrinsic reward of one env step."""
        return self.measured_intrinsic if measured else self.unmeasured_intrinsic

    def intrinsic_total(self, measurements: int, unmeasured: int) -> float:
        """The intrinsic reward of an episode with these counts of env steps."""
        raise NotImplementedError

    @classmethod
    def choice_intrinsic(cls, prices: Sequence[float]) -> tuple[float, ...]:
        """With sensors: the intrinsic reward of an env step by its choice ``0..m``.

        Choice 0 reads nothing; choice ``s`` reads with the sensor priced
        ``prices[s - 1]``. Every model charges a reading by ``s`` exactly ``price_s``
        relative to no reading; one sensor priced ``c`` gives ``(unmeasured_intrinsic,
        measured_intrinsic)`` of ``cost = c``, bit for bit.
        """
        raise NotImplementedError

    def intrinsic_batch(self, measured: BoolArray, active: BoolArray | None = None) -> FloatArray:
        """The intrinsic reward of one env step of every sub-env (0 where not ``active``)."""
        unmeasured: Any = self.unmeasured_intrinsic
        if active is not None:
            unmeasured = np.where(active, unmeasured, 0.0)
        result: FloatArray = np.where(measured, self.measured_intrinsic, unmeasured)
        return result

    @property
    def bonus(self) -> float:
        """Matrix form: the intrinsic reward per unmeasured step."""
        return self.unmeasured_intrinsic

    @property
    def penalty(self) -> float:
        """Matrix form: the charge per measured step (``-measured_intrinsic``)."""
        return 0.0 - self.measured_intrinsic


class Bonus(CostModel):
    """The paper's model: an unmeasured step pays the intrinsic reward ``c``.

    Example:
        >>> Bonus(1.1).intrinsic(measured=False), Bonus(1.1).intrinsic(measured=True)
        (1.1, 0.0)
    """

    name = "bonus"
    summary = "an unmeasured step pays the intrinsic reward c (may be negative)"

    @property
    def measured_intrinsic(self) -> float:
        return 0.0

    @property
    def unmeasured_intrinsic(self) -> float:
        return self.cost

    def intrinsic_total(self, measurements: int, unmeasured: int) -> float:
        return self.cost * unmeasured

    @classmethod
    def choice_intrinsic(cls, prices: Sequence[float]) -> tuple[float, ...]:
        """Relative to the dearest sensor ``P``: no reading pays ``P``, a reading by
        ``s`` pays ``P - price_s``.

        Example:
            >>> Bonus.choice_intrinsic([0.5, 0.125])
            (0.5, 0.0, 0.375)
        """
        for price in prices:
            cls.check(price, "price")
        top = max(prices)
        return (top, *(top - p for p in prices))


class Penalty(CostModel):
    """A measurement is charged: a measured step pays ``r_ext - c`` (``c >= 0``).

    Example:
        >>> Penalty(0.5).intrinsic(measured=True), Penalty(0.5).intrinsic(measured=False)
        (-0.5, 0.0)
    """

    name = "penalty"
    summary = "a measured step is charged c (c >= 0)"

    @classmethod
    def check(cls, cost: float, name: str = "cost") -> None:
        if cost < 0:
            raise ValueError(
                f"{name} must be >= 0 with cost_model='penalty' (a measured step pays "
                f"r_ext - {name}); got {cost!r}. Use cost_model='bonus' for a "
                f"negative intrinsic reward."
            )

    @property
    def measured_intrinsic(self) -> float:
        return -self.cost

    @property
    def unmeasured_intrinsic(self) -> float:
        return 0.0

    def intrinsic_total(self, measurements: int, unmeasured: int) -> float:
        return -self.cost * measurements

    @classmethod
    def choice_intrinsic(cls, prices: Sequence[float]) -> tuple[float, ...]:
        """No reading pays 0, a reading by ``s`` pays ``-price_s``.

        Example:
            >>> Penalty.choice_intrinsic([0.5, 0.125])
            (0.0, -0.5, -0.125)
        """
        for price in prices:
            cls.check(price, "price")
        return (0.0, *(-p for p in prices))


# ------------------------------------------------------------------ reward modes
class RewardMode:
    """What an unmeasured env step that does not end the episode does with ``r_ext``.

    The reward is split three ways: paid at once, held for the next measured step (or
    the episode's end), or withheld for good. :attr:`paid_share` and
    :attr:`held_share` are that split (the rest is withheld); the scalar and batched
    methods apply it.
    """

    #: The setting's value (``reward_mode="..."``).
    name: ClassVar[str]
    #: One line for the docs' table of reward modes.
    summary: ClassVar[str]
    #: Matrix form: the share of ``r_ext`` paid at once.
    paid_share: ClassVar[float]
    #: Matrix form: the share of ``r_ext`` held for the next measured step.
    held_share: ClassVar[float]

    def unmeasured(self, r_ext: float, held: float) -> tuple[float, float, float]:
        """One step: ``(extrinsic paid now, held afterwards, withheld)``."""
        raise NotImplementedError

    def unmeasured_batch(self, r_ext: FloatArray, held: FloatArray) -> tuple[Any, FloatArray]:
        """A batch: ``(extrinsic paid now, held afterwards)`` per sub-env (arrays or scalars)."""
        raise NotImplementedError

    @property
    def holds(self) -> bool:
        """Whether this mode ever holds reward (else nothing is ever deferred)."""
        return self.held_share != 0.0

    @property
    def reveals(self) -> bool:
        """Whether an unmeasured step's payment shows ``r_ext`` (information, for the solver)."""
        return self.paid_share != 0.0


class Withhold(RewardMode):
    """The paper's mode: an unmeasured step's extrinsic reward is never paid.

    Example:
        >>> Withhold().unmeasured(r_ext=1.0, held=0.0)  # (paid, held, withheld)
        (0.0, 0.0, 1.0)
    """

    name = "withhold"
    summary = "never paid (the paper)"
    paid_share = 0.0
    held_share = 0.0

    def unmeasured(self, r_ext: float, held: float) -> tuple[float, float, float]:
        return 0.0, held, r_ext

    def unmeasured_batch(self, r_ext: FloatArray, held: FloatArray) -> tuple[Any, FloatArray]:
        return 0.0, held


class Defer(RewardMode):
    """An unmeasured step's extrinsic reward is held and paid with the next measured step.

    Example:
        >>> Defer().unmeasured(r_ext=1.0, held=0.5)
        (0.0, 1.5, 0.0)
    """

    name = "defer"
    summary = "held, summed, and paid with the next measured step (or the episode's end)"
    paid_share = 0.0
    held_share = 1.0

    def unmeasured(self, r_ext: float, held: float) -> tuple[float, float, float]:
        return 0.0, held + r_ext, 0.0

    def unmeasured_batch(self, r_ext: FloatArray, held: FloatArray) -> tuple[Any, FloatArray]:
        return 0.0, held + r_ext


class Reveal(RewardMode):
    """An unmeasured step's extrinsic reward is paid at once (privileged information).

    Example:
        >>> Reveal().unmeasured(r_ext=1.0, held=0.0)
        (1.0, 0.0, 0.0)
    """

    name = "reveal"
    summary = "paid at once (the reward reveals information)"
    paid_share = 1.0
    held_share = 0.0

    def unmeasured(self, r_ext: float, held: float) -> tuple[float, float, float]:
        return r_ext, held, 0.0

    def unmeasured_batch(self, r_ext: FloatArray, held: FloatArray) -> tuple[Any, FloatArray]:
        return r_ext, held


#: The cost models by name: the allowed values of ``cost_model``.
COST_MODELS: dict[str, type[CostModel]] = {rule.name: rule for rule in (Bonus, Penalty)}
#: The reward modes by name: the allowed values of ``reward_mode``.
REWARD_MODES: dict[str, type[RewardMode]] = {rule.name: rule for rule in (Withhold, Defer, Reveal)}


# ------------------------------------------------------------------ the payment rule
class PaymentRule:
    """The payment table of one configuration: a cost model and a reward mode.

    Args:
        cost: The measurement cost ``c``.
        cost_model: A name in :data:`COST_MODELS`.
        reward_mode: A name in :data:`REWARD_MODES`.
        prices: With sensors (:mod:`acnomdp_envs.rules.sensors`): each sensor's price,
            for :meth:`pay_choice`; ``None`` is one sensor priced ``cost``.
        reveals_reward: With sensors: per sensor, whether its reading counts as
            measured for the reward mode (``None``: all do).

    **With sensors** a step's choice is ``0`` (no reading) or ``s`` in ``1..m``. The
    intrinsic part is :meth:`CostModel.choice_intrinsic`: ``penalty`` pays
    ``-price_s`` for a reading by ``s`` and 0 for none; ``bonus`` pays, relative to the
    dearest sensor's price ``P``, ``P - price_s`` for a reading by ``s`` and ``P`` for
    none. In both models a reading by ``s`` costs exactly ``price_s`` against no
    reading, and bonus = penalty + ``P`` on every step (today: + ``c``); one sensor
    priced ``c`` pays today's amounts bit for bit. The extrinsic part is the table
    above, the step counting as *measured* iff the chosen sensor
    ``reveals_reward`` (:func:`sensor_payment_table`).

    Example:
        >>> rule = PaymentRule(1.1, "bonus", "defer")
        >>> # (intrinsic, extrinsic, held afterwards, withheld)
        >>> rule.pay(1.0, measured=False, done=False, held=0.0)
        (1.1, 0.0, 1.0, 0.0)
        >>> rule.pay(1.0, measured=True, done=False, held=1.0)  # the held 1.0 is paid now
        (0.0, 2.0, 0.0, 0.0)
    """

    def __init__(
        self,
        cost: float,
        cost_model: str,
        reward_mode: str,
        prices: Sequence[float] | None = None,
        reveals_reward: Sequence[bool] | None = None,
    ) -> None:
        self.cost_model: CostModel = COST_MODELS[cost_model](cost)
        self.reward_mode: RewardMode = REWARD_MODES[reward_mode]()
        self.measured_intrinsic = self.cost_model.measured_intrinsic
        self.unmeasured_intrinsic = self.cost_model.unmeasured_intrinsic
        prices = (self.cost_model.cost,) if prices is None else tuple(prices)
        reveals = (True,) * len(prices) if reveals_reward is None else tuple(reveals_reward)
        if len(reveals) != len(prices):
            raise ValueError(
                f"reveals_reward must have one entry per price ({len(prices)}); got {reveals!r}"
            )
        #: With sensors: the intrinsic reward of an env step by its choice ``0..m``.
        self.choice_intrinsic: tuple[float, ...] = type(self.cost_model).choice_intrinsic(prices)
        #: Per choice ``0..m``: whether the step counts as measured for the reward mode.
        self.choice_reveals: tuple[bool, ...] = (False, *(bool(r) for r in reveals))
        self._intrinsic_table = np.array(self.choice_intrinsic, np.float64)
        self._reveals_table = np.array(self.choice_reveals, np.bool_)

    def pay(
        self, r_ext: float, measured: bool | int, done: bool, held: float
    ) -> tuple[float, float, float, float]:
        """One env step: ``(intrinsic, extrinsic, held afterwards, withheld)``.

        ``measured`` is the step's choice: ``False``/``0`` no reading, ``True``/``1`` a
        measurement (with sensors: ``s`` in ``1..m``, a reading by sensor ``s``). The
        intrinsic part is :attr:`choice_intrinsic`; a step that counts as measured for
        the reward mode (:attr:`choice_reveals`), or the step that ends the episode,
        pays ``r_ext`` and all that is held; any other step leaves ``r_ext`` to the
        reward mode.
        """
        intrinsic = self.choice_intrinsic[measured]
        if self.choice_reveals[measured]:
            return intrinsic, r_ext + held if held else r_ext, 0.0, 0.0
        if done:
            return intrinsic, r_ext + held, 0.0, 0.0
        extrinsic, held, withheld = self.reward_mode.unmeasured(r_ext, held)
        return intrinsic, extrinsic, held, withheld

    def pay_choice(
        self, r_ext: float, choice: int, done: bool, held: float
    ) -> tuple[float, float, float, float]:
        """With sensors, one env step by its choice ``0..m``: :meth:`pay`.

        Example:
            >>> prices, reveals = [0.5, 0.1], [True, False]
            >>> rule = PaymentRule(0.0, "bonus", "defer", prices=prices, reveals_reward=reveals)
            >>> rule.pay_choice(1.0, choice=2, done=False, held=0.0)  # cheap, reward hidden
            (0.4, 0.0, 1.0, 0.0)
            >>> rule.pay_choice(1.0, choice=1, done=False, held=1.0)  # dear: pays the held 1.0
            (0.0, 2.0, 0.0, 0.0)
        """
        return self.pay(r_ext, choice, done, held)

    def pay_batch(
        self,
        r_ext: FloatArray,
        measured: BoolArray,
        done: BoolArray,
        held: FloatArray,
        active: BoolArray | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """One env step of every sub-env by its measured bit: ``(intrinsic, extrinsic,
        held afterwards)``, :meth:`pay` row by row.

        Rows not ``active`` take no step: their ``r_ext`` must be 0 and
        ``measured``/``done`` False, so they pay 0 and keep what they hold. (A batch keeps
        no withheld total: the ground truth replays its log through :meth:`pay`.)
        """
        intrinsic = self.cost_model.intrinsic_batch(measured, active)
        extrinsic, held_after = self._extrinsic_batch(r_ext, measured, done, held)
        return intrinsic, extrinsic, held_after

    def pay_choice_batch(
        self,
        r_ext: FloatArray,
        choice: npt.NDArray[Any],
        done: BoolArray,
        held: FloatArray,
        active: BoolArray | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """With sensors, one env step of every sub-env by its choice ``0..m``: the same
        table as :meth:`pay_batch` (rows not ``active`` must have choice 0), through the
        choice tables (:attr:`choice_intrinsic`, :attr:`choice_reveals`)."""
        intrinsic: FloatArray = self._intrinsic_table[choice]
        if active is not None:
            intrinsic = np.where(active, intrinsic, 0.0)
        extrinsic, held_after = self._extrinsic_batch(
            r_ext, self._reveals_table[choice], done, held
        )
        return intrinsic, extrinsic, held_after

    def _extrinsic_batch(
        self, r_ext: FloatArray, measured: BoolArray, done: BoolArray, held: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """The extrinsic part of :meth:`pay_batch`: ``(extrinsic, held afterwards)``."""
        pay_now = measured | done
        if not self.reward_mode.holds:
            now, _ = self.reward_mode.unmeasured_batch(r_ext, held)
            return np.where(pay_now, r_ext, now), held
        now, held_after = self.reward_mode.unmeasured_batch(r_ext, held)
        extrinsic = np.where(pay_now, r_ext + held, now)
        return extrinsic, np.where(pay_now, 0.0, held_after)


def payment_table() -> list[tuple[str, str, str]]:
    """The rows of the payment table (step, bonus, penalty), from the registered rules.

    What the docs print; a new reward mode appears here without an edit.

    Example:
        >>> payment_table()[1]
        ('unmeasured, ``withhold``', 'c', '0')
    """
    rows = [("measured", "r_ext + deferred", "r_ext + deferred - c")]
    for mode in REWARD_MODES.values():
        share = mode.paid_share
        paid = "" if share == 0 else "r_ext" if share == 1 else f"{share} r_ext"
        held = " (r_ext is held)" if mode.held_share else ""
        bonus = f"c + {paid}" if paid else "c"
        rows.append((f"unmeasured, ``{mode.name}``", bonus + held, (paid or "0") + held))
    rows.append(("unmeasured, and it ends the episode", "c + r_ext + deferred", "r_ext + deferred"))
    return rows


def sensor_payment_table() -> list[tuple[str, str, str]]:
    """The payment table with sensors (step, bonus, penalty), from the registered rules.

    ``P`` is the dearest sensor's price, ``p_s`` the chosen sensor's; "the mode's share"
    is the reward mode's treatment of an unmeasured step (:func:`payment_table`). With
    one sensor priced ``c``, ``P - p_s = 0`` and the table is :func:`payment_table`'s.

    Example:
        >>> sensor_payment_table()[0]
        ('reading by s, s.reveals_reward', 'P - p_s + r_ext + deferred', 'r_ext + deferred - p_s')
    """
    rows = [
        ("reading by s, s.reveals_reward", "P - p_s + r_ext + deferred", "r_ext + deferred - p_s")
    ]
    for mode in REWARD_MODES.values():
        share = mode.paid_share
        paid = "" if share == 0 else "r_ext" if share == 1 else f"{share} r_ext"
        held = " (r_ext is held)" if mode.held_share else ""
        rows.append(
            (
                f"no reading, ``{mode.name}``",
                (f"P + {paid}" if paid else "P") + held,
                (paid or "0") + held,
            )
        )
        rows.append(
            (
                f"reading by s, not s.reveals_reward, ``{mode.name}``",
                (f"P - p_s + {paid}" if paid else "P - p_s") + held,
                (f"{paid} - p_s" if paid else "-p_s") + held,
            )
        )
    rows.append(
        (
            "any step that ends the episode",
            "(its intrinsic) + r_ext + deferred",
            "(its intrinsic) + r_ext + deferred",
        )
    )
    return rows
