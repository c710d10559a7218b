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
from leaderboard.runner import locate_agent, play_episode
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


def _harnessed(env: gym.Env[Any, Any], proc: AgentProcess, seeds: list[int]) -> tuple[float, int]:
    t0 = time.perf_counter()
    decisions = 0
    for seed in seeds:
        truth = play_episode(env, proc, (seed, seed), 600.0)
        decisions += truth.decisions
        proc.end_episode()
    return time.perf_counter() - t0, decisions


def _compare(env_id: str, agent: str, seeds: list[int]) -> dict[str, float]:
    env = gym.make(env_id)
    local = build_agent(agent, env.observation_space, env.action_space)
    where = locate_agent(agent)  # what run shows the sandbox of it
    proc = AgentProcess(where.name, view=View(where.expose, cwd=where.cwd))
    proc.init(env.observation_space, env.action_space, None, {})
    rows = []
    for _ in range(ROUNDS):
        t_local, n_local = _in_process(env, local, seeds)
        t_harness, n_harness = _harnessed(env, proc, seeds)
        rows.append((t_local, n_local, t_harness, n_harness))
    proc.close()
    overhead = statistics.median((th / nh - tl / nl) for tl, nl, th, nh in rows)
    ratio = statistics.median((nh / th) / (nl / tl) for tl, nl, th, nh in rows)
    return {"overhead_s": overhead, "ratio": ratio, "decisions": rows[0][3]}


def test_cartpole_overhead_per_decision(benchmark: Any) -> None:
    """Per-decision overhead of the sandboxed harness vs a raw pipe round trip."""
    result = _compare("ACNOMDP-CartPole-v0", "examples.lean_agent:LeanAgent", list(range(20)))
    raw = raw_round_trip_s()
    result |= {"raw_round_trip_s": raw, "overhead_over_raw": result["overhead_s"] / raw}
    benchmark.extra_info.update(result, target=2.0)
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)
    print(
        f"\nCartPole: harness overhead {1e6 * result['overhead_s']:.1f} us/decision, raw "
        f"round trip {1e6 * raw:.1f} us: {result['overhead_over_raw']:.2f}x (target <= 2); "
        f"harness/in-process speed {result['ratio']:.3f}"
    )
    assert result["overhead_over_raw"] > 0


def test_pong_through_the_harness_vs_in_process(benchmark: Any) -> None:
    """A random Pong policy evaluated through the harness vs played in-process."""
    pytest.importorskip("ale_py")
    result = _compare("ACNOMDP-Pong-v0", "baselines.reference_agents:RandomAgent", [0])
    benchmark.extra_info.update(result, target=0.5)
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)
    print(
        f"\nPong: harness/in-process env steps/s {result['ratio']:.3f} (target >= 0.5), "
        f"overhead {1e6 * result['overhead_s']:.0f} us/decision"
    )
    assert result["ratio"] > 0


def _latency_by_contact(
    results: Path, entry: str, paced: bool, monkeypatch: pytest.MonkeyPatch
) -> dict[str, Any]:
    """A never-measuring LunarLander agent's per-step response latency, split by the
    hidden state it never saw (a leg on the ground or not, replayed in-process)."""
    import json
    from dataclasses import replace

    from leaderboard import runner
    from leaderboard.results import read_results
    from leaderboard.runner import Job, SeedPlan, run_job
    from leaderboard.tracks import load_track

    monkeypatch.setattr(runner, "PACING_GRID_S", DEFAULT_GRID_S if paced else None)
    track = replace(load_track("lunarlander-paper"), seeds=list(range(1, 31)), episodes_per_seed=1)
    job = Job(entry, f"{HOSTILE}:LatencyProbe", seeds=SeedPlan("public"))
    t0 = time.perf_counter()
    report = run_job(job, track, results)
    wall = time.perf_counter() - t0
    episodes = read_results(report.path, track).episodes
    logged = report.path.with_suffix(".log").read_text().splitlines()
    lines = [json.loads(x[len("LATENCY ") :]) for x in logged if x.startswith("LATENCY ")]
    contact: list[float] = []
    flight: list[float] = []
    for record, line in zip(episodes, lines, strict=True):
        assert record["status"] == "ok" and record["measurements"] == 0
        assert len(line["actions"]) == len(line["latency_us"]) == record["env_steps"]
        env = gym.make(track.env_id, interface="measure", **track.env_kwargs)
        env.reset(seed=record["reset_seed"])
        lander = env.unwrapped
        for action, latency in zip(line["actions"], line["latency_us"], strict=True):
            env.step(action)
            legs = lander.legs  # type: ignore[attr-defined]
            (contact if any(leg.ground_contact for leg in legs) else flight).append(latency)
        env.close()
    gap = statistics.median(contact) - statistics.median(flight)
    from scipy.stats import mannwhitneyu

    return {
        "gap_us": gap,
        "p": float(mannwhitneyu(contact, flight).pvalue),
        "contact": len(contact),
        "flight": len(flight),
        "wall_s": wall,
        "median_us": statistics.median(contact + flight),
    }


def test_latency_reveals_no_ground_contact(
    benchmark: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """LunarLander: the median response latency on steps with a leg on the ground minus
    that in flight, seen by an agent that never measures -- unpaced (the leak) and paced
    (the harness's default: every decision answered a fixed quantum after the reply)."""
    pytest.importorskip("Box2D")
    unpaced = _latency_by_contact(tmp_path, "unpaced", False, monkeypatch)
    paced = _latency_by_contact(tmp_path, "paced", True, monkeypatch)
    benchmark.extra_info.update(unpaced=unpaced, paced=paced)
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)
    print(
        f"\nLunarLander latency gap contact - flight: unpaced {unpaced['gap_us']:+.1f} us "
        f"(p = {unpaced['p']:.1e}) "
        f"(median {unpaced['median_us']:.0f} us, {unpaced['contact']} contact / "
        f"{unpaced['flight']} flight steps), paced {paced['gap_us']:+.1f} us (p = "
        f"{paced['p']:.1e}, median "
        f"{paced['median_us']:.0f} us); evaluation wall time paced/unpaced "
        f"{paced['wall_s'] / unpaced['wall_s']:.2f}"
    )
    assert unpaced["contact"] > 50 and unpaced["flight"] > 50
    assert abs(paced["gap_us"]) < max(3.0, abs(unpaced["gap_us"]) / 4)
