"""Compare two sets of training runs of the same tasks, run statistic by run statistic.

    git archive dd84ee3 baselines/results | tar -x -C runs/before   # the 5 single-trainer runs
    python scripts/compare_runs.py runs/before/baselines/results baselines/results \\
        --tasks CartPole Acrobot CartPoleSticky

For every task and agent present in both folders (``<task>/<agent>/seed*/summary.json``,
the layout of ``scripts/reproduce_baselines.py``) it prints, per statistic, the mean
+- std over runs of each set and two-sided p-values of the Mann-Whitney U and the
Kolmogorov-Smirnov two-sample tests. The statistics are the greedy evaluation of the
best-validated weights (``eval_best``) and the training episodes of the last 10% of
the budget (``train_last_10pct``): costed return and unmeasured : measured ratio.
docs/BATCHED.md uses it to compare the 20 batched runs with the 5 single-trainer runs
published before them. Needs scipy (``pip install scipy``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

#: (summary.json section, key, label)
STATISTICS = (
    ("eval_best", "mean_costed_return", "greedy costed return"),
    ("eval_best", "unmeasured_per_measured", "greedy ratio 1:x"),
    ("train_last_10pct", "mean_costed_return", "training costed return"),
    ("train_last_10pct", "unmeasured_per_measured", "training ratio 1:x"),
)


def summaries(folder: Path) -> list[dict[str, Any]]:
    """The ``summary.json`` of every finished run in ``folder`` (``seed*/``)."""
    return [json.loads(p.read_text()) for p in sorted(folder.glob("seed*/summary.json"))]


def compare(a: list[dict[str, Any]], b: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per statistic: each set's mean and std over runs, and the two p-values."""
    from scipy.stats import ks_2samp, mannwhitneyu  # type: ignore[import-untyped]

    rows = []
    for section, key, label in STATISTICS:
        x = np.array([s[section][key] for s in a])
        y = np.array([s[section][key] for s in b])
        rows.append(
            {
                "statistic": label,
                "a": (float(x.mean()), float(x.std()), len(x)),
                "b": (float(y.mean()), float(y.std()), len(y)),
                "mann_whitney_p": float(mannwhitneyu(x, y).pvalue),
                "ks_p": float(ks_2samp(x, y).pvalue),
            }
        )
    return rows


def main(argv: list[str] | None = None) -> None:
    """CLI."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("a", type=Path, help="first results folder")
    parser.add_argument("b", type=Path, help="second results folder")
    parser.add_argument("--tasks", nargs="+", default=["CartPole", "Acrobot", "CartPoleSticky"])
    parser.add_argument("--agents", nargs="+", default=["dmsoa", "osmboa"])
    args = parser.parse_args(argv)
    for name in ("a", "b"):
        if not getattr(args, name).is_dir():
            parser.error(f"{name}: no results folder at {getattr(args, name)}")
    header = "| task | agent | statistic | a: mean +- std (runs) | b: mean +- std (runs) |"
    print(header + " MW p | KS p |")
    print("|---|---|---|---|---|---|---|")
    tests = 0
    for task in args.tasks:
        for agent in args.agents:
            a, b = summaries(args.a / task / agent), summaries(args.b / task / agent)
            if len(a) < 2 or len(b) < 2:
                continue
            for r in compare(a, b):
                tests += 1
                (ma, sa, na), (mb, sb, nb) = r["a"], r["b"]
                print(
                    f"| {task} | {agent} | {r['statistic']} | {ma:.2f} +- {sa:.2f} ({na}) "
                    f"| {mb:.2f} +- {sb:.2f} ({nb}) | {r['mann_whitney_p']:.2f} | {r['ks_p']:.2f} |"
                )
    print(f"\n{tests} comparisons; Bonferroni at 0.05 overall: p < {0.05 / max(tests, 1):.4f}")


if __name__ == "__main__":
    main()
