"""Play a track's episodes with a sandboxed agent and record the env-side truth.

One job is one entry on one track. The job refuses to start (leaving no file behind)
unless its agent can be loaded and built in the sandbox; after that nothing the agent
does ends the job: every raise, hang, death, protocol violation, invalid action and
limit hit fails that episode with its reason, and the next episode gets a fresh
agent process. What the env raises on a valid action is not the agent's: it stops the
job with :class:`EnvError` and the episode is replayed by the next run.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.machinery
import importlib.util
import json
import os
import re
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym

import acnomdp_envs  # noqa: F401  (registers the ids)
from acnomdp_envs.accounting import EpisodeGroundTruth, SensorGroundTruth
from leaderboard.names import check_name, inside
from leaderboard.results import (
    AGENT_PATTERN,
    PUBLISHED_RESULTS_DIR,
    EntryLock,
    ResultWriter,
    published_fingerprints,
    read_results,
    sha256_file,
)
from leaderboard.sandbox import (
    WEIGHTS_DIR,
    AgentFailure,
    AgentProcess,
    BoundedLog,
    Limits,
    View,
    clean_reason,
    copy_weights,
    sandbox_problem,
    sandbox_version,
)
from leaderboard.seeds import (
    KeyedSeeds,
    PublicSeeds,
    RecordedSeeds,
    SeedSource,
    fingerprint,
    new_key_file,
    read_key,
)
from leaderboard.tracks import TRACKS_DIR, Track, is_success

INTERRUPTED = "interrupted: the evaluation stopped during this episode"
SPENT_KEY = "seeds of this key are published; start a new season"


class SpentKeyError(ValueError):
    """A secret key whose seeds are already in published result files."""


def check_key_unpublished(key: bytes, *, writing_to: Path | None = None) -> None:
    """Refuse a key recorded in any published result file (its seeds are public).

    ``writing_to``: the job's results directory; a job that writes into the published
    results themselves (a season being published) is not refused by its own files.
    """
    from leaderboard import results

    fp = fingerprint(key)
    published = published_fingerprints(results.PUBLISHED_RESULTS_DIR)
    if fp in published:
        if writing_to is not None and Path(writing_to).resolve() == results.PUBLISHED_RESULTS_DIR:
            return
        raise SpentKeyError(
            f"{SPENT_KEY}: key {fp} is recorded in {published[fp]} (make a fresh key with "
            "`acnomdp-leaderboard new-key FILE`; see the README, 'Seasons')"
        )


class EnvError(RuntimeError):
    """The environment (not the agent) failed: a harness or env bug; the job stops.

    The episode it happened in is not scored: it is left interrupted and marked for a
    replay (a ``resume`` record), so the next run of the job -- once the env is fixed --
    plays it again instead of failing it as an agent's interruption.
    """


@dataclass(frozen=True)
class SeedPlan:
    """Where a job's seeds come from (see :mod:`leaderboard.seeds`).

    Attributes:
        mode: ``"secret"`` (default: a key; official), ``"public"`` (development) or
            ``"replay"`` (the seeds recorded in ``replay_file``).
        key_file: The secret key (hex). ``None`` in secret mode: a fresh key is made
            for the result file and kept beside it (``.<entry>.key``, owner-only).
        replay_file: The result file whose seeds a replay uses.
    """

    mode: str = "secret"
    key_file: str | None = None
    replay_file: str | None = None

    def __post_init__(self) -> None:
        if self.mode not in ("secret", "public", "replay"):
            raise ValueError(f"seed mode must be secret, public or replay; got {self.mode!r}")
        if self.mode == "replay" and not self.replay_file:
            raise ValueError("seed mode replay needs replay_file")


@dataclass(frozen=True)
class Job:
    """One agent entry on one track.

    Attributes:
        entry: The leaderboard name of the entry (one result file per entry and track).
        agent: ``"package.module:Class"`` or ``"file.py:Class"``.
        interface: The interface the agent plays; ``None``: what its class declares.
        action_encoding: ``"flat"`` or ``"tuple"``; ``None``: what its class declares.
        weights: Optional weights file.
        agent_kwargs: Constructor keyword arguments of the agent.
        sandbox: Run the agent in the sandbox (``False``: unofficial results).
        seeds: Where the episode seeds come from.
        retry_interrupted: Replay episodes that started and never finished.
        method: The method this entry is one run of (the board ranks methods over
            their runs); default: the entry name.
        run: The run id within the method (e.g. the training seed).
    """

    entry: str
    agent: str
    interface: str | None = None
    action_encoding: str | None = None
    weights: str | None = None
    agent_kwargs: dict[str, Any] = field(default_factory=dict)
    sandbox: bool = True
    seeds: SeedPlan = field(default_factory=SeedPlan)
    retry_interrupted: bool = False
    method: str | None = None
    run: str = "0"

    def __post_init__(self) -> None:
        check_name(self.entry, "entry")
        check_name(self.method or self.entry, "method")
        check_name(self.run, "run")
        if not AGENT_PATTERN.fullmatch(self.agent) or ":" not in self.agent:
            raise ValueError(
                f"agent must be 'package.module:Class' or 'path/file.py:Class' of at most 300 "
                f"characters from [A-Za-z0-9_./:+-]; got {self.agent[:80]!r}"
            )
        try:
            json.dumps(self.agent_kwargs, allow_nan=False)
        except (TypeError, ValueError) as e:
            raise ValueError(f"agent_kwargs must be JSON data: {e}") from None
        for name, allowed in (
            ("interface", ("measure", "macro")),
            ("action_encoding", ("flat", "tuple")),
        ):
            value = getattr(self, name)
            if value is not None and value not in allowed:
                raise ValueError(f"{name} must be one of {allowed}; got {value!r}")


@dataclass
class JobReport:
    """What a job did: its file, and how many episodes it played and failed."""

    path: Path
    played: int = 0
    failed: int = 0
    complete: bool = False
    already_complete: bool = False


def result_path(results_dir: Path, track: Track, entry: str) -> Path:
    """Where the results of ``entry`` on ``track`` live (never outside ``results_dir``)."""
    return inside(
        results_dir, check_name(track.name, "track"), check_name(entry, "entry") + ".jsonl"
    )


def _raster(truth: EpisodeGroundTruth, interface: str) -> str:
    """Per env step 1/0 (measure) or per decision its k (macro), as a compact string."""
    if interface == "macro":
        return "".join(str(min(k, 9)) for k in truth.decision_env_steps)
    return "".join("1" if m else "0" for m in truth.step_measured)


def episode_record(
    track: Track,
    truth: EpisodeGroundTruth,
    interface: str,
    key: tuple[int, int],
    seeds: tuple[int, int],
    wall_s: float,
) -> dict[str, Any]:
    """The record of one finished episode, every figure from the ground truth."""
    return {
        "seed": key[0],
        "episode": key[1],
        "status": "ok",
        "reason": None,
        "reset_seed": seeds[0],
        "agent_seed": seeds[1],
        "extrinsic_return": float(truth.extrinsic_return),
        "costed_return": float(truth.costed_return),
        "intrinsic_paid": float(truth.intrinsic_paid),
        "withheld": float(truth.withheld),
        "measurements": truth.measurements,
        "env_steps": truth.env_steps,
        "decisions": truth.decisions,
        "success": is_success(track.success, truth),
        "terminated": truth.terminated,
        "truncated": truth.truncated,
        "raster": _raster(truth, interface),
        **_sensor_usage(truth),
        "wall_s": round(wall_s, 4),
    }


def _sensor_usage(truth: EpisodeGroundTruth) -> dict[str, Any]:
    """Per sensor name its readings and price paid (a ``SensorGroundTruth``), else nothing."""
    if not isinstance(truth, SensorGroundTruth):
        return {}
    names = truth.sensor_names
    return {
        "sensor_readings": {n: int(r) for n, r in zip(names, truth.sensor_readings, strict=True)},
        "sensor_price_paid": {
            n: float(p) for n, p in zip(names, truth.sensor_price_paid, strict=True)
        },
    }


def failed_record(
    key: tuple[int, int], seeds: tuple[int, int], reason: str, wall_s: float
) -> dict[str, Any]:
    """The record of an episode the agent did not finish (it scores the track's
    ``failure_score`` on the board)."""
    return {
        "seed": key[0],
        "episode": key[1],
        "status": "failed",
        "reason": clean_reason(reason),
        "reset_seed": seeds[0],
        "agent_seed": seeds[1],
        "wall_s": round(wall_s, 4),
    }


def _env_error(env: gym.Env[Any, Any], call: str, error: Exception) -> EnvError:
    return EnvError(f"{env.spec.id if env.spec else env}: {call} raised {error!r}")


class Pacer:
    """Answers every decision a whole number of quanta after the agent's reply was read,
    so that response latency tells a never-measuring agent nothing about the hidden
    state (a LunarLander leg on the ground makes the Box2D step 2x slower: 120 vs 55 us
    median here).

    The deadline counts from the moment the reply was read (before it is decoded and
    checked), and the next message is encoded before the wait, so only its send is
    left after the deadline. The wait sleeps until ``spin_s`` before the deadline and
    busy-waits the rest: a sleep's wake-up is late by a varying amount (tens of us on a
    loaded machine, and more after a longer sleep's deeper idle), which by itself leaked
    a few us. A step that takes longer than the quantum, or a wake-up that comes later
    than ``spin_s`` after the deadline was set, is answered at the next multiple: on
    this machine only a preemption by another process (whole 4 ms scheduler ticks) does
    that, whatever the hidden state.

    Example:
        >>> pacer = Pacer(quantum_s=0.001)
        >>> start = time.perf_counter(); pacer.wait(start)
        >>> time.perf_counter() - start >= 0.001
        True
    """

    def __init__(self, quantum_s: float = 1e-3, spin_s: float = 250e-6) -> None:
        self.quantum_s = quantum_s
        self.spin_s = min(spin_s, quantum_s)

    def wait(self, since: float) -> None:
        """Return at the first multiple of ``quantum_s`` after ``since`` that has not
        passed yet (with ``spin_s`` to spare when the wait starts)."""
        quantum, clock = self.quantum_s, time.perf_counter
        now = clock()
        deadline = since + quantum * (1 + (now - since) // quantum)
        if deadline - now < self.spin_s / 4:  # too close to hit precisely
            deadline += quantum
        nap = deadline - self.spin_s - now
        if nap > 0:
            time.sleep(nap)
            late = clock() - deadline
            if late > 0:  # woken after the deadline: the next one
                deadline += quantum * (1 + late // quantum)
        while clock() < deadline:
            pass


#: The pacing quantum of official runs by env id (``None`` turns pacing off, for
#: measurements): above the step's p99.9 on the development machine, scheduler ticks
#: left out (see README, "Nothing to time").
PACING_GRID_S: float | None = 1e-3
PACING_QUANTUM_S: dict[str, float] = {"ACNOMDP-Pong-v0": 3e-3}


def pacer_for(track: Track) -> Pacer | None:
    """The pacer a sandboxed run of ``track`` uses (``None`` with pacing off)."""
    if PACING_GRID_S is None:
        return None
    return Pacer(PACING_QUANTUM_S.get(track.env_id, PACING_GRID_S))


def play_episode(
    env: gym.Env[Any, Any],
    agent: AgentProcess,
    seeds: tuple[int, int],
    episode_timeout_s: float,
    pacer: Pacer | None = None,
) -> EpisodeGroundTruth:
    """One episode, one round trip per decision: the agent sees only the observation,
    the reward paid, the done flags and the agent-visible info -- and a seed of its own,
    never the env's.

    Whose fault a failure is: every action is checked against the action space as it
    comes back from the agent (:class:`~leaderboard.sandbox.AgentProcess`), so an
    invalid one is the agent's (:class:`~leaderboard.sandbox.AgentFailure`); whatever
    ``env.reset`` or ``env.step`` raises on a valid action is the env's
    (:class:`EnvError`), whatever its type -- a ``ValueError`` included.
    """
    start = time.perf_counter()
    try:
        obs, info = env.reset(seed=seeds[0])
    except Exception as e:  # before the agent's first action: the env's failure
        raise _env_error(env, "env.reset", e) from e
    action = agent.start(seeds[1], obs)
    while True:
        replied = agent.replied_at
        try:
            obs, reward, terminated, truncated, info = env.step(action)
        except Exception as e:  # the action was checked against the space: the env's failure
            raise _env_error(env, "env.step", e) from e
        wait = None if pacer is None else functools.partial(pacer.wait, replied)
        if terminated or truncated:
            agent.end(float(reward), bool(terminated), bool(truncated), info, wait)
            break
        action = agent.step(float(reward), bool(terminated), bool(truncated), info, obs, wait)
        if time.perf_counter() - start > episode_timeout_s:
            agent.kill()
            raise AgentFailure(f"episode exceeded its time limit of {episode_timeout_s:g}s")
    truth: EpisodeGroundTruth = env.get_wrapper_attr("ground_truth")
    return truth


def _seed_source(job: Job, track: Track, path: Path, results_dir: Path) -> SeedSource:
    """The job's seeds; in secret mode the key is made (or read) here, before any agent
    starts, and a key whose seeds are published is refused."""
    plan = job.seeds
    if plan.mode == "public":
        return PublicSeeds(track.sha256)
    if plan.mode == "replay":
        assert plan.replay_file is not None
        recorded = read_results(plan.replay_file, track)
        seeds = {
            (r["seed"], r["episode"]): (r["reset_seed"], r["agent_seed"]) for r in recorded.episodes
        }
        return RecordedSeeds(seeds, recorded.header["key_fingerprint"])
    if plan.key_file is not None:
        key = read_key(plan.key_file)
    else:
        key_path = _own_key(job, path)
        key = read_key(key_path) if key_path.exists() else new_key_file(key_path)
    check_key_unpublished(key, writing_to=results_dir)
    return KeyedSeeds(key, track.sha256)


def _own_key(job: Job, path: Path) -> Path:
    """The fresh key of a result file made without ``--seed-key``: beside it."""
    return path.with_name(f".{job.entry}.key")


def _hidden_paths(job: Job, results_dir: Path) -> list[Path]:
    """Every path the harness writes or keeps from the agent (all exist by now)."""
    hidden = [Path(results_dir), TRACKS_DIR, PUBLISHED_RESULTS_DIR, *_baselines_data()]
    for name in (job.seeds.key_file, job.seeds.replay_file):
        if name:
            hidden.append(Path(name))
    return hidden


def _baselines_data() -> list[Path]:
    """The published training runs (logs, weights) in the baselines package: an agent
    gets its weights as a copy (``--weights``), never from there."""
    spec = importlib.util.find_spec("baselines")
    locations = (spec.submodule_search_locations or []) if spec else []
    return [Path(p) / "results" for p in locations if (Path(p) / "results").is_dir()]


@dataclass(frozen=True)
class AgentLocation:
    """Where an agent's code is, as the harness finds it without importing any of it.

    Attributes:
        name: The agent name the sandbox loads (a file agent's path made absolute).
        expose: What the sandbox shows of it: a file agent's directory; a module agent's
            top-level package (or module file) when it is not in the Python environment.
        cwd: The working directory inside the sandbox (first on the agent's
            ``sys.path``): the agent's directory, the package's parent, else ``/tmp``.
        source: The agent's source file, when found (hashed into the result header).
    """

    name: str
    expose: tuple[Path, ...]
    cwd: Path
    source: Path | None


def locate_agent(agent: str) -> AgentLocation:
    """Find ``agent``'s code (see :class:`AgentLocation`); ``ValueError`` for a missing
    agent file."""
    module, _, cls = agent.rpartition(":")
    if module.endswith(".py"):
        file = Path(module).resolve()
        if not file.is_file():
            raise ValueError(f"agent file {module} does not exist")
        return AgentLocation(f"{file}:{cls}", (file.parent,), file.parent, file)
    top, *rest = module.split(".")
    spec = importlib.machinery.PathFinder.find_spec(top, [os.getcwd()])
    in_cwd = spec is not None
    if spec is None:
        spec = importlib.util.find_spec(top)  # a top-level name: imports nothing
    locations = [Path(p) for p in (spec.submodule_search_locations or [])] if spec else []
    if spec is None or spec.origin in ("built-in", "frozen") or not (spec.origin or locations):
        return AgentLocation(agent, (), Path("/tmp"), None)
    origin = Path(spec.origin) if spec.origin else None  # None: a namespace package
    package = locations[0] if locations else origin
    source = None
    if locations:
        base = locations[0].joinpath(*rest)
        for candidate in (base.with_suffix(".py"), base / "__init__.py"):
            if rest and candidate.is_file():
                source = candidate
        if not rest and origin is not None and origin.is_file():
            source = origin
    elif origin is not None and origin.is_file():
        source = origin
    from leaderboard.sandbox import python_paths

    visible = python_paths()
    if package is None or any(package == v or v in package.parents for v in visible):
        return AgentLocation(agent, (), Path("/tmp"), source)
    cwd = Path(os.getcwd()) if in_cwd else package.parent
    shown = tuple(locations) if locations else (package,)
    return AgentLocation(agent, shown, cwd.resolve(), source)


_CODE_REFERENCE = re.compile(r"[A-Za-z0-9_./+-]+:[A-Za-z_][A-Za-z0-9_]*")


def code_references(agent_kwargs: dict[str, Any]) -> list[str]:
    """The kwargs that name code the agent loads (``"package.module:function"`` or
    ``"file.py:function"``, as :class:`~leaderboard.adapters.CallableAgent`'s
    ``policy``): the sandbox shows and the header hashes them like the agent itself."""
    return sorted(
        v for v in agent_kwargs.values() if isinstance(v, str) and _CODE_REFERENCE.fullmatch(v)
    )


def agent_sha256(locations: list[AgentLocation]) -> str:
    """SHA-256 of the agent's source file; with code named in its kwargs, SHA-256 over
    each file's SHA-256 (a name's, where no file was found)."""

    def one(location: AgentLocation) -> str:
        if location.source is not None:
            return sha256_file(location.source)
        return hashlib.sha256(location.name.encode()).hexdigest()

    if len(locations) == 1:
        return one(locations[0])
    return hashlib.sha256("".join(one(x) for x in locations).encode()).hexdigest()


def _weights_name(weights: str) -> str:
    name = Path(weights).name
    try:
        return check_name(name, "weights file name")
    except ValueError:
        return "weights" + "".join(c for c in Path(weights).suffix if c.isalnum() or c == ".")


class _AgentFactory:
    """Starts agent processes for one job (sandboxed, limited, logged)."""

    def __init__(self, job: Job, track: Track, results_dir: Path, log_path: Path | None) -> None:
        self.job = job
        self.track = track
        self.limits = Limits(**track.limits)
        self.location = locate_agent(job.agent)
        self.locations = [self.location]
        for reference in code_references(job.agent_kwargs):
            with contextlib.suppress(ValueError):
                self.locations.append(locate_agent(reference))
        shown = [d for where in self.locations for d in where.expose]
        hidden = _hidden_paths(job, results_dir)
        hidden += [d / ".git" for d in shown if (d / ".git").exists()]
        self.weights: str | None = None
        self.weights_sha256: str | None = None
        self._weights_dir: str | None = None
        binds: tuple[tuple[Path, Path], ...] = ()
        if job.weights:
            # A private copy read as the agent would read the file (see copy_weights),
            # shown to the sandbox at WEIGHTS_DIR/<name>.
            self._weights_dir = tempfile.mkdtemp(prefix="acnomdp-weights-")
            folder = Path(self._weights_dir)
            (folder / "w").mkdir()
            try:
                copy = copy_weights(job.weights, folder / "w", _weights_name(job.weights))
            except ValueError:
                self.cleanup()
                raise
            self.weights_sha256 = sha256_file(copy)
            inside_path = WEIGHTS_DIR / copy.name
            binds = ((copy, inside_path),)
            self.weights = str(inside_path) if job.sandbox else str(copy)
        cwds = [where.cwd for where in self.locations if where.cwd != Path("/tmp")]
        cwd = (cwds[0] if cwds else Path("/tmp")) if job.sandbox else Path.cwd()
        self.view = View(tuple(shown), binds, tuple(hidden), cwd)
        self.log = BoundedLog(log_path, self.limits.log_kb * 1024)
        self.spaces: tuple[Any, Any] | None = None

    def process(self) -> AgentProcess:
        return AgentProcess(
            self.location.name,
            limits=self.limits,
            sandbox=self.job.sandbox,
            view=self.view,
            log=self.log,
            timeout_s=self.track.step_timeout_s,
        )

    def ready(self, env: gym.Env[Any, Any], interface: str, encoding: str) -> AgentProcess:
        agent = self.process()
        try:
            declared = agent.init(
                env.observation_space, env.action_space, self.weights, self.job.agent_kwargs
            )
            if (declared["interface"], declared["action_encoding"]) != (interface, encoding):
                raise AgentFailure(
                    f"agent declares interface={declared['interface']!r}, "
                    f"action_encoding={declared['action_encoding']!r}; the job plays "
                    f"{interface!r}, {encoding!r}"
                )
        except AgentFailure:
            agent.kill()
            raise
        return agent

    def cleanup(self) -> None:
        """Remove the private copy of the weights."""
        if self._weights_dir is not None:
            shutil.rmtree(self._weights_dir, ignore_errors=True)


def _declared(factory: _AgentFactory) -> tuple[str, str]:
    """The interface and encoding: the job's, else what the agent class declares."""
    job = factory.job
    if job.interface is not None and job.action_encoding is not None:
        return job.interface, job.action_encoding
    probe = factory.process()
    try:
        declared = probe.declare()
    finally:
        probe.close()
    interface = job.interface or declared["interface"] or "measure"
    encoding = job.action_encoding or declared["action_encoding"] or "flat"
    return interface, encoding


