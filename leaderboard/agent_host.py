"""The agent's side of the channel: run inside the sandbox, serve one agent, then exit.

Started by :class:`leaderboard.sandbox.AgentProcess` as
``python -m leaderboard.agent_host FD``: ``FD`` is the one socket to the harness.
Messages in (pickles from the harness) and replies out (JSON), one reply per decision:

* ``("declare", agent_name)`` -> the class's declared ``interface``/``action_encoding``
* ``("init", spec)`` -> build the agent for the spaces in ``spec`` and load its weights
* ``("start", agent_seed, observation)`` -> ``reset(agent_seed)``, then ``act(observation)``
* ``("step", reward, terminated, truncated, info, observation)`` -> ``observe(...)``,
  then ``act(observation)``
* ``("end", reward, terminated, truncated, info)`` -> ``observe(...)``; no reply
* ``("close",)`` -> exit

Everything here runs with the agent's privileges: it is a convenience for honest agents,
not a security boundary (the sandbox and the harness's checks are).
"""

from __future__ import annotations

import errno
import socket
import sys
import traceback
from typing import Any

import numpy as np

from leaderboard.channel import (
    MAX_REQUEST_BYTES,
    ChannelError,
    FrameReader,
    decode_request,
    encode_reply,
    send_frame,
)
from leaderboard.protocol import build_agent, load_agent_class

REASON_CHARS = 500


def to_jsonable(action: Any) -> Any:
    """An action as plain JSON data (numpy scalars and arrays become numbers and lists).

    Example:
        >>> to_jsonable((np.int64(1), np.array([0.5, 1.0])))
        [1, [0.5, 1.0]]
    """
    if isinstance(action, np.ndarray):
        return action.tolist()
    if isinstance(action, np.generic):
        return action.item()
    if isinstance(action, (tuple, list)):
        return [to_jsonable(a) for a in action]
    if isinstance(action, (bool, int, float)):
        return action
    raise TypeError(f"an action must be numbers, arrays or tuples of them; got {type(action)}")


def describe_error(e: BaseException, where: str, limits: dict[str, Any]) -> str:
    """A one-line reason, naming the sandbox limit when one was hit."""
    text = str(e)
    if isinstance(e, MemoryError) or (
        isinstance(e, RuntimeError) and ("can't allocate memory" in text or "out of memory" in text)
    ):
        reason = f"memory limit {limits.get('memory_mb', '?')} MiB reached in {where}"
    elif isinstance(e, OSError) and e.errno == errno.EAGAIN:
        reason = f"process limit {limits.get('processes', '?')} reached in {where}"
    elif isinstance(e, OSError) and e.errno == errno.EFBIG:
        reason = f"file size limit {limits.get('file_mb', '?')} MiB reached in {where}"
    else:
        last = traceback.format_exception_only(type(e), e)[-1].strip()
        reason = f"agent raised in {where}: {last}"
    return reason[:REASON_CHARS]


class _Host:
    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.agent: Any = None
        self.limits: dict[str, Any] = {}

    def reply(self, value: Any = None, error: str | None = None) -> None:
        if error is not None:
            send_frame(self.sock, encode_reply({"ok": False, "error": error[:REASON_CHARS]}))
        else:
            send_frame(self.sock, encode_reply({"ok": True, "value": value}))

    def act(self, observation: Any) -> Any:
        return to_jsonable(self.agent.act(observation))

    def observe(self, reward: float, terminated: bool, truncated: bool, info: Any) -> None:
        observe = getattr(self.agent, "observe", None)
        if observe is not None:
            observe(reward, terminated, truncated, info)

    def handle(self, message: tuple[Any, ...]) -> bool:
        kind = message[0]
        if kind == "close":
            return False
        try:
            if kind == "declare":
                cls = load_agent_class(message[1])
                self.reply(
                    {
                        "interface": getattr(cls, "interface", None),
                        "action_encoding": getattr(cls, "action_encoding", None),
                    }
                )
            elif kind == "init":
                spec = message[1]
                self.limits = spec["limits"]
                self.agent = build_agent(
                    spec["agent"],
                    spec["observation_space"],
                    spec["action_space"],
                    spec["weights"],
                    **spec["kwargs"],
                )
                self.reply(
                    {
                        "interface": self.agent.interface,
                        "action_encoding": self.agent.action_encoding,
                    }
                )
            elif kind == "start":
                self.agent.reset(message[1])
                self.reply(self.act(message[2]))
            elif kind == "step":
                self.observe(*message[1:5])
                self.reply(self.act(message[5]))
            elif kind == "end":
                self.observe(*message[1:5])
        except Exception as e:
            where = {"declare": "loading", "init": "__init__", "start": "reset/act"}.get(
                kind, "observe/act"
            )
            error = describe_error(e, where, self.limits)
            if kind == "end":
                print(error, file=sys.stderr)
            else:
                self.reply(error=error)
        return True


def main(argv: list[str] | None = None) -> int:
    """Serve the agent on the socket ``argv[0]`` (a file descriptor number)."""
    args = sys.argv[1:] if argv is None else argv
    sock = socket.socket(fileno=int(args[0]))
    host = _Host(sock)
    reader = FrameReader(sock, blocking=True)
    while True:
        try:
            message = decode_request(reader.read(MAX_REQUEST_BYTES, timeout_s=1e9))
        except (ChannelError, TimeoutError):
            return 0
        if not host.handle(message):
            return 0


if __name__ == "__main__":
    raise SystemExit(main())
