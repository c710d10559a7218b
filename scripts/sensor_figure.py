"""Figure of which features were read when, by which sensor (``docs/sensors_readings.png``).

    python scripts/sensor_figure.py --out docs/sensors_readings.png

Plays one seeded episode of ``ACNOMDP-CartPole-v0`` with two sensors -- ``exact`` (every
feature, the id's cost 1.1) and ``cheap`` (cart position and pole angle only, Gaussian
noise, a quarter of the price) -- in ``obs_mode="dict"``, under a fixed schedule (the
cheap sensor every 2nd decision, the exact one every 6th, otherwise none) and a lean
controller on what it observes (push toward ``angle + 0.5 * angular velocity``). The
figure has one row per feature and one column per env step, coloured by the sensor whose
reading the observation shows for that feature at that step (white: a stale feature),
and prints one JSON line: env steps, readings per sensor and price paid per sensor (from
the env-side ground truth).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np

import acnomdp_envs  # noqa: F401  (registers the ids)
from acnomdp_envs.rules.sensors import Gaussian, Sensor

FEATURES = ("cart position", "cart velocity", "pole angle", "pole angular velocity")
SENSORS = (
    Sensor("exact", 1.1),
    Sensor("cheap", 0.275, Gaussian((0.05, 0.0, 0.01, 0.0)), features=(0, 2)),
)


def play(seed: int, steps: int) -> tuple[np.ndarray, dict[str, object]]:
    """Per env step and feature: the sensor (1..m) whose fresh reading is shown, else 0."""
    env = gym.make("ACNOMDP-CartPole-v0", obs_mode="dict", sensors=list(SENSORS))
    obs, _ = env.reset(seed=seed)
    fresh: list[np.ndarray] = []
    for t in range(steps):
        x = obs["observation"]
        control = int(x[2] + 0.5 * x[3] > 0)
        choice = 1 if t % 6 == 5 else 2 if t % 2 == 1 else 0
        obs, _, terminated, truncated, _ = env.step(control + 2 * choice)
        fresh.append(np.where(obs["feature_age"] == 0, obs["feature_sensor"], 0))
        if terminated or truncated:
            break
    truth = env.get_wrapper_attr("ground_truth")
    summary = {
        "env_steps": truth.env_steps,
        "readings": dict(zip(truth.sensor_names, truth.sensor_readings, strict=True)),
        "price_paid": dict(zip(truth.sensor_names, truth.sensor_price_paid, strict=True)),
        "costed_return": truth.costed_return,
    }
    return np.array(fresh).T, summary


def draw(fresh: np.ndarray, out: Path) -> None:
    """The raster: features by env steps, coloured by the reading's sensor."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    colours = ["#ffffff", "#1f77b4", "#ff7f0e"]
    fig, ax = plt.subplots(figsize=(8, 2.2), dpi=90)
    ax.imshow(
        fresh, aspect="auto", cmap=ListedColormap(colours), vmin=0, vmax=2, interpolation="nearest"
    )
    ax.set_yticks(range(len(FEATURES)), FEATURES, fontsize=8)
    ax.set_xlabel("env step", fontsize=8)
    ax.tick_params(axis="x", labelsize=8)
    handles = [Patch(color=c, label=s.name) for c, s in zip(colours[1:], SENSORS, strict=True)]
    handles.append(Patch(facecolor="#ffffff", edgecolor="#999999", label="stale"))
    ax.legend(handles=handles, fontsize=7, loc="upper right", bbox_to_anchor=(1.0, 1.35), ncol=3)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/sensors/readings.png"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=60)
    args = parser.parse_args(argv)
    fresh, summary = play(args.seed, args.steps)
    draw(fresh, args.out)
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
