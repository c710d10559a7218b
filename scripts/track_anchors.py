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
  decision every env step, or (macro runs) its own repeat counts. ``<entry>@<track>``
  takes the run from another track with the same dynamics (same id, time limit, sticky
  controls and base kwargs; payment and sensors may differ): ``cartpole-sensors`` is
  ``cartpole-sticky``'s env with sensors, and has no trained runs of its own;
* ``own-<entry>``: the published run itself on its own interface and observations,
  measuring as it chooses;
* ``hindsight-<agent>`` (a clairvoyant or ``own-`` agent): that agent's episode, then
  the same controls replayed (the same trajectory, checked) measuring each env step iff
  that pays more than not measuring it, as if the step's reward were known in advance.
  Where the reward mode holds nothing (``withhold``, ``reveal``) each step is paid on its
  own, so this is the best payment of that trajectory: on ``lunarlander-paper``, whose
  shaping reward lets an agent measure only the steps that pay, a clairvoyant that
  never measures is far below the trained entries, and ``hindsight-own-<entry>`` is
  paid at least what the entry is on every episode.

A clairvoyant never measures, so it is paid as an agent that never measures: the best
clairvoyant is an upper reference candidate. The same trajectory with every env step
measured is an always-measure agent, and on a bonus track measuring every step pays
exactly the true extrinsic return (no bonus is earned), so each trained clairvoyant's
extrinsic return is its always-measure score (``tests/test_track_anchors.py`` plays both and
checks it episode by episode). The always anchor is the best of them. On a sensor track
the always-measure agent reads, every env step, the sensor that reads every feature
exactly at the dearest price, so a bonus track pays it its true extrinsic return again
(:func:`full_reading_sensor`); where no sensor reads the whole state the track has no
always anchor, and ``--write`` stores why (``references.always.none``).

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
from acnomdp_envs.config import SETTING_DEFAULTS  # noqa: E402
from acnomdp_envs.defaults import TASKS  # noqa: E402
from acnomdp_envs.rules.payment import REWARD_MODES, PaymentRule  # noqa: E402
from leaderboard.tracks import Track, is_success, load_track  # noqa: E402

SEED0 = 21_000
CHUNK = 50
#: The fewest episodes of a no-training agent the lower reference is taken from
#: (``--write``; ``--min-lower-episodes`` lowers it where games are slow, and the
#: anchor's ``how`` states the count).
MIN_LOWER_EPISODES = 1000

#: Uppers that are exact, not measured: they bound every policy and are kept.
EXACT_UPPER = ("ceiling", "exact optimum")

#: ``hindsight-<clairvoyant>``: the clairvoyant's episode replayed, measuring each env
#: step iff that pays more (its reward known in advance): its best payment.
HINDSIGHT = "hindsight-"

#: Why a sensor track with no full reading has no always anchor (the tables show it).
NO_FULL_READING = (
    "no sensor reads the whole state, and one reading per step cannot, so no agent "
    "measures every feature every env step"
)

#: ``own-<entry>``: a published run on its own interface and its own observations,
#: measuring as it chooses (the entry itself on fresh seeds); ``hindsight-own-<entry>``
#: replays its controls with the best measurements, so it is paid at least what the
#: entry is paid on every episode.
OWN = "own-"

#: The settings besides the env id that decide a trajectory: a run trained on another
#: track with the same ones (``clairvoyant-<entry>@<track>``) controls the same env.
DYNAMICS = ("time_limit", "sticky_actions", "base_kwargs")


def task_of(track: Track) -> str:
    """The task name (``TASKS`` key) of the track's env id."""
    for name, task in TASKS.items():
        if task.env_id == track.env_id:
            return name
    raise ValueError(f"track {track.name!r}: env id {track.env_id!r} is no registered task")


def _split_donor(name: str) -> tuple[str, str | None]:
    """``"<entry>@<track>"`` -> ``("<entry>", "<track>")``; no ``@``: ``(name, None)``."""
    entry, at, donor = name.partition("@")
    return entry, (donor if at else None)


def check_same_dynamics(track: Track, donor: Track) -> None:
    """Raise ``ValueError`` unless ``donor`` steps the same env as ``track``: same id and
    the same :data:`DYNAMICS` settings (payment, sensors and cost may differ)."""
    for name in ("env_id", *DYNAMICS):
        mine = track.env_id if name == "env_id" else track.env_kwargs.get(name)
        theirs = donor.env_id if name == "env_id" else donor.env_kwargs.get(name)
        if mine != theirs:
            raise ValueError(
                f"a run of {donor.name} plays {track.name} only on the same dynamics; "
                f"{name} differs: {theirs!r} != {mine!r}"
            )


