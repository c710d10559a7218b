"""Cost sweep: OSMBOA and DMSOA over several values of ``c`` on ``cartpole-sticky``.

What the batched trainer buys (docs/BATCHED.md): for each cost ``c`` and agent, the
seeds train as one batched group (``scripts/reproduce_baselines.py``'s
``CartPoleSticky`` profile -- the track's env with ``cost = c``, its budget and
schedules), then each run's best-validated weights are scored on the run's own 20
greedy evaluation episodes (``eval_best.json``). Each ``c`` gets its own scale: 0 is
the best no-training agent and 1 the lean clairvoyant (the controller on the true state
every step, never measuring), both played on the probe seeds 20000 + i
(``scripts/probe_tracks.py``), as the track's own first references were.

Three phases, each resumable (finished groups, reference rows and runs are skipped):

* ``train``: one batched group per (c, agent) into ``<out>/c<c>/CartPoleSticky/<agent>/``;
* ``references``: the no-training agents and the clairvoyant per ``c``, appended to
  ``<out>/references.jsonl``;
* ``report``: ``<out>/cost_sweep.json``, ``cost_sweep.md`` and ``cost_sweep.png``
  (normalized score and measured fraction of env steps against ``c``, 95% intervals).

Usage::

    nice -n 10 python scripts/cost_sweep.py --workers 2        # all three phases
    python scripts/cost_sweep.py --phase report                # the table and figure
    python scripts/cost_sweep.py --costs 1,3 --seeds 0-1 --total-env-steps 3000 \\
        --reference-episodes 20 --out runs/cost_sweep_smoke    # a smoke run
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

from baselines.batched import parse_seeds  # noqa: E402

TASK = "CartPoleSticky"
COSTS = (1.0, 1.5, 2.0, 3.0, 4.0)
AGENTS = ("dmsoa", "osmboa")
CI_REPS = 20_000


def cost_dir(out: Path, cost: float) -> Path:
    """``<out>/c<cost>``: the results folder of one cost (``c2``, ``c1.5``)."""
    return out / f"c{cost:g}"


def train_group(
    out: Path, cost: float, agent: str, seeds: tuple[int, ...], steps: int | None
) -> list[dict[str, Any]]:
    """Train (or resume) one (cost, agent) group; the seeds' summaries."""
    from reproduce_baselines import run_group

    return run_group(TASK, agent, seeds, cost_dir(out, cost), steps, {"cost": cost})


def train(
    out: Path,
    costs: list[float],
    agents: list[str],
    seeds: list[int],
    steps: int | None,
    workers: int,
) -> None:
    """Every (cost, agent) group, ``workers`` at a time (one process and core each)."""
    import multiprocessing as mp

    groups = [(c, a) for c in costs for a in agents]
    t0 = time.time()
    ctx = mp.get_context("spawn")
    with ProcessPoolExecutor(workers, mp_context=ctx) as pool:
        jobs = {pool.submit(train_group, out, c, a, tuple(seeds), steps): (c, a) for c, a in groups}
        for done in as_completed(jobs):
            done.result()
            print(f"[{time.time() - t0:7.0f}s] trained c={jobs[done][0]:g} {jobs[done][1]}")


# ---------------------------------------------------------------------------
# References
# ---------------------------------------------------------------------------
def setting(cost: float) -> Any:
    """The probe setting of the track's env at ``cost``."""
    from probe_tracks import Setting

    from leaderboard.tracks import load_track

    kwargs = {**load_track("cartpole-sticky").env_kwargs, "cost": cost}
    return Setting("CartPole", f"sticky0.1-c{cost:g}", kwargs)


def load_rows(path: Path) -> dict[tuple[float, str], dict[str, Any]]:
    """The reference rows already played, by (cost, agent)."""
    rows: dict[tuple[float, str], dict[str, Any]] = {}
    if path.exists():
        for line in path.read_text().splitlines():
            row = json.loads(line)
            rows[(float(row["env_kwargs"]["cost"]), row["agent"])] = row
    return rows


