"""Recompute the default measurement costs by the paper's heuristic.

The paper (Discussion) suggests starting from "the mean of the extrinsic reward
collected over multiple random walks in the environment". For every registered task
this script runs seeded uniform-random rollouts of the base env under the task's
protocol (base kwargs and env-step time limit) and records the mean per-step extrinsic
reward, rounded to 3 significant figures, as the task's derived default cost.
Tasks whose cost comes from the paper are measured too, so the table shows how far the
paper's hand-tuned values sit from the heuristic.

Results are written to ``acnomdp_envs/derived_costs.json`` after every task, so a
killed run resumes where it stopped (``--force`` recomputes everything).

Usage::

    python scripts/derive_costs.py                 # all tasks, resumable
    python scripts/derive_costs.py CartPole Pong   # some tasks
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym

from acnomdp_envs.defaults import ATARI_TASKS, CLASSIC_TASKS, TaskDefaults

OUT = Path(__file__).resolve().parents[1] / "acnomdp_envs" / "derived_costs.json"


def round_sig(x: float, digits: int = 3) -> float:
    """``x`` rounded to ``digits`` significant figures (0 stays 0)."""
    if x == 0 or not math.isfinite(x):
        return 0.0
    return round(x, digits - 1 - math.floor(math.log10(abs(x))))


def random_rollouts(task: TaskDefaults, episodes: int, max_steps: int, seed: int) -> dict[str, Any]:
    """Mean per-step extrinsic reward of ``episodes`` uniform-random episodes."""
    if task.extra == "atari":
        import ale_py

        gym.register_envs(ale_py)
    env = gym.make(task.base_id, **task.base_kwargs)
    env.action_space.seed(seed)
    limit = min(task.time_limit or max_steps, max_steps)
    total_reward, total_steps = 0.0, 0
    for ep in range(episodes):
        env.reset(seed=seed + ep)
        for _ in range(limit):
            _, r, term, trunc, _ = env.step(env.action_space.sample())
            total_reward += float(r)
            total_steps += 1
            if term or trunc:
                break
    env.close()
    mean = total_reward / total_steps
    return {
        "mean_reward_per_step": mean,
        "cost": round_sig(mean),
        "episodes": episodes,
        "env_steps": total_steps,
        "max_steps_per_episode": limit,
        "seed": seed,
    }


def _load() -> dict[str, Any]:
    if OUT.is_file():
        data: dict[str, Any] = json.loads(OUT.read_text())
        return data
    return {"protocol": {}, "tasks": {}}


def _save(data: dict[str, Any]) -> None:
    tmp = OUT.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    with open(tmp, "rb+") as fh:
        os.fsync(fh.fileno())
    tmp.replace(OUT)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("names", nargs="*", help="task names (default: all)")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--max-steps", type=int, default=4500, help="env steps per episode cap")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--force", action="store_true", help="recompute finished tasks")
    args = parser.parse_args(argv)

    tasks = {t.name: t for t in CLASSIC_TASKS + ATARI_TASKS}
    unknown = [n for n in args.names if n not in tasks]
    if unknown:
        parser.error(f"unknown task names {unknown}; choose from {sorted(tasks)}")
    names = args.names or list(tasks)
    data = _load()
    data["protocol"] = {
        "policy": "uniform random, seeded; episodes, cap and seed are per task",
        "cost": "mean per-step extrinsic reward, 3 significant figures",
    }
    for i, name in enumerate(names, 1):
        if name in data["tasks"] and not args.force:
            continue
        t0 = time.perf_counter()
        row = random_rollouts(tasks[name], args.episodes, args.max_steps, args.seed)
        data["tasks"][name] = row
        _save(data)
        paper = tasks[name].cost
        note = f" (paper {paper})" if paper is not None else ""
        print(
            f"[{i}/{len(names)}] {name:20s} mean r/step {row['mean_reward_per_step']:+.5f}"
            f" -> c={row['cost']}{note}  [{row['env_steps']} steps,"
            f" {time.perf_counter() - t0:.1f}s]",
            flush=True,
        )
    print(f"table in {OUT}", file=sys.stderr)


if __name__ == "__main__":
    main()
