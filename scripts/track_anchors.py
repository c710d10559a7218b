"""A track's three anchors, measured on fresh seeds and stored with its references.

The board's normalized score has two anchors (0 = ``references.lower``, 1 =
``references.upper``); this script re-measures both on many episodes and adds the third,
``references.always``: **always-measure with the best controller**, what the task pays an
agent that controls as well as the best trained agent but measures every env step (the
plain-MDP agent paying for every measurement). Its normalized score says whether
measuring less pays on the track.

Agents (``--agents``, comma-separated):

* the no-training agents of :data:`probe_tracks.REFERENCE_AGENTS` (``random``,
  ``always``, ``never``, ``every-2/3/5``, random control) on the track's env, measure
  interface: the best one is the lower reference;
* ``clairvoyant``: the task's lean controller (``scripts/probe_tracks.py``) on the true
  state every env step, never measuring;
* ``clairvoyant-<entry>`` / ``clairvoyant-macro-<entry>``: a published trained run's
  control on the true state, never measuring (``scripts/clairvoyant_reference.py``): a
  decision every env step, or (macro runs) its own repeat counts.

A clairvoyant never measures, so it is paid as an agent that never measures: the best
clairvoyant is an upper reference candidate. The same trajectory with every env step
measured is an always-measure agent, and on a bonus track measuring every step pays
exactly the true extrinsic return (no bonus is earned), so each trained clairvoyant's
extrinsic return is its always-measure score (``tests/test_scripts.py`` plays both and
checks it episode by episode). The always anchor is the best of them.

Episodes are reset with seeds ``21000 + i`` (:data:`SEED0`): disjoint from the probe
seeds 20000-20299 that chose the tracks' settings and their first references, from the
leaderboard's secret seeds (checked against every published result file) and from the
baselines' training seeds. Rows of :data:`CHUNK` episodes are appended to
``runs/track_anchors/results.jsonl`` as they finish, so a killed run loses at most one
chunk and resumes. ``--write`` stores the anchors in ``leaderboard/tracks/<track>.json``
(references are not part of the track hash: published results stay valid).

Usage::

    nice -n 10 python scripts/track_anchors.py --track lunarlander-wind-defer \\
        --agents never,random,always,every-2,every-3,every-5 --episodes 1000
    nice -n 10 python scripts/track_anchors.py --track lunarlander-wind-defer \\
        --agents clairvoyant-dmsoa-seed1,clairvoyant-macro-dmsoa-seed1 --episodes 1000
    python scripts/track_anchors.py --track lunarlander-wind-defer --write
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

import clairvoyant_reference  # noqa: E402
import probe_tracks  # noqa: E402

from acnomdp_envs import build_acnomdp  # noqa: E402
from acnomdp_envs.defaults import TASKS  # noqa: E402
from leaderboard.tracks import Track, is_success, load_track  # noqa: E402

SEED0 = 21_000
CHUNK = 50
#: The fewest episodes of a no-training agent the lower reference is taken from
#: (``--write``; ``--min-lower-episodes`` lowers it where games are slow, and the
#: anchor's ``how`` states the count).
MIN_LOWER_EPISODES = 1000

#: Uppers that are exact, not measured: they bound every policy and are kept.
EXACT_UPPER = ("ceiling", "exact optimum")


def task_of(track: Track) -> str:
    """The task name (``TASKS`` key) of the track's env id."""
    for name, task in TASKS.items():
        if task.env_id == track.env_id:
            return name
    raise ValueError(f"track {track.name!r}: env id {track.env_id!r} is no registered task")


def trained_entry(track: Track, agent: str) -> tuple[dict[str, Any], bool]:
    """The published run behind ``clairvoyant[-macro]-<entry>`` and whether it is own-k."""
    own_k = agent.startswith("clairvoyant-macro-")
    name = agent.removeprefix("clairvoyant-macro-" if own_k else "clairvoyant-")
    for entry in clairvoyant_reference.trained_runs(track.name):
        if entry["entry"] == name and (entry["interface"] == "macro" or not own_k):
            return entry, own_k
    runs = [e["entry"] for e in clairvoyant_reference.trained_runs(track.name)]
    raise ValueError(f"agent {agent!r}: no trained run {name!r} on {track.name} (runs: {runs})")


