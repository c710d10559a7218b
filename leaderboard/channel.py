"""The one channel between the harness and an agent process: length-prefixed frames.

Every message is a 4-byte big-endian length followed by that many bytes. The two
directions are not alike, because only one side is trusted:

* harness -> agent: a pickle (observations, rewards, the agent-visible info). Only the
  agent's own process unpickles it.
* agent -> harness: UTF-8 JSON, read with a size cap fixed *before* the bytes are read,
  and a nesting cap checked *before* the JSON is parsed. Nothing the agent sends is
  ever unpickled, imported or executed.

Example:
    >>> import socket
    >>> a, b = socket.socketpair()
    >>> send_frame(a, encode_reply({"ok": True, "action": 3}))
    >>> decode_reply(FrameReader(b).read(max_bytes=1024, timeout_s=1.0), max_depth=4)
    {'ok': True, 'action': 3}
"""

from __future__ import annotations

import json
import math
import pickle
import select
import socket
import struct
import time
from typing import Any

import numpy as np

_LENGTH = struct.Struct(">I")
#: The largest harness -> agent message (a Pong frame is ~0.1 MB).
MAX_REQUEST_BYTES = 1 << 30


class ChannelError(RuntimeError):
    """The peer broke the protocol: closed, too slow, too big, too deep, not JSON."""


def send_frame(sock: socket.socket, payload: bytes, timeout_s: float = 10.0) -> None:
    """Send one frame (raises ``ChannelError`` if the peer is gone, or, on a
    non-blocking socket, has not taken it within ``timeout_s``)."""
    data = memoryview(_LENGTH.pack(len(payload)) + payload)
    try:
        if sock.gettimeout() != 0.0:
            sock.sendall(data)
            return
        deadline = time.monotonic() + timeout_s
        while data:
            try:
                data = data[sock.send(data) :]
            except BlockingIOError:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise ChannelError("channel closed (the peer took no data in time)") from None
                select.select([], [sock], [], left)
    except OSError as e:
        raise ChannelError(f"channel closed ({e.strerror or e})") from None


class FrameReader:
    """Reads frames from a socket through one buffer (a recv may hold several frames).

    Example:
        >>> a, b = socket.socketpair()
        >>> send_frame(a, b"one"); send_frame(a, b"two")
        >>> reader = FrameReader(b)
        >>> reader.read(max_bytes=16, timeout_s=1.0), reader.read(max_bytes=16, timeout_s=1.0)
        (b'one', b'two')
    """

    def __init__(self, sock: socket.socket, blocking: bool = False) -> None:
        self.sock = sock
        self._buf = bytearray()
        #: ``blocking``: no timeout at all (the agent's side, which waits for the
        #: harness as long as it takes): one ``recv`` per read. Otherwise (the harness)
        #: the socket is made non-blocking once: a read is a ``poll`` with the time
        #: left and a ``recv``, without a ``settimeout`` (an ``ioctl``) each time, and
        #: a send is one ``send`` (a socket with a timeout polls before it).
        self.blocking = blocking
        sock.setblocking(blocking)
        self._poll = select.poll()
        self._poll.register(sock, select.POLLIN)

    def _fill(self, deadline: float) -> None:
        while True:
            if not self.blocking:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError
                if not self._poll.poll(math.ceil(left * 1000)):
                    continue
            try:
                chunk = self.sock.recv(1 << 16)
                break
            except BlockingIOError:
                continue
            except OSError as e:
                raise ChannelError(f"channel closed ({e.strerror or e})") from None
        if not chunk:
            raise ChannelError("channel closed")
        self._buf += chunk

    def read(self, max_bytes: int, timeout_s: float) -> bytes:
        """One frame of at most ``max_bytes`` within ``timeout_s`` seconds.

        Raises:
            TimeoutError: nothing complete arrived in time.
            ChannelError: the peer closed, or announced more than ``max_bytes``.
        """
        deadline = 0.0 if self.blocking else time.monotonic() + timeout_s
        buf = self._buf
        while len(buf) < _LENGTH.size:
            self._fill(deadline)
        (length,) = _LENGTH.unpack_from(buf)
        if length > max_bytes:
            raise ChannelError(f"reply of {length} bytes exceeds the cap of {max_bytes} bytes")
        end = _LENGTH.size + length
        while len(buf) < end:
            self._fill(deadline)
        frame = bytes(buf[_LENGTH.size : end])
        del buf[:end]
        return frame


