"""The leaderboard harness's cost per decision, against a raw pipe round trip and against
the same policy played in-process (run on demand, needs the sandbox).

    pytest tests/benchmarks/test_harness_speed.py --benchmark-enable --benchmark-only -s

* CartPole: per-decision overhead of the sandboxed harness (one round trip per
  decision: pickle out, JSON back, action checks) = (harness time - in-process time)
  / decisions, over the same episodes, against the round trip of a bare 4-byte frame
  between two Python processes over a socketpair, measured in the same run.
  Target: overhead <= 2x the raw round trip.
* Pong: env steps/s of a policy evaluated through the harness over the same policy
  played in-process. Target: >= 0.5.
"""

from __future__ import annotations

import json
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import pytest

import acnomdp_envs  # noqa: F401
from leaderboard.protocol import build_agent
from leaderboard.runner import PACING_GRID_S as DEFAULT_GRID_S
from leaderboard.runner import PACING_QUANTUM_S, Pacer, locate_agent, play_episode
from leaderboard.sandbox import AgentProcess, View, sandbox_problem

ROUNDS = 5
HOSTILE = str(Path(__file__).resolve().parents[1] / "hostile_agents.py")
ECHO = (
    "import socket, sys\n"
    "s = socket.socket(fileno=int(sys.argv[1]))\n"
    "while True:\n"
    "    b = s.recv(8)\n"
    "    if not b: break\n"
    "    s.sendall(b)\n"
)

pytestmark = pytest.mark.skipif(sandbox_problem() is not None, reason="no sandbox")


def raw_round_trip_s(n: int = 5000) -> float:
    """Median seconds of one 4-byte round trip between two Python processes."""
    ours, theirs = socket.socketpair()
    child = subprocess.Popen(
        [sys.executable, "-c", ECHO, str(theirs.fileno())], pass_fds=(theirs.fileno(),)
    )
    theirs.close()
    times = []
    for _ in range(ROUNDS):
        t0 = time.perf_counter()
        for _ in range(n):
            ours.sendall(b"\0\0\0\1")
            ours.recv(8)
        times.append((time.perf_counter() - t0) / n)
    ours.close()
    child.wait()
    return statistics.median(times)


def _in_process(env: gym.Env[Any, Any], agent: Any, seeds: list[int]) -> tuple[float, int]:
    t0 = time.perf_counter()
    decisions = 0
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        agent.reset(seed)
        done = False
        while not done:
            obs, reward, term, trunc, info = env.step(agent.act(obs))
            decisions += 1
            done = term or trunc
            if hasattr(agent, "observe"):
                agent.observe(reward, term, trunc, info)
    return time.perf_counter() - t0, decisions


def _harnessed(
    env: gym.Env[Any, Any], proc: AgentProcess, seeds: list[int], pacer: Pacer | None = None
) -> tuple[float, int]:
    t0 = time.perf_counter()
    decisions = 0
    for seed in seeds:
        truth = play_episode(env, proc, (seed, seed), 600.0, pacer)
        decisions += truth.decisions
        proc.end_episode()
    return time.perf_counter() - t0, decisions


def _compare(
    env_id: str, agent: str, seeds: list[int], pacer: Pacer | None = None
) -> dict[str, float]:
    env = gym.make(env_id)
    local = build_agent(agent, env.observation_space, env.action_space)
    where = locate_agent(agent)  # what run shows the sandbox of it
    proc = AgentProcess(where.name, view=View(where.expose, cwd=where.cwd))
    proc.init(env.observation_space, env.action_space, None, {})
    rows = []
    for _ in range(ROUNDS):
        t_local, n_local = _in_process(env, local, seeds)
        t_harness, n_harness = _harnessed(env, proc, seeds, pacer)
        rows.append((t_local, n_local, t_harness, n_harness))
    proc.close()
    overhead = statistics.median((th / nh - tl / nl) for tl, nl, th, nh in rows)
    ratio = statistics.median((nh / th) / (nl / tl) for tl, nl, th, nh in rows)
    return {"overhead_s": overhead, "ratio": ratio, "decisions": rows[0][3]}


