"""Speed of the vector AC-NOMDP envs and of ALE under the wrappers, against the raw envs.

    pytest tests/benchmarks/test_vector_speed.py --benchmark-enable --benchmark-only -s

Every case alternates raw and AC-NOMDP runs over the same pre-drawn actions for
``ROUNDS`` rounds and reports the median of the per-round ratios of env steps/s
(AC-NOMDP / raw) in ``extra_info`` and on stdout, then asserts its target.
Timings on a shared 2-core machine are noisy: rerun before concluding.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import acnomdp_envs  # noqa: F401
from acnomdp_envs.vector import ATARI_VECTOR_PROTOCOL, ACNOMDPVectorWrapper
from benchmarks.timing import Run, median_ratio, report, single_loop

ROUNDS = 7


def _vector_loop(
    envs: Any, actions: list[Any], env_steps: Callable[[Any], int], steady: bool = False
) -> Run:
    """Step a vector env through ``actions`` (autoreset inside); returns env steps.

    ``steady``: reset (seeded) once, here, not at the start of every run; each run steps
    on from where the last stopped. A seeded reset of 8 ALE games takes 400-480 ms (an
    unseeded one ~16 ms) and would weigh on both sides of the ratio alike.
    """
    if steady:
        envs.reset(seed=0)

    def run() -> int:
        if not steady:
            envs.reset(seed=0)
        step = envs.step
        total = 0
        for a in actions:
            *_, info = step(a)
            total += env_steps(info)
        return total

    return run


# --------------------------------------------------------------------- CartPole
CARTPOLE_ENVS = 64
CARTPOLE_STEPS = 1500
CARTPOLE_ROUNDS = 15  # short, many rounds: other users' load comes in bursts


def _cartpole_actions(n_actions: int, seed: int) -> list[Any]:
    rng = np.random.default_rng(seed)
    return list(rng.integers(0, n_actions, (CARTPOLE_STEPS, CARTPOLE_ENVS)))


def test_cartpole_vector_vs_raw_cartpole_vector_env(benchmark: Any) -> None:
    """make_vec ACNOMDP-CartPole-v0 (64 envs, measure) over raw CartPoleVectorEnv (64)."""
    raw_env = gym.make_vec(
        "CartPole-v1", num_envs=CARTPOLE_ENVS, vectorization_mode="vector_entry_point"
    )
    envs = gym.make_vec("ACNOMDP-CartPole-v0", num_envs=CARTPOLE_ENVS)
    # Both count num_envs per vector step (a NEXT_STEP reset row counts in both), so the
    # loops do the same bookkeeping; the measure interface takes one env step a decision.
    raw = _vector_loop(raw_env, _cartpole_actions(2, 0), lambda info: CARTPOLE_ENVS)
    wrapped = _vector_loop(envs, _cartpole_actions(4, 1), lambda info: CARTPOLE_ENVS)
    result = median_ratio(raw, wrapped, rounds=CARTPOLE_ROUNDS)
    # The layer alone: the same wrapper over the raw CartPoleVectorEnv (measure, no limit).
    layer_only = ACNOMDPVectorWrapper(
        gym.make_vec(
            "CartPole-v1", num_envs=CARTPOLE_ENVS, vectorization_mode="vector_entry_point"
        ),
        cost=1.1,
    )
    layer = median_ratio(
        raw,
        _vector_loop(layer_only, _cartpole_actions(4, 1), lambda info: CARTPOLE_ENVS),
        rounds=CARTPOLE_ROUNDS,
    )
    result["layer_over_raw_ratio"] = layer["ratio"]
    report(benchmark, "CartPole vector 64 envs (measure)", result, 0.95)
    print(f"  generic layer over the raw CartPoleVectorEnv: ratio {layer['ratio']:.3f}")
    benchmark.pedantic(wrapped, rounds=1, iterations=1)
    assert result["ratio"] >= 0.95


def test_cartpole_vector_with_sensors_vs_raw(benchmark: Any) -> None:
    """make_vec ACNOMDP-CartPole-v0 with two sensors (cartpole-sensors': exact, and a cheap
    Gaussian one of the velocities), 64 envs, measure, over raw CartPoleVectorEnv (64).

    No target: the batched sensor layer builds the observation per sensor and draws each
    noisy reading from its sensor's stream, pre-drawn in blocks (0.34 of raw, from 0.25
    before the blocks, against 0.96 for the layer without sensors; medians of 72 rounds
    on a loaded 2-core machine). The floor catches a regression of more than 3x.
    """
    from acnomdp_envs.rules.sensors import Gaussian, Sensor

    sensors = [
        Sensor("exact", 2.0),
        Sensor("noisy", 1.1, Gaussian([0.0, 0.1, 0.0, 0.1]), features=(1, 3)),
    ]
    raw_env = gym.make_vec(
        "CartPole-v1", num_envs=CARTPOLE_ENVS, vectorization_mode="vector_entry_point"
    )
    envs = gym.make_vec("ACNOMDP-CartPole-v0", num_envs=CARTPOLE_ENVS, sensors=sensors)
    raw = _vector_loop(raw_env, _cartpole_actions(2, 0), lambda info: CARTPOLE_ENVS)
    wrapped = _vector_loop(envs, _cartpole_actions(6, 1), lambda info: CARTPOLE_ENVS)
    result = median_ratio(raw, wrapped, rounds=5)
    report(benchmark, "CartPole vector 64 envs (measure, two sensors)", result, 0.0)
    benchmark.pedantic(wrapped, rounds=1, iterations=1)
    assert result["ratio"] >= 0.1


def test_cartpole_vector_macro_env_steps(benchmark: Any) -> None:
    """Macro interface, random k in 1..3 per sub-env: env steps/s over the raw env (no target)."""
    raw_env = gym.make_vec(
        "CartPole-v1", num_envs=CARTPOLE_ENVS, vectorization_mode="vector_entry_point"
    )
    envs = gym.make_vec("ACNOMDP-CartPole-v0", num_envs=CARTPOLE_ENVS, interface="macro")
    raw = _vector_loop(raw_env, _cartpole_actions(2, 0), lambda info: CARTPOLE_ENVS)
    wrapped = _vector_loop(envs, _cartpole_actions(6, 1), lambda info: int(info["env_steps"].sum()))
    result = median_ratio(raw, wrapped, rounds=5)
    report(benchmark, "CartPole vector 64 envs (macro, random k)", result, 0.0)
    benchmark.pedantic(wrapped, rounds=1, iterations=1)
    assert result["wrapped_steps_per_s"] > 0


# ------------------------------------------------------------------------- Pong
PONG_STEPS = 1500


def _register_ale() -> None:
    ale_py = pytest.importorskip("ale_py")
    gym.register_envs(ale_py)


def test_pong_single_measure_vs_raw(benchmark: Any) -> None:
    """ACNOMDP-Pong-v0 (measure, random measure bits) over raw ALE/Pong-v5."""
    _register_ale()
    rng = np.random.default_rng(0)
    raw = single_loop(gym.make("ALE/Pong-v5"), rng.integers(0, 6, PONG_STEPS).tolist(), steady=True)
    env = gym.make("ACNOMDP-Pong-v0")
    wrapped = single_loop(env, rng.integers(0, 12, PONG_STEPS).tolist(), steady=True)
    result = median_ratio(raw, wrapped)
    report(benchmark, "Pong single env (measure)", result, 0.97)
    benchmark.pedantic(wrapped, rounds=1, iterations=1)
    assert result["ratio"] >= 0.97


def test_pong_single_macro_k3_vs_raw(benchmark: Any) -> None:
    """ACNOMDP-Pong-v0 macro, k = 3 always: env steps/s over raw ALE/Pong-v5 steps/s."""
    _register_ale()
    rng = np.random.default_rng(0)
    raw = single_loop(gym.make("ALE/Pong-v5"), rng.integers(0, 6, PONG_STEPS).tolist(), steady=True)
    env = gym.make("ACNOMDP-Pong-v0", interface="macro")
    controls = rng.integers(0, 6, PONG_STEPS // 3)
    # a = control + n * (k - 1)
    wrapped = single_loop(env, (controls + 6 * 2).tolist(), steady=True)
    result = median_ratio(raw, wrapped)
    report(benchmark, "Pong single env (macro, k=3)", result, 1.0)
    benchmark.pedantic(wrapped, rounds=1, iterations=1)
    assert result["ratio"] >= 1.0


# ---------------------------------------------------------------- vector Atari
ATARI_ENVS = 8
ATARI_STEPS = 150
ATARI_ROUNDS = 11


def test_atari_vector_vs_raw_atari_vector_env(benchmark: Any) -> None:
    """make_vec ACNOMDP-Pong-v0 (8 envs, measure) over raw AtariVectorEnv (8), same protocol."""
    _register_ale()
    from ale_py.vector_env import AtariVectorEnv

    protocol = {
        **ATARI_VECTOR_PROTOCOL,
        "frameskip": 4,
        "repeat_action_probability": 0.25,
        "full_action_space": False,
        "max_num_frames_per_episode": 108_000,
    }
    raw_env = AtariVectorEnv("pong", ATARI_ENVS, **protocol)
    envs = gym.make_vec("ACNOMDP-Pong-v0", num_envs=ATARI_ENVS)
    rng = np.random.default_rng(0)
    raw = _vector_loop(
        raw_env,
        list(rng.integers(0, 6, (ATARI_STEPS, ATARI_ENVS))),
        lambda info: ATARI_ENVS,
        steady=True,
    )
    wrapped = _vector_loop(
        envs,
        list(rng.integers(0, 12, (ATARI_STEPS, ATARI_ENVS))),
        lambda info: ATARI_ENVS,
        steady=True,
    )
    result = median_ratio(raw, wrapped, rounds=ATARI_ROUNDS)
    report(benchmark, "Atari vector 8 envs (measure)", result, 0.90)
    benchmark.pedantic(wrapped, rounds=1, iterations=1)
    assert result["ratio"] >= 0.90


@pytest.mark.parametrize("env_id", ["ACNOMDP-CartPole-v0", "ACNOMDP-Pong-v0"])
def test_unmeasured_steps_cost_no_more_than_measured_ones(benchmark: Any, env_id: str) -> None:
    """Vector env, measure interface: every sub-env unmeasured vs every one measured."""
    if "Pong" in env_id:
        _register_ale()
    n, steps = (CARTPOLE_ENVS, 2000) if "CartPole" in env_id else (ATARI_ENVS, 120)
    envs = gym.make_vec(env_id, num_envs=n)
    controls = np.random.default_rng(0).integers(0, 2, (steps, n))
    half = int(envs.single_action_space.n) // 2  # type: ignore[attr-defined]
    steady = "Pong" in env_id  # see _vector_loop
    unmeasured = _vector_loop(envs, list(controls), lambda info: n, steady=steady)
    measured = _vector_loop(envs, list(controls + half), lambda info: n, steady=steady)
    result = median_ratio(measured, unmeasured, rounds=ATARI_ROUNDS)
    benchmark.extra_info.update(result)
    print(
        f"\n{env_id} vector: all measured {result['raw_steps_per_s']:,.0f} steps/s, all "
        f"unmeasured {result['wrapped_steps_per_s']:,.0f} steps/s, ratio {result['ratio']:.3f}, "
        f"best-of {result['best_of_ratio']:.3f}"
    )
    benchmark.pedantic(unmeasured, rounds=1, iterations=1)
    # Never dearer (tests/test_vector.py checks that nothing is copied at all): the
    # median of the interleaved rounds' ratios is the stable figure, not the best-of.
    assert result["ratio"] >= 0.97


@pytest.mark.parametrize("interface", ["measure", "macro"])
def test_vector_memory_is_flat(benchmark: Any, interface: str) -> None:
    """1M CartPole env steps (64 envs): the resident set stays where it was early on."""
    envs = gym.make_vec("ACNOMDP-CartPole-v0", num_envs=CARTPOLE_ENVS, interface=interface)
    envs.reset(seed=0)
    n_actions = int(envs.single_action_space.n)  # type: ignore[attr-defined]
    actions = list(np.random.default_rng(0).integers(0, n_actions, (512, CARTPOLE_ENVS)))

    def rss_mib() -> float:  # the current resident set (Linux), not the peak
        try:
            with open("/proc/self/statm") as f:
                return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
        except OSError:
            pytest.skip("needs /proc/self/statm")

    env_steps, checkpoints = 0, []
    t0 = time.perf_counter()
    while env_steps < 1_000_000:
        for a in actions:
            *_, info = envs.step(a)
            env_steps += int(info["env_steps"].sum())
        checkpoints.append(rss_mib())
    elapsed = time.perf_counter() - t0
    early, late = checkpoints[len(checkpoints) // 4], checkpoints[-1]
    benchmark.extra_info.update(rss_early_mib=early, rss_end_mib=late, env_steps=env_steps)
    print(
        f"\n{interface}: {env_steps:,} env steps in {elapsed:.1f}s, RSS "
        f"{early:.1f} MiB at 25% -> {late:.1f} MiB at the end (max {max(checkpoints):.1f})"
    )
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)
    assert late - early < 2.0