def nesting_depth(data: bytes, limit: int) -> int:
    """The bracket nesting depth of JSON text (strings skipped), stopping past ``limit``.

    Returns 0 without scanning when there are at most ``limit`` brackets at all.

    Example:
        >>> nesting_depth(b'[1, [2, "[[["], {"a": [3]}]', limit=4)
        3
    """
    if data.count(b"[") + data.count(b"{") <= limit:  # the common case, at C speed
        return 0 if limit >= 0 else 1
    depth = deepest = 0
    in_string = escaped = False
    for byte in data:
        if in_string:
            if escaped:
                escaped = False
            elif byte == 0x5C:  # backslash
                escaped = True
            elif byte == 0x22:  # quote
                in_string = False
        elif byte == 0x22:
            in_string = True
        elif byte in (0x5B, 0x7B):  # [ {
            depth += 1
            if depth > deepest:
                deepest = depth
                if deepest > limit:
                    return deepest
        elif byte in (0x5D, 0x7D):
            depth -= 1
    return deepest


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number")


_DECODER = json.JSONDecoder(parse_constant=_reject_constant)
_ENCODER = json.JSONEncoder(separators=(",", ":"), allow_nan=False)


def decode_reply(data: bytes, max_depth: int) -> Any:
    """Parse an agent's JSON reply: ``ChannelError`` if it is too deep or not JSON.

    ``NaN`` and ``Infinity`` are refused: an action is made of finite numbers.
    """
    if nesting_depth(data, max_depth) > max_depth:
        raise ChannelError(f"reply nested deeper than {max_depth} levels")
    try:
        return _DECODER.decode(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as e:
        raise ChannelError(f"reply is not valid JSON: {str(e)[:200]}") from None


def encode_reply(value: Any) -> bytes:
    """What an agent process sends (JSON); a plain discrete action without the encoder
    (about 0.5 us instead of 3).

    Example:
        >>> encode_reply({"ok": True, "value": 3})
        b'{"ok":true,"value":3}'
        >>> encode_reply({"ok": True, "value": [0.5, 1]})
        b'{"ok":true,"value":[0.5,1]}'
    """
    if type(value) is dict and len(value) == 2 and value.get("ok") is True:
        action = value.get("value")
        if type(action) is int:
            return b'{"ok":true,"value":%d}' % action
    return _ENCODER.encode(value).encode()


_ARRAY = "\x00ndarray"


def _unpack(item: Any) -> Any:
    if type(item) is tuple and len(item) == 4 and item[0] == _ARRAY:
        return np.frombuffer(item[3], dtype=np.dtype(item[1])).reshape(item[2]).copy()
    return item


def encode_request(value: tuple[Any, ...]) -> bytes:
    """What the harness sends: a pickle (only the agent's process reads it), with the
    message's top-level arrays (observations) as raw bytes.

    Example:
        >>> message = ("start", 7, np.arange(3.0))
        >>> decode_request(encode_request(message))
        ('start', 7, array([0., 1., 2.]))
    """
    packed = tuple(  # arrays as raw bytes: unpickling an ndarray costs ~10 us, this ~1
        (_ARRAY, v.dtype.str, v.shape, v.tobytes()) if type(v) is np.ndarray else v for v in value
    )
    return pickle.dumps(packed, protocol=pickle.HIGHEST_PROTOCOL)


def decode_request(data: bytes) -> tuple[Any, ...]:
    """Read a harness message (agent side only; the harness never calls this)."""
    return tuple(_unpack(v) for v in pickle.loads(data))
