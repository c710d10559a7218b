"""Multi-agent wrapper speed against the raw PettingZoo env, in the same run (on demand).

    pytest tests/benchmarks/test_multiagent_speed.py --benchmark-enable --benchmark-only -s

Each case alternates raw and wrapped runs over the same pre-drawn actions for several
rounds and reports medians of env steps/s and of the per-round ratio (wrapped / raw).
"raw" is what a PettingZoo user builds: ``pettingzoo.make("parallel", "atari/pong_v3")``
and ``pettingzoo.make("parallel", "butterfly/pistonball_v6")``. The wrapped Pong sits on
PettingZoo's ``ParallelAtariEnv`` directly (no AEC round trip), so for Pong the wrapper's
own cost is also reported against that base ("vs its base").
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import pytest

pettingzoo = pytest.importorskip("pettingzoo")

from acnomdp_envs.multiagent import pistonball_v0, pong_v0  # noqa: E402
from acnomdp_envs.multiagent.tasks import TASKS, _ale_rom_folder, make_base  # noqa: E402


def _actions(env: Any, steps: int, seed: int) -> list[dict[str, Any]]:
    """Pre-drawn action dicts for every possible agent (samples of its action space)."""
    for i, agent in enumerate(env.possible_agents):
        env.action_space(agent).seed(seed + i)
    return [{a: env.action_space(a).sample() for a in env.possible_agents} for _ in range(steps)]


def _loop(env: Any, actions: list[dict[str, Any]], env_steps: bool = False) -> Callable[[], int]:
    """A closure stepping ``env`` through ``actions``; returns the env steps taken.

    One call is one env step, except for the macro wrapper (``env_steps=True``), whose
    env steps are read from its ground truth at each episode end.
    """
    first = env.possible_agents[0]

    def run() -> int:
        env.reset(seed=0)
        step, reset = env.step, env.reset
        n = 0
        for act in actions:
            live = env.agents
            step(act if len(live) == len(act) else {a: act[a] for a in live})
            if not env.agents:
                n += env.ground_truth[first].env_steps if env_steps else 0
                reset()
        if env_steps:
            return n + env.ground_truth[first].env_steps
        return len(actions)

    return run


def _median_rates(runs: dict[str, Callable[[], int]], rounds: int) -> dict[str, float]:
    rates: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(rounds):
        for name, run in runs.items():
            t0 = time.perf_counter()
            n = run()
            rates[name].append(n / (time.perf_counter() - t0))
    out = {f"{name}_steps_per_s": statistics.median(r) for name, r in rates.items()}
    for name in runs:
        if name != "raw":
            ratios = [w / r for w, r in zip(rates[name], rates["raw"], strict=True)]
            out[f"{name}_ratio"] = statistics.median(ratios)
    return out


def _report(label: str, result: dict[str, float], benchmark: Any, target: float) -> None:
    benchmark.extra_info.update(result, target=target)
    parts = [f"{k} {v:,.3f}" if "ratio" in k else f"{k} {v:,.0f}" for k, v in result.items()]
    print(f"\n{label}: " + ", ".join(parts) + f" (target >= {target})")


def test_parallel_pong_wrapped_vs_raw(benchmark: Any) -> None:
    """Wrapped Parallel Pong (measure and macro) against pettingzoo.make's Parallel Pong."""
    steps, rounds, target = 3000, 7, 0.90
    base_env = make_base(TASKS["pong_v0"], "parallel")  # the wrapper's own base
    pz_env = pettingzoo.make("parallel", "atari/pong_v3", auto_rom_install_path=_ale_rom_folder())
    measure = pong_v0.parallel_env(cost=0.001)
    macro = pong_v0.parallel_env(cost=0.001, interface="macro")
    runs = {
        "raw": _loop(pz_env, _actions(pz_env, steps, 0)),
        "base": _loop(base_env, _actions(base_env, steps, 0)),
        "measure": _loop(measure, _actions(measure, steps, 0)),
        "macro": _loop(macro, _actions(macro, steps, 0), env_steps=True),
    }
    result = _median_rates(runs, rounds)
    result["measure_vs_base_ratio"] = result["measure_steps_per_s"] / result["base_steps_per_s"]
    _report("Parallel Pong", result, benchmark, target)
    benchmark.pedantic(runs["measure"], rounds=1, iterations=1)
    assert result["measure_ratio"] > 0


def test_parallel_pistonball_wrapped_vs_raw(benchmark: Any) -> None:
    """Wrapped Parallel pistonball (20 pistons) against pettingzoo.make's pistonball."""
    steps, rounds, target = 250, 5, 0.90
    raw_env = pettingzoo.make("parallel", "butterfly/pistonball_v6")
    measure = pistonball_v0.parallel_env()
    runs = {
        "raw": _loop(raw_env, _actions(raw_env, steps, 0)),
        "measure": _loop(measure, _actions(measure, steps, 0)),
    }
    result = _median_rates(runs, rounds)
    _report("Parallel pistonball", result, benchmark, target)
    benchmark.pedantic(runs["measure"], rounds=1, iterations=1)
    assert result["measure_ratio"] > 0
