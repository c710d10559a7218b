"""Action encodings: how (control, measure) and (control, k) are packed into one space.

``measure`` interface, action = (control, measure in {0, 1}):
    * flat, ``Discrete(n)`` control: ``Discrete(2n)``, ``a = control + n * measure``.
    * flat, ``Box`` control ``(d,)``: ``Box`` ``(d + 1,)``, the last entry in ``[0, 1]``
      (measure when ``> 0.5``).
    * tuple: ``Tuple(control_space, Discrete(2))``.

``macro`` interface, action = (control, k in 1..K):
    * flat, ``Discrete(n)`` control: ``Discrete(n * K)``, ``a = control + n * (k - 1)``.
    * flat, ``Box`` control ``(d,)``: ``Box`` ``(d + 1,)``, the last entry ``x`` in
      ``[0, 1]`` gives ``k = min(K, 1 + floor(x * K))`` (K equal bins).
    * tuple: ``Tuple(control_space, Discrete(K, start=1))``.

Every codec rejects an action outside its space with :class:`InvalidActionError`,
naming the action and the space.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from acnomdp_envs.config import ActionEncoding


class InvalidActionError(ValueError):
    """An action outside the AC-NOMDP action space."""


def _as_int(action: Any) -> int | None:
    """``action`` as a Python int if it is an integer scalar, else ``None``."""
    if type(action) is int:
        return action
    if isinstance(action, np.integer):
        return int(action)
    if isinstance(action, np.ndarray) and action.shape == () and action.dtype.kind in "iu":
        return int(action)
    return None


class _Codec:
    """Shared parts of the two codecs: the encoded space and error reporting."""

    space: spaces.Space[Any]

    def __init__(self, control_space: spaces.Space[Any], encoding: ActionEncoding) -> None:
        self.control_space = control_space
        self.encoding = encoding
        self.flat_discrete = encoding == "flat" and isinstance(control_space, spaces.Discrete)
        self.flat_box = encoding == "flat" and isinstance(control_space, spaces.Box)
        if encoding == "flat" and not (self.flat_discrete or self.flat_box):
            raise ValueError(
                f"action_encoding='flat' supports Discrete and 1-D Box control spaces; got "
                f"{control_space}. Use action_encoding='tuple'."
            )
        if self.flat_box and len(control_space.shape or ()) != 1:
            raise ValueError(
                f"action_encoding='flat' supports 1-D Box control spaces; got "
                f"{control_space}. Use action_encoding='tuple'."
            )
        if self.flat_discrete:
            assert isinstance(control_space, spaces.Discrete)
            self._n = int(control_space.n)
            self._start = int(control_space.start)

    def _decode_all(self) -> tuple[Any, ...]:
        """Every flat Discrete action decoded, by index (empty for other encodings): the
        lookup table :attr:`decoded` that :meth:`decode` fills once."""
        if not self.flat_discrete:
            return ()
        return tuple(self.decode(a) for a in range(int(self.space.n)))  # type: ignore[attr-defined]

    def invalid(self, action: Any) -> InvalidActionError:
        return InvalidActionError(f"action {action!r} is not in the action space {self.space}")

    def _box_with_extra_dim(self) -> spaces.Box:
        box = self.control_space
        assert isinstance(box, spaces.Box)
        low = np.append(box.low, 0.0).astype(box.dtype)
        high = np.append(box.high, 1.0).astype(box.dtype)
        return spaces.Box(low, high, dtype=box.dtype)  # type: ignore[arg-type]

    def _split_box(self, action: Any) -> tuple[np.ndarray, float]:
        arr = np.asarray(action)
        if arr.shape != self.space.shape or not self.space.contains(arr.astype(self.space.dtype)):
            raise self.invalid(action)
        return arr[:-1].astype(self.control_space.dtype), float(arr[-1])

    def _split_tuple(self, action: Any) -> tuple[Any, Any]:
        if not isinstance(action, (tuple, list)) or len(action) != 2:
            raise self.invalid(action)
        control, choice = action
        assert isinstance(self.space, spaces.Tuple)
        if not self.control_space.contains(control) or not self.space[1].contains(choice):
            raise self.invalid(action)
        return control, choice


class MeasureActionCodec(_Codec):
    """Decodes measure-interface actions into ``(control, measure)``.

    Example:
        >>> codec = MeasureActionCodec(spaces.Discrete(2), "flat")
        >>> codec.space
        Discrete(4)
        >>> codec.decode(3)  # control 1, measure
        (1, True)
        >>> codec.encode(0, False)
        0
    """

    def __init__(self, control_space: spaces.Space[Any], encoding: ActionEncoding) -> None:
        super().__init__(control_space, encoding)
        if self.flat_discrete:
            self.space = spaces.Discrete(2 * self._n)
        elif self.flat_box:
            self.space = self._box_with_extra_dim()
        else:
            self.space = spaces.Tuple((control_space, spaces.Discrete(2)))
        #: ``decoded[a] == decode(a)`` for every flat Discrete action ``a``.
        self.decoded: tuple[tuple[Any, bool], ...] = self._decode_all()

    def decode(self, action: Any) -> tuple[Any, bool]:
        """``(control, measure)`` for an encoded action; raises on an invalid one."""
        if self.flat_discrete:
            a = action if type(action) is int else _as_int(action)
            n = self._n
            if a is None or not 0 <= a < 2 * n:
                raise self.invalid(action)
            if a >= n:
                return self._start + a - n, True
            return self._start + a, False
        if self.flat_box:
            control, m = self._split_box(action)
            return control, m > 0.5
        control, m = self._split_tuple(action)
        return control, bool(m)

    def encode(self, control: Any, measure: bool) -> Any:
        """The encoded action for ``(control, measure)``."""
        if self.flat_discrete:
            return int(control) - self._start + self._n * int(bool(measure))
        if self.flat_box:
            return np.append(np.asarray(control), 1.0 if measure else 0.0).astype(self.space.dtype)
        return (control, int(bool(measure)))


class MacroActionCodec(_Codec):
    """Decodes macro-interface actions into ``(control, k)``, ``1 <= k <= K``.

    Example:
        >>> codec = MacroActionCodec(spaces.Discrete(2), "flat", max_repeat=3)
        >>> codec.space
        Discrete(6)
        >>> codec.decode(5)  # control 1, k = 3
        (1, 3)
        >>> codec.encode(0, 2)
        2
    """

    def __init__(
        self, control_space: spaces.Space[Any], encoding: ActionEncoding, max_repeat: int
    ) -> None:
        super().__init__(control_space, encoding)
        self.max_repeat = int(max_repeat)
        if self.flat_discrete:
            self.space = spaces.Discrete(self._n * self.max_repeat)
        elif self.flat_box:
            self.space = self._box_with_extra_dim()
        else:
            self.space = spaces.Tuple((control_space, spaces.Discrete(self.max_repeat, start=1)))
        #: ``decoded[a] == decode(a)`` for every flat Discrete action ``a``.
        self.decoded: tuple[tuple[Any, int], ...] = self._decode_all()

    def decode(self, action: Any) -> tuple[Any, int]:
        """``(control, k)`` for an encoded action; raises on an invalid one."""
        if self.flat_discrete:
            a = _as_int(action)
            if a is None or not 0 <= a < self._n * self.max_repeat:
                raise self.invalid(action)
            k, c = divmod(a, self._n)
            return self._start + c, k + 1
        if self.flat_box:
            control, x = self._split_box(action)
            return control, min(self.max_repeat, 1 + int(x * self.max_repeat))
        control, k = self._split_tuple(action)
        return control, int(k)

    def encode(self, control: Any, k: int) -> Any:
        """The encoded action for ``(control, k)``."""
        if not 1 <= int(k) <= self.max_repeat:
            raise ValueError(f"k must be in 1..{self.max_repeat}; got {k!r}")
        if self.flat_discrete:
            return int(control) - self._start + self._n * (int(k) - 1)
        if self.flat_box:
            x = (int(k) - 0.5) / self.max_repeat  # the centre of bin k
            return np.append(np.asarray(control), x).astype(self.space.dtype)
        return (control, int(k))


# ------------------------------------------------------------------ with sensors
class MeasureSensorCodec(MeasureActionCodec):
    """With ``m`` sensors: measure-interface actions decode into ``(control, choice)``,
    ``choice`` in ``0..m`` (0: no reading, ``s``: sensor ``s``).

    * flat ``Discrete(n)`` control: ``Discrete(n * (m + 1))``, ``a = control + n * choice``
      (``m = 1``: :class:`MeasureActionCodec`'s ``Discrete(2n)``);
    * flat ``Box`` control ``(d,)``: ``Box`` ``(d + 1,)``, the last entry ``x`` in
      ``[0, 1]``: ``choice`` = the count of ``j`` in ``1..m`` with ``x > j / (m + 1)``
      (``m + 1`` equal bins; ``m = 1``: read when ``x > 0.5``, as today);
    * tuple: ``Tuple(control_space, Discrete(m + 1))``.

    Example:
        >>> codec = MeasureSensorCodec(spaces.Discrete(2), "flat", sensors=2)
        >>> codec.space, codec.decode(5), codec.encode(1, 2)
        (Discrete(6), (1, 2), 5)
    """

    def __init__(
        self, control_space: spaces.Space[Any], encoding: ActionEncoding, sensors: int
    ) -> None:
        _Codec.__init__(self, control_space, encoding)
        self.m = int(sensors)
        if self.flat_discrete:
            self.space = spaces.Discrete(self._n * (self.m + 1))
        elif self.flat_box:
            self.space = self._box_with_extra_dim()
        else:
            self.space = spaces.Tuple((control_space, spaces.Discrete(self.m + 1)))
        self._bins = np.arange(1, self.m + 1) / (self.m + 1)
        self.decoded = self._decode_all()  # type: ignore[assignment]

    def decode(self, action: Any) -> tuple[Any, int]:  # type: ignore[override]
        """``(control, choice)`` for an encoded action; raises on an invalid one."""
        if self.flat_discrete:
            a = _as_int(action)
            if a is None or not 0 <= a < int(self.space.n):  # type: ignore[attr-defined]
                raise self.invalid(action)
            choice, c = divmod(a, self._n)
            return self._start + c, choice
        if self.flat_box:
            control, x = self._split_box(action)
            return control, int((x > self._bins).sum())
        control, choice = self._split_tuple(action)
        return control, int(choice)

    def encode(self, control: Any, measure: bool | int) -> Any:
        """The encoded action for ``(control, choice)``."""
        choice = int(measure)
        if not 0 <= choice <= self.m:
            raise ValueError(f"choice must be in 0..{self.m}; got {measure!r}")
        if self.flat_discrete:
            return int(control) - self._start + self._n * choice
        if self.flat_box:
            x = (choice + 0.5) / (self.m + 1)  # the centre of bin `choice`
            return np.append(np.asarray(control), x).astype(self.space.dtype)
        return (control, choice)


class MacroSensorCodec(MacroActionCodec):
    """With ``m`` sensors: macro-interface actions decode into ``(control, k, sensor)``,
    ``sensor`` in ``1..m`` reading the decision's last state.

    * flat ``Discrete(n)`` control: ``Discrete(n * K * m)``,
      ``a = control + n * (k - 1) + n * K * (sensor - 1)`` (``m = 1``: today's);
    * flat ``Box`` control ``(d,)``: ``Box`` ``(d + 2,)``: the entry ``d`` gives ``k`` as
      today, the last entry ``y`` in ``[0, 1]`` gives ``sensor = min(m, 1 + floor(y * m))``;
    * tuple: ``Tuple(control_space, Discrete(K, start=1), Discrete(m, start=1))``.

    With ``m = 1`` every encoding is :class:`MacroActionCodec`'s (the sensor is 1).

    Example:
        >>> codec = MacroSensorCodec(spaces.Discrete(2), "flat", max_repeat=3, sensors=2)
        >>> codec.space, codec.decode(7), codec.encode(1, 1, 2)
        (Discrete(12), (1, 1, 2), 7)
    """

    def __init__(
        self,
        control_space: spaces.Space[Any],
        encoding: ActionEncoding,
        max_repeat: int,
        sensors: int,
    ) -> None:
        _Codec.__init__(self, control_space, encoding)
        self.max_repeat = int(max_repeat)
        self.m = int(sensors)
        if self.m == 1:  # today's encodings exactly
            MacroActionCodec.__init__(self, control_space, encoding, max_repeat)
            return  # (its decoded table is this class's: (control, k, 1))
        if self.flat_discrete:
            self.space = spaces.Discrete(self._n * self.max_repeat * self.m)
        elif self.flat_box:
            box = self._box_with_extra_dim()
            low = np.append(box.low, 0.0).astype(box.dtype)
            high = np.append(box.high, 1.0).astype(box.dtype)
            self.space = spaces.Box(low, high, dtype=box.dtype)  # type: ignore[arg-type]
        else:
            self.space = spaces.Tuple(
                (
                    control_space,
                    spaces.Discrete(self.max_repeat, start=1),
                    spaces.Discrete(self.m, start=1),
                )
            )
        self.decoded = self._decode_all()  # type: ignore[assignment]

    def decode(self, action: Any) -> tuple[Any, int, int]:  # type: ignore[override]
        """``(control, k, sensor)`` for an encoded action; raises on an invalid one."""
        if self.m == 1:
            return (*MacroActionCodec.decode(self, action), 1)
        if self.flat_discrete:
            a = _as_int(action)
            if a is None or not 0 <= a < int(self.space.n):  # type: ignore[attr-defined]
                raise self.invalid(action)
            rest, c = divmod(a, self._n)
            s, k = divmod(rest, self.max_repeat)
            return self._start + c, k + 1, s + 1
        if self.flat_box:
            arr = np.asarray(action)
            if arr.shape != self.space.shape or not self.space.contains(
                arr.astype(self.space.dtype)
            ):
                raise self.invalid(action)
            x, y = float(arr[-2]), float(arr[-1])
            k = min(self.max_repeat, 1 + int(x * self.max_repeat))
            return arr[:-2].astype(self.control_space.dtype), k, min(self.m, 1 + int(y * self.m))
        if not isinstance(action, (tuple, list)) or len(action) != 3:
            raise self.invalid(action)
        if not self.space.contains(tuple(action)):
            raise self.invalid(action)
        return action[0], int(action[1]), int(action[2])

    def encode(self, control: Any, k: int, sensor: int = 1) -> Any:  # type: ignore[override]
        """The encoded action for ``(control, k, sensor)``."""
        if not 1 <= int(k) <= self.max_repeat:
            raise ValueError(f"k must be in 1..{self.max_repeat}; got {k!r}")
        if not 1 <= int(sensor) <= self.m:
            raise ValueError(f"sensor must be in 1..{self.m}; got {sensor!r}")
        if self.m == 1:
            return MacroActionCodec.encode(self, control, k)
        if self.flat_discrete:
            n, big_k = self._n, self.max_repeat
            return int(control) - self._start + n * (int(k) - 1) + n * big_k * (int(sensor) - 1)
        if self.flat_box:
            x = (int(k) - 0.5) / self.max_repeat
            y = (int(sensor) - 0.5) / self.m
            return np.append(np.asarray(control), [x, y]).astype(self.space.dtype)
        return (control, int(k), int(sensor))
