"""Measurement raster of a trained Pong agent: what it measured, point by point.

    python scripts/pong_raster.py \\
        --run dmsoa=baselines.dmsoa:DMSOA=runs/pong/dmsoa_lean_seed0/best.pt \\
        --points 2 --seed 10000 --out docs/pong_raster.png

Plays one greedy game of ``ACNOMDP-Pong-v0`` (the paper's cost 0.001, rewards withheld)
per ``--run`` and draws ``--points`` of its points from ``--first-point`` on: the
ball's and the agent's paddle's height every env step (read from the console's RAM by
this trusted script, never shown to the agent), the env steps whose state the agent
measured (for DMSOA the last env step of each macro action) and the points won or
lost. The figure shows where an agent spends its measurements (around the ball's
approach, or evenly) and what it did not see.

Prints one JSON object per run: the env steps and measurements of the points drawn,
the measured fraction while the ball comes towards the agent and while it goes away,
the game's points in order (``+`` won, ``-`` lost) and its score.

The RAM addresses (Pong's ball at bytes 49/54, the right paddle at 51) were checked
against the rendered frames; the heights are converted to rows of the playing field
(ball centre ``ram[54] - 46.5``, paddle centre ``ram[51] - 40``) and the ball's
horizontal position to ``ram[49] - 48.5``.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import acnomdp_envs  # noqa: E402,F401  (registers the ids)
from acnomdp_envs import build_acnomdp  # noqa: E402
from leaderboard.protocol import build_agent, load_agent_class  # noqa: E402

BALL_X, PADDLE_Y, BALL_Y = 49, 51, 54


@dataclass
class Trace:
    """Per env step of one game: ball and paddle positions, measured, true reward
    (and per decision its env steps)."""

    ball_x: list[float] = field(default_factory=list)
    ball_y: list[float] = field(default_factory=list)
    paddle_y: list[float] = field(default_factory=list)
    measured: tuple[bool, ...] = ()
    extrinsic: tuple[float, ...] = ()
    repeats: tuple[int, ...] = ()
    score: float = 0.0


def pong_env(interface: str, ram_log: Trace) -> gym.Env[Any, Any]:
    """``ACNOMDP-Pong-v0``'s env (as ``gym.make`` builds it) with the RAM recorded per step."""

    def record_ram(base: Any) -> Any:
        step = base.step

        def recording_step(action: Any) -> Any:
            out = step(action)
            ram = base.ale.getRAM()
            ball_in_play = bool(ram[BALL_X]) and bool(ram[BALL_Y])
            ram_log.ball_x.append(float(ram[BALL_X]) - 48.5 if ball_in_play else np.nan)
            ram_log.ball_y.append(float(ram[BALL_Y]) - 46.5 if ball_in_play else np.nan)
            ram_log.paddle_y.append(float(ram[PADDLE_Y]) - 40.0)
            return out

        base.step = recording_step  # the wrapper binds base.step when it is built
        return base

    return build_acnomdp("Pong", interface, wrap_base=record_ram)


def play(agent_name: str, weights: str, seed: int) -> Trace:
    """One greedy game of ``agent_name`` with ``weights`` on reset seed ``seed``."""
    interface = getattr(load_agent_class(agent_name), "interface", "measure")
    trace = Trace()
    env = pong_env(interface, trace)
    agent = build_agent(agent_name, env.observation_space, env.action_space, weights=weights)
    obs, info = env.reset(seed=seed)
    agent.reset(seed + 1)
    observe = getattr(agent, "observe", None)  # optional in the agent protocol
    while True:
        obs, reward, terminated, truncated, info = env.step(agent.act(obs))
        if observe is not None:
            observe(float(reward), bool(terminated), bool(truncated), info)
        if terminated or truncated:
            break
    truth = env.get_wrapper_attr("ground_truth")
    env.close()
    trace.measured = truth.step_measured
    trace.extrinsic = truth.step_extrinsic
    trace.repeats = truth.decision_env_steps
    trace.score = truth.extrinsic_return
    return trace


def point_window(trace: Trace, points: int, first: int = 1) -> tuple[int, int]:
    """``(begin, end)``: the env steps of points ``first`` .. ``first + points - 1``
    (1-based, as played; ``begin`` is the env step after the point before ``first``),
    cut at the game's last point; a ``first`` beyond the points played is an error."""
    scored = np.flatnonzero(np.asarray(trace.extrinsic) != 0.0)
    if first > max(len(scored), 1):
        raise ValueError(f"--first-point {first}: the game has {len(scored)} points")
    if not len(scored):
        return 0, len(trace.extrinsic)
    last = min(first + points - 1, len(scored))
    begin = int(scored[first - 2]) + 1 if 1 < first <= len(scored) else 0
    return begin, int(scored[last - 1]) + 1