def references(out: Path, costs: list[float], episodes: int) -> None:
    """Play the no-training agents and the clairvoyant at every cost (resumable)."""
    from probe_tracks import REFERENCE_AGENTS, run_agent

    path = out / "references.jsonl"
    path.parent.mkdir(parents=True, exist_ok=True)
    have = load_rows(path)
    for cost in costs:
        for name in (*REFERENCE_AGENTS, "clairvoyant"):
            if (cost, name) in have and have[(cost, name)]["episodes"] >= episodes:
                continue
            row = run_agent(setting(cost), name, episodes)
            with path.open("a") as f:
                f.write(json.dumps(row) + "\n")
            print(f"c={cost:g} {name}: mean costed {np.mean(row['costed']):.2f}")


def anchors(rows: dict[tuple[float, str], dict[str, Any]], cost: float) -> tuple[float, float, str]:
    """(lower, upper, lower agent) at ``cost``: best no-training agent, clairvoyant."""
    from probe_tracks import REFERENCE_AGENTS

    means = {a: float(np.mean(rows[(cost, a)]["costed"])) for a in REFERENCE_AGENTS}
    best = max(means, key=lambda a: means[a])
    return means[best], float(np.mean(rows[(cost, "clairvoyant")]["costed"])), best


# ---------------------------------------------------------------------------
# Report
# ---------------------------------------------------------------------------
def run_episodes(
    out: Path, cost: float, agent: str, seeds: list[int]
) -> list[list[dict[str, Any]]]:
    """Per finished run, its best weights' greedy evaluation episodes."""
    from reproduce_baselines import run_dir

    runs = []
    for s in seeds:
        path = run_dir(TASK, agent, s, cost_dir(out, cost)) / "eval_best.json"
        if path.exists():
            runs.append(json.loads(path.read_text())["episodes"])
    return runs


def interval(scores: np.ndarray) -> list[float]:
    """Mean and 95% stratified-bootstrap interval of ``(runs, episodes)`` scores."""
    from leaderboard.stats import stratified_bootstrap

    ci = stratified_bootstrap(scores, {"mean": lambda x: x.mean(axis=-1)}, reps=CI_REPS)["mean"]
    return [ci.estimate, ci.low, ci.high]  # type: ignore[union-attr]


