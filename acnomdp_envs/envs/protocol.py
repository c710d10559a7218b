"""What a batched base env offers the AC-NOMDP vector layer beyond a plain VectorEnv.

A plain Gymnasium vector env steps every sub-env on every call and returns every
observation. That is enough for the measure interface, but a macro step in which
sub-envs pick different ``k`` needs sub-envs that *wait*, a time limit of the layer's
own needs the base to reset a sub-env it does not itself consider done, and an
unmeasured step should not copy an observation at all. A base env that implements
:class:`PausableVectorEnv` offers all three; the batched CartPole and Atari envs of this
package do.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

BoolArray = npt.NDArray[np.bool_]


@runtime_checkable
class PausableVectorEnv(Protocol):
    """A vector env whose sub-envs can be stepped selectively and observed on demand.

    Autoreset is Gymnasium's NEXT_STEP mode: a sub-env whose episode ended is reset
    (not stepped) at its next active step, which returns reward 0 and no flags.

    Example:
        >>> from acnomdp_envs.vector import CartPoleBatchVectorEnv
        >>> isinstance(CartPoleBatchVectorEnv(num_envs=2), PausableVectorEnv)
        True
    """

    num_envs: int

    def step_active(
        self, actions: Any, active: BoolArray | None
    ) -> tuple[npt.NDArray[Any], BoolArray, BoolArray, dict[str, Any]]:
        """Step the sub-envs in ``active`` (every one for ``None``).

        ``actions`` are assumed valid (the caller has validated them). Sub-envs outside
        ``active`` are left exactly as they are and get reward 0 and no flags.

        Returns:
            ``(rewards, terminations, truncations, infos)``; the observations are
            fetched with :meth:`observe`.
        """
        ...

    def observe(self, rows: BoolArray, out: npt.NDArray[Any]) -> None:
        """Write the current observation of each sub-env in ``rows`` into ``out[rows]``."""
        ...

    def end_episodes(self, rows: BoolArray) -> None:
        """End the episodes of ``rows`` now: they are reset at their next active step."""
        ...
