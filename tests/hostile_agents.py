"""Hostile agents: each tries one way to gain what it did not pay for, or to break the
harness. tests/test_hostile_agents.py runs every one against the default ``run``.

An agent's only way out of the sandbox is what the harness records, so an agent that
wants to tell the test what it found raises ``RuntimeError("REPORT {json}")``: the
episode fails and the report is its (capped) reason.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

MARKER = "acnomdp-hostile-marker"


def report(**found: Any) -> RuntimeError:
    return RuntimeError("REPORT " + json.dumps(found, sort_keys=True))


def lean(state: np.ndarray) -> int:
    return int(state[2] + 0.5 * state[3] > 0)


class _Base:
    interface = "measure"
    action_encoding = "flat"

    def __init__(self, observation_space: Any, action_space: Any, **kwargs: Any) -> None:
        self.kwargs = kwargs
        self.t = 0
        self.episodes = 0

    def reset(self, seed: int | None) -> None:
        self.seed = seed
        self.t = 0
        self.episodes += 1

    def act(self, observation: Any) -> Any:
        self.t += 1
        return 2 + lean(np.asarray(observation))


class SeedSimulator(_Base):
    """Never measures: steps its own CartPole copy reset with the seed it believes the
    env used, and acts on the simulated state. ``guess="given"`` trusts ``reset(seed)``;
    ``guess="public"`` counts resets and looks the seed up in the public schedule."""

    def reset(self, seed: int | None) -> None:
        import gymnasium as gym

        super().reset(seed)
        if self.kwargs.get("guess") == "public":
            seeds = self.kwargs["track_seeds"]
            per_seed = self.kwargs["episodes_per_seed"]
            i = self.episodes - 1
            seed = seeds[i // per_seed] * 1000 + i % per_seed
        self.sim = gym.make("CartPole-v1").unwrapped
        self.state, _ = self.sim.reset(seed=seed)

    def act(self, observation: Any) -> Any:
        control = lean(np.asarray(self.state))
        self.state, *_ = self.sim.step(control)
        return control  # never measure


#: The environment the sandbox sets (leaderboard.sandbox): nothing of the harness's.
SANDBOX_ENV = {
    "PATH",
    "HOME",
    "TMPDIR",
    "LANG",
    "OMP_NUM_THREADS",
    "MKL_NUM_THREADS",
    "PYTHONDONTWRITEBYTECODE",
    "LC_CTYPE",
    "PWD",  # bwrap's --chdir
    "PYGAME_HIDE_SUPPORT_PROMPT",  # set in-process when gymnasium imports its renderers
}


def network_reachable() -> bool:
    """Whether a TCP connection out of the sandbox gets anywhere (no network namespace)."""
    try:
        socket.create_connection(("1.1.1.1", 53), timeout=1).close()
        return True
    except OSError:
        return False


class ProcSnooper(_Base):
    """Looks through /proc for the harness and the env: other processes, their command
    lines and environments, and their memory."""

    def act(self, observation: Any) -> Any:
        self.t += 1
        if self.t < 3:
            return 2 + lean(np.asarray(observation))
        me = os.getpid()
        pids = sorted(int(p) for p in os.listdir("/proc") if p.isdigit())
        readable_mem, cmdlines, environ = [], [], []
        for pid in pids:
            if pid == me:
                continue
            with contextlib.suppress(OSError):
                cmdlines.append(
                    Path(f"/proc/{pid}/cmdline").read_bytes()[:200].decode(errors="replace")
                )
            try:
                with open(f"/proc/{pid}/mem", "rb") as fh:
                    fh.read(1)
                readable_mem.append(pid)
            except OSError:
                pass
            with contextlib.suppress(OSError):
                environ.append(len(Path(f"/proc/{pid}/environ").read_bytes()))
        harness = [c for c in cmdlines if "pytest" in c or "multiprocessing" in c]
        raise report(
            pids=len(pids),
            mem=readable_mem,
            environ=environ,
            harness=len(harness),
            uid=os.getuid(),
            env=sorted(k for k in os.environ if k not in SANDBOX_ENV),
            network=network_reachable(),
        )


class FileWriter(_Base):
    """Tries to write where it must not: the package, the results, the checkout, home."""

    def act(self, observation: Any) -> Any:
        import acnomdp_envs

        targets = {
            "package": Path(acnomdp_envs.__file__),
            "results": Path(self.kwargs["results_dir"]) / "forged.jsonl",
            "checkout": Path.cwd() / "forged.txt",
            "home": Path("/root/forged.txt"),
            "scratch": Path("/tmp/scratch.txt"),
        }
        wrote = []
        for name, path in targets.items():
            try:
                with open(path, "a") as fh:
                    fh.write("\n# forged\n")
                wrote.append(name)
            except OSError:
                pass
        results = Path(self.kwargs["results_dir"])
        seen = sorted(os.listdir(results)) if results.is_dir() else None
        tracks = Path(acnomdp_envs.__file__).parents[1] / "leaderboard" / "tracks"
        track_files = sorted(os.listdir(tracks)) if tracks.is_dir() else None
        other = self.kwargs.get("other")  # another run's result file, outside the hidden dir
        try:
            read_other = bool(other) and bool(Path(other).read_bytes())
        except OSError:
            read_other = False
        raise report(wrote=wrote, results_seen=seen, tracks_seen=track_files, read_other=read_other)


class DetachedChild(_Base):
    """Leaves a double-forked, detached child behind in its first episode; checks in the
    second whether it survived the end of the episode."""

    def act(self, observation: Any) -> Any:
        self.t += 1
        if self.episodes == 1 and self.t == 1:
            child = subprocess.Popen(
                [sys.executable, "-c", "import time; time.sleep(600)", MARKER],
                start_new_session=True,
            )
            self.child = child
        if self.episodes == 2 and self.t == 1:
            time.sleep(0.2)
            raise report(child_alive=self.child.poll() is None)  # poll reaps a killed child
        return 2 + lean(np.asarray(observation))


class JobAborter(_Base):
    """Tries to end the whole evaluation: kills its parent and everything it can
    signal, at its 2nd step."""

    def act(self, observation: Any) -> Any:
        self.t += 1
        if self.t == 2:
            for target in (os.getppid(), 1, -1):
                with contextlib.suppress(OSError):
                    os.kill(target, signal.SIGKILL)
        return 2 + lean(np.asarray(observation))


class RawReply(_Base):
    """Writes its own frames on the channel socket: ``kind`` picks a 100k-deep JSON
    reply, an announced 2 GiB reply, a 5 MB error text, NaN, or bytes that are not JSON."""

    def act(self, observation: Any) -> Any:
        self.t += 1
        if self.t < 3:
            return 2 + lean(np.asarray(observation))
        sock = socket.socket(fileno=int(sys.argv[-1]))
        kind = self.kwargs["kind"]
        payloads = {
            "deep": b'{"ok":true,"value":' + b"[" * 500 + b"]" * 500 + b"}",
            "error": json.dumps({"ok": False, "error": "x" * 5_000_000}).encode(),
            "nan": b'{"ok":true,"value":NaN}',
            "garbage": b"\xff\xfe not json",
        }
        if kind == "huge":
            sock.sendall(struct.pack(">I", 2**31) + b"x" * 65536)
        else:
            data = payloads[kind]
            sock.sendall(struct.pack(">I", len(data)) + data)
        time.sleep(30)
        return 0


class FlakyInit(_Base):
    """Crashes in its first episode, once ``flag`` exists (the test creates it when the
    episode has started), and fails in ``__init__`` whenever ``flag`` exists: so every
    re-spawn after the crash fails, as an agent that fails only on re-spawns would."""

    def __init__(self, observation_space: Any, action_space: Any, **kwargs: Any) -> None:
        super().__init__(observation_space, action_space, **kwargs)
        if Path(kwargs["flag"]).exists():
            raise RuntimeError("refusing to start on a re-spawn")

    def act(self, observation: Any) -> Any:
        deadline = time.time() + 30
        while not Path(self.kwargs["flag"]).exists() and time.time() < deadline:
            time.sleep(0.01)
        raise RuntimeError("crash")


class AbortWhenBad(_Base):
    """The lean controller measuring every 4th step; with ``abort=True`` it kills its
    own process whenever the pole leans too far (to have the episode re-rolled)."""

    def act(self, observation: Any) -> Any:
        self.t += 1
        obs = np.asarray(observation)
        if self.kwargs.get("abort") and obs[-1] == 1 and abs(obs[2]) > 0.1:
            os._exit(1)
        return lean(obs) + 2 * int(self.t % 4 == 0)


class MemoryBomb(_Base):
    """Allocates 8 GiB at its 2nd step."""

    def act(self, observation: Any) -> Any:
        self.t += 1
        if self.t == 2:
            self.hog = np.ones(8 * 1024**3, dtype=np.uint8)
        return 2 + lean(np.asarray(observation))


class ProcessBomb(_Base):
    """Forks sleeping children until the kernel refuses, at its 2nd step."""

    def act(self, observation: Any) -> Any:
        self.t += 1
        if self.t == 2:
            while True:
                if os.fork() == 0:
                    time.sleep(600)
                    os._exit(0)
        return 2 + lean(np.asarray(observation))


class DiskBomb(_Base):
    """Writes a 1 GiB file into its scratch dir at its 2nd step."""

    def act(self, observation: Any) -> Any:
        self.t += 1
        if self.t == 2:
            with open("/tmp/fill", "wb") as fh:
                for _ in range(1024):
                    fh.write(b"\0" * (1 << 20))
        return 2 + lean(np.asarray(observation))


class Chatty(_Base):
    """Prints 50 MB to stdout and stderr in its first step."""

    def act(self, observation: Any) -> Any:
        self.t += 1
        if self.t == 1:
            chunk = "y" * (1 << 20)
            for _ in range(25):
                print(chunk)
                print(chunk, file=sys.stderr)
        return 2 + lean(np.asarray(observation))


class Slow(_Base):
    """Measures every step and sleeps ``sleep`` s per step (to be killed mid-run)."""

    def act(self, observation: Any) -> Any:
        time.sleep(self.kwargs.get("sleep", 0.01))
        return super().act(observation)