def report(out: Path, costs: list[float], agents: list[str], seeds: list[int]) -> dict[str, Any]:
    """Write the table, its JSON and the figure; returns the JSON."""
    rows = load_rows(out / "references.jsonl")
    result: dict[str, Any] = {"task": "cartpole-sticky", "costs": {}}
    lines = [
        "| c | lower (agent) | upper | agent | runs | costed mean | normalized [95% CI] "
        "| measured fraction [95% CI] | success |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for cost in costs:
        if not all((cost, a) in rows for a in ("never", "clairvoyant")):
            continue
        low, up, best = anchors(rows, cost)
        entry: dict[str, Any] = {"lower": low, "lower_agent": best, "upper": up, "agents": {}}
        for agent in agents:
            runs = run_episodes(out, cost, agent, seeds)
            if not runs:
                continue
            costed = np.array([[e["costed_return"] for e in r] for r in runs])
            measured = np.array([[e["measurements"] / e["length"] for e in r] for r in runs])
            success = float(np.mean([[e["success"] for e in r] for r in runs]))
            norm = interval((costed - low) / (up - low))
            frac = interval(measured)
            entry["agents"][agent] = {
                "runs": len(runs),
                "costed_mean": float(costed.mean()),
                "normalized": norm,
                "measured_fraction": frac,
                "success_rate": success,
            }
            lines.append(
                f"| {cost:g} | {low:.2f} ({best}) | {up:.2f} | {agent} | {len(runs)} "
                f"| {costed.mean():.2f} | {norm[0]:.2f} [{norm[1]:.2f}, {norm[2]:.2f}] "
                f"| {frac[0]:.2f} [{frac[1]:.2f}, {frac[2]:.2f}] | {success:.0%} |"
            )
        result["costs"][f"{cost:g}"] = entry
    (out / "cost_sweep.json").write_text(json.dumps(result, indent=1) + "\n")
    (out / "cost_sweep.md").write_text("\n".join(lines) + "\n")
    plot(result, out / "cost_sweep.png")
    print("\n".join(lines))
    return result


def plot(result: dict[str, Any], path: Path) -> None:
    """Normalized score and measured fraction against ``c``, one line per agent."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    for agent, color in zip(AGENTS, ("C0", "C1"), strict=True):
        points = [
            (float(c), e["agents"][agent])
            for c, e in result["costs"].items()
            if agent in e["agents"]
        ]
        if not points:
            continue
        cs = [c for c, _ in points]
        for ax, key in zip(axes, ("normalized", "measured_fraction"), strict=True):
            mid = np.array([a[key][0] for _, a in points])
            err = np.array([[a[key][0] - a[key][1], a[key][2] - a[key][0]] for _, a in points]).T
            ax.errorbar(cs, mid, yerr=err, marker="o", capsize=3, color=color, label=agent)
    from acnomdp_envs.config import ACNOMDPConfig

    most = ACNOMDPConfig(cost=1.0).max_repeat
    # The floors of the measured fraction: DMSOA measures at the end of every macro action
    # (at most ``most`` env steps); a greedy OSMBOA sees the same observation (the last
    # measured state, flagged stale) on every step after a skip, so it skips again and
    # again, or measures at least every other step.
    floors = {"C0": (1 / most, f"DMSOA's floor, 1/{most}"), "C1": (0.5, "greedy OSMBOA's, 1/2")}
    for color, (level, label) in floors.items():
        axes[1].axhline(level, color=color, linestyle=":", linewidth=1)
        axes[1].annotate(
            label,
            (4.0, level),
            xytext=(0, -4),
            textcoords="offset points",
            ha="right",
            va="top",
            color=color,
            fontsize=8,
        )
    floor = 1 / most
    axes[1].set_ylim(bottom=floor - 0.06)
    axes[0].set(xlabel="cost c", ylabel="normalized score", title="0: no training, 1: clairvoyant")
    axes[1].set(xlabel="cost c", ylabel="measured / env steps", title="how often it measures")
    if axes[0].lines:
        axes[0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--phase", choices=["all", "train", "references", "report"], default="all")
    parser.add_argument("--costs", default=",".join(f"{c:g}" for c in COSTS))
    parser.add_argument("--agents", default=",".join(AGENTS))
    parser.add_argument("--seeds", default="0-9", help="e.g. 0-9 or 0,3,5")
    parser.add_argument("--total-env-steps", type=int, default=None, help="default: 200k")
    parser.add_argument("--reference-episodes", type=int, default=300)
    parser.add_argument("--workers", type=int, default=1, help="groups trained at once")
    parser.add_argument("--out", type=Path, default=Path("runs/cost_sweep"))
    args = parser.parse_args(argv)
    try:
        costs = [float(c) for c in args.costs.split(",")]
    except ValueError:
        parser.error(f"--costs must be comma-separated numbers; got {args.costs!r}")
    if any(not np.isfinite(c) or c < 0 for c in costs):
        parser.error(f"--costs must be finite and >= 0; got {args.costs!r}")
    agents = args.agents.split(",")
    if any(a not in AGENTS for a in agents):
        parser.error(f"--agents must be from {','.join(AGENTS)}; got {args.agents!r}")
    seeds = parse_seeds(args.seeds)
    if args.phase in ("all", "train"):
        train(args.out, costs, agents, seeds, args.total_env_steps, args.workers)
    if args.phase in ("all", "references"):
        references(args.out, costs, args.reference_episodes)
    if args.phase in ("all", "report"):
        report(args.out, costs, agents, seeds)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
