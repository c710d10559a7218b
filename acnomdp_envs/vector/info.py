"""Vector info helpers: Gymnasium's ``key`` / ``_key`` layout, and hiding rows.

A vector env's info maps each key to an array over sub-envs and ``_key`` to a boolean
mask of the sub-envs that have it (``SyncVectorEnv``'s layout). The AC-NOMDP layer shows
the base env's info only for measured sub-envs: :func:`visible_rows` blanks the other
rows (zeros, ``None`` for objects) and narrows every mask, so nothing of an unmeasured
sub-env's base info reaches the agent.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

BoolArray = npt.NDArray[np.bool_]


def readonly(array: npt.NDArray[Any]) -> npt.NDArray[Any]:
    """``array``, made read-only (safe to hand out many times)."""
    array.flags.writeable = False
    return array


def visible_rows(info: dict[str, Any], rows: BoolArray) -> dict[str, Any]:
    """A copy of the vector ``info`` with only the sub-envs in ``rows`` visible.

    Every key gets a mask ``_key`` (the base's own mask narrowed to ``rows``, or ``rows``
    where the base gives none, as ale-py's vector env does).

    Example:
        >>> info = {"lives": np.array([3, 2]), "t": np.array([5, 6]), "_t": np.array([True, False])}
        >>> out = visible_rows(info, np.array([False, True]))
        >>> out["lives"].tolist(), out["_lives"].tolist(), out["_t"].tolist()
        ([0, 2], [False, True], [False, False])
    """
    out: dict[str, Any] = {}
    hidden = ~rows
    for key, value in info.items():
        if key.startswith("_") and key[1:] in info:
            continue  # a mask: rebuilt with its key below
        if isinstance(value, dict):
            out[key] = visible_rows(value, rows)
        else:
            shown = np.array(value, copy=True)
            if shown.ndim and shown.shape[0] == len(rows):
                shown[hidden] = None if shown.dtype == object else 0
            out[key] = shown
        mask = info.get(f"_{key}")
        out[f"_{key}"] = rows.copy() if mask is None else np.asarray(mask, np.bool_) & rows
    return out


def merge_rows(dst: dict[str, Any], src: dict[str, Any], rows: BoolArray) -> dict[str, Any]:
    """``dst`` with the rows ``rows`` of every (nested) array of ``src`` copied in.

    Example:
        >>> merge_rows({"a": np.array([1, 2])}, {"a": np.array([7, 8])}, np.array([False, True]))
        {'a': array([1, 8])}
    """
    for key, value in src.items():
        if isinstance(value, dict):
            dst[key] = merge_rows(dst.get(key, {}), value, rows)
            continue
        value = np.asarray(value)
        old = dst.get(key)
        if old is None:
            old = np.zeros_like(value) if value.dtype != object else np.full_like(value, None)
        np.copyto(old, value, where=rows.reshape((-1,) + (1,) * (value.ndim - 1)))
        dst[key] = old
    return dst