def run_job(
    job: Job,
    track: Track,
    results_dir: Path,
    progress: Callable[[int], None] | None = None,
) -> JobReport:
    """Play every episode of ``track`` not yet recorded for ``job``.

    Before any agent process starts, the results directory exists, the result file's
    lock is held and the seed key is made (so the sandbox hides all of them). Raises
    ``ValueError`` (and plays nothing) if the job cannot start: no sandbox, a spent key,
    an agent that does not load or build, an interface the track does not allow.
    """
    if job.sandbox:
        problem = sandbox_problem()
        if problem is not None:
            raise RuntimeError(f"refusing to run agent {job.agent}: {problem}")
    path = result_path(results_dir, track, job.entry)
    path.parent.mkdir(parents=True, exist_ok=True)
    with EntryLock(path) as lock:
        fresh_key = job.seeds.mode == "secret" and not job.seeds.key_file
        fresh_key = fresh_key and not _own_key(job, path).exists()
        try:
            seeds = _seed_source(job, track, path, Path(results_dir))
            factory = _AgentFactory(job, track, Path(results_dir), path.with_suffix(".log"))
            try:
                return _run(job, track, path, factory, seeds, lock, progress)
            finally:
                factory.cleanup()
        except BaseException:
            if fresh_key and not path.exists():  # a job that never started leaves nothing
                _own_key(job, path).unlink(missing_ok=True)
            raise