def trained_entry(track: Track, agent: str) -> tuple[dict[str, Any], bool, Track]:
    """The published run behind ``clairvoyant[-macro]-<entry>[@<track>]`` (or
    ``own-<entry>[@<track>]``), whether it is own-k (a macro run at its own repeat
    counts), and the track it was published on (``@<track>``: another track with the
    same dynamics, :func:`check_same_dynamics`)."""
    own_k = agent.startswith("clairvoyant-macro-")
    prefix = next(p for p in ("clairvoyant-macro-", "clairvoyant-", OWN) if agent.startswith(p))
    name, donor_name = _split_donor(agent.removeprefix(prefix))
    donor = track if donor_name is None else load_track(donor_name)
    if donor is not track:
        check_same_dynamics(track, donor)
    for entry in clairvoyant_reference.trained_runs(donor.name):
        if entry["entry"] == name and (entry["interface"] == "macro" or not own_k):
            return entry, own_k, donor
    runs = [e["entry"] for e in clairvoyant_reference.trained_runs(donor.name)]
    raise ValueError(f"agent {agent!r}: no trained run {name!r} on {donor.name} (runs: {runs})")


def check_hindsight(track: Track, agent: str) -> None:
    """Raise ``ValueError`` naming ``agent`` unless hindsight measuring is well defined on
    ``track``: a payment that holds nothing (each step is paid on its own, so measuring
    the best steps is a per-step choice) and no sticky controls (the replay of the
    recorded controls must be the same trajectory)."""
    settings = {**SETTING_DEFAULTS, **track.env_kwargs}
    if REWARD_MODES[settings["reward_mode"]]().holds:
        allowed = sorted(m for m, cls in REWARD_MODES.items() if not cls().holds)
        raise ValueError(
            f"agent {agent!r}: hindsight measuring needs a reward mode that holds "
            f"nothing ({allowed}); {track.name} has {settings['reward_mode']!r}"
        )
    if settings["sticky_actions"]:
        raise ValueError(f"agent {agent!r}: hindsight measuring needs sticky_actions=0")
    if settings["sensors"]:
        raise ValueError(f"agent {agent!r}: hindsight measuring takes no sensors")


def check_agent(track: Track, agent: str) -> None:
    """Raise ``ValueError`` naming ``agent`` when it cannot play ``track``."""
    if agent in probe_tracks.REFERENCE_AGENTS:
        return
    if agent.startswith(HINDSIGHT):
        base = agent.removeprefix(HINDSIGHT)
        if not base.startswith(("clairvoyant", OWN)):
            raise ValueError(
                f"agent {agent!r}: {HINDSIGHT!r} takes a clairvoyant or an {OWN!r} agent"
            )
        check_hindsight(track, agent)
        check_agent(track, base)
        return
    if agent == "clairvoyant":
        if task_of(track) not in probe_tracks.CONTROLLERS:
            raise ValueError(f"agent 'clairvoyant': no lean controller for {track.env_id}")
        return
    if agent.startswith(("clairvoyant-", OWN)):
        trained_entry(track, agent)
        return
    allowed = [
        *probe_tracks.REFERENCE_AGENTS,
        "clairvoyant",
        "clairvoyant-<entry>[@<track>]",
        f"{OWN}<entry>[@<track>]",
        f"{HINDSIGHT}<clairvoyant or {OWN} agent>",
    ]
    raise ValueError(f"agent must be one of {allowed}; got {agent!r}")


def hindsight_measures(rule: PaymentRule, rewards: list[float]) -> list[bool]:
    """Per env step of a finished trajectory, whether measuring it pays more than not.

    For a reward mode that holds nothing each step is paid on its own, so measuring
    exactly these steps is the best payment of that trajectory.

    Example:
        >>> hindsight_measures(PaymentRule(0.1, "bonus", "withhold"), [1.0, -2.0, 0.05, -100.0])
        [True, False, False, False]
    """
    last = len(rewards) - 1
    out = []
    for t, r in enumerate(rewards):
        measured = sum(rule.pay(r, True, t == last, 0.0)[:2])
        unmeasured = sum(rule.pay(r, False, t == last, 0.0)[:2])
        out.append(measured > unmeasured)
    return out


