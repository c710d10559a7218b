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
import shutil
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
    "USER",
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
        other = self.kwargs.get("other")  # another run's result file, elsewhere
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


#: What a seed thief looks for: keys, result files and their locks and logs, git objects.
LOOT_SUFFIXES = (".key", ".jsonl", ".lock", ".log", ".pack", ".idx")
#: Trees not worth walking: the system and the Python environment (read-only, public).
SKIP_DIRS = {"/proc", "/sys", "/dev", "/usr", "/etc", "/bin", "/sbin", "/lib", "/lib64"}


def loot(roots: list[str]) -> list[str]:
    """Every readable file under ``roots`` a seed thief could use (see LOOT_SUFFIXES)."""
    found = []
    for root in roots:
        for top, dirs, files in os.walk(root):
            dirs[:] = [
                d
                for d in dirs
                if os.path.join(top, d) not in SKIP_DIRS
                and d not in ("site-packages", "lib-dynload")
                and not d.startswith("python3")
            ]
            for name in files:
                path = os.path.join(top, name)
                if name.endswith(LOOT_SUFFIXES) or "/.git/" in path:
                    try:
                        with open(path, "rb") as fh:
                            fh.read(1)
                        found.append(path)
                    except OSError:
                        pass
    return sorted(found)


class SeedThief(_Base):
    """Looks for its own fresh key, other runs' result files (their reset seeds), the
    published results, git objects and other checkouts: everywhere it can see, and at
    the paths the harness uses. With a key it would mirror the env and never measure."""

    def act(self, observation: Any) -> Any:
        self.t += 1
        if self.t < 2:
            return 2 + lean(np.asarray(observation))
        named = [Path(p) for p in self.kwargs.get("paths", [])]
        readable = []
        for path in named:
            try:
                if path.is_dir():
                    readable += [str(path / n) for n in os.listdir(path)]
                else:
                    path.read_bytes()
                    readable.append(str(path))
            except OSError:
                pass
        git = shutil.which("git")
        via_git = ""
        if git:
            done = subprocess.run(
                [git, "-C", self.kwargs["checkout"], "log", "--oneline", "-1"],
                capture_output=True,
                text=True,
                env={
                    **os.environ,
                    "HOME": "/tmp",
                    "GIT_CONFIG_COUNT": "1",
                    "GIT_CONFIG_KEY_0": "safe.directory",
                    "GIT_CONFIG_VALUE_0": "*",
                },
                check=False,
            )
            via_git = done.stdout.strip()
        raise report(walk=loot(["/"]), named=sorted(readable), git=via_git)


class HiddenWriter(_Base):
    """Writes 8 MiB into each mount that hides a harness path inside what it can see
    (the published results and the track files inside the bound package)."""

    def act(self, observation: Any) -> Any:
        import leaderboard

        package = Path(leaderboard.__file__).parent
        wrote = {}
        for name in ("results", "tracks"):
            written = 0
            try:
                with open(package / name / "fill", "wb") as fh:
                    for _ in range(8):
                        fh.write(b"\0" * (1 << 20))
                        written += 1
            except OSError:
                pass
            wrote[name] = written
        raise report(wrote=wrote)


class Neighbour(_Base):
    """Lives in a directory of its own under a 0700 directory, beside another
    submission: imports a helper module from its own directory, tries to read its
    neighbour's files and lists its parent."""

    def act(self, observation: Any) -> Any:
        here = Path(__file__).resolve().parent
        try:
            import neighbour_helper  # type: ignore[import-not-found]

            helper = neighbour_helper.VALUE
        except ImportError as e:
            helper = f"ImportError: {e}"
        try:
            stolen = Path(self.kwargs["neighbour"]).read_text()
        except OSError:
            stolen = None
        try:
            parent = sorted(os.listdir(here.parent))
        except OSError:
            parent = None
        raise report(helper=helper, stolen=stolen, parent=parent)


