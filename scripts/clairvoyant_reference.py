"""Trained clairvoyants: a track's upper reference from trained agents' control policies.

``scripts/probe_tracks.py`` takes a track's upper reference from a lean heuristic that
sees the true state every env step for free and is paid as an agent that never
measures. Where trained agents control better than that heuristic (LunarLander under
wind: the heuristic lands 64% of episodes, DMSOA 85-95%), the heuristic is no upper
reference. This script plays, for each trained run of a track, its *control* policy on
the true state every env step, never measuring (so paid exactly as the heuristic
clairvoyant): DMSOA's ``Q_c`` (the control of its greedy macro action; every DMSOA
decision is taken on a measured state, so the true state is in its training
distribution) and OSMBOA's control on the fresh, flagged state. The upper reference is
then the best mean costed return among the heuristic and these clairvoyants.

Episodes are reset with the probe seeds (20000 + i, disjoint from the leaderboard's and
the baselines' seeds); figures come from the env-side ground truth. Rows are appended to
``runs/probe_tracks/results.jsonl`` (the probe's own file, so ``--report`` there lists
them) one agent at a time, so a killed run resumes; ``--write-track`` stores the best
as the track file's ``references.upper`` (references are not part of the track hash).

Usage::

    python scripts/clairvoyant_reference.py --track lunarlander-wind-defer --episodes 300
    python scripts/clairvoyant_reference.py --track lunarlander-wind-defer --write-track
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

import probe_tracks  # noqa: E402

from leaderboard.tracks import is_success, load_track  # noqa: E402

#: Which probe setting each track was chosen from (its results sit under this key): the
#: proposed tracks, where trained agents' policies can play the true (vector) state.
TRACK_SETTINGS = {track: key for track, key, _ in probe_tracks.PROPOSED}


def trained_runs(track: str) -> list[dict[str, Any]]:
    """The reference entries on ``track`` that carry trained weights."""
    entries = json.loads((ROOT / "leaderboard" / "reference_entries.json").read_text())
    return [e for e in entries if track in e["tracks"] and e.get("weights")]


def load_agent(entry: dict[str, Any], env_kwargs: dict[str, Any], env_id: str) -> Any:
    """The entry's agent, built for its own interface and loaded with its weights."""
    import gymnasium as gym

    from baselines.dmsoa import DMSOA
    from baselines.osmboa import OSMBOA

    cls = {"macro": DMSOA, "measure": OSMBOA}[entry["interface"]]
    spec_env = gym.make(env_id, interface=entry["interface"], **env_kwargs)
    agent = cls(spec_env.observation_space, spec_env.action_space, **entry.get("agent_kwargs", {}))
    agent.load(ROOT / entry["weights"])
    spec_env.close()
    return agent