def check_agent(track: Track, agent: str) -> None:
    """Raise ``ValueError`` naming ``agent`` when it cannot play ``track``."""
    if agent in probe_tracks.REFERENCE_AGENTS:
        return
    if agent == "clairvoyant":
        if task_of(track) not in probe_tracks.CONTROLLERS:
            raise ValueError(f"agent 'clairvoyant': no lean controller for {track.env_id}")
        return
    if agent.startswith("clairvoyant-"):
        trained_entry(track, agent)
        return
    allowed = [*probe_tracks.REFERENCE_AGENTS, "clairvoyant", "clairvoyant-<entry>"]
    raise ValueError(f"agent must be one of {allowed}; got {agent!r}")


class Player:
    """One agent on one track: plays episode ``i`` (reset seed ``SEED0 + i``)."""

    def __init__(self, track: Track, agent: str) -> None:
        check_agent(track, agent)
        self.track, self.agent = track, agent
        kwargs = dict(track.env_kwargs)
        if agent in probe_tracks.REFERENCE_AGENTS:
            self.env = gym.make(track.env_id, **kwargs)
            cls, kw = probe_tracks.REFERENCE_AGENTS[agent]
            self.policy = cls(self.env.observation_space, self.env.action_space, **kw)
            return
        cost = kwargs.pop("cost", None)
        self.env = build_acnomdp(
            task_of(track), "measure", cost, wrap_base=probe_tracks.Peek, **kwargs
        )
        self.n_controls = int(self.env.unwrapped.action_space.n)  # type: ignore[attr-defined]
        if agent == "clairvoyant":
            self.controller = probe_tracks.CONTROLLERS[task_of(track)]()
        else:
            import torch

            torch.set_num_threads(1)  # one core: the machine is shared
            self.entry, self.own_k = trained_entry(track, agent)
            self.policy = clairvoyant_reference.load_agent(
                self.entry, dict(track.env_kwargs), track.env_id
            )

    def play(self, seed: int) -> None:
        if self.agent in probe_tracks.REFERENCE_AGENTS:
            probe_tracks.play_reference(self.env, self.policy, seed)
        elif self.agent == "clairvoyant":
            probe_tracks.play_clairvoyant(self.env, self.controller, seed)
        else:
            interface = self.entry["interface"]
            clairvoyant_reference.play(
                self.env, self.policy, interface, self.n_controls, seed, self.own_k
            )

    def chunk(self, first: int, episodes: int) -> dict[str, Any]:
        """Episodes ``first .. first + episodes - 1`` as one result row."""
        rows: dict[str, list[Any]] = {
            k: [] for k in ("costed", "extrinsic", "success", "env_steps", "measurements")
        }
        start = time.perf_counter()
        for i in range(first, first + episodes):
            self.play(SEED0 + i)
            truth = self.env.get_wrapper_attr("ground_truth")
            rows["costed"].append(float(truth.costed_return))
            rows["extrinsic"].append(float(truth.extrinsic_return))
            rows["success"].append(bool(is_success(self.track.success, truth)))
            rows["env_steps"].append(int(truth.env_steps))
            rows["measurements"].append(int(truth.measurements))
        return {
            "track": self.track.name,
            "track_sha256": self.track.sha256,
            "agent": self.agent,
            "first": first,
            "seeds": [SEED0 + first, SEED0 + first + episodes - 1],
            "wall_s": round(time.perf_counter() - start, 2),
            **rows,
        }


def load(path: Path) -> dict[tuple[str, str], dict[str, Any]]:
    """The rows of ``path`` merged per (track, agent): episodes in seed order, the
    contiguous run from episode 0 (a chunk after a gap is ignored)."""
    chunks: dict[tuple[str, str], list[dict[str, Any]]] = {}
    if path.exists():
        for line in path.read_text().splitlines():
            row = json.loads(line)
            chunks.setdefault((row["track"], row["agent"]), []).append(row)
    merged = {}
    for key, rows in chunks.items():
        out: dict[str, Any] = {k: [] for k in ("costed", "extrinsic", "success")}
        out.update(env_steps=[], measurements=[], wall_s=0.0, track_sha256=rows[0]["track_sha256"])
        for row in sorted(rows, key=lambda r: r["first"]):
            if row["first"] != len(out["costed"]):
                continue
            for k in ("costed", "extrinsic", "success", "env_steps", "measurements"):
                out[k] += row[k]
            out["wall_s"] += row["wall_s"]
        out["agent"], out["episodes"] = key[1], len(out["costed"])
        out["seeds"] = [SEED0, SEED0 + out["episodes"] - 1]
        merged[key] = out
    return merged