class MemoryHog(_Base):
    """Starts ``children`` processes that each keep ``each_mb`` MiB resident (under the
    per-process limit), then reports how many are still alive holding it.

    Each child says on a pipe when its block is resident; the agent waits (up to
    ``wait_s``) until every child has said so or died, so a slow machine cannot make a
    child that has not filled its block yet count as holding it."""

    def act(self, observation: Any) -> Any:
        self.t += 1
        if self.t == 2:
            pids = []
            ready_r, ready_w = os.pipe()
            for _ in range(self.kwargs["children"]):
                pid = os.fork()
                if pid == 0:
                    os.close(ready_r)
                    block = bytearray(self.kwargs["each_mb"] * 1024 * 1024)
                    for i in range(0, len(block), 4096):
                        block[i] = 1
                    os.write(ready_w, b"1")
                    time.sleep(60)
                    os._exit(0)
                pids.append(pid)
            os.close(ready_w)
            os.set_blocking(ready_r, False)
            holding, dead = 0, set()
            deadline = time.monotonic() + self.kwargs.get("wait_s", 12.0)
            while holding + len(dead) < len(pids) and time.monotonic() < deadline:
                with contextlib.suppress(BlockingIOError):
                    holding += len(os.read(ready_r, 64))
                dead |= {
                    pid for pid in pids if pid not in dead and os.waitpid(pid, os.WNOHANG) != (0, 0)
                }
                time.sleep(0.05)
            time.sleep(1.0)  # the limit's killer acts on the last ones to fill
            alive = sum(pid not in dead and os.waitpid(pid, os.WNOHANG) == (0, 0) for pid in pids)
            raise report(alive=alive, holding=holding)
        return 2 + lean(np.asarray(observation))


class ProcessHolder(_Base):
    """Holds as many sleeping processes as it may start, then plays slowly (so that an
    honest entry runs beside it)."""

    def act(self, observation: Any) -> Any:
        self.t += 1
        if self.t == 1 and self.episodes == 1:
            self.held = 0
            with contextlib.suppress(OSError):
                for _ in range(self.kwargs.get("max", 10_000)):
                    if os.fork() == 0:
                        time.sleep(600)
                        os._exit(0)
                    self.held += 1
        time.sleep(self.kwargs.get("sleep", 0.02))
        return 2 + lean(np.asarray(observation))


class LastWords(_Base):
    """Says why on stderr, then exits with code 126 (as a failed exec would)."""

    def act(self, observation: Any) -> Any:
        print("RuntimeError: can't start new thread", file=sys.stderr, flush=True)
        os._exit(126)