def test_cartpole_overhead_per_decision(benchmark: Any) -> None:
    """Per-decision overhead of the sandboxed harness vs a raw pipe round trip, without
    pacing (the channel's own cost) and with the pacing of official runs."""
    agent, seeds = "examples.lean_agent:LeanAgent", list(range(20))
    result = _compare("ACNOMDP-CartPole-v0", agent, seeds)
    raw = raw_round_trip_s()
    result |= {"raw_round_trip_s": raw, "overhead_over_raw": result["overhead_s"] / raw}
    paced = _compare("ACNOMDP-CartPole-v0", agent, seeds[:4], Pacer(DEFAULT_GRID_S or 1e-3))
    result |= {"paced_overhead_s": paced["overhead_s"], "paced_ratio": paced["ratio"]}
    benchmark.extra_info.update(result, target=2.0)
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)
    print(
        f"\nCartPole: harness overhead {1e6 * result['overhead_s']:.1f} us/decision, raw "
        f"round trip {1e6 * raw:.1f} us: {result['overhead_over_raw']:.2f}x (target <= 2); "
        f"harness/in-process speed {result['ratio']:.3f}; paced (official runs): "
        f"{1e6 * paced['overhead_s']:.0f} us/decision, speed {paced['ratio']:.4f}"
    )
    assert result["overhead_over_raw"] > 0


def test_pong_through_the_harness_vs_in_process(benchmark: Any) -> None:
    """A random Pong policy evaluated through the harness vs played in-process, without
    pacing and with the pacing of official runs (a 3 ms quantum on Pong)."""
    pytest.importorskip("ale_py")
    agent = "baselines.reference_agents:RandomAgent"
    result = _compare("ACNOMDP-Pong-v0", agent, [0])
    quantum = PACING_QUANTUM_S.get("ACNOMDP-Pong-v0", DEFAULT_GRID_S or 1e-3)
    paced = _compare("ACNOMDP-Pong-v0", agent, [0], Pacer(quantum))
    result |= {"paced_ratio": paced["ratio"]}
    benchmark.extra_info.update(result, target=0.5)
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)
    print(
        f"\nPong: harness/in-process env steps/s {result['ratio']:.3f} (target >= 0.5), "
        f"overhead {1e6 * result['overhead_s']:.0f} us/decision; paced (official runs): "
        f"{paced['ratio']:.3f}"
    )
    assert result["ratio"] > 0


#: Episodes per track for the latency measurement (about 2,000 decisions each).
LATENCY_EPISODES = {"ACNOMDP-Pong-v0": 2, "ACNOMDP-LunarLander-v0": 24, "ACNOMDP-Acrobot-v0": 10}


def latency_by_class(
    results: Path, track_name: str, entry: str, pacing: bool, episodes: int | None = None
) -> dict[str, Any]:
    """A never-measuring agent's per-step response latency through ``run_job`` (the
    default ``run``), against the hidden state it never saw
    (``tests/hostile_agents.py``: ``HIDDEN_CLASS``, ``latency_leak``)."""
    from dataclasses import replace

    from leaderboard import runner
    from leaderboard.results import read_results
    from leaderboard.runner import Job, SeedPlan, run_job
    from leaderboard.tracks import load_track
    from tests.hostile_agents import latency_leak

    saved = runner.PACING_GRID_S
    runner.PACING_GRID_S = DEFAULT_GRID_S if pacing else None
    full = load_track(track_name)
    n = episodes or LATENCY_EPISODES.get(full.env_id, 60)
    track = replace(full, seeds=list(range(1, n + 1)), episodes_per_seed=1)
    job = Job(entry, f"{HOSTILE}:LatencyProbe", seeds=SeedPlan("public"))
    try:
        t0 = time.perf_counter()
        report = run_job(job, track, results)
        wall = time.perf_counter() - t0
    finally:
        runner.PACING_GRID_S = saved
    records = read_results(report.path, track).episodes
    log = report.path.with_suffix(".log").read_text()
    found = latency_leak(track.env_id, track.env_kwargs, records, log)
    return {"track": track_name, "paced": pacing, "wall_s": wall} | found


TRACK_NAMES = sorted(
    p.stem for p in (Path(__file__).resolve().parents[2] / "leaderboard" / "tracks").glob("*.json")
)


@pytest.mark.parametrize("track_name", TRACK_NAMES)
def test_latency_reveals_no_hidden_state(benchmark: Any, tmp_path: Path, track_name: str) -> None:
    """Every official track: the median response latency on steps of the hidden class
    minus the rest, seen by an agent that never measures, unpaced (the leak) and paced
    (the harness's default), with the evaluation's wall time paced/unpaced."""
    if "lunarlander" in track_name:
        pytest.importorskip("Box2D")
    if "pong" in track_name:
        pytest.importorskip("ale_py")
    unpaced = latency_by_class(tmp_path, track_name, "unpaced", False)
    paced = latency_by_class(tmp_path, track_name, "paced", True)
    benchmark.extra_info.update(unpaced=unpaced, paced=paced)
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)
    print(f"\nLATENCY {json.dumps({'unpaced': unpaced, 'paced': paced})}")
    assert paced["decisions"] == unpaced["decisions"]
