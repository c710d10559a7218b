"""Time and memory of the measure-interface solver as H and |A| grow.

Usage: ``python scripts/tabular_speed.py [--repeats 3] [--max-nodes 400000]``

Rows: FrozenLake 8x8 (64 states, 4 controls, 200 steps) for H = 1..6, and a 64-state
ring with |A| in {2, 4, 8} controls (control a moves by a + 1 cells, slipping one cell
either way with probability 0.1 each) for H = 2..4. Time: the fastest of ``--repeats``
solves, wall and CPU time (the machine is shared); memory: tracemalloc's peak during
one solve (numpy allocations included). A setting whose tree would exceed ``--max-nodes`` is not run
(the row says so). One JSON line per row is appended to ``runs/tabular/speed.jsonl``.
"""

from __future__ import annotations

import argparse
import json
import time
import tracemalloc
from pathlib import Path

import gymnasium as gym

from acnomdp_envs.tabular import SolverConfig, TabularMDP, solve_measure, tables_from_env


def ring(n_states: int, n_actions: int) -> TabularMDP:
    """A ring whose control a moves a + 1 cells, slipping +-1 (0.1 each); the last
    cell is a rewarded terminal goal."""
    goal = n_states - 1
    P: dict[int, dict[int, list[tuple[float, int, float, bool]]]] = {}
    for s in range(n_states):
        P[s] = {}
        for a in range(n_actions):
            out = []
            for p, d in ((0.8, a + 1), (0.1, a), (0.1, a + 2)):
                s2 = (s + d) % n_states
                out.append((p, s2, 1.0 if s2 == goal else 0.0, s2 == goal))
            P[s][a] = [(1.0, s, 0.0, True)] if s == goal else out
    initial = [1.0] + [0.0] * (n_states - 1)
    return TabularMDP.from_transitions(P, initial, {goal})


def measure(mdp: TabularMDP, cfg: SolverConfig, repeats: int) -> dict[str, float]:
    best = cpu = float("inf")
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        sol = solve_measure(mdp, cfg)
        best = min(best, time.perf_counter() - start)
        cpu = min(cpu, time.process_time() - start_cpu)
    tracemalloc.start()
    solve_measure(mdp, cfg)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {
        "solve_s": best,
        "cpu_s": cpu,
        "peak_mib": peak / 2**20,
        "nodes": sol.policy.tree.n_nodes,  # type: ignore[union-attr]
        "value": sol.value,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--max-nodes", type=int, default=400_000)
    p.add_argument("--out", type=Path, default=Path("runs/tabular/speed.jsonl"))
    args = p.parse_args()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    lake = tables_from_env(gym.make("FrozenLake8x8-v1"))
    rows = [("FrozenLake8x8", lake, H) for H in range(1, 7)]
    rows += [(f"ring64-A{A}", ring(64, A), H) for A in (2, 4, 8) for H in (2, 3, 4)]
    print("task | |S| | |A| | H | nodes | solve_s (wall) | cpu_s | peak MiB")
    for name, mdp, H in rows:
        cfg = SolverConfig(0.001, "penalty", time_limit=200, horizon=H)
        bound = mdp.n_states * sum(mdp.n_actions**j for j in range(H + 1))
        if bound > args.max_nodes:
            print(f"{name} | {mdp.n_states} | {mdp.n_actions} | {H} | <= {bound} | not run |")
            continue
        r = measure(mdp, cfg, args.repeats)
        print(
            f"{name} | {mdp.n_states} | {mdp.n_actions} | {H} | {r['nodes']} | "
            f"{r['solve_s']:.3f} | {r['cpu_s']:.3f} | {r['peak_mib']:.1f}",
            flush=True,
        )
        with args.out.open("a") as f:
            f.write(
                json.dumps(
                    {
                        "task": name,
                        "states": mdp.n_states,
                        "actions": mdp.n_actions,
                        "horizon": H,
                        **r,
                    }
                )
                + "\n"
            )


if __name__ == "__main__":
    main()