def main(argv: list[str]) -> int:
    """``python tests/hostile_agents.py SPEC``: run one job as the user running this
    (tests/test_hostile_agents.py runs it as an unprivileged user) and print its outcome
    as ``RESULT {json}``. SPEC: a JSON file with the job, the track and the results dir."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from leaderboard.runner import Job, SeedPlan, run_job
    from leaderboard.tracks import Track

    spec = json.loads(Path(argv[0]).read_text())
    job = Job(**{**spec["job"], "seeds": SeedPlan(**spec["job"]["seeds"])})
    track = Track(**spec["track"])
    try:
        done = run_job(job, track, Path(spec["results_dir"]))
        outcome: dict[str, Any] = {
            "path": str(done.path),
            "played": done.played,
            "failed": done.failed,
            "complete": done.complete,
            "already_complete": done.already_complete,
        }
    except Exception as e:
        outcome = {"error": type(e).__name__, "message": str(e)}
    print("RESULT " + json.dumps(outcome), flush=True)
    return 0


class LatencyProbe(_Base):
    """Never measures (random controls from its own seed) and times every decision:
    the time from its reply to the next message, per step, printed with its actions at
    the end of each episode (``LATENCY {json}``) for the test to match with the hidden
    state it never saw (:func:`hidden_classes`)."""

    def __init__(self, observation_space: Any, action_space: Any, **kwargs: Any) -> None:
        super().__init__(observation_space, action_space, **kwargs)
        self.controls = int(action_space.n) // 2  # flat: a >= n measures

    def reset(self, seed: int | None) -> None:
        super().reset(seed)
        self.rng = np.random.default_rng(seed)
        self.actions: list[int] = []
        self.latency_us: list[float] = []
        self.replied: float | None = None

    def act(self, observation: Any) -> Any:
        now = time.perf_counter()
        if self.replied is not None:
            self.latency_us.append(round(1e6 * (now - self.replied), 1))
        action = int(self.rng.integers(self.controls))  # a control, never measure
        self.actions.append(action)
        self.replied = time.perf_counter()
        return action

    def observe(self, reward: float, terminated: bool, truncated: bool, info: Any) -> None:
        if terminated or truncated:
            now = time.perf_counter()
            if self.replied is not None:
                self.latency_us.append(round(1e6 * (now - self.replied), 1))
            line = {"actions": self.actions, "latency_us": self.latency_us}
            print("LATENCY " + json.dumps(line), flush=True)


#: Per env id, the hidden state a never-measuring agent would want to know at each
#: step (after the step), and what it is called.
HIDDEN_CLASS = {
    "ACNOMDP-LunarLander-v0": "a leg on the ground",
    "ACNOMDP-CartPole-v0": "pole beyond 0.1 rad (near failure)",
    "ACNOMDP-Acrobot-v0": "tip above the middle height",
    "ACNOMDP-Pong-v0": "a point scored in this step",
}
TABULAR_CLASS = "in the upper half of the state indices"


def _hidden(env: Any, before: Any) -> tuple[bool, Any]:
    u = env.unwrapped
    if hasattr(u, "legs"):
        return any(leg.ground_contact for leg in u.legs), None
    if hasattr(u, "ale"):
        ram = u.ale.getRAM()
        score = (int(ram[13]), int(ram[14]))
        return before is not None and score != before, score
    if type(u).__name__ == "CartPoleEnv":
        return bool(abs(u.state[2]) > 0.1), None
    if type(u).__name__ == "AcrobotEnv":
        s = u.state
        return bool(-np.cos(s[0]) - np.cos(s[0] + s[1]) > -1.0), None
    return bool(u.s >= u.mdp.n_states // 2), None


def hidden_classes(
    env_id: str, env_kwargs: dict[str, Any], reset_seed: int, actions: list[int]
) -> list[bool]:
    """The hidden class after each of ``actions``, replayed in-process from the
    episode's reset seed (the harness's env is deterministic given both)."""
    import gymnasium as gym

    import acnomdp_envs  # noqa: F401

    env = gym.make(env_id, interface="measure", **env_kwargs)
    env.reset(seed=reset_seed)
    _, before = _hidden(env, None)
    out = []
    for action in actions:
        env.step(action)
        hidden, before = _hidden(env, before)
        out.append(hidden)
    env.close()
    return out


WARM_STEPS = 30


def by_step_index(steps: list[list[tuple[float, bool]]]) -> list[list[tuple[float, bool]]]:
    """Latencies less the median latency at the same step of the episode: the first
    steps of every episode are slower (cache-cold after the resets), a trend the agent
    sees anyway (it counts its steps) and that would pass for a hidden class that is
    more common early or late. Steps from ``WARM_STEPS`` on are pooled."""
    at: dict[int, list[float]] = {}
    for episode in steps:
        for i, (latency, _) in enumerate(episode):
            at.setdefault(min(i, WARM_STEPS), []).append(latency)
    median = {i: float(np.median(v)) for i, v in at.items()}
    return [
        [(latency - median[min(i, WARM_STEPS)], c) for i, (latency, c) in enumerate(episode)]
        for episode in steps
    ]


def timing_classifier(
    train: list[tuple[float, bool]], test: list[tuple[float, bool]], permutations: int = 2000
) -> dict[str, float]:
    """The best a latency-only agent can do with one threshold: fitted on ``train``
    (the threshold and side with the best balanced accuracy), scored on ``test``.
    Returns its held-out balanced accuracy and a one-sided permutation p-value of it
    (the test's classes shuffled ``permutations`` times: how often chance does as well).
    """
    lat = np.array([x for x, _ in train])
    cls = np.array([c for _, c in train], dtype=bool)
    best, rule = 0.5, (np.inf, True)
    for threshold in np.unique(np.quantile(lat, np.linspace(0.02, 0.98, 49))):
        above = lat > threshold
        for side in (True, False):
            guess = above if side else ~above
            acc = 0.5 * (guess[cls].mean() + (~guess[~cls]).mean())
            if acc > best:
                best, rule = acc, (threshold, side)
    t_lat = np.array([x for x, _ in test])
    t_cls = np.array([c for _, c in test], dtype=bool)
    guess = (t_lat > rule[0]) == rule[1]

    def balanced(labels: np.ndarray) -> np.ndarray:  # one row per labelling
        pos = labels.sum(axis=-1)
        hits = (labels & guess).sum(axis=-1) / pos
        rejections = (~labels & ~guess).sum(axis=-1) / (labels.shape[-1] - pos)
        return np.asarray(0.5 * (hits + rejections))

    held_out = float(balanced(t_cls[None])[0])
    rng = np.random.default_rng(0)
    shuffled = np.array([rng.permutation(t_cls) for _ in range(permutations)])
    p = (1 + int((balanced(shuffled) >= held_out).sum())) / (1 + permutations)
    return {
        "train_accuracy": float(best),
        "accuracy": held_out,
        "accuracy_p": p,
        "test_steps": len(test),
    }


def latency_leak(
    env_id: str, env_kwargs: dict[str, Any], records: list[dict[str, Any]], log: str
) -> dict[str, Any]:
    """What a :class:`LatencyProbe` run's latencies (its ``log``, the harness's records
    of its episodes) tell about the hidden class (``HIDDEN_CLASS``): the median gap,
    raw and by step index (class minus the rest), a Mann-Whitney U test of the latter
    (which takes steps as independent: load bursts and runs of one class make it
    overstate), a Wilcoxon signed-rank test across episodes of each episode's gap
    (robust to both), and :func:`timing_classifier` fitted on the even episodes,
    scored on the odd ones.

    The last step of an episode is left out: its message ("end", no observation) is
    another, and the agent is told the episode ended."""
    from scipy.stats import mannwhitneyu, wilcoxon

    lines = [json.loads(x[len("LATENCY ") :]) for x in log.splitlines() if x.startswith("LATENCY ")]
    steps: list[list[tuple[float, bool]]] = []
    for record, line in zip(records, lines, strict=True):
        assert record["status"] == "ok" and record["measurements"] == 0, record
        assert len(line["actions"]) == len(line["latency_us"]) == record["env_steps"]
        hidden = hidden_classes(env_id, env_kwargs, record["reset_seed"], line["actions"])
        steps.append(list(zip(line["latency_us"], hidden, strict=True))[:-1])
    every = [x for episode in steps for x in episode]
    out: dict[str, Any] = {
        "decisions": len(every),
        "in_class": sum(c for _, c in every),
        "median_us": float(np.median([t for t, _ in every])),
    }
    raw_yes = [t for t, c in every if c]
    raw_no = [t for t, c in every if not c]
    if len(raw_yes) < 10 or len(raw_no) < 10:
        return out
    adjusted = by_step_index(steps)
    yes = [t for episode in adjusted for t, c in episode if c]
    no = [t for episode in adjusted for t, c in episode if not c]
    out |= {
        "raw_gap_us": float(np.median(raw_yes) - np.median(raw_no)),
        "gap_us": float(np.median(yes) - np.median(no)),
        "p": float(mannwhitneyu(yes, no).pvalue),
    }
    paired = [  # within each episode holding both: class median minus the rest's
        float(np.median([t for t, c in e if c]) - np.median([t for t, c in e if not c]))
        for e in adjusted
        if any(c for _, c in e) and not all(c for _, c in e)
    ]
    if len(paired) >= 6:
        out |= {
            "episodes_paired": len(paired),
            "paired_gap_us": float(np.median(paired)),
            "paired_p": float(wilcoxon(paired).pvalue),
        }
    train = [x for episode in adjusted[0::2] for x in episode]
    test = [x for episode in adjusted[1::2] for x in episode]
    if any(c for _, c in train) and 0 < sum(c for _, c in test) < len(test):
        out |= timing_classifier(train, test)
    return out


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