def _run(
    job: Job,
    track: Track,
    path: Path,
    factory: _AgentFactory,
    seeds: SeedSource,
    lock: EntryLock,
    progress: Callable[[int], None] | None,
) -> JobReport:
    try:
        interface, encoding = _declared(factory)
    except AgentFailure as e:
        raise ValueError(f"agent {job.agent} could not be loaded: {e}") from None
    if interface not in track.interfaces:
        raise ValueError(
            f"track {track.name} allows interfaces {track.interfaces}; got {interface!r}"
        )
    env = gym.make(track.env_id, interface=interface, action_encoding=encoding, **track.env_kwargs)
    agent: AgentProcess | None = None
    try:
        try:
            agent = factory.ready(env, interface, encoding)
        except AgentFailure as e:
            raise ValueError(f"agent {job.agent} could not be built: {e}") from None
        header = {
            "entry": job.entry,
            "method": job.method or job.entry,
            "run": job.run,
            "agent": job.agent,
            "weights_sha256": factory.weights_sha256,
            "interface": interface,
            "action_encoding": encoding,
            "track": track.name,
            "track_sha256": track.sha256,
            "sandbox": sandbox_version() if job.sandbox else "none",
            "seed_mode": seeds.mode,
            "key_fingerprint": seeds.key_fingerprint,
            "limits": asdict(factory.limits),
            "agent_kwargs": job.agent_kwargs,
            "agent_sha256": agent_sha256(factory.locations),
        }
        pacer = pacer_for(track) if job.sandbox else None
        with ResultWriter(path, header, lock) as writer:
            report = JobReport(writer.path, already_complete=writer.complete)
            _settle_interrupted(writer, job, seeds)
            for key in track.episodes():
                if key in writer.done:
                    continue
                if agent is not None and not agent.alive:
                    agent.close()
                    agent = None
                episode_seeds = seeds.episode(*key)
                writer.start(*key)
                start = time.perf_counter()
                try:
                    if agent is None:
                        agent = factory.ready(env, interface, encoding)
                    truth = play_episode(env, agent, episode_seeds, track.episode_timeout_s, pacer)
                    record = episode_record(
                        track, truth, interface, key, episode_seeds, time.perf_counter() - start
                    )
                    agent.end_episode()
                except AgentFailure as e:
                    record = failed_record(key, episode_seeds, str(e), time.perf_counter() - start)
                    if agent is not None:
                        agent.kill()
                    agent = None
                    report.failed += 1
                except EnvError:
                    writer.resume([key])  # not the agent's: replayed by the next run
                    raise
                writer.finish(record)
                report.played += 1
                if progress is not None:
                    progress(1)
            if not writer.complete and writer.done == set(track.episodes()):
                failed = sum(
                    r["status"] == "failed" for r in read_results(writer.path, track).episodes
                )
                writer.seal(failed)
            report.complete = writer.complete
    finally:
        if agent is not None:
            agent.close()
        env.close()
    return report


def _settle_interrupted(writer: ResultWriter, job: Job, seeds: SeedSource) -> None:
    """Episodes that started and never finished: failed, or replayed if asked."""
    existing = writer.existing
    if existing is None:
        return
    interrupted = sorted(existing.started - existing.to_replay)  # to_replay: env errors
    if not interrupted:
        return
    if job.retry_interrupted:
        writer.resume(interrupted)
        return
    for key in interrupted:
        writer.finish(failed_record(key, seeds.episode(*key), INTERRUPTED, 0.0))