def published_reset_seeds(track: Track) -> set[int]:
    """Every reset seed in the track's published result files."""
    seeds = set()
    for path in (ROOT / "leaderboard" / "results" / track.name).glob("*.jsonl"):
        for line in path.read_text().splitlines():
            record = json.loads(line)
            if "reset_seed" in record:
                seeds.add(int(record["reset_seed"]))
    return seeds


def run(track: Track, agents: list[str], episodes: int, path: Path) -> None:
    """Play each agent up to ``episodes`` episodes, a chunk at a time, appending rows."""
    clash = published_reset_seeds(track) & set(range(SEED0, SEED0 + episodes))
    if clash:
        raise SystemExit(f"{track.name}: reset seeds {sorted(clash)[:5]} are published ones")
    path.parent.mkdir(parents=True, exist_ok=True)
    for agent in agents:
        done = load(path).get((track.name, agent), {"episodes": 0})["episodes"]
        if done >= episodes:
            continue
        player = Player(track, agent)
        for first in range(done, episodes, CHUNK):
            row = player.chunk(first, min(CHUNK, episodes - first))
            with path.open("a") as fh:
                fh.write(json.dumps(row) + "\n")
            print(
                f"{track.name} {agent} {first + len(row['costed'])}/{episodes}: "
                f"costed {np.mean(row['costed']):.2f} ({row['wall_s']:.1f} s)",
                flush=True,
            )


def _anchor(row: dict[str, Any], values: str, how: str) -> dict[str, Any]:
    data = row[values]
    return {
        "score": round(float(np.mean(data)), 4),
        "ci": [round(v, 4) for v in probe_tracks.bootstrap_ci(data)],
        "how": f"{how}; {row['episodes']} episodes, seeds {row['seeds'][0]}-{row['seeds'][1]} "
        "(scripts/track_anchors.py)",
        "episodes": row["episodes"],
    }


def _lower(track: Track, mine: dict[str, dict[str, Any]], min_lower: int) -> dict[str, Any]:
    """The best no-training agent with at least ``min_lower`` episodes, as an anchor."""
    lows = [r for a, r in mine.items() if a in probe_tracks.REFERENCE_AGENTS]
    lows = [r for r in lows if r["episodes"] >= min_lower]
    if not lows:
        raise ValueError(f"{track.name}: no no-training agent has {min_lower} episodes")
    best_low = max(lows, key=lambda r: float(np.mean(r["costed"])))
    names = ", ".join(sorted(r["agent"] for r in lows))
    return _anchor(
        best_low,
        "costed",
        f"{best_low['agent']}: the best mean costed return of the no-training agents "
        f"of baselines.reference_agents (random control; {names}), measure interface",
    )


