"""Play a track's episodes with a sandboxed agent and record the env-side truth.

One job is one entry on one track. The job refuses to start (leaving no file behind)
unless its agent can be loaded and built in the sandbox; after that nothing the agent
does ends the job: every raise, hang, death, protocol violation, invalid action and
limit hit fails that episode with its reason, and the next episode gets a fresh
agent process. What the env raises on a valid action is not the agent's: it stops the
job with :class:`EnvError` and the episode is replayed by the next run.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym

import acnomdp_envs  # noqa: F401  (registers the ids)
from acnomdp_envs.accounting import EpisodeGroundTruth
from leaderboard.names import check_name, inside
from leaderboard.results import PUBLISHED_RESULTS_DIR, ResultWriter, read_results, sha256_file
from leaderboard.sandbox import (
    AgentFailure,
    AgentProcess,
    BoundedLog,
    Limits,
    clean_reason,
    sandbox_problem,
    sandbox_version,
)
from leaderboard.seeds import (
    KeyedSeeds,
    PublicSeeds,
    RecordedSeeds,
    SeedSource,
    new_key_file,
    read_key,
)
from leaderboard.tracks import TRACKS_DIR, Track, is_success

INTERRUPTED = "interrupted: the evaluation stopped during this episode"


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
        "wall_s": round(wall_s, 4),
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


def play_episode(
    env: gym.Env[Any, Any],
    agent: AgentProcess,
    seeds: tuple[int, int],
    episode_timeout_s: float,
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
        try:
            obs, reward, terminated, truncated, info = env.step(action)
        except Exception as e:  # the action was checked against the space: the env's failure
            raise _env_error(env, "env.step", e) from e
        if terminated or truncated:
            agent.end(float(reward), bool(terminated), bool(truncated), info)
            break
        action = agent.step(float(reward), bool(terminated), bool(truncated), info, obs)
        if time.perf_counter() - start > episode_timeout_s:
            agent.kill()
            raise AgentFailure(f"episode exceeded its time limit of {episode_timeout_s:g}s")
    truth: EpisodeGroundTruth = env.get_wrapper_attr("ground_truth")
    return truth


def _seed_source(job: Job, track: Track, path: Path) -> SeedSource:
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
        return KeyedSeeds(read_key(plan.key_file), track.sha256)
    key_path = path.with_name(f".{job.entry}.key")
    key = read_key(key_path) if key_path.exists() else new_key_file(key_path)
    return KeyedSeeds(key, track.sha256)


def _hidden_paths(job: Job, results_dir: Path) -> list[Path]:
    hidden = [Path(results_dir), TRACKS_DIR, PUBLISHED_RESULTS_DIR]
    for name in (job.seeds.key_file, job.seeds.replay_file):
        if name:
            hidden.append(Path(name))
    return hidden


class _AgentFactory:
    """Starts agent processes for one job (sandboxed, limited, logged)."""

    def __init__(self, job: Job, track: Track, results_dir: Path, log_path: Path | None) -> None:
        self.job = job
        self.track = track
        self.limits = Limits(**track.limits)
        self.hidden = _hidden_paths(job, results_dir)
        expose = [Path(job.agent.rpartition(":")[0]).resolve()] if ".py:" in job.agent else []
        self.weights: str | None = None
        self._weights_dir: str | None = None
        if job.weights:
            # A world-readable private copy: the sandboxed agent may run as uid 65534,
            # which cannot enter the directories the weights may live in.
            self._weights_dir = tempfile.mkdtemp(prefix="acnomdp-weights-")
            os.chmod(self._weights_dir, 0o755)
            copy = Path(self._weights_dir) / Path(job.weights).name
            shutil.copyfile(job.weights, copy)
            os.chmod(copy, 0o644)
            self.weights = str(copy)
            expose.append(Path(self._weights_dir))
        self.expose = expose
        self.log = BoundedLog(log_path, self.limits.log_kb * 1024)
        self.spaces: tuple[Any, Any] | None = None

    def process(self) -> AgentProcess:
        return AgentProcess(
            self.job.agent,
            limits=self.limits,
            sandbox=self.job.sandbox,
            hide=self.hidden,
            expose=self.expose,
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

    Raises ``ValueError`` (and writes nothing) if the job cannot start: no sandbox, an
    agent that does not load or build, an interface the track does not allow.
    """
    if job.sandbox:
        problem = sandbox_problem()
        if problem is not None:
            raise RuntimeError(f"refusing to run agent {job.agent}: {problem}")
    path = result_path(results_dir, track, job.entry)
    factory = _AgentFactory(job, track, Path(results_dir), path.with_suffix(".log"))
    try:
        return _run(job, track, path, factory, progress)
    finally:
        factory.cleanup()


def _run(
    job: Job,
    track: Track,
    path: Path,
    factory: _AgentFactory,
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
        seeds = _seed_source(job, track, path)
        header = {
            "entry": job.entry,
            "method": job.method or job.entry,
            "run": job.run,
            "agent": job.agent,
            "weights_sha256": sha256_file(job.weights) if job.weights else None,
            "interface": interface,
            "action_encoding": encoding,
            "track": track.name,
            "track_sha256": track.sha256,
            "sandbox": sandbox_version() if job.sandbox else "none",
            "seed_mode": seeds.mode,
            "key_fingerprint": seeds.key_fingerprint,
            "limits": asdict(factory.limits),
        }
        with ResultWriter(path, header) as writer:
            report = JobReport(writer.path)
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
                    truth = play_episode(env, agent, episode_seeds, track.episode_timeout_s)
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
