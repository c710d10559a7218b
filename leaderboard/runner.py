"""Play a track's episodes with an agent process and record the env-side truth."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym

import acnomdp_envs  # noqa: F401  (registers the ids)
from acnomdp_envs.accounting import EpisodeGroundTruth
from leaderboard.results import ResultWriter, sha256_file
from leaderboard.sandbox import AgentFailure, AgentProcess
from leaderboard.tracks import Track, is_success


@dataclass(frozen=True)
class Job:
    """One agent entry on one track.

    Attributes:
        entry: The leaderboard name of the entry (one result file per entry and track).
        agent: ``"package.module:Class"`` or ``"file.py:Class"``.
        weights: Optional weights file.
        agent_kwargs: Constructor keyword arguments of the agent.
        interface: The interface the agent plays (checked against its declaration).
        action_encoding: ``"flat"`` or ``"tuple"`` (checked likewise).
    """

    entry: str
    agent: str
    interface: str = "measure"
    action_encoding: str = "flat"
    weights: str | None = None
    agent_kwargs: dict[str, Any] = field(default_factory=dict)


def result_path(results_dir: Path, track: Track, entry: str) -> Path:
    """Where the results of ``entry`` on ``track`` live."""
    return Path(results_dir) / track.name / f"{entry}.jsonl"


def _raster(truth: EpisodeGroundTruth, interface: str) -> str:
    """Per env step 1/0 (measure) or per decision its k (macro), as a compact string."""
    if interface == "macro":
        return "".join(str(min(k, 9)) for k in truth.decision_env_steps)
    return "".join("1" if m else "0" for m in truth.step_measured)


def episode_record(
    track: Track, truth: EpisodeGroundTruth, interface: str, seed: int, index: int, wall_s: float
) -> dict[str, Any]:
    """The record of one finished episode, every figure from the ground truth."""
    return {
        "seed": seed,
        "episode": index,
        "status": "ok",
        "reason": None,
        "extrinsic_return": truth.extrinsic_return,
        "costed_return": truth.costed_return,
        "intrinsic_paid": truth.intrinsic_paid,
        "withheld": truth.withheld,
        "measurements": truth.measurements,
        "env_steps": truth.env_steps,
        "decisions": truth.decisions,
        "success": is_success(track.success, truth),
        "terminated": truth.terminated,
        "truncated": truth.truncated,
        "raster": _raster(truth, interface),
        "wall_s": round(wall_s, 4),
    }


def failed_record(seed: int, index: int, reason: str, wall_s: float) -> dict[str, Any]:
    """The record of an episode the agent did not finish (crash, hang, invalid action)."""
    return {
        "seed": seed,
        "episode": index,
        "status": "failed",
        "reason": reason,
        "extrinsic_return": None,
        "costed_return": None,
        "measurements": None,
        "env_steps": None,
        "decisions": None,
        "success": None,
        "wall_s": round(wall_s, 4),
    }


def play_episode(
    env: gym.Env[Any, Any], agent: AgentProcess, seed: int | None, episode_timeout_s: float
) -> EpisodeGroundTruth:
    """One episode: the agent sees only obs, reward paid, done flags and visible info."""
    start = time.perf_counter()
    obs, info = env.reset(seed=seed)
    agent.reset(seed)
    done = False
    while not done:
        action = agent.act(obs)
        try:
            obs, reward, terminated, truncated, info = env.step(action)
        except ValueError as e:  # InvalidActionError and friends
            raise AgentFailure(f"invalid action: {e}") from None
        done = terminated or truncated
        agent.observe(float(reward), bool(terminated), bool(truncated), info)
        if time.perf_counter() - start > episode_timeout_s:
            raise AgentFailure(f"episode exceeded {episode_timeout_s:g}s")
    truth: EpisodeGroundTruth = env.get_wrapper_attr("ground_truth")
    return truth


def run_job(
    job: Job,
    track: Track,
    results_dir: Path,
    progress: Callable[[int], None] | None = None,
) -> Path:
    """Play every episode of ``track`` not yet recorded for ``job``; return the file.

    Every episode is reset with its own seed (:meth:`Track.episode_seed`), so episodes
    are independent: a resumed job plays exactly the episodes that are missing.
    """
    if job.interface not in track.interfaces:
        raise ValueError(
            f"track {track.name} allows interfaces {track.interfaces}; got {job.interface!r}"
        )
    env = gym.make(
        track.env_id,
        interface=job.interface,
        action_encoding=job.action_encoding,
        **track.env_kwargs,
    )
    header = {
        "entry": job.entry,
        "agent": job.agent,
        "weights_sha256": sha256_file(job.weights) if job.weights else None,
        "interface": job.interface,
        "action_encoding": job.action_encoding,
        "track": track.name,
        "track_sha256": track.sha256,
    }
    writer = ResultWriter(result_path(results_dir, track, job.entry), header)
    agent: AgentProcess | None = None
    try:
        for seed in track.seeds:
            for index in range(track.episodes_per_seed):
                if (seed, index) in writer.done:
                    continue
                if agent is None or not agent.alive:
                    agent = _start_agent(job, env, track)
                start = time.perf_counter()
                try:
                    truth = play_episode(
                        env, agent, track.episode_seed(seed, index), track.episode_timeout_s
                    )
                    record = episode_record(
                        track, truth, job.interface, seed, index, time.perf_counter() - start
                    )
                except AgentFailure as e:
                    record = failed_record(seed, index, str(e), time.perf_counter() - start)
                    agent.kill()
                writer.append(record)
                if progress is not None:
                    progress(1)
    finally:
        if agent is not None:
            agent.close()
        env.close()
    return writer.path


def _start_agent(job: Job, env: gym.Env[Any, Any], track: Track) -> AgentProcess:
    agent = AgentProcess(
        job.agent,
        env.observation_space,
        env.action_space,
        job.weights,
        job.agent_kwargs,
        timeout_s=track.step_timeout_s,
    )
    if (agent.interface, agent.action_encoding) != (job.interface, job.action_encoding):
        agent.close()
        raise ValueError(
            f"agent {job.agent} declares interface={agent.interface!r}, "
            f"action_encoding={agent.action_encoding!r}; the job asked for "
            f"{job.interface!r}, {job.action_encoding!r}"
        )
    return agent