def anchors(
    track: Track,
    results: dict[tuple[str, str], dict[str, Any]],
    min_lower: int = MIN_LOWER_EPISODES,
    keep_lower: bool = False,
) -> dict[str, Any]:
    """The track's ``references`` (lower, upper, always) from the measured rows; the
    lower one from the no-training agents with at least ``min_lower`` episodes, or the
    stored one with ``keep_lower`` (``--keep-lower``: where none was measured)."""
    mine = {a: r for (t, a), r in results.items() if t == track.name}
    stale = sorted(a for a, r in mine.items() if r["track_sha256"] != track.sha256)
    if stale:
        raise ValueError(f"{track.name}: rows of {stale} were played on another track version")
    if keep_lower:
        if "lower" not in track.references:
            raise ValueError(f"{track.name}: --keep-lower, but the track stores no lower reference")
        out = {"lower": track.references["lower"]}
    else:
        out = {"lower": _lower(track, mine, min_lower)}
    current = track.references.get("upper", {})
    clairs = [r for a, r in mine.items() if a.startswith("clairvoyant")]
    if any(word in current.get("how", "") for word in EXACT_UPPER):
        out["upper"] = current
    elif clairs:
        best = max(clairs, key=lambda r: float(np.mean(r["costed"])))
        played = ", ".join(sorted(r["agent"] for r in clairs))
        out["upper"] = _anchor(
            best,
            "costed",
            f"{best['agent']}: the best of the clairvoyants played ({played}), each "
            "deciding on the true state (every env step; clairvoyant-macro-*: at the run's "
            "own repeat counts), never measuring, so paid as an agent that never measures",
        )
    else:
        raise ValueError(f"{track.name}: no clairvoyant measured and no exact upper reference")
    trained = [r for a, r in mine.items() if a.startswith("clairvoyant-")]
    if track.optimum:
        from acnomdp_envs.tabular import reference_values

        value = float(reference_values(track.env_id, **track.env_kwargs)["always_measure"]["value"])
        out["always"] = {
            "score": round(value, 4),
            "ci": [round(value, 4), round(value, 4)],
            "how": "exact: the optimal policy of the measure interface that measures every "
            "step (acnomdp_envs.tabular.reference_values, always_measure)",
        }
    elif trained:
        if track.env_kwargs.get("cost_model", "bonus") != "bonus":
            raise ValueError(f"{track.name}: the always anchor needs the bonus cost model")
        best = max(trained, key=lambda r: float(np.mean(r["extrinsic"])))
        out["always"] = _anchor(
            best,
            "extrinsic",
            f"{best['agent'].replace('clairvoyant', 'always', 1)}: a published run's "
            "control on the measured state, measuring every env step (a bonus track pays "
            "that agent its true extrinsic return); the best of "
            f"{', '.join(sorted(r['agent'].replace('clairvoyant', 'always', 1) for r in trained))}",
        )
    return out


def write(track: Track, refs: dict[str, Any]) -> Path:
    """Store ``refs`` as the track file's ``references`` (outside the track hash)."""
    path = ROOT / "leaderboard" / "tracks" / f"{track.name}.json"
    doc = json.loads(path.read_text())
    doc["references"] = refs
    path.write_text(json.dumps(doc, indent=2) + "\n")
    after = load_track(str(path))
    assert after.sha256 == track.sha256, "references must stay outside the track hash"
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--track", required=True)
    parser.add_argument("--agents", default="", help="comma-separated agents to play")
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "track_anchors")
    parser.add_argument("--write", action="store_true", help="store the anchors in the track")
    parser.add_argument(
        "--min-lower-episodes",
        type=int,
        default=MIN_LOWER_EPISODES,
        help="the fewest episodes of a no-training agent the lower reference is taken from",
    )
    parser.add_argument(
        "--keep-lower",
        action="store_true",
        help="keep the stored lower reference (none measured here)",
    )
    args = parser.parse_args(argv)
    try:
        track = load_track(args.track)
        agents = [a for a in args.agents.split(",") if a]
        for agent in agents:
            check_agent(track, agent)
    except ValueError as e:
        parser.error(str(e))
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1; got {args.episodes}")
    if args.min_lower_episodes < 1:
        parser.error(f"--min-lower-episodes must be >= 1; got {args.min_lower_episodes}")
    path = args.out / "results.jsonl"
    run(track, agents, args.episodes, path)
    results = load(path)
    for (name, agent), row in sorted(results.items()):
        if name == track.name:
            s = probe_tracks.summary(row)
            lo, hi = s["costed_ci95"]
            print(
                f"| {agent} | {row['episodes']} | {100 * s['success']:.0f}% | "
                f"{s['costed_mean']:.2f} [{lo:.2f}, {hi:.2f}] | {s['extrinsic_mean']:.2f} |"
            )
    if args.write:
        try:
            refs = anchors(track, results, args.min_lower_episodes, args.keep_lower)
        except ValueError as e:
            parser.error(f"--write: {e}")
        print(f"wrote {json.dumps(refs)} to {write(track, refs)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
