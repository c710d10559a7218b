"""Learning curves (mean and std over seeds) and the measurement raster (paper Fig. 4).

    python -m baselines.plot curves baselines/results/CartPole --out cartpole.png
    python -m baselines.plot raster baselines/results/CartPole/dmsoa/seed0 --out r.png

``curves`` reads every ``<agent>/seed*/episodes.jsonl[.gz]`` under the task folder,
averages each seed's training episodes in bins of env steps, and draws the mean and
std over seeds of the costed return, the episode length, the unmeasured : measured
ratio and the success rate (landings on LunarLander; ``baselines/outcomes.py``)
against env steps, plus the greedy validation return (``validation.jsonl``) where the
runs have one. ``raster`` draws the greedy evaluation episodes of ``eval_best.json``
(the best-validated weights; ``eval.json`` without validation): for OSMBOA one cell
per env step (orange measured, blue not), for DMSOA one cell per decision coloured by
its ``k`` (blue 1, orange 2, red 3).
"""

from __future__ import annotations

import argparse
import gzip
import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np


def read_episodes(run_dir: Path) -> list[dict[str, Any]]:
    """The episode log of a run (plain or gzipped JSONL)."""
    plain, packed = run_dir / "episodes.jsonl", run_dir / "episodes.jsonl.gz"
    if plain.exists():
        lines = plain.read_text().splitlines()
    elif packed.exists():
        with gzip.open(packed, "rt") as f:
            lines = f.read().splitlines()
    else:
        return []
    return [json.loads(line) for line in lines if line.strip()]


def read_validation(run_dir: Path) -> list[dict[str, Any]]:
    """The greedy validation log of a run (empty without ``--validation-interval``)."""
    path = run_dir / "validation.jsonl"
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def binned(rows: list[dict[str, Any]], edges: np.ndarray) -> dict[str, np.ndarray]:
    """Per env-step bin: mean costed return, mean length, pooled ratio, success rate.

    Empty bins (and success where the task has no rule) are NaN.
    """
    steps = np.array([r["env_steps"] for r in rows])
    which = np.digitize(steps, edges) - 1
    keys = ("costed", "length", "ratio", "success")
    out = {k: np.full(len(edges) - 1, np.nan) for k in keys}
    for b in range(len(edges) - 1):
        sel = [r for r, w in zip(rows, which, strict=True) if w == b]
        if not sel:
            continue
        length = sum(r["length"] for r in sel)
        meas = sum(r["measurements"] for r in sel)
        out["costed"][b] = np.mean([r["costed_return"] for r in sel])
        out["length"][b] = length / len(sel)
        out["ratio"][b] = (length - meas) / meas if meas else np.nan
        outcomes = [r["success"] for r in sel if r.get("success") is not None]
        out["success"][b] = np.mean(outcomes) if outcomes else np.nan
    return out


def steps_label(steps: float) -> str:
    """A short tick label for an env-step count.

    Example:
        >>> [steps_label(x) for x in (0, 25_000, 150_000, 1_500_000)]
        ['0', '25k', '150k', '1.5M']
    """
    if abs(steps) >= 1_000_000:
        return f"{steps / 1_000_000:g}M"
    if abs(steps) >= 1_000:
        return f"{steps / 1_000:g}k"
    return f"{steps:g}"


