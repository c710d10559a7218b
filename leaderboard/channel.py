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
    >>> decode_reply(recv_frame(b, max_bytes=1024, timeout_s=1.0), max_depth=4)
    {'ok': True, 'action': 3}
"""

from __future__ import annotations

import json
import pickle
import select
import socket
import struct
import time
from typing import Any

_LENGTH = struct.Struct(">I")
#: The largest harness -> agent message (a Pong frame is ~0.1 MB).
MAX_REQUEST_BYTES = 1 << 30


class ChannelError(RuntimeError):
    """The peer broke the protocol: closed, too slow, too big, too deep, not JSON."""


def send_frame(sock: socket.socket, payload: bytes) -> None:
    """Send one frame (raises ``ChannelError`` if the peer is gone)."""
    try:
        sock.sendall(_LENGTH.pack(len(payload)) + payload)
    except OSError as e:
        raise ChannelError(f"channel closed ({e.strerror or e})") from None


def _recv_exact(sock: socket.socket, n: int, deadline: float) -> bytes:
    buf = bytearray(n)
    view = memoryview(buf)
    got = 0
    while got < n:
        left = deadline - time.monotonic()
        if left <= 0 or not select.select([sock], [], [], left)[0]:
            raise TimeoutError
        try:
            k = sock.recv_into(view[got:], n - got)
        except OSError as e:
            raise ChannelError(f"channel closed ({e.strerror or e})") from None
        if k == 0:
            raise ChannelError("channel closed")
        got += k
    return bytes(buf)


def recv_frame(sock: socket.socket, max_bytes: int, timeout_s: float) -> bytes:
    """Receive one frame of at most ``max_bytes`` within ``timeout_s`` seconds.

    Raises:
        TimeoutError: nothing complete arrived in time.
        ChannelError: the peer closed, or announced more than ``max_bytes``.
    """
    deadline = time.monotonic() + timeout_s
    (length,) = _LENGTH.unpack(_recv_exact(sock, _LENGTH.size, deadline))
    if length > max_bytes:
        raise ChannelError(f"reply of {length} bytes exceeds the cap of {max_bytes} bytes")
    return _recv_exact(sock, length, deadline)


def nesting_depth(data: bytes, limit: int) -> int:
    """The bracket nesting depth of JSON text (strings skipped), stopping past ``limit``.

    Example:
        >>> nesting_depth(b'[1, [2, "[[["], {"a": [3]}]', limit=10)
        3
    """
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


def decode_reply(data: bytes, max_depth: int) -> Any:
    """Parse an agent's JSON reply: ``ChannelError`` if it is too deep or not JSON.

    ``NaN`` and ``Infinity`` are refused: an action is made of finite numbers.
    """
    if nesting_depth(data, max_depth) > max_depth:
        raise ChannelError(f"reply nested deeper than {max_depth} levels")
    try:
        return json.loads(data.decode("utf-8"), parse_constant=_reject_constant)
    except (UnicodeDecodeError, ValueError, RecursionError) as e:
        raise ChannelError(f"reply is not valid JSON: {str(e)[:200]}") from None


def encode_reply(value: Any) -> bytes:
    """What an agent process sends (JSON)."""
    return json.dumps(value, separators=(",", ":"), allow_nan=False).encode()


def encode_request(value: Any) -> bytes:
    """What the harness sends (a pickle: only the agent's process reads it)."""
    return pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)


def decode_request(data: bytes) -> Any:
    """Read a harness message (agent side only; the harness never calls this)."""
    return pickle.loads(data)
