"""Progress of a Pong training run from its logs: a status line and a learning-curve figure.

    python scripts/pong_progress.py runs/pong/dmsoa_lean_seed0 --out docs/pong_progress.png

Reads ``episodes.jsonl``, ``train.jsonl`` and ``validation.jsonl`` of the run folder.
A Pong episode is one game to 21 points; its extrinsic return is the score (points won
minus points lost), so for a finished game ``won = 21 + score`` when the agent lost and
21 when it won (the loser's points are ``21 - |score|``). Measurements per point divide
the episode's measurements (DMSOA: one per decision) by the points played.

Prints one JSON object: env steps, decisions, episodes, the mean score, points won and
measurements per point over the last ``--last`` episodes and over the whole run, the
greedy validation rows, and the training speed (env steps/s) of the last log rows.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _rows(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def points(score: float) -> tuple[float, float]:
    """``(won, lost)`` of a finished game to 21 with this score.

    Example:
        >>> points(-21.0), points(-5.0), points(3.0)
        ((0.0, 21.0), (16.0, 21.0), (21.0, 18.0))
    """
    return (21.0 + score, 21.0) if score <= 0 else (21.0, 21.0 - score)


def status(run_dir: Path, last: int = 10, window: int = 10) -> dict[str, Any]:
    """The run's progress (see the module docstring)."""
    episodes = _rows(run_dir / "episodes.jsonl")
    train = _rows(run_dir / "train.jsonl")
    validation = _rows(run_dir / "validation.jsonl")

    def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
        if not rows:
            return {}
        scores = np.array([r["extrinsic_return"] for r in rows])
        won = np.array([points(s)[0] for s in scores])
        played = np.array([sum(points(s)) for s in scores])
        meas = np.array([r["measurements"] for r in rows])
        return {
            "episodes": len(rows),
            "mean_score": round(float(scores.mean()), 2),
            "best_score": float(scores.max()),
            "mean_points_won": round(float(won.mean()), 2),
            "mean_costed_return": round(float(np.mean([r["costed_return"] for r in rows])), 3),
            "measurements_per_point": round(float(meas.sum() / played.sum()), 1),
            "env_steps_per_measurement": round(
                float(sum(r["length"] for r in rows) / max(meas.sum(), 1)), 3
            ),
        }

    out: dict[str, Any] = {
        "run": str(run_dir),
        "env_steps": episodes[-1]["env_steps"] if episodes else 0,
        "decisions": episodes[-1]["decisions_total"] if episodes else 0,
        "episodes": len(episodes),
        "epsilon": episodes[-1]["epsilon"] if episodes else None,
        f"last_{last}": summary(episodes[-last:]),
        "all": summary(episodes),
        "validation": [
            {
                k: r.get(k)
                for k in ("env_steps", "mean_extrinsic_return", "mean_costed_return", "best")
            }
            for r in validation
        ],
    }
    if train:
        out["log_env_steps"] = train[-1]["env_steps"]
        out["updates"] = train[-1]["updates"]
        out["env_steps_per_s_cumulative"] = train[-1]["env_steps_per_s"]
        out["env_steps_per_s_recent"] = recent_speed(train, window)
    return out


def recent_speed(train: list[dict[str, Any]], window: int = 10) -> float | None:
    """Env steps/s over the last ``window`` rows of ``train.jsonl``.

    Each row holds the cumulative rate since the run started (a resume continues the
    clock), so its time is ``env_steps / rate``; the recent rate is the slope.

    Example:
        >>> recent_speed([{"env_steps": 100, "env_steps_per_s": 10.0},
        ...               {"env_steps": 300, "env_steps_per_s": 15.0}], 1)
        20.0
    """
    rows = [r for r in train if r.get("env_steps_per_s")]
    if len(rows) < 2:
        return None
    a, b = rows[-1 - min(window, len(rows) - 1)], rows[-1]
    dt = b["env_steps"] / b["env_steps_per_s"] - a["env_steps"] / a["env_steps_per_s"]
    return round((b["env_steps"] - a["env_steps"]) / dt, 1) if dt > 0 else None


def figure(run_dir: Path, path: Path, title: str) -> None:
    """Score, points won and measurements per point against env steps (+ validation)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    episodes = _rows(run_dir / "episodes.jsonl")
    validation = _rows(run_dir / "validation.jsonl")
    steps = np.array([r["env_steps"] for r in episodes]) / 1e3
    scores = np.array([r["extrinsic_return"] for r in episodes])
    won = np.array([points(s)[0] for s in scores])
    per_point = np.array([r["measurements"] / sum(points(r["extrinsic_return"])) for r in episodes])

    def rolling(x: np.ndarray, w: int = 10) -> np.ndarray:
        c = np.cumsum(np.insert(x, 0, 0.0))
        return np.array([(c[i + 1] - c[max(0, i + 1 - w)]) / min(w, i + 1) for i in range(len(x))])

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    for ax, y, label in (
        (axes[0], scores, "score (points won - lost)"),
        (axes[1], won, "points won (of 21)"),
        (axes[2], per_point, "measurements per point"),
    ):
        ax.plot(steps, y, ".", color="0.7", ms=3, label="training episode")
        if len(y):
            ax.plot(steps, rolling(y), color="C0", label="mean of 10")
        ax.set_xlabel("env steps (thousands)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    if validation:
        v_steps = np.array([r["env_steps"] for r in validation]) / 1e3
        v_score = np.array([r["mean_extrinsic_return"] for r in validation])
        axes[0].plot(v_steps, v_score, "s", color="C3", label="greedy validation")
        axes[1].plot(v_steps, [points(s)[0] for s in v_score], "s", color="C3")
    axes[0].axhline(0, color="k", lw=0.5)
    axes[0].legend(fontsize=7, loc="upper left")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    """CLI."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0], allow_abbrev=False)
    parser.add_argument("run_dir", type=Path, help="a training run's output folder")
    parser.add_argument("--out", type=Path, default=None, help="write the figure here (PNG)")
    parser.add_argument("--title", default="", help="figure title (default: the folder)")
    parser.add_argument("--last", type=int, default=10, help="episodes in the recent means")
    args = parser.parse_args(argv)
    if not (args.run_dir / "episodes.jsonl").exists():
        parser.error(f"no episodes.jsonl in {args.run_dir}")
    print(json.dumps(status(args.run_dir, args.last), indent=1))
    if args.out:
        figure(args.run_dir, args.out, args.title or str(args.run_dir))


if __name__ == "__main__":
    main()
