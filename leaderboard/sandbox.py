"""Run an agent in its own process, talking to it only through a pipe.

The agent process is *spawned* (a fresh interpreter: nothing of the harness, its envs
or its ground truth is in its memory). It receives observations, rewards and the
agent-visible info; it answers with actions encoded as JSON, so nothing the agent sends
is ever unpickled by the harness. A call that does not answer within its timeout kills
the process; the next episode gets a new one.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import traceback
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
from gymnasium import spaces


class AgentFailure(RuntimeError):
    """The agent raised, hung, died or answered something that is not an action."""


def to_jsonable(action: Any) -> Any:
    """An action as plain JSON data (numpy scalars and arrays become numbers and lists)."""
    if isinstance(action, np.ndarray):
        return action.tolist()
    if isinstance(action, np.generic):
        return action.item()
    if isinstance(action, (tuple, list)):
        return [to_jsonable(a) for a in action]
    if isinstance(action, (bool, int, float)):
        return action
    raise TypeError(f"an action must be numbers, arrays or tuples of them; got {type(action)}")


def from_jsonable(data: Any, space: spaces.Space[Any]) -> Any:
    """The action for ``space`` from JSON data (never executes anything)."""
    if isinstance(space, spaces.Tuple):
        if not isinstance(data, list) or len(data) != len(space.spaces):
            raise AgentFailure(f"invalid action {data!r} for {space}")
        return tuple(from_jsonable(d, s) for d, s in zip(data, space.spaces, strict=True))
    if isinstance(space, spaces.Box):
        try:
            return np.asarray(data, dtype=space.dtype)
        except (TypeError, ValueError):
            raise AgentFailure(f"invalid action {data!r} for {space}") from None
    return data


def _serve(
    conn: Connection,
    agent_name: str,
    observation_space: spaces.Space[Any],
    action_space: spaces.Space[Any],
    weights: str | None,
    agent_kwargs: dict[str, Any],
) -> None:
    from leaderboard.protocol import build_agent

    def reply(ok: bool, value: Any = None) -> None:
        conn.send_bytes(json.dumps({"ok": ok, "value": value}).encode())

    try:
        agent = build_agent(agent_name, observation_space, action_space, weights, **agent_kwargs)
        reply(True, {"interface": agent.interface, "action_encoding": agent.action_encoding})
    except Exception as e:
        reply(False, f"could not build agent: {type(e).__name__}: {e}")
        return
    observe = getattr(agent, "observe", None)
    while True:
        try:
            message = conn.recv()
        except EOFError:
            return
        kind = message[0]
        try:
            if kind == "close":
                return
            if kind == "reset":
                agent.reset(message[1])
                reply(True)
            elif kind == "act":
                reply(True, to_jsonable(agent.act(message[1])))
            elif kind == "observe":
                if observe is not None:
                    observe(*message[1:])
                reply(True)
        except Exception as e:
            last = traceback.format_exception_only(type(e), e)[-1].strip()
            reply(False, f"agent raised in {kind}: {last}")


def _spawn_entry(
    conn: Connection,
    agent_name: str,
    observation_space: spaces.Space[Any],
    action_space: spaces.Space[Any],
    weights: str | None,
    agent_kwargs: dict[str, Any],
) -> None:
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    _serve(conn, agent_name, observation_space, action_space, weights, agent_kwargs)


class AgentProcess:
    """An agent served from a spawned process (see the module docstring).

    Args:
        agent_name: ``"package.module:Class"`` or ``"file.py:Class"``.
        observation_space: The env's observation space (what the agent is built for).
        action_space: The env's action space.
        weights: Optional weights file passed to the agent's ``load``.
        agent_kwargs: Extra constructor keyword arguments.
        timeout_s: Seconds one call may take before the agent counts as hung.

    Example:
        >>> from gymnasium import spaces
        >>> proc = AgentProcess("baselines.reference_agents:RandomAgent",
        ...     spaces.Box(-1, 1, (5,)), spaces.Discrete(4))  # doctest: +SKIP
    """

    def __init__(
        self,
        agent_name: str,
        observation_space: spaces.Space[Any],
        action_space: spaces.Space[Any],
        weights: str | None = None,
        agent_kwargs: dict[str, Any] | None = None,
        timeout_s: float = 10.0,
        startup_timeout_s: float = 120.0,
    ) -> None:
        self.action_space = action_space
        self.timeout_s = timeout_s
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(
            target=_spawn_entry,
            args=(child, agent_name, observation_space, action_space, weights, agent_kwargs or {}),
            daemon=True,
        )
        self._proc.start()
        child.close()
        declared = self._answer("start", startup_timeout_s)
        self.interface: str = declared["interface"]
        self.action_encoding: str = declared["action_encoding"]

    def _answer(self, what: str, timeout_s: float) -> Any:
        if not self._conn.poll(timeout_s):
            alive = self._proc.is_alive()
            self.kill()
            raise AgentFailure(
                f"agent did not answer {what} within {timeout_s:g}s"
                if alive
                else f"agent process died during {what} (exit code {self._proc.exitcode})"
            )
        try:
            raw = self._conn.recv_bytes(maxlength=10_000_000)
        except (EOFError, OSError):
            self._proc.join(timeout=5)
            code = self._proc.exitcode
            self.kill()
            raise AgentFailure(f"agent process died during {what} (exit code {code})") from None
        try:
            message = json.loads(raw)
        except ValueError as e:
            self.kill()
            raise AgentFailure(f"agent sent no valid answer to {what}: {e}") from None
        if not isinstance(message, dict) or not message.get("ok"):
            value = message.get("value") if isinstance(message, dict) else message
            raise AgentFailure(str(value))
        return message.get("value")

    def reset(self, seed: int | None) -> None:
        """Tell the agent an episode starts."""
        self._conn.send(("reset", seed))
        self._answer("reset", self.timeout_s)

    def act(self, observation: Any) -> Any:
        """The agent's action for ``observation`` (decoded for the action space)."""
        self._conn.send(("act", observation))
        return from_jsonable(self._answer("act", self.timeout_s), self.action_space)

    def observe(self, reward: float, terminated: bool, truncated: bool, info: Any) -> None:
        """Give the agent the outcome of its last action."""
        self._conn.send(("observe", reward, terminated, truncated, info))
        self._answer("observe", self.timeout_s)

    @property
    def alive(self) -> bool:
        return self._proc.is_alive()

    def kill(self) -> None:
        """End the agent process at once."""
        if self._proc.is_alive():
            self._proc.kill()
        self._proc.join(timeout=5)

    def close(self) -> None:
        """Ask the agent process to stop; kill it if it does not."""
        try:
            if self._proc.is_alive():
                self._conn.send(("close",))
                self._proc.join(timeout=2)
        except (BrokenPipeError, OSError):
            pass
        self.kill()
        self._conn.close()