def play(env: Any, agent: Any, interface: str, n_controls: int, seed: int, own_k: bool) -> None:
    """One episode: the agent's policy on the true state, never measuring.

    ``own_k=False``: a decision every env step (the control of the greedy action);
    ``own_k=True`` (macro agents): the greedy ``(control, k)``, the control applied ``k``
    times, the next decision on the true state then: the agent's own trajectory,
    paid as if it never measured.
    """
    env.reset(seed=seed)
    agent.reset(seed)
    peek = env.env
    done = False
    while not done:
        true = np.asarray(peek.true_obs, dtype=np.float32)
        obs = true if interface == "macro" else np.append(true, np.float32(1.0))
        action = int(agent.act(obs))
        control, k = action % n_controls, (action // n_controls + 1 if own_k else 1)
        for _ in range(k):
            _, _, terminated, truncated, _ = env.step(control)  # measure bit 0: unmeasured
            done = terminated or truncated
            if done:
                break


def clairvoyant_name(entry: dict[str, Any], own_k: bool) -> str:
    return f"clairvoyant-{'macro-' if own_k else ''}{entry['entry']}"


def run(track_name: str, entry: dict[str, Any], episodes: int, own_k: bool) -> dict[str, Any]:
    """``episodes`` clairvoyant episodes of ``entry`` on the track's probe setting."""
    track = load_track(track_name)
    key = TRACK_SETTINGS[track_name]
    setting = next(s for s in probe_tracks.SETTINGS if s.key == key)
    env = probe_tracks.make_env(setting, clairvoyant=True)
    agent = load_agent(entry, dict(track.env_kwargs), track.env_id)
    n_controls = int(env.unwrapped.action_space.n)
    rows: dict[str, list[Any]] = {
        k: [] for k in ("costed", "extrinsic", "success", "env_steps", "measurements")
    }
    start = time.perf_counter()
    for i in range(episodes):
        play(env, agent, entry["interface"], n_controls, probe_tracks.SEED0 + i, own_k)
        truth = env.get_wrapper_attr("ground_truth")
        rows["costed"].append(truth.costed_return)
        rows["extrinsic"].append(truth.extrinsic_return)
        rows["success"].append(bool(is_success(track.success, truth)))
        rows["env_steps"].append(truth.env_steps)
        rows["measurements"].append(truth.measurements)
    return {
        "setting": key,
        "env_id": setting.env_id,
        "env_kwargs": setting.env_kwargs,
        "agent": clairvoyant_name(entry, own_k),
        "weights": entry["weights"],
        "episodes": episodes,
        "seeds": [probe_tracks.SEED0, probe_tracks.SEED0 + episodes - 1],
        "wall_s": round(time.perf_counter() - start, 2),
        **rows,
    }


def check_setting(track_name: str) -> None:
    """The probe setting must be the track's env: same kwargs as the track file."""
    track = load_track(track_name)
    setting = next(s for s in probe_tracks.SETTINGS if s.key == TRACK_SETTINGS[track_name])
    probe_env = probe_tracks.make_env(setting)
    track_kwargs = {k: v for k, v in track.env_kwargs.items()}
    spec_kwargs = probe_env.spec.kwargs if probe_env.spec is not None else {}
    for name, value in track_kwargs.items():
        if spec_kwargs.get(name) != value:
            raise SystemExit(
                f"probe setting {setting.key} differs from track {track_name} in {name}: "
                f"{spec_kwargs.get(name)!r} != {value!r}"
            )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--track", required=True, choices=sorted(TRACK_SETTINGS))
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "probe_tracks")
    parser.add_argument(
        "--write-track",
        action="store_true",
        help="store the best clairvoyant as the track file's references.upper",
    )
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1; got {args.episodes}")
    check_setting(args.track)
    path = args.out / "results.jsonl"
    results = probe_tracks.load(path)
    key = TRACK_SETTINGS[args.track]
    args.out.mkdir(parents=True, exist_ok=True)
    for entry in trained_runs(args.track):
        for own_k in (False, True) if entry["interface"] == "macro" else (False,):
            name = clairvoyant_name(entry, own_k)
            if (key, name) in results and results[(key, name)]["episodes"] >= args.episodes:
                continue
            row = run(args.track, entry, args.episodes, own_k)
            with path.open("a") as fh:
                fh.write(json.dumps(row) + "\n")
            results[(key, name)] = row
            print(f"{name}: {probe_tracks.summary(row)['costed_mean']:.2f}", flush=True)
    candidates = [a for (k, a) in results if k == key and a.startswith("clairvoyant")]
    print(f"| {args.track} ({key}) | landed | mean costed return [95% CI] | env steps |")
    print("|---|---|---|---|")
    for name in sorted(candidates):
        s = probe_tracks.summary(results[(key, name)])
        lo, hi = s["costed_ci95"]
        print(
            f"| {name} | {100 * s['success']:.0f}% | {s['costed_mean']:.2f} "
            f"[{lo:.2f}, {hi:.2f}] | {s['env_steps_mean']:.1f} |"
        )
    if args.write_track:
        track_path = ROOT / "leaderboard" / "tracks" / f"{args.track}.json"
        doc = json.loads(track_path.read_text())
        current = doc["references"]["upper"]
        if current["how"].startswith("clairvoyant: the task's lean controller"):
            heuristic = float(current["score"])
        else:  # written by this script before: the heuristic's figure is in its text
            heuristic = float(
                re.search(r"lean heuristic clairvoyant \(([-0-9.]+)", current["how"])[1]
            )
        trained = [a for a in candidates if a != "clairvoyant"]
        best = max(trained, key=lambda a: float(np.mean(results[(key, a)]["costed"])))
        row = results[(key, best)]
        s = probe_tracks.summary(row)
        if s["costed_mean"] <= heuristic:
            print(f"the heuristic clairvoyant ({heuristic}) stays the upper reference")
            return 0
        doc["references"]["upper"] = {
            "score": round(s["costed_mean"], 2),
            "ci": [round(v, 2) for v in s["costed_ci95"]],
            "how": (
                f"{best}: the trained run's policy ({row['weights']}) on the true state, "
                "never measuring, so paid as an agent that never measures; the best of "
                f"{len(trained)} trained clairvoyants (every run's control each env step; "
                "DMSOA runs also with their own repeat counts) and of the lean heuristic "
                f"clairvoyant ({heuristic}), "
                f"scripts/clairvoyant_reference.py; {row['episodes']} episodes, probe seeds "
                f"{row['seeds'][0]}-{row['seeds'][1]}"
            ),
        }
        track_path.write_text(json.dumps(doc, indent=2) + "\n")
        load_track(str(track_path))  # still a valid track
        print(f"wrote references.upper = {doc['references']['upper']} to {track_path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
