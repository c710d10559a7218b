"""Probe sensor prices for the deep sensor tracks, and their reference scores.

Sibling of ``scripts/probe_tracks.py`` (its controllers, models and statistics) for
envs with several sensors (``sensors=``, docs/sensors.md). For each setting it plays,
on the measure interface:

* ``mpc:<pattern>``: the lean model-predictive controller of ``probe_tracks.py`` on
  its belief, choosing at decision ``t`` the sensor ``pattern[t % len(pattern)]``
  (``0``: no reading, ``s``: sensor ``s``). The belief is the model's one-step
  prediction from the previous belief and the chosen control; the features the read
  sensor reveals are then replaced by its reading (an exact sensor), or moved toward
  it by :data:`NOISY_GAIN` (a noisy one: a constant-gain filter).
  A *single-sensor* pattern uses one sensor only; a *mixed* one at least two.
* ``clairvoyant``: the controller on the true state every env step, reading nothing
  (the upper reference: on these settings every reading pays less than no reading).
* The no-training agents of ``baselines.reference_agents`` (random control; random,
  always, never, every-3 measure rules, reading sensor 1): the best is the lower
  reference.

Episodes are reset with seeds 20000 + i (disjoint from the leaderboard's 10000+ and
the baselines' seeds); per episode the costed return, success (the leaderboard's rule)
and the readings per sensor come from the env-side ground truth
(``SensorGroundTruth``). Results are appended to
``runs/probe_sensor_tracks/results.jsonl`` one (setting, agent) at a time, so a killed
run resumes. ``--report`` prints, per setting, the best single-sensor and the best
mixed pattern with percentile-bootstrap 95% intervals and the *margin*: (best mixed -
best single) over the normalized range (clairvoyant - best no-training); a setting
passes when the margin is at least 5%.

Usage::

    nice -n 10 python scripts/probe_sensor_tracks.py --settings CartPole/noisy-a
    python scripts/probe_sensor_tracks.py --report
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import acnomdp_envs  # noqa: F401  (registers the ids)
from acnomdp_envs import build_acnomdp
from acnomdp_envs.defaults import TASKS
from acnomdp_envs.rules.sensors import Exact, Gaussian, Sensor

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # baselines/ and leaderboard/ from a checkout
sys.path.insert(0, str(ROOT / "scripts"))

from probe_tracks import (  # noqa: E402
    SUCCESS,
    CartPoleController,
    LunarLanderController,
    Peek,
    bootstrap_ci,
)

from baselines.reference_agents import (  # noqa: E402
    AlwaysMeasure,
    MeasureEveryK,
    NeverMeasure,
    RandomAgent,
)
from leaderboard.tracks import is_success  # noqa: E402

SEED0 = 20_000
PASS_SHARE = 0.05
NOISY_GAIN = 0.5
CONTROLLERS: dict[str, Any] = {"CartPole": CartPoleController, "LunarLander": LunarLanderController}


@dataclass(frozen=True)
class Setting:
    """One task with one sensor suite: the env id, its kwargs, the patterns probed."""

    task: str
    label: str
    env_kwargs: dict[str, Any]
    patterns: tuple[str, ...]

    @property
    def env_id(self) -> str:
        return TASKS[self.task].env_id

    @property
    def key(self) -> str:
        return f"{self.task}/{self.label}"

    @property
    def sensors(self) -> list[Sensor]:
        return [Sensor.from_dict(d) for d in self.env_kwargs["sensors"]]


def every(k: int, sensor: int) -> str:
    """The pattern reading ``sensor`` every ``k``-th decision."""
    return "0" * (k - 1) + str(sensor)


def interleaved(exact_every: int, noisy_every: int) -> str:
    """Sensor 1 every ``exact_every``-th decision, sensor 2 every ``noisy_every``-th of
    the others."""
    out = []
    for i in range(exact_every):
        if (i + 1) % exact_every == 0:
            out.append("1")
        elif (i + 1) % noisy_every == 0:
            out.append("2")
        else:
            out.append("0")
    return "".join(out)


def cartpole_setting(
    label: str, noisy_price: float, std: tuple[float, ...], features: tuple[int, ...] | None = None
) -> Setting:
    """CartPole, sticky p = 0.1, bonus, withhold, 200 steps: exact (2.0) + noisy (of
    ``features``, all by default)."""
    sensors = [
        Sensor("exact", 2.0).as_dict(),
        Sensor("noisy", noisy_price, Gaussian(std), features=features).as_dict(),
    ]
    patterns = (
        *(every(k, 1) for k in (1, 2, 3, 5, 10)),
        *(every(k, 2) for k in (1, 2, 3, 5)),
        *(interleaved(e, n) for e in (3, 5, 10, 20) for n in (1, 2)),
        "0",
    )
    kwargs = {"cost": 2.0, "sticky_actions": 0.1, "sensors": sensors}
    return Setting("CartPole", label, kwargs, patterns)


#: LunarLander's feature groups (observation indices) in sensor order.
LANDER_GROUPS = (("position", (0, 1)), ("velocity", (2, 3)), ("angle", (4, 5)), ("legs", (6, 7)))


def lander_setting(label: str, prices: tuple[float, float, float, float]) -> Setting:
    """LunarLander (bonus, defer, 400 steps): one exact sensor per feature group."""
    sensors = [
        Sensor(name, price, features=feats).as_dict()
        for (name, feats), price in zip(LANDER_GROUPS, prices, strict=True)
    ]
    patterns = (
        *(every(k, s) for s in (1, 2, 3) for k in (1, 2)),
        "4",
        "0",
        "23",
        "123",
        "1234",
        "2323231",
        "23231",
        "2312",
        "232314",
        "3232321",
    )
    return Setting("LunarLander", label, {"reward_mode": "defer", "sensors": sensors}, patterns)


SETTINGS: tuple[Setting, ...] = (
    cartpole_setting("noisy-a", 1.25, (0.1, 0.2, 0.02, 0.2)),
    cartpole_setting("noisy-b", 1.25, (0.2, 0.4, 0.04, 0.4)),
    cartpole_setting("noisy-c", 1.5, (0.1, 0.2, 0.02, 0.2)),
    # the cheap sensor reads positions only (cart position, pole angle), like docs/sensors.md
    cartpole_setting("positions-a", 1.25, (0.05, 0.0, 0.01, 0.0), (0, 2)),
    cartpole_setting("positions-b", 1.25, (0.1, 0.0, 0.02, 0.0), (0, 2)),
    # ... or velocities only (cart and pole), at a price close to an unmeasured step's
    cartpole_setting("velocities-a", 1.1, (0.0, 0.1, 0.0, 0.1), (1, 3)),
    cartpole_setting("velocities-b", 1.1, (0.0, 0.2, 0.0, 0.2), (1, 3)),
    lander_setting("groups-a", (0.1, 0.1, 0.1, 0.02)),
    lander_setting("groups-b", (0.05, 0.1, 0.2, 0.01)),
)

REFERENCE_AGENTS: dict[str, tuple[type, dict[str, Any]]] = {
    "random": (RandomAgent, {}),
    "always": (AlwaysMeasure, {}),
    "never": (NeverMeasure, {}),
    "every-3": (MeasureEveryK, {"k": 3}),
}


def agent_names(setting: Setting) -> list[str]:
    return [*(f"mpc:{p}" for p in setting.patterns), "clairvoyant", *REFERENCE_AGENTS]


def make_env(setting: Setting, clairvoyant: bool = False) -> Any:
    if not clairvoyant:
        return gym.make(setting.env_id, **setting.env_kwargs)
    kwargs = dict(setting.env_kwargs)
    return build_acnomdp(
        setting.task, "measure", kwargs.pop("cost", None), wrap_base=Peek, **kwargs
    )


def play_mpc(env: Any, ctrl: Any, setting: Setting, pattern: str, seed: int) -> None:
    """One episode of the controller reading the sensors of ``pattern`` in turn."""
    sensors = setting.sensors
    n = ctrl.n_controls
    obs, _ = env.reset(seed=seed)
    d = len(obs) - len(sensors)
    belief = np.array(ctrl.state_of(obs), dtype=np.float64)
    t, done = 0, False
    while not done:
        control = ctrl.control(belief)
        choice = int(pattern[t % len(pattern)])
        obs, _, terminated, truncated, _ = env.step(control + n * choice)
        belief = np.array(ctrl.predict(belief, control), dtype=np.float64)
        if choice:
            sensor = sensors[choice - 1]
            feats = list(sensor.features) if sensor.features is not None else list(range(d))
            gain = 1.0 if isinstance(sensor.noise, Exact) else NOISY_GAIN
            reading = np.asarray(obs[feats], dtype=np.float64)
            belief[feats] += gain * (reading - belief[feats])
        done, t = terminated or truncated, t + 1


def play_clairvoyant(env: Any, ctrl: Any, seed: int) -> None:
    env.reset(seed=seed)
    done = False
    while not done:
        control = ctrl.control(ctrl.state_of(np.asarray(env.env.true_obs)))
        _, _, terminated, truncated, _ = env.step(control)
        done = terminated or truncated


def play_reference(env: Any, agent: Any, seed: int) -> None:
    obs, _ = env.reset(seed=seed)
    agent.reset(seed)
    done = False
    while not done:
        obs, _, terminated, truncated, _ = env.step(agent.act(obs))
        done = terminated or truncated


def run_agent(setting: Setting, name: str, episodes: int) -> dict[str, Any]:
    """Play ``episodes`` episodes of agent ``name``; per-episode figures from the truth."""
    env = make_env(setting, clairvoyant=name == "clairvoyant")
    ctrl = CONTROLLERS[setting.task]()
    agent = None
    if name in REFERENCE_AGENTS:
        cls, kw = REFERENCE_AGENTS[name]
        agent = cls(env.observation_space, env.action_space, sensors=len(setting.sensors), **kw)
    rows: dict[str, list[Any]] = {k: [] for k in ("costed", "success", "env_steps", "readings")}
    start = time.perf_counter()
    for i in range(episodes):
        seed = SEED0 + i
        if name == "clairvoyant":
            play_clairvoyant(env, ctrl, seed)
        elif agent is not None:
            play_reference(env, agent, seed)
        else:
            play_mpc(env, ctrl, setting, name.split(":", 1)[1], seed)
        truth = env.get_wrapper_attr("ground_truth")
        rows["costed"].append(truth.costed_return)
        rows["success"].append(bool(is_success(SUCCESS[setting.task], truth)))
        rows["env_steps"].append(truth.env_steps)
        rows["readings"].append(list(getattr(truth, "sensor_readings", ())))
    return {
        "setting": setting.key,
        "env_id": setting.env_id,
        "env_kwargs": setting.env_kwargs,
        "agent": name,
        "episodes": episodes,
        "seeds": [SEED0, SEED0 + episodes - 1],
        "wall_s": round(time.perf_counter() - start, 2),
        **rows,
    }


def load(path: Path) -> dict[tuple[str, str], dict[str, Any]]:
    if not path.exists():
        return {}
    out = {}
    for line in path.read_text().splitlines():
        row = json.loads(line)
        out[(row["setting"], row["agent"])] = row
    return out


def sensors_used(name: str) -> set[str]:
    return set(name.split(":", 1)[1]) - {"0"} if name.startswith("mpc:") else set()


def analyse(results: dict[tuple[str, str], dict[str, Any]], setting: Setting) -> dict[str, Any]:
    """Lower/upper references, best single-sensor and mixed pattern, the margin."""
    key = setting.key
    rows = {a: results[(key, a)] for a in agent_names(setting) if (key, a) in results}
    mean = {a: float(np.mean(r["costed"])) for a, r in rows.items()}
    refs = [a for a in REFERENCE_AGENTS if a in rows]
    if not refs or "clairvoyant" not in rows:
        raise ValueError(f"setting {key!r} needs the reference agents and the clairvoyant")
    lower = max(refs, key=mean.__getitem__)
    single = [a for a in rows if len(sensors_used(a)) <= 1 and a.startswith("mpc:")]
    mixed = [a for a in rows if len(sensors_used(a)) >= 2]
    best_single = max(single, key=mean.__getitem__)
    best_mixed = max(mixed, key=mean.__getitem__)
    span = mean["clairvoyant"] - mean[lower]

    def stat(a: str) -> dict[str, Any]:
        r = rows[a]
        return {
            "agent": a,
            "mean": round(mean[a], 3),
            "ci95": [round(v, 3) for v in bootstrap_ci(r["costed"])],
            "normalized": round((mean[a] - mean[lower]) / span, 3),
            "success": round(float(np.mean(r["success"])), 3),
            "readings": [round(float(v), 2) for v in np.mean(r["readings"], axis=0)],
            "episodes": r["episodes"],
            "seeds": r["seeds"],
        }

    margin = (mean[best_mixed] - mean[best_single]) / span
    return {
        "setting": key,
        "lower": stat(lower),
        "upper": stat("clairvoyant"),
        "best_single": stat(best_single),
        "best_mixed": stat(best_mixed),
        "margin": round(margin, 3),
        "passes": bool(margin >= PASS_SHARE),
        "all": [stat(a) for a in rows],
    }


def report(results: dict[tuple[str, str], dict[str, Any]]) -> None:
    for setting in SETTINGS:
        try:
            a = analyse(results, setting)
        except ValueError:
            continue
        print(f"\n## {setting.key}  margin {a['margin']:.3f}  passes {a['passes']}")
        print("| agent | mean [95% CI] | normalized | success | readings per sensor |")
        print("|---|---|---|---|---|")
        for s in sorted(a["all"], key=lambda s: -s["mean"]):
            lo, hi = s["ci95"]
            print(
                f"| {s['agent']} | {s['mean']:.2f} [{lo:.2f}, {hi:.2f}] | {s['normalized']:.2f} "
                f"| {s['success']:.0%} | {s['readings']} |"
            )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "probe_sensor_tracks")
    parser.add_argument("--settings", default=None, help="comma-separated setting keys")
    parser.add_argument("--report", action="store_true", help="print the tables only")
    parser.add_argument("--json", type=Path, default=None, help="write the analyses here")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1; got {args.episodes}")
    known = {s.key for s in SETTINGS}
    chosen = args.settings.split(",") if args.settings else sorted(known)
    if set(chosen) - known:
        parser.error(f"--settings must be among {sorted(known)}; got {chosen}")
    path = args.out / "results.jsonl"
    results = load(path)
    if not args.report and args.json is None:
        args.out.mkdir(parents=True, exist_ok=True)
        for setting in SETTINGS:
            if setting.key not in chosen:
                continue
            for name in agent_names(setting):
                done = results.get((setting.key, name))
                if done is not None and done["episodes"] >= args.episodes:
                    continue
                row = run_agent(setting, name, args.episodes)
                with path.open("a") as f:
                    f.write(json.dumps(row) + "\n")
                results[(setting.key, name)] = row
                print(f"{setting.key} {name}: {np.mean(row['costed']):.2f} ({row['wall_s']} s)")
    report(results)
    if args.json is not None:
        out = [analyse(results, s) for s in SETTINGS if s.key in chosen]
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
