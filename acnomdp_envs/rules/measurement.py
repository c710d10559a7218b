"""The measurement rule: which env steps of a decision end in a measured state.

* ``interface="measure"``: a decision is one env step, and it is measured if the
  action chose to measure.
* ``interface="macro"``: a decision applies its control ``k`` times; its ``k``-th state
  is measured, and so is the state of the step that ends the episode early. Every macro
  decision therefore ends in exactly one measurement.

Both forms side by side: :meth:`MeasurementRule.measures` for one decision,
:meth:`MeasurementRule.measures_batch` for a batch of sub-envs.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[Any]  # integer choices (k) or booleans (measure bits)


class MeasurementRule:
    """Whether the env step a decision is taking now is measured.

    ``choice`` is the decision's measure bit (measure interface) or its ``k`` (macro);
    ``taken`` the env steps it took before this one; ``done`` whether this step ends
    the episode.
    """

    #: The interface this rule belongs to.
    interface: ClassVar[str]

    def measures(self, choice: int, taken: int, done: bool) -> bool:
        """One decision's current env step."""
        raise NotImplementedError

    def measures_batch(self, choice: IntArray, taken: int, done: BoolArray) -> BoolArray:
        """Every sub-env's current env step (``taken``: the batch's inner step index)."""
        raise NotImplementedError

    def ends_decision(self, choice: int, taken: int, done: bool) -> bool:
        """Whether the decision closes after its current env step."""
        raise NotImplementedError


class MeasureWhenChosen(MeasurementRule):
    """The measure interface: one env step, measured if the action says so.

    Example:
        >>> MeasureWhenChosen().measures(choice=1, taken=0, done=False)
        True
    """

    interface = "measure"

    def measures(self, choice: int, taken: int, done: bool) -> bool:
        return bool(choice)

    def measures_batch(self, choice: IntArray, taken: int, done: BoolArray) -> BoolArray:
        return choice.astype(np.bool_)

    def ends_decision(self, choice: int, taken: int, done: bool) -> bool:
        return True


class MeasureKthOrLast(MeasurementRule):
    """The macro interface: the ``k``-th state, or the episode's last, is measured.

    Example:
        >>> rule = MeasureKthOrLast()
        >>> [rule.measures(choice=3, taken=t, done=False) for t in range(3)]
        [False, False, True]
        >>> rule.measures(choice=3, taken=0, done=True)  # the episode ended early
        True
    """

    interface = "macro"

    def measures(self, choice: int, taken: int, done: bool) -> bool:
        return done or taken + 1 >= choice

    def measures_batch(self, choice: IntArray, taken: int, done: BoolArray) -> BoolArray:
        result: BoolArray = done | (choice <= taken + 1)
        return result

    def ends_decision(self, choice: int, taken: int, done: bool) -> bool:
        return self.measures(choice, taken, done)


#: The measurement rule of each interface.
MEASUREMENT_RULES: dict[str, type[MeasurementRule]] = {
    rule.interface: rule for rule in (MeasureWhenChosen, MeasureKthOrLast)
}
