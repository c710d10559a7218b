"""Solve tabular AC-NOMDP ids over a grid of settings and print the solver's figures.

Usage::

    python scripts/solve_tabular.py                      # every tabular id, its defaults
    python scripts/solve_tabular.py --task FrozenLake8x8 --cost 0.005 0.01 --horizon 2 4 6
    python scripts/solve_tabular.py --task CliffWalking --reward-mode defer reveal

One JSON line per setting is appended to ``--out`` (default
``runs/tabular/solve.jsonl``) as soon as it is solved; settings already in that file
are skipped (``--fresh`` starts over), so an interrupted grid resumes.
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import acnomdp_envs  # noqa: F401  (registers the ids)
from acnomdp_envs.tabular import TABULAR_TASKS, OracleAgent, reference_values

COLUMNS = (
    "task",
    "c",
    "model",
    "mode",
    "T",
    "H",
    "lower",
    "upper",
    "gap%",
    "rate",
    "goal",
    "macro",
    "m.rate",
    "always",
    "clairv.",
    "solve_s",
)


def row(task: str, ref: dict[str, Any]) -> list[str]:
    m, mac = ref["measure"], ref["macro"]
    return [
        task,
        f"{ref['cost']:g}",
        ref["cost_model"],
        ref["reward_mode"],
        str(ref["time_limit"]),
        str(ref["horizon"]),
        f"{m['lower']:.4f}",
        f"{m['upper']:.4f}",
        f"{100 * m['gap']:.2f}",
        f"{m['measurement_rate']:.3f}",
        f"{m['goal_rate']:.3f}",
        f"{mac['value']:.4f}",
        f"{mac['measurement_rate']:.3f}",
        f"{ref['always_measure']['value']:.4f}",
        f"{ref['clairvoyant']['measure']:.4f}",
        f"{ref['total_solve_s']:.2f}",
    ]


def rollouts(
    env_id: str, kwargs: dict[str, Any], interface: str, horizon: int, episodes: int
) -> dict[str, float]:
    """The oracle's mean costed return over seeded episodes (seeds 0..episodes-1)."""
    env = gym.make(env_id, interface=interface, **kwargs)
    agent = OracleAgent(
        env.observation_space,
        env.action_space,
        env_id=env_id,
        env_kwargs=kwargs,
        interface=interface,
        horizon=horizon,
    )
    returns, measured, steps = [], 0, 0
    for seed in range(episodes):
        obs, info = env.reset(seed=seed)
        agent.reset(seed)
        done, total = False, 0.0
        while not done:
            obs, reward, term, trunc, info = env.step(agent.act(obs))
            agent.observe(reward, term, trunc, info)
            total += float(reward)
            done = term or trunc
        truth = env.get_wrapper_attr("ground_truth")
        measured, steps = measured + truth.measurements, steps + truth.env_steps
        returns.append(total)
    r = np.array(returns)
    return {
        "mean": float(r.mean()),
        "se": float(r.std(ddof=1) / np.sqrt(r.size)),
        "measurement_rate": measured / steps,
        "episodes": episodes,
    }


def main(argv: list[str] | None = None) -> None:
    names = [t.name for t in TABULAR_TASKS]
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--task", nargs="+", default=names, choices=names)
    p.add_argument("--cost", nargs="+", type=float, default=None)
    p.add_argument("--cost-model", nargs="+", default=None, choices=["bonus", "penalty"])
    p.add_argument(
        "--reward-mode", nargs="+", default=None, choices=["withhold", "defer", "reveal"]
    )
    p.add_argument("--horizon", nargs="+", type=int, default=None)
    p.add_argument("--time-limit", nargs="+", type=int, default=None)
    p.add_argument(
        "--rollouts",
        type=int,
        default=0,
        help="also play the oracle for this many seeded episodes per interface",
    )
    p.add_argument("--out", type=Path, default=Path("runs/tabular/solve.jsonl"))
    p.add_argument("--fresh", action="store_true", help="ignore settings already in --out")
    args = p.parse_args(argv)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    done: set[str] = set()
    if args.out.exists() and not args.fresh:
        done = {json.loads(line)["key"] for line in args.out.read_text().splitlines() if line}
    print(" | ".join(COLUMNS))
    tasks = {t.name: t for t in TABULAR_TASKS}
    for name in args.task:
        task = tasks[name]
        grid = itertools.product(
            args.cost or [task.cost],
            args.cost_model or [task.cost_model],
            args.reward_mode or [task.reward_mode],
            args.horizon or [task.horizon],
            args.time_limit or [task.time_limit],
        )
        for cost, model, mode, horizon, limit in grid:
            kwargs = {"cost": cost, "cost_model": model, "reward_mode": mode, "time_limit": limit}
            key = json.dumps([name, kwargs, horizon], sort_keys=True)
            if key in done:
                continue
            ref = reference_values(task.env_id, horizon=horizon, **kwargs)
            print(" | ".join(row(name, ref)), flush=True)
            if args.rollouts:
                ref["rollouts"] = {
                    i: rollouts(task.env_id, kwargs, i, horizon, args.rollouts)
                    for i in ("measure", "macro")
                }
                for i, r in ref["rollouts"].items():
                    exact = ref["measure" if i == "measure" else "macro"]["expected_return"]
                    print(
                        f"  {i}: oracle {r['mean']:.4f} +- {r['se']:.4f} over "
                        f"{r['episodes']} episodes (exact {exact:.4f}), "
                        f"measurement rate {r['measurement_rate']:.3f}",
                        flush=True,
                    )
            with args.out.open("a") as f:
                f.write(json.dumps({"key": key, "task": name, **ref}) + "\n")


if __name__ == "__main__":
    main()