def curves(task_dir: Path, out: Path, bins: int = 40) -> Path:
    """Draw the learning curves of every agent under ``task_dir``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = {
        "costed": "costed return",
        "length": "episode length (env steps)",
        "ratio": "unmeasured : measured",
        "success": "success rate",
        "validation": "greedy validation costed return",
    }
    fig, grid_axes = plt.subplots(2, 3, figsize=(15, 8))
    for spare in grid_axes.flat[len(panels) :]:
        spare.set_visible(False)
    axes = dict(zip(panels, grid_axes.flat, strict=False))
    for agent_dir in sorted(p for p in task_dir.iterdir() if p.is_dir()):
        seed_dirs = sorted(agent_dir.glob("seed*"))
        runs = [r for r in (read_episodes(d) for d in seed_dirs) if r]
        if not runs:
            continue
        top = max(r[-1]["env_steps"] for r in runs)
        edges = np.linspace(0, top, bins + 1)
        centres = 0.5 * (edges[1:] + edges[:-1])
        per_seed = [binned(r, edges) for r in runs]
        validations = [v for v in (read_validation(d) for d in seed_dirs) if v]
        if validations:  # each seed validates at its own episode ends: interpolate
            grid = np.linspace(0, top, 2 * bins + 1)
            for s, v in zip(per_seed, validations, strict=False):
                x = [row["env_steps"] for row in v]
                y = [row["mean_costed_return"] for row in v]
                s["validation"] = np.interp(grid, x, y, left=np.nan)
        label = f"{agent_dir.name.upper()} ({len(runs)} seeds)"
        for key, ax in axes.items():
            data = np.array([s[key] for s in per_seed if key in s])
            if not data.size or np.isnan(data).all():
                continue
            xs = grid if key == "validation" else centres
            with warnings.catch_warnings():  # a bin no seed reached is NaN, as wanted
                warnings.simplefilter("ignore", RuntimeWarning)
                mean, std = np.nanmean(data, axis=0), np.nanstd(data, axis=0)
            ax.plot(xs, mean, label=label)
            ax.fill_between(xs, mean - std, mean + std, alpha=0.25)
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    for key, ax in axes.items():
        ax.set_xlabel("env steps")
        ax.set_ylabel(panels[key])
        # at most 6 ticks, labelled 50k / 1.5M: full numbers ran into each other
        ax.xaxis.set_major_locator(MaxNLocator(6))
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: steps_label(x)))
        if not ax.lines:
            ax.set_visible(False)
    axes["costed"].legend()
    fig.suptitle(
        f"{task_dir.name}: training episodes (and greedy validation), mean and std over seeds"
    )
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def raster(run_dir: Path, out: Path, episodes: int = 10) -> Path:
    """Draw the measurement behaviour of the greedy evaluation episodes of a run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    source = run_dir / "eval_best.json"
    if not source.exists():
        source = run_dir / "eval.json"
    evaluation = json.loads(source.read_text())["episodes"][:episodes]
    macro = any(k > 1 for e in evaluation for k in e["decision_k"]) or ("dmsoa" in str(run_dir))
    if macro:
        seqs = [e["decision_k"] for e in evaluation]
        cmap, ticks, names = (
            ListedColormap(["tab:blue", "tab:orange", "tab:red"]),
            [1, 2, 3],
            ["k=1", "k=2", "k=3"],
        )
        vmin, vmax, xlabel = 0.5, 3.5, "decision"
    else:
        seqs = [e["step_measured"] for e in evaluation]
        cmap, ticks, names = (
            ListedColormap(["tab:blue", "tab:orange"]),
            [0, 1],
            ["not measured", "measured"],
        )
        vmin, vmax, xlabel = -0.5, 1.5, "env step"
    width = max(len(s) for s in seqs)
    grid = np.full((len(seqs), width), np.nan)
    for i, s in enumerate(seqs):
        grid[i, : len(s)] = s
    fig, ax = plt.subplots(figsize=(min(20, 2 + width / 12), 1 + 0.4 * len(seqs)))
    image = ax.imshow(grid, aspect="auto", cmap=cmap, vmin=vmin, vmax=vmax, interpolation="none")
    bar = fig.colorbar(image, ax=ax, ticks=ticks)
    bar.ax.set_yticklabels(names)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("episode")
    policy = "best-validated" if source.name == "eval_best.json" else "final"
    ax.set_title(
        f"{run_dir.parent.parent.name} {run_dir.parent.name.upper()}: greedy episodes "
        f"({policy} weights)"
    )
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> None:
    """CLI."""
    parser = argparse.ArgumentParser(prog="python -m baselines.plot")
    sub = parser.add_subparsers(dest="command", required=True)
    c = sub.add_parser("curves", help="learning curves of a task folder")
    c.add_argument("task_dir", type=Path)
    c.add_argument("--out", type=Path, default=None)
    c.add_argument("--bins", type=int, default=40)
    r = sub.add_parser("raster", help="measurement raster of one run")
    r.add_argument("run_dir", type=Path)
    r.add_argument("--out", type=Path, default=None)
    r.add_argument("--episodes", type=int, default=10)
    args = parser.parse_args(argv)
    if args.command == "curves":
        print(curves(args.task_dir, args.out or args.task_dir / "curves.png", args.bins))
    else:
        print(raster(args.run_dir, args.out or args.run_dir / "raster.png", args.episodes))


if __name__ == "__main__":
    main()
