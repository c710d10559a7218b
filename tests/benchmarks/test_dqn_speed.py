"""Training speed of our double-DQN core against Stable-Baselines3 DQN (run on demand).

    pytest tests/benchmarks/test_dqn_speed.py --benchmark-enable --benchmark-only -s

Both train on ACNOMDP-CartPole-v0 (measure interface, flat ``Discrete(4)``) with the same
settings: MLP [128], Adam 1e-3, batch 64, one gradient step per env step, buffer 10k,
3-step returns, target sync every 100 updates, 1,000 env steps of warm-up, one torch
thread each. Ours is double DQN with prioritized replay on, or off (uniform); SB3's DQN
is plain DQN with uniform replay (it has no PER). Rounds alternate (ours PER, ours
uniform, SB3) in one process; the median ratio of env steps/s is reported. SB3 also
clips gradients (norm 10) and uses the Huber loss; ours is the paper's MSE.
"""

from __future__ import annotations

import dataclasses
import statistics
import tempfile
import time
from typing import Any

import gymnasium as gym
import pytest

torch = pytest.importorskip("torch")
sb3 = pytest.importorskip("stable_baselines3")

import acnomdp_envs  # noqa: E402, F401
from baselines.configs import get_config  # noqa: E402
from baselines.train import Trainer  # noqa: E402

ROUNDS = 3
STEPS = 6_000
WARMUP = 1_000


def _ours(prioritized: bool) -> float:
    run, dqn = get_config("ACNOMDP-CartPole-v0", "osmboa")
    run = dataclasses.replace(
        run,
        total_env_steps=STEPS,
        eval_episodes=0,
        progress=False,
        out_dir=tempfile.mkdtemp(),
        checkpoint_interval=10**9,
    )
    dqn = dataclasses.replace(
        dqn, learning_starts=WARMUP, eps_decay_steps=STEPS // 2, prioritized=prioritized
    )
    summary = Trainer(run, dqn).train()
    return float(summary["env_steps"]) / float(summary["train_seconds"])


def _sb3() -> float:
    env = gym.make("ACNOMDP-CartPole-v0")
    model = sb3.DQN(
        "MlpPolicy",
        env,
        learning_rate=1e-3,
        buffer_size=10_000,
        learning_starts=WARMUP,
        batch_size=64,
        train_freq=1,
        gradient_steps=1,
        target_update_interval=100,
        n_steps=3,
        exploration_fraction=0.5,
        exploration_final_eps=0.01,
        policy_kwargs={"net_arch": [128]},
        device="cpu",
        seed=0,
        verbose=0,
    )
    t0 = time.perf_counter()
    model.learn(total_timesteps=STEPS)
    return STEPS / (time.perf_counter() - t0)


def test_dqn_core_vs_sb3(benchmark: Any) -> None:
    """Env steps/s of our core (PER on / off) over SB3 DQN, same run, one thread."""
    torch.set_num_threads(1)
    rates: dict[str, list[float]] = {"per": [], "uniform": [], "sb3": []}
    for _ in range(ROUNDS):
        rates["per"].append(_ours(True))
        rates["uniform"].append(_ours(False))
        rates["sb3"].append(_sb3())
    ratio_per = statistics.median(p / s for p, s in zip(rates["per"], rates["sb3"], strict=True))
    ratio_uni = statistics.median(
        u / s for u, s in zip(rates["uniform"], rates["sb3"], strict=True)
    )
    result = {f"{k}_steps_per_s": statistics.median(v) for k, v in rates.items()}
    result.update(ratio_per=ratio_per, ratio_uniform=ratio_uni)
    benchmark.extra_info.update(result, target_per=1.0, target_uniform=1.5)
    benchmark.pedantic(lambda: _ours(True), rounds=1, iterations=1)
    print(
        f"\nDQN on ACNOMDP-CartPole-v0: ours PER {result['per_steps_per_s']:,.0f}, ours uniform "
        f"{result['uniform_steps_per_s']:,.0f}, SB3 {result['sb3_steps_per_s']:,.0f} env steps/s;"
        f" ratio PER {ratio_per:.2f} (target >= 1.0), uniform {ratio_uni:.2f} (target >= 1.5)"
    )
    assert ratio_per > 0 and ratio_uni > 0
