"""Batched action decoding: one vector step's actions into controls and measure bits / k.

The encodings are the core's (:mod:`acnomdp_envs.actions`); the batched space of an
encoded single space is Gymnasium's ``batch_space`` of it (``MultiDiscrete`` for flat
``Discrete``, a stacked ``Box`` for flat ``Box``, a ``Tuple`` of batches for ``"tuple"``).

For flat ``Discrete`` encodings the decoder is a lookup table built *from the core
codec's own* ``decode`` for every encoded action, so the batched and single decodings
cannot drift; a lookup with the action as an unsigned index also validates it (a
negative action becomes a huge index) in the same numpy call.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.vector.utils import batch_space

from acnomdp_envs.actions import (
    InvalidActionError,
    MacroActionCodec,
    MacroSensorCodec,
    MeasureActionCodec,
    MeasureSensorCodec,
)

IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]


#: The unsigned view of each signed integer dtype: a negative action becomes huge.
_UNSIGNED = {np.dtype(f"i{b}"): np.dtype(f"u{b}") for b in (1, 2, 4, 8)}


class _BatchCodec:
    """What the two batched codecs share: the batched space and error reporting."""

    def __init__(self, core: MeasureActionCodec | MacroActionCodec, num_envs: int) -> None:
        self.core = core
        self.num_envs = int(num_envs)
        self.single_space: spaces.Space[Any] = core.space
        self.space: spaces.Space[Any] = batch_space(core.space, self.num_envs)
        self.kind = "discrete" if core.flat_discrete else "box" if core.flat_box else "tuple"
        self._shape = (self.num_envs,)
        self._no_rows = bytes(self.num_envs)  # tobytes() of an all-False mask
        if self.kind == "discrete":
            self._n_actions = np.uint64(core.space.n)  # type: ignore[attr-defined]

    def invalid(self, actions: Any) -> InvalidActionError:
        return InvalidActionError(f"action {actions!r} is not in the action space {self.space}")

    def _lookup(
        self, actions: Any, control_of: npt.NDArray[Any], second_of: npt.NDArray[Any]
    ) -> tuple[npt.NDArray[Any], npt.NDArray[Any]]:
        """Validate a flat Discrete batch and decode it with two table lookups."""
        arr = actions if type(actions) is np.ndarray else np.asarray(actions)
        if arr.shape != self._shape or arr.dtype.kind not in "iu":
            raise self.invalid(actions)
        if not arr.flags.c_contiguous:
            arr = np.ascontiguousarray(arr)
        unsigned = _UNSIGNED.get(arr.dtype)
        if (
            (arr.view(unsigned) if unsigned is not None else arr) >= self._n_actions
        ).tobytes() != self._no_rows:
            raise self.invalid(actions)
        return control_of.take(arr), second_of.take(arr)

    def _box_rows(self, actions: Any) -> npt.NDArray[Any]:
        arr = np.asarray(actions)
        space = self.space
        if arr.shape != space.shape or not space.contains(arr.astype(space.dtype)):
            raise self.invalid(actions)
        return arr

    def _tuple_parts(self, actions: Any) -> tuple[Any, npt.NDArray[Any]]:
        if not isinstance(actions, (tuple, list)) or len(actions) != 2:
            raise self.invalid(actions)
        control, choice = np.asarray(actions[0]), np.asarray(actions[1])
        assert isinstance(self.space, spaces.Tuple)
        if not self.space[0].contains(control) or not self.space[1].contains(choice):
            raise self.invalid(actions)
        return control, choice


class BatchMeasureCodec(_BatchCodec):
    """Decodes a batch of measure-interface actions into ``(controls, measure)``.

    Example:
        >>> codec = BatchMeasureCodec(MeasureActionCodec(spaces.Discrete(2), "flat"), 3)
        >>> codec.space
        MultiDiscrete([4 4 4])
        >>> controls, measure = codec.decode(np.array([0, 3, 2]))
        >>> controls.tolist(), measure.tolist()
        ([0, 1, 0], [False, True, True])
    """

    def __init__(self, core: MeasureActionCodec, num_envs: int) -> None:
        super().__init__(core, num_envs)
        if self.kind == "discrete":
            decoded = [core.decode(a) for a in range(int(core.space.n))]  # type: ignore[attr-defined]
            self._control_of = np.array([c for c, _ in decoded], np.int64)
            self._measure_of = np.array([m for _, m in decoded], np.bool_)

    def decode(self, actions: Any) -> tuple[Any, BoolArray]:
        """``(controls, measure)`` for a batch; raises ``InvalidActionError`` if invalid."""
        if self.kind == "discrete":  # the hot path: _lookup, inlined
            arr = actions if type(actions) is np.ndarray else np.asarray(actions)
            if arr.shape == self._shape and arr.flags.c_contiguous:
                unsigned = _UNSIGNED.get(arr.dtype)
                if unsigned is not None:
                    if (arr.view(unsigned) >= self._n_actions).tobytes() == self._no_rows:
                        return self._control_of.take(arr), self._measure_of.take(arr)
                    raise self.invalid(actions)
            return self._lookup(actions, self._control_of, self._measure_of)
        if self.kind == "box":
            arr = self._box_rows(actions)
            control = arr[:, :-1].astype(self.core.control_space.dtype)
            return control, arr[:, -1].astype(np.float64) > 0.5
        control, choice = self._tuple_parts(actions)
        return control, choice.astype(np.bool_)


class BatchMacroCodec(_BatchCodec):
    """Decodes a batch of macro-interface actions into ``(controls, k)``, ``1 <= k <= K``.

    Example:
        >>> core = MacroActionCodec(spaces.Discrete(2), "flat", max_repeat=3)
        >>> controls, k = BatchMacroCodec(core, 2).decode([1, 4])
        >>> controls.tolist(), k.tolist()
        ([1, 0], [1, 3])
    """

    def __init__(self, core: MacroActionCodec, num_envs: int) -> None:
        super().__init__(core, num_envs)
        self.max_repeat = core.max_repeat
        if self.kind == "discrete":
            decoded = [core.decode(a) for a in range(int(core.space.n))]  # type: ignore[attr-defined]
            self._control_of = np.array([c for c, _ in decoded], np.int64)
            self._k_of = np.array([k for _, k in decoded], np.int64)

    def decode(self, actions: Any) -> tuple[Any, IntArray]:
        """``(controls, k)`` for a batch; raises ``InvalidActionError`` if invalid."""
        if self.kind == "discrete":
            return self._lookup(actions, self._control_of, self._k_of)
        if self.kind == "box":
            arr = self._box_rows(actions)
            control = arr[:, :-1].astype(self.core.control_space.dtype)
            x = arr[:, -1].astype(np.float64)
            k = np.minimum(self.max_repeat, 1 + np.floor(x * self.max_repeat)).astype(np.int64)
            return control, k
        control, choice = self._tuple_parts(actions)
        return control, choice.astype(np.int64)


# ------------------------------------------------------------------ with sensors
class BatchMeasureSensorCodec(_BatchCodec):
    """Decodes a batch of measure-interface actions with ``m`` sensors into
    ``(controls, choice)``, ``choice`` in ``0..m`` (0: no reading).

    The batched form of :class:`~acnomdp_envs.actions.MeasureSensorCodec`: flat
    ``Discrete`` actions through tables built from its ``decode``, a flat ``Box``'s last
    entry through the same ``m + 1`` bins, a tuple's choice as given.

    Example:
        >>> codec = BatchMeasureSensorCodec(MeasureSensorCodec(spaces.Discrete(2), "flat", 2), 3)
        >>> codec.space
        MultiDiscrete([6 6 6])
        >>> controls, choice = codec.decode(np.array([0, 3, 5]))
        >>> controls.tolist(), choice.tolist()
        ([0, 1, 1], [0, 1, 2])
    """

    def __init__(self, core: MeasureSensorCodec, num_envs: int) -> None:
        super().__init__(core, num_envs)
        self.m = core.m
        self._bins = np.arange(1, self.m + 1) / (self.m + 1)
        if self.kind == "discrete":
            decoded = [core.decode(a) for a in range(int(core.space.n))]  # type: ignore[attr-defined]
            self._control_of = np.array([c for c, _ in decoded], np.int64)
            self._choice_of = np.array([s for _, s in decoded], np.int64)

    def decode(self, actions: Any) -> tuple[Any, IntArray]:
        """``(controls, choice)`` for a batch; raises ``InvalidActionError`` if invalid."""
        if self.kind == "discrete":
            return self._lookup(actions, self._control_of, self._choice_of)
        if self.kind == "box":
            arr = self._box_rows(actions)
            control = arr[:, :-1].astype(self.core.control_space.dtype)
            x = arr[:, -1].astype(np.float64)
            return control, (x[:, None] > self._bins).sum(axis=1).astype(np.int64)
        control, choice = self._tuple_parts(actions)
        return control, choice.astype(np.int64)


class BatchMacroSensorCodec(_BatchCodec):
    """Decodes a batch of macro-interface actions with ``m`` sensors into
    ``(controls, k, sensor)``, ``1 <= k <= K``, ``1 <= sensor <= m``.

    The batched form of :class:`~acnomdp_envs.actions.MacroSensorCodec` (``m = 1``:
    today's encodings, the sensor is 1).

    Example:
        >>> core = MacroSensorCodec(spaces.Discrete(2), "flat", max_repeat=3, sensors=2)
        >>> controls, k, sensor = BatchMacroSensorCodec(core, 2).decode([1, 7])
        >>> controls.tolist(), k.tolist(), sensor.tolist()
        ([1, 1], [1, 1], [1, 2])
    """

    def __init__(self, core: MacroSensorCodec, num_envs: int) -> None:
        super().__init__(core, num_envs)
        self.max_repeat = core.max_repeat
        self.m = core.m
        if self.kind == "discrete":
            decoded = [core.decode(a) for a in range(int(core.space.n))]  # type: ignore[attr-defined]
            self._control_of = np.array([c for c, _, _ in decoded], np.int64)
            self._k_of = np.array([k for _, k, _ in decoded], np.int64)
            self._sensor_of = np.array([s for _, _, s in decoded], np.int64)

    def _k_of_entry(self, x: npt.NDArray[Any]) -> IntArray:
        x = x.astype(np.float64)
        k: IntArray = np.minimum(self.max_repeat, 1 + np.floor(x * self.max_repeat)).astype(
            np.int64
        )
        return k

    def decode(self, actions: Any) -> tuple[Any, IntArray, IntArray]:
        """``(controls, k, sensor)`` for a batch; raises ``InvalidActionError`` if invalid."""
        ones = np.ones(self.num_envs, np.int64)
        if self.kind == "discrete":
            control, k = self._lookup(actions, self._control_of, self._k_of)
            sensor = self._sensor_of.take(np.asarray(actions)) if self.m > 1 else ones
            return control, k, sensor
        if self.kind == "box":
            arr = self._box_rows(actions)
            if self.m == 1:
                control = arr[:, :-1].astype(self.core.control_space.dtype)
                return control, self._k_of_entry(arr[:, -1]), ones
            control = arr[:, :-2].astype(self.core.control_space.dtype)
            y = arr[:, -1].astype(np.float64)
            sensor = np.minimum(self.m, 1 + np.floor(y * self.m)).astype(np.int64)
            return control, self._k_of_entry(arr[:, -2]), sensor
        if self.m == 1:
            control, k = self._tuple_parts(actions)
            return control, k.astype(np.int64), ones
        if not isinstance(actions, (tuple, list)) or len(actions) != 3:
            raise self.invalid(actions)
        parts = [np.asarray(a) for a in actions]
        assert isinstance(self.space, spaces.Tuple)
        if not all(space.contains(part) for space, part in zip(self.space, parts, strict=True)):
            raise self.invalid(actions)
        return parts[0], parts[1].astype(np.int64), parts[2].astype(np.int64)