def summary(name: str, trace: Trace, window: tuple[int, int]) -> dict[str, Any]:
    """Figures of the env steps in ``window``: measurements, towards/away fractions."""
    begin, end = window
    measured = np.asarray(trace.measured[begin:end])
    x = np.asarray(trace.ball_x[begin:end])
    towards = np.zeros(len(x), dtype=bool)
    towards[1:] = np.diff(x) > 0  # the agent's paddle is on the right
    away = np.zeros(len(x), dtype=bool)
    away[1:] = np.diff(x) < 0
    return {
        "run": name,
        "window": [begin, end],
        "env_steps": end - begin,
        "measurements": int(measured.sum()),
        "measured_fraction": round(float(measured.mean()), 3),
        "measured_fraction_ball_towards": round(float(measured[towards].mean()), 3)
        if towards.any()
        else None,
        "measured_fraction_ball_away": round(float(measured[away].mean()), 3)
        if away.any()
        else None,
        "points": [int(r) for r in np.asarray(trace.extrinsic[begin:end]) if r != 0.0],
        "game_points": "".join("+" if r > 0 else "-" for r in trace.extrinsic if r != 0.0),
        "game_score": trace.score,
        "game_env_steps": len(trace.measured),
        "game_measurements": int(np.sum(trace.measured)),
    }


def figure(traces: dict[str, tuple[Trace, tuple[int, int]]], path: Path) -> None:
    """One panel per run: heights, measured steps, points."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(traces), 1, figsize=(13, 3.4 * len(traces)), squeeze=False)
    for ax, (name, (trace, (begin, end))) in zip(axes[:, 0], traces.items(), strict=True):
        steps = end - begin
        t = np.arange(begin + 1, end + 1)
        ax.plot(t, trace.ball_y[begin:end], color="0.2", lw=1.2, label="ball height")
        ax.plot(t, trace.paddle_y[begin:end], color="tab:green", lw=1.2, label="agent's paddle")
        measured = np.flatnonzero(np.asarray(trace.measured[begin:end])) + begin + 1
        ax.vlines(measured, 172, 182, color="tab:blue", lw=0.8, label="measured env step")
        for i, r in enumerate(trace.extrinsic[begin:end]):
            if r != 0.0:
                ax.axvline(begin + i + 1, color="tab:green" if r > 0 else "tab:red", ls="--", lw=1)
        ax.set_ylim(195, -5)  # screen rows grow downwards
        ax.set_xlim(begin, end + 1)
        ax.set_ylabel("row of the field")
        n = len(measured)
        ax.set_title(
            f"{name}: {n} of {steps} env steps measured ({n / max(steps, 1):.0%}); "
            f"dashed: point lost (red) / won (green)",
            fontsize=10,
            loc="left",
        )
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper right", fontsize=8, ncol=3, frameon=False)
    axes[-1, 0].set_xlabel("env step of the game")
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - 0.25 / (3.4 * len(traces))))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def parse_run(text: str) -> tuple[str, str, str]:
    """``NAME=package.module:Class=weights.pt`` -> its three parts."""
    parts = text.split("=")
    if len(parts) != 3 or not all(parts):
        raise argparse.ArgumentTypeError(
            f"--run must be NAME=package.module:Class=WEIGHTS; got {text!r}"
        )
    return parts[0], parts[1], parts[2]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--run", type=parse_run, action="append", required=True)
    parser.add_argument("--points", type=int, default=2, help="points to draw (>= 1)")
    parser.add_argument(
        "--first-point", type=int, default=1, help="the first point drawn (1-based, >= 1)"
    )
    parser.add_argument("--seed", type=int, default=10000, help="the game's reset seed")
    parser.add_argument("--out", type=Path, default=Path("runs/pong/pong_raster.png"))
    args = parser.parse_args(argv)
    for flag, value in (("--points", args.points), ("--first-point", args.first_point)):
        if value < 1:
            parser.error(f"{flag} must be >= 1; got {value}")
    traces: dict[str, tuple[Trace, tuple[int, int]]] = {}
    for name, agent, weights in args.run:
        trace = play(agent, weights, args.seed)
        try:
            window = point_window(trace, args.points, args.first_point)
        except ValueError as e:
            parser.error(f"{name}: {e}")
        traces[name] = (trace, window)
        print(json.dumps(summary(name, trace, window)))
    figure(traces, args.out)
    print(json.dumps({"figure": str(args.out)}))


if __name__ == "__main__":
    main()
