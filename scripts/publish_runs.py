"""Publish trained runs: copy them into ``baselines/results`` and list them as entries.

    python scripts/publish_runs.py --source runs/results20 \\
        --tasks CartPole CartPoleSticky Acrobot --agents dmsoa osmboa

For every task and agent it

1. replaces ``baselines/results/<task>/<agent>/`` with the ``seed*`` run folders of
   ``--source`` (the files a published run ships, :data:`PUBLISHED_FILES`; never a resume
   state), refusing a run that has not finished (no ``summary.json``);
2. redraws the task's ``curves.png`` and seed 0's ``raster.png`` where the old runs had
   them (``python -m baselines.plot``);
3. rewrites that task and agent's rows of ``leaderboard/reference_entries.json``: one
   entry per published seed, each a copy of the first existing entry (its agent,
   interface, keyword arguments and tracks) with its own name and weights;
4. re-tabulates ``baselines/results/summary.{json,md}``.

The board changes only in a new season of the task's tracks
(``acnomdp-leaderboard reference --publish --seed-key NEW --track T``; README, Seasons):
the results of the old runs stay in ``leaderboard/results`` until then, and
``tests/test_install.py`` refuses a results folder whose entries are not listed.
Run from the repository root.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from scripts.reproduce_baselines import PROFILES, RESULTS, tabulate  # noqa: E402

#: What a published run ships (``CONTRIBUTING.md``, Large artifacts): the weights, the
#: compressed episode log, the evaluations, the summary and the small logs.
PUBLISHED_FILES = (
    "best.pt",
    "weights.pt",
    "episodes.jsonl.gz",
    "eval.json",
    "eval_best.json",
    "summary.json",
    "train.jsonl",
    "validation.jsonl",
)
ENTRIES = ROOT / "leaderboard" / "reference_entries.json"


def seed_dirs(folder: Path) -> list[Path]:
    """``folder``'s ``seed<N>`` run folders, in seed order."""
    return sorted(folder.glob("seed*"), key=lambda p: int(p.name.removeprefix("seed")))


def copy_runs(source: Path, target: Path) -> list[int]:
    """Replace ``target``'s runs with ``source``'s; returns the seeds published."""
    runs = seed_dirs(source)
    if not runs:
        raise SystemExit(f"--source: no seed* runs in {source}")
    unfinished = [r.name for r in runs if not (r / "summary.json").exists()]
    if unfinished:
        raise SystemExit(f"--source: runs without summary.json (not finished): {unfinished}")
    missing = {
        r.name: [f for f in PUBLISHED_FILES if not (r / f).exists()]
        for r in runs
        if any(not (r / f).exists() for f in PUBLISHED_FILES)
    }
    if missing:
        raise SystemExit(f"--source: runs without a published file: {missing}")
    if target.exists():
        shutil.rmtree(target)
    for run in runs:
        (target / run.name).mkdir(parents=True)
        for name in PUBLISHED_FILES:
            shutil.copy2(run / name, target / run.name / name)
    return [int(r.name.removeprefix("seed")) for r in runs]


def rewrite_entries(
    entries: list[dict[str, Any]], task: str, agent: str, seeds: list[int]
) -> list[dict[str, Any]]:
    """``entries`` with ``task``/``agent``'s rows replaced by one per seed, in place of the old."""
    prefix = f"baselines/results/{task}/{agent}/"
    mine = [i for i, e in enumerate(entries) if str(e.get("weights", "")).startswith(prefix)]
    if not mine:
        raise SystemExit(
            f"no entry of leaderboard/reference_entries.json has weights under {prefix}: "
            "add the first one by hand (its agent, interface and tracks), then publish"
        )
    template = entries[mine[0]]
    weights_name = Path(template["weights"]).name
    fresh = []
    for seed in seeds:
        entry = dict(template)
        entry.update(
            entry=f"{agent}-seed{seed}",
            run=f"seed{seed}",
            weights=f"{prefix}seed{seed}/{weights_name}",
        )
        fresh.append(entry)
    kept = [e for i, e in enumerate(entries) if i not in set(mine)]
    at = mine[0]  # no entry before the first of ours is dropped
    return kept[:at] + fresh + kept[at:]


def write_entries(entries: list[dict[str, Any]], path: Path = ENTRIES) -> None:
    """The file's layout: one entry per line."""
    path.write_text("[\n" + ",\n".join("  " + json.dumps(e) for e in entries) + "\n]\n")


def main(argv: list[str] | None = None) -> None:
    """CLI."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--source", type=Path, required=True, help="a --results-dir")
    parser.add_argument("--tasks", nargs="+", required=True, choices=sorted(PROFILES))
    parser.add_argument("--agents", nargs="+", default=["dmsoa", "osmboa"])
    parser.add_argument("--no-plots", action="store_true", help="skip curves and rasters")
    args = parser.parse_args(argv)
    from baselines.plot import curves, raster

    entries = json.loads(ENTRIES.read_text())
    for task in args.tasks:
        had_curves = (RESULTS / task / "curves.png").exists()
        for agent in args.agents:
            seed0 = RESULTS / task / agent / "seed0"
            had_raster = (seed0 / "raster.png").exists()
            seeds = copy_runs(args.source / task / agent, RESULTS / task / agent)
            entries = rewrite_entries(entries, task, agent, seeds)
            print(f"{task}/{agent}: published seeds {seeds[0]}-{seeds[-1]} ({len(seeds)} runs)")
            if had_raster and not args.no_plots:
                raster(seed0, seed0 / "raster.png")
        if had_curves and not args.no_plots:
            curves(RESULTS / task, RESULTS / task / "curves.png")
    write_entries(entries)
    tabulate(RESULTS)


if __name__ == "__main__":
    main()
