"""Probe prices for a tabular sensor track: FrozenLake with a cheap blurry sensor.

``ACNOMDP-FrozenLake4x4-v0`` (penalty, withhold, 100 steps, gamma 1) with two sensors:
``exact`` (price ``p_e``) and ``blurry`` (price ``p_b``), a ``Confusion`` over the 16
cells that confuses a cell with its neighbours:

* ``pair``: the cells of a row pair up (0-1, 2-3); a reading shows the true cell with
  probability ``1 - q`` and its partner with ``q``;
* ``grid``: the true cell with ``1 - q``, else one of its grid neighbours (up, down,
  left, right), uniformly.

For each setting the exact solver (:mod:`acnomdp_envs.tabular`) gives the mixed
policy's ``[lower, upper]`` (both sensors), the exact sensor alone (``[lower, upper]``
at ``--exact-horizon``), the blurry sensor alone (``upper`` only: with no exact sensor
the capped lower bound does not exist), always reading exactly, and the no-training
reference: random control reading nothing (under withhold it pays the goal's reward at
the ending step; computed exactly). The *normalized range* is ``mixed.lower -
no-training``; a setting passes when ``mixed.lower - max(single-sensor uppers) >= 5%``
of it (a conservative test: the best single-sensor policy is at most its upper bound).
The stricter ratio against ``mixed.lower - always reading exactly`` is printed too.

Results are appended to ``--out`` (default ``runs/probe_tabular_sensors/results.jsonl``)
one setting at a time; settings already there are skipped, so a killed run resumes.

Usage::

    nice -n 10 python scripts/probe_tabular_sensors.py            # the default grid
    python scripts/probe_tabular_sensors.py --report               # the table
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import acnomdp_envs  # noqa: F401  (registers the ids)
from acnomdp_envs.rules.sensors import Confusion, Sensor
from acnomdp_envs.tabular import TabularMDP, solver_config
from acnomdp_envs.tabular.sensor_agent import SensorOracleAgent
from acnomdp_envs.tabular.sensor_evaluate import evaluate_sensors
from acnomdp_envs.tabular.sensor_solver import solve_measure_sensors

ENV_ID = "ACNOMDP-FrozenLake4x4-v0"
SIDE = 4
PASS_SHARE = 0.05


def blurry_matrix(kind: str, q: float) -> np.ndarray:
    """The blurry sensor's ``M[true, read]`` on the 4x4 lake (see the module docstring).

    Example:
        >>> m = blurry_matrix("pair", 0.25)
        >>> m[0, :2].tolist(), m[3, 2:4].tolist(), bool(np.allclose(m.sum(axis=1), 1.0))
        ([0.75, 0.25], [0.25, 0.75], True)
    """
    if kind not in ("pair", "grid"):
        raise ValueError(f"kind must be 'pair' or 'grid'; got {kind!r}")
    if not 0.0 <= q <= 1.0:
        raise ValueError(f"q must be in [0, 1]; got {q!r}")
    n = SIDE * SIDE
    matrix = np.zeros((n, n))
    for s in range(n):
        row, col = divmod(s, SIDE)
        if kind == "pair":
            near = [s ^ 1]
        else:
            cells = ((row - 1, col), (row + 1, col), (row, col - 1), (row, col + 1))
            near = [r * SIDE + c for r, c in cells if 0 <= r < SIDE and 0 <= c < SIDE]
        matrix[s, s] = 1.0 - q
        matrix[s, near] += q / len(near)
    return matrix


def random_control_value(mdp: TabularMDP, time_limit: int) -> float:
    """Exact expected return of uniform random control that never reads (withhold,
    penalty: only the ending step's reward is paid, and it is)."""
    tab = mdp.reward_tables()
    alive = mdp.alive.mean(axis=0)  # (S, S) under the uniform control
    reward = tab["r_all"].mean(axis=1)  # (S,) every outcome's reward counts
    w, total = mdp.initial.copy(), 0.0
    for t in range(time_limit):
        # withhold: a step pays its reward only if it ends the episode (the last one,
        # truncated by the time limit, pays every outcome's)
        total += float(w @ (reward if t == time_limit - 1 else tab["r_end"].mean(axis=1)))
        w = w @ alive
    return total


def probe(kind: str, q: float, p_exact: float, p_blurry: float, args: Any) -> dict[str, Any]:
    """Every figure of one setting (see the module docstring)."""
    start = time.perf_counter()
    exact = Sensor("exact", p_exact)
    blurry = Sensor("blurry", p_blurry, Confusion(blurry_matrix(kind, q).tolist()))
    mdp, cfg = solver_config(ENV_ID, horizon=args.horizon, sensors=[exact, blurry])
    mixed_lo = solve_measure_sensors(mdp, cfg, "lower")
    mixed_up = solve_measure_sensors(mdp, cfg, "upper")
    stats = evaluate_sensors(mdp, cfg, mixed_lo.policy)  # type: ignore[arg-type]
    only_exact = cfg.with_changes(sensors=(exact,), horizon=args.exact_horizon)
    exact_lo = solve_measure_sensors(mdp, only_exact, "lower").value
    exact_up = solve_measure_sensors(mdp, only_exact, "upper").value
    blurry_up = solve_measure_sensors(mdp, cfg.with_changes(sensors=(blurry,)), "upper").value
    always = solve_measure_sensors(mdp, only_exact.with_changes(horizon=0)).value
    assert cfg.time_limit is not None
    no_training = random_control_value(mdp, cfg.time_limit)
    best_single = max(exact_up, blurry_up)
    margin = mixed_lo.value - best_single
    return {
        "kind": kind,
        "q": q,
        "p_exact": p_exact,
        "p_blurry": p_blurry,
        "horizon": args.horizon,
        "exact_horizon": args.exact_horizon,
        "mixed_lower": mixed_lo.value,
        "mixed_upper": mixed_up.value,
        "nodes": mixed_lo.policy.tree.n_nodes,  # type: ignore[union-attr]
        "readings_exact": stats["readings/exact"],
        "readings_blurry": stats["readings/blurry"],
        "goal": stats["goal"],
        "exact_lower": exact_lo,
        "exact_upper": exact_up,
        "blurry_upper": blurry_up,
        "always_exact": always,
        "no_training": no_training,
        "margin": margin,
        "margin_share": margin / (mixed_lo.value - no_training),
        "margin_share_vs_always": margin / (mixed_lo.value - always),
        "passes": margin >= PASS_SHARE * (mixed_lo.value - no_training),
        "solve_s": time.perf_counter() - start,
    }


def rollouts(
    kind: str, q: float, p_exact: float, p_blurry: float, horizon: int, episodes: int, seed: int
) -> tuple[float, float, float]:
    """Mean and standard error of the mixed lower policy's costed return, and its mean
    blurry readings, over episodes of ``gym.make(ENV_ID, sensors=...)`` (the wrapper's
    noise and payments) played by :class:`SensorOracleAgent`, reset with seeds
    ``seed + i``: an independent check of the exact value."""
    exact = Sensor("exact", p_exact)
    blurry = Sensor("blurry", p_blurry, Confusion(blurry_matrix(kind, q).tolist()))
    mdp, cfg = solver_config(ENV_ID, horizon=horizon, sensors=[exact, blurry])
    agent = SensorOracleAgent(solve_measure_sensors(mdp, cfg))
    env = gym.make(ENV_ID, sensors=[exact, blurry])
    returns, reads = [], []
    for i in range(episodes):
        obs, info = env.reset(seed=seed + i)
        agent.reset(seed + i)
        total, n, done = 0.0, 0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(agent.act(obs))
            agent.observe(float(reward), terminated, truncated, info)
            total += float(reward)
            n += info.get("sensor") == "blurry"
            done = terminated or truncated
        returns.append(total)
        reads.append(n)
    values = np.array(returns)
    se = float(values.std(ddof=1) / np.sqrt(values.size))
    return float(values.mean()), se, float(np.mean(reads))


def report(path: Path) -> None:
    """Print the table of every setting in ``path``."""
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    print(
        "| kind | q | p_exact | p_blurry | mixed [lower, upper] | reads exact / blurry | "
        "exact alone [lower, upper] | blurry alone upper | always exact | no-training | "
        "margin / range | margin / (mixed - always) | passes |"
    )
    print("|---" * 13 + "|")
    for r in rows:
        print(
            f"| {r['kind']} | {r['q']} | {r['p_exact']} | {r['p_blurry']} | "
            f"[{r['mixed_lower']:.4f}, {r['mixed_upper']:.4f}] | "
            f"{r['readings_exact']:.2f} / {r['readings_blurry']:.2f} | "
            f"[{r['exact_lower']:.4f}, {r['exact_upper']:.4f}] | {r['blurry_upper']:.4f} | "
            f"{r['always_exact']:.4f} | {r['no_training']:.4f} | {r['margin_share']:.3f} | "
            f"{r['margin_share_vs_always']:.3f} | {'yes' if r['passes'] else 'no'} |"
        )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kind", nargs="+", default=["pair", "grid"])
    parser.add_argument("--q", type=float, nargs="+", default=[0.2, 0.4])
    parser.add_argument("--p-exact", type=float, nargs="+", default=[0.01, 0.02])
    parser.add_argument("--p-blurry", type=float, nargs="+", default=[0.001, 0.003])
    parser.add_argument("--horizon", type=int, default=2, help="H of the mixed problem")
    parser.add_argument("--exact-horizon", type=int, default=4, help="H, exact sensor alone")
    parser.add_argument(
        "--out", type=Path, default=Path("runs/probe_tabular_sensors/results.jsonl")
    )
    parser.add_argument("--report", action="store_true", help="print the table and exit")
    parser.add_argument(
        "--rollouts", type=int, default=0, help="sample this many episodes of the first setting"
    )
    args = parser.parse_args(argv)
    if args.report:
        report(args.out)
        return
    if args.rollouts:
        kind, q, pe, pb = args.kind[0], args.q[0], args.p_exact[0], args.p_blurry[0]
        mean, se, reads = rollouts(kind, q, pe, pb, args.horizon, args.rollouts, seed=20000)
        print(
            json.dumps(
                {
                    "kind": kind,
                    "q": q,
                    "p_exact": pe,
                    "p_blurry": pb,
                    "episodes": args.rollouts,
                    "mean": mean,
                    "se": se,
                    "blurry_readings": reads,
                }
            )
        )
        return
    args.out.parent.mkdir(parents=True, exist_ok=True)
    done = set()
    if args.out.exists():
        for line in args.out.read_text().splitlines():
            r = json.loads(line)
            done.add((r["kind"], r["q"], r["p_exact"], r["p_blurry"], r["horizon"]))
    for kind, q, pe, pb in itertools.product(args.kind, args.q, args.p_exact, args.p_blurry):
        if (kind, q, pe, pb, args.horizon) in done:
            continue
        row = probe(kind, q, pe, pb, args)
        with args.out.open("a") as f:
            f.write(json.dumps(row) + "\n")
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