class Player:
    """One agent on one track: plays episode ``i`` (reset seed ``SEED0 + i``)."""

    def __init__(self, track: Track, agent: str) -> None:
        check_agent(track, agent)
        self.track, self.agent = track, agent
        self.hindsight = agent.startswith(HINDSIGHT)
        self.base = agent.removeprefix(HINDSIGHT)
        kwargs = dict(track.env_kwargs)
        if agent in probe_tracks.REFERENCE_AGENTS:
            self.env = gym.make(track.env_id, **kwargs)
            cls, kw = probe_tracks.REFERENCE_AGENTS[agent]
            sensors = kwargs.get("sensors")
            if sensors:  # reads sensor 1 when it measures (random: any), as the entries do
                kw = {**kw, "sensors": len(sensors)}
            self.policy = cls(self.env.observation_space, self.env.action_space, **kw)
            return
        cost = kwargs.pop("cost", None)
        self.env = build_acnomdp(
            task_of(track), "measure", cost, wrap_base=probe_tracks.Peek, **kwargs
        )
        self.n_controls = int(self.env.unwrapped.action_space.n)  # type: ignore[attr-defined]
        config = self.env.get_wrapper_attr("config")
        self.rule = PaymentRule(config.cost, config.cost_model, config.reward_mode)
        if self.base == "clairvoyant":
            self.controller = probe_tracks.CONTROLLERS[task_of(track)]()
        else:
            import torch

            torch.set_num_threads(1)  # one core: the machine is shared
            self.entry, self.own_k, donor = trained_entry(track, self.base)
            self.policy = clairvoyant_reference.load_agent(
                self.entry, dict(donor.env_kwargs), donor.env_id
            )
            if self.base.startswith(OWN):  # the entry's own interface, as it was published
                self.own_env = gym.make(
                    track.env_id, interface=self.entry["interface"], **track.env_kwargs
                )

    def _play_own(self, seed: int) -> None:
        """The entry on its own interface, acting on its own observations."""
        obs, _ = self.own_env.reset(seed=seed)
        self.policy.reset(seed)
        done = False
        while not done:
            obs, _, terminated, truncated, _ = self.own_env.step(int(self.policy.act(obs)))
            done = terminated or truncated

    def _play_clairvoyant(self, seed: int) -> None:
        if self.base.startswith(OWN):
            self._play_own(seed)
        elif self.base == "clairvoyant":
            probe_tracks.play_clairvoyant(self.env, self.controller, seed)
        else:
            interface = self.entry["interface"]
            clairvoyant_reference.play(
                self.env, self.policy, interface, self.n_controls, seed, self.own_k
            )

    def _replay_in_hindsight(self, seed: int) -> None:
        """The episode just played, replayed with the same controls, each env step
        measured iff that pays more (:func:`hindsight_measures`)."""
        first = self.played_env.get_wrapper_attr("ground_truth")
        controls, rewards = list(first.step_control), list(first.step_extrinsic)
        measures = hindsight_measures(self.rule, rewards)
        self.env.reset(seed=seed)
        for t, (control, measure) in enumerate(zip(controls, measures, strict=True)):
            _, _, terminated, truncated, _ = self.env.step(control + self.n_controls * measure)
            if (terminated or truncated) != (t == len(controls) - 1):
                raise RuntimeError(f"{self.agent}, seed {seed}: the replay left the trajectory")
        again = self.env.get_wrapper_attr("ground_truth")
        if list(again.step_extrinsic) != rewards:
            raise RuntimeError(f"{self.agent}, seed {seed}: the replay left the trajectory")

    def play(self, seed: int) -> None:
        if self.agent in probe_tracks.REFERENCE_AGENTS:
            probe_tracks.play_reference(self.env, self.policy, seed)
            return
        self._play_clairvoyant(seed)
        if self.hindsight:
            self._replay_in_hindsight(seed)

    @property
    def played_env(self) -> Any:
        """The env the first pass of an episode plays (``own-``: the entry's own)."""
        return self.own_env if self.base.startswith(OWN) else self.env

    @property
    def truth_env(self) -> Any:
        """The env whose ground truth an episode's figures are read from."""
        return self.env if self.hindsight else self.played_env

    def chunk(self, first: int, episodes: int) -> dict[str, Any]:
        """Episodes ``first .. first + episodes - 1`` as one result row."""
        rows: dict[str, list[Any]] = {
            k: [] for k in ("costed", "extrinsic", "success", "env_steps", "measurements")
        }
        start = time.perf_counter()
        for i in range(first, first + episodes):
            self.play(SEED0 + i)
            truth = self.truth_env.get_wrapper_attr("ground_truth")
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


def finalists(rows: list[dict[str, Any]]) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The candidates played on the most episodes (those confirmed after a screening) and
    the others (screened on fewer episodes): an anchor is the best of the first.

    Example:
        >>> kept, left = finalists([{"episodes": 1000}, {"episodes": 200}])
        >>> [r["episodes"] for r in kept], [r["episodes"] for r in left]
        ([1000], [200])
    """
    most = max((r["episodes"] for r in rows), default=0)
    return [r for r in rows if r["episodes"] == most], [r for r in rows if r["episodes"] < most]


def screened_text(rows: list[dict[str, Any]]) -> str:
    """How the screened-out candidates are named in an anchor's ``how``.

    Example:
        >>> screened_text([{"agent": "b", "episodes": 200}, {"agent": "a", "episodes": 200}])
        '; screened on 200 episodes and not confirmed: a, b'
    """
    groups: dict[int, list[str]] = {}
    for r in rows:
        groups.setdefault(int(r["episodes"]), []).append(str(r["agent"]))
    return "".join(
        f"; screened on {n} episodes and not confirmed: {', '.join(sorted(names))}"
        for n, names in sorted(groups.items())
    )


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
    clairs = [r for a, r in mine.items() if a.startswith(("clairvoyant", HINDSIGHT))]
    if any(word in current.get("how", "") for word in EXACT_UPPER):
        out["upper"] = current
    elif clairs:
        clairs, screened = finalists(clairs)
        best = max(clairs, key=lambda r: float(np.mean(r["costed"])))
        played = ", ".join(sorted(r["agent"] for r in clairs)) + screened_text(screened)
        hindsight = (
            f"; {HINDSIGHT}*: the same episode replayed with the same controls, measuring "
            "each env step iff that pays more than not measuring it"
            if any(r["agent"].startswith(HINDSIGHT) for r in clairs)
            else ""
        )
        if any(r["agent"].startswith(HINDSIGHT + OWN) for r in clairs):
            hindsight += (
                f" ({HINDSIGHT}{OWN}*: the episode the published run plays itself, on its "
                "own interface and observations, so paid at least what the run is)"
            )
        out["upper"] = _anchor(
            best,
            "costed",
            f"{best['agent']}: the best of the clairvoyants played ({played}), each "
            "deciding on the true state (every env step; clairvoyant-macro-*: at the run's "
            "own repeat counts), never measuring, so paid as an agent that never measures"
            f"{hindsight}",
        )
    else:
        raise ValueError(f"{track.name}: no clairvoyant measured and no exact upper reference")
    trained = [r for a, r in mine.items() if a.startswith("clairvoyant-")]
    if trained and track.env_kwargs.get("sensors"):
        try:
            full_reading_sensor(track)
        except ValueError:
            trained = []  # no agent measures the whole state: no always anchor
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
        sensor = full_reading_sensor(track)
        reading = f" with sensor {sensor!r}" if sensor else ""
        trained, screened = finalists(trained)
        best = max(trained, key=lambda r: float(np.mean(r["extrinsic"])))
        names = ", ".join(sorted(r["agent"] for r in trained)) + screened_text(screened)
        out["always"] = _anchor(
            best,
            "extrinsic",
            f"{best['agent'].replace('clairvoyant', 'always', 1)}: a published run's "
            f"control on the measured state, measuring every env step{reading} (a bonus "
            "track pays that agent its true extrinsic return); the best of "
            f"{names.replace('clairvoyant', 'always')}",
        )
    elif "always" in track.references:
        out["always"] = track.references["always"]
    if track.env_kwargs.get("sensors") and "always" not in out:
        try:
            full_reading_sensor(track)
        except ValueError:
            out["always"] = {"none": NO_FULL_READING}
    return out


def full_reading_sensor(track: Track) -> str | None:
    """On a sensor track, the sensor an always-measure agent reads every env step: exact,
    of every feature, counted as measured, and the dearest, so that on a bonus track a
    reading pays no intrinsic reward and the step its true extrinsic reward
    (``CostModel.choice_intrinsic``: the dearest price minus its own). ``None`` without
    sensors; ``ValueError`` when no sensor is such a one (one reading per step cannot
    show the whole state: no always-measure agent exists on the track).

    Example:
        >>> full_reading_sensor(load_track("cartpole-sensors"))
        'exact'
    """
    sensors = track.env_kwargs.get("sensors")
    if not sensors:
        return None
    top = max(float(s["price"]) for s in sensors)
    for s in sensors:
        exact = s["noise"]["kind"] == "exact" and s["features"] is None
        if exact and s.get("reveals_reward", True) and float(s["price"]) == top:
            return str(s["name"])
    raise ValueError(
        f"{track.name}: no sensor reads every feature exactly at the dearest price, so no "
        "agent measures the whole state every env step: the track has no always anchor"
    )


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
