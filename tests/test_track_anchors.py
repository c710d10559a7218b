"""``scripts/track_anchors.py``: a track's three anchors from many fresh episodes.

The always anchor is read off the trained clairvoyants' true extrinsic returns; the
first test plays the same control measuring every env step through the track's own env
and checks, episode by episode, that this is what such an agent is paid.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import acnomdp_envs  # noqa: F401  (registers the ids)
from leaderboard.tracks import load_track
from tests.utils import load_script


@pytest.fixture(scope="module")
def anchors() -> Any:
    pytest.importorskip("torch")
    return load_script("track_anchors")


def play_always(track: Any, agent: Any, seed: int) -> Any:
    """A macro run's control on the measure interface, measuring every env step (on a
    sensor track with sensor 1, the exact reading of every feature)."""
    env = gym.make(track.env_id, **track.env_kwargs)
    n = int(env.unwrapped.action_space.n)  # type: ignore[attr-defined]
    dims = int(env.unwrapped.observation_space.shape[0])  # type: ignore[index]
    obs, _ = env.reset(seed=seed)
    agent.reset(seed)
    done = False
    while not done:
        assert obs[dims] == 1.0  # fresh: the previous step measured (sensor 1 read)
        control = int(agent.act(np.asarray(obs[:dims], dtype=np.float32))) % n
        obs, _, terminated, truncated, _ = env.step(control + n)  # measure bit / sensor 1
        done = terminated or truncated
    return env.get_wrapper_attr("ground_truth")


@pytest.mark.parametrize(
    ("track_name", "agent"),
    [
        ("cartpole-sticky", "clairvoyant-dmsoa-seed1"),
        ("lunarlander-wind-defer", "clairvoyant-dmsoa-seed1"),
        # cartpole-sticky's run on its sensor twin: the exact sensor is the dearest, so a
        # reading pays no intrinsic reward (Bonus.choice_intrinsic: 2.0 - 2.0)
        ("cartpole-sensors", "clairvoyant-dmsoa-seed1@cartpole-sticky"),
    ],
)
def test_always_measure_is_paid_the_clairvoyants_true_extrinsic_return(
    anchors: Any, track_name: str, agent: str
) -> None:
    if "lunarlander" in track_name:
        pytest.importorskip("Box2D")
    track = load_track(track_name)
    player = anchors.Player(track, agent)
    row = player.chunk(0, 2)
    assert row["measurements"] == [0, 0] and row["seeds"] == [anchors.SEED0, anchors.SEED0 + 1]
    for i, (extrinsic, steps) in enumerate(zip(row["extrinsic"], row["env_steps"], strict=True)):
        truth = play_always(track, player.policy, anchors.SEED0 + i)
        assert truth.env_steps == steps and truth.measurements == steps  # same trajectory
        assert truth.costed_return == pytest.approx(extrinsic)
        assert truth.extrinsic_return == pytest.approx(extrinsic)


def test_hindsight_measures_exactly_the_steps_that_pay_more(anchors: Any) -> None:
    """Replayed in hindsight, the clairvoyant's episode is the same trajectory, measured
    where its reward beats the bonus (and on the last step where the bonus is negative),
    so it is paid the best of the two on every step."""
    for name, cost in (("acrobot-paper", -0.85), ("lunarlander-paper", 0.1)):
        if "lunarlander" in name:
            pytest.importorskip("Box2D")
        track = load_track(name)
        plain, best = (anchors.Player(track, a) for a in ("clairvoyant", "hindsight-clairvoyant"))
        for seed in (anchors.SEED0, anchors.SEED0 + 1):
            plain.play(seed)
            never = plain.truth_env.get_wrapper_attr("ground_truth")
            best.play(seed)
            truth = best.truth_env.get_wrapper_attr("ground_truth")
            rewards = list(truth.step_extrinsic)
            assert rewards == list(never.step_extrinsic) and never.measurements == 0
            assert list(truth.step_measured) == [r > cost for r in rewards[:-1]] + [cost < 0]
            paid = sum(max(r, cost) for r in rewards[:-1]) + rewards[-1] + max(cost, 0.0)
            assert truth.costed_return == pytest.approx(paid)
            assert truth.costed_return >= never.costed_return


def test_hindsight_own_is_paid_at_least_what_the_entry_is_on_each_episode(anchors: Any) -> None:
    pytest.importorskip("Box2D")
    track = load_track("lunarlander-paper")
    own, best = (
        anchors.Player(track, a) for a in ("own-osmboa-seed0", "hindsight-own-osmboa-seed0")
    )
    mine, theirs = own.chunk(0, 2), best.chunk(0, 2)
    assert mine["extrinsic"] == theirs["extrinsic"] and mine["env_steps"] == theirs["env_steps"]
    assert sum(mine["measurements"]) > 0  # the entry measures as it chooses
    assert all(b >= a for a, b in zip(mine["costed"], theirs["costed"], strict=True))


def _row(agent: str, costed: float, extrinsic: float, episodes: int, sha: str) -> dict[str, Any]:
    return {
        "agent": agent,
        "track_sha256": sha,
        "episodes": episodes,
        "seeds": [21000, 21000 + episodes - 1],
        "costed": [costed - 1.0, costed + 1.0] * (episodes // 2),
        "extrinsic": [extrinsic] * episodes,
        "success": [True] * episodes,
    }


def test_anchors_take_the_best_of_enough_episodes_and_keep_exact_uppers(anchors: Any) -> None:
    sticky = load_track("cartpole-sticky")
    sha = sticky.sha256
    rows = {
        ("cartpole-sticky", name): _row(name, costed, extrinsic, episodes, sha)
        for name, costed, extrinsic, episodes in (
            ("never", 40.0, 14.0, 1000),
            ("random", 45.0, 20.0, 1000),
            ("always", 60.0, 60.0, 998),  # too few episodes for the lower reference
            ("clairvoyant", 400.0, 199.0, 1000),
            ("clairvoyant-dmsoa-seed1", 401.0, 198.0, 1000),
            ("clairvoyant-macro-dmsoa-seed1", 380.0, 200.0, 1000),
        )
    }
    refs = anchors.anchors(sticky, rows)
    assert refs["lower"]["score"] == 45.0 and refs["lower"]["how"].startswith("random:")
    assert (
        refs["upper"]["score"] == 401.0
        and "clairvoyants played (clairvoyant, " in refs["upper"]["how"]
    )
    assert refs["always"]["score"] == 200.0
    assert refs["always"]["how"].startswith("always-macro-dmsoa-seed1:")
    assert all(refs[k]["ci"][0] <= refs[k]["score"] <= refs[k]["ci"][1] for k in refs)
    replace(sticky, references=refs)  # a valid track

    paper = load_track("cartpole-paper")  # the 221 ceiling is exact: kept
    rows = {("cartpole-paper", k[1]): {**r, "track_sha256": paper.sha256} for k, r in rows.items()}
    assert anchors.anchors(paper, rows)["upper"] == paper.references["upper"]

    stale = {k: {**r, "track_sha256": "0" * 64} for k, r in rows.items()}
    with pytest.raises(ValueError, match="another track version"):
        anchors.anchors(paper, stale)
    few = {k: r for k, r in rows.items() if k[1] == "always"}
    with pytest.raises(ValueError, match="1000 episodes"):
        anchors.anchors(paper, few)
    lower = anchors.anchors(paper, few, min_lower=998)["lower"]  # --min-lower-episodes
    assert lower["score"] == 60.0 and "998 episodes" in lower["how"]
    assert anchors.anchors(paper, few, keep_lower=True)["lower"] == paper.references["lower"]


def test_hindsight_upper_and_sensor_tracks_always_anchor(anchors: Any) -> None:
    paper = load_track("lunarlander-paper")
    rows = {
        ("lunarlander-paper", name): _row(name, costed, extrinsic, 1000, paper.sha256)
        for name, costed, extrinsic in (
            ("never", -90.0, -260.0),
            ("clairvoyant-osmboa-seed0", 100.0, 180.0),
            ("hindsight-own-osmboa-seed0", 700.0, 120.0),
        )
    }
    screened = _row("clairvoyant", 800.0, 200.0, 200, paper.sha256)  # too few episodes
    rows[("lunarlander-paper", "clairvoyant")] = screened
    refs = anchors.anchors(paper, rows)
    assert refs["upper"]["score"] == 700.0
    assert "screened on 200 episodes and not confirmed: clairvoyant" in refs["upper"]["how"]
    assert refs["upper"]["how"].startswith("hindsight-own-osmboa-seed0:")
    assert "replayed with the same controls" in refs["upper"]["how"]
    assert refs["always"]["score"] == 180.0  # the trained clairvoyant's, not hindsight's

    sensors = load_track("cartpole-sensors")
    donor = "clairvoyant-dmsoa-seed1@cartpole-sticky"
    rows = {
        ("cartpole-sensors", name): _row(name, costed, extrinsic, 1000, sensors.sha256)
        for name, costed, extrinsic in (("never", 40.0, 14.0), (donor, 400.0, 199.0))
    }
    refs = anchors.anchors(sensors, rows)
    assert refs["always"]["score"] == 199.0
    assert "with sensor 'exact'" in refs["always"]["how"]
    assert refs["always"]["how"].startswith("always-dmsoa-seed1@cartpole-sticky:")

    lander = load_track("lunarlander-sensors")  # one reading per step never shows it all
    with pytest.raises(ValueError, match="no sensor reads every feature"):
        anchors.full_reading_sensor(lander)
    rows = {
        ("lunarlander-sensors", name): _row(name, costed, extrinsic, 1000, lander.sha256)
        for name, costed, extrinsic in (("never", -180.0, -260.0), ("clairvoyant", 280.0, 200.0))
    }
    refs = anchors.anchors(lander, rows)
    assert refs["always"] == {"none": anchors.NO_FULL_READING}
    assert replace(lander, references=refs).no_always_reason == anchors.NO_FULL_READING


def test_tabular_always_anchor_is_the_solvers_always_measure_optimum(anchors: Any) -> None:
    from acnomdp_envs.tabular import reference_values

    track = load_track("trapchain-regret")
    rows = {("trapchain-regret", "never"): _row("never", 0.3, 0.3, 1000, track.sha256)}
    refs = anchors.anchors(track, rows)
    exact = reference_values(track.env_id, **track.env_kwargs)["always_measure"]["value"]
    assert refs["always"]["score"] == pytest.approx(exact, abs=1e-4)
    assert refs["upper"] == track.references["upper"]  # the exact optimum, kept


def test_rows_resume_in_seed_order_and_a_chunk_after_a_gap_is_ignored(
    anchors: Any, tmp_path: Path
) -> None:
    path = tmp_path / "results.jsonl"
    track = load_track("cartpole-sticky")
    player = anchors.Player(track, "never")
    rows = [player.chunk(first, 3) for first in (3, 0, 9)]  # 0-5 contiguous, 9-11 not
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    merged = anchors.load(path)[("cartpole-sticky", "never")]
    assert merged["episodes"] == 6 and merged["seeds"] == [21000, 21005]
    assert merged["costed"] == rows[1]["costed"] + rows[0]["costed"]
    anchors.run(track, ["never"], 8, path)  # resumes: plays 6 and 7 only
    again = anchors.load(path)[("cartpole-sticky", "never")]
    assert again["episodes"] == 8 and again["costed"][:6] == merged["costed"]
    assert again["costed"][6:] == player.chunk(6, 2)["costed"]  # seeded: the same episodes


def test_bad_input_is_refused_with_what_is_allowed(anchors: Any, monkeypatch: Any) -> None:
    track = load_track("cartpole-sticky")
    with pytest.raises(ValueError, match="agent must be one of"):
        anchors.check_agent(track, "oracle")
    with pytest.raises(ValueError, match="no trained run 'dmsoa-seed99'"):
        anchors.check_agent(track, "clairvoyant-dmsoa-seed99")
    with pytest.raises(ValueError, match="no lean controller"):
        anchors.check_agent(load_track("trapchain-regret"), "clairvoyant")
    with pytest.raises(ValueError, match="sticky_actions differs"):
        anchors.check_agent(track, "clairvoyant-dmsoa-seed1@cartpole-paper")
    with pytest.raises(ValueError, match="holds nothing"):
        anchors.check_agent(load_track("lunarlander-defer"), "hindsight-clairvoyant")
    with pytest.raises(ValueError, match="sticky_actions=0"):
        anchors.check_agent(track, "hindsight-clairvoyant")
    with pytest.raises(ValueError, match="takes a clairvoyant"):
        anchors.check_agent(load_track("acrobot-paper"), "hindsight-never")
    with pytest.raises(SystemExit):
        anchors.main(["--track", "cartpole-sticky", "--agents", "oracle"])
    monkeypatch.setattr(anchors, "published_reset_seeds", lambda t: {anchors.SEED0 + 3})
    with pytest.raises(SystemExit, match="published"):
        anchors.run(track, ["never"], 5, Path("/nonexistent/results.jsonl"))


def test_fresh_seeds_are_no_published_episode_and_no_probe_seed(anchors: Any) -> None:
    probe = load_script("probe_tracks")
    assert anchors.SEED0 >= probe.SEED0 + 300  # after the probes that chose the settings
    for name in ("cartpole-sticky", "lunarlander-wind-defer", "pong-defer"):
        seeds = anchors.published_reset_seeds(load_track(name))
        assert seeds and not seeds & set(range(anchors.SEED0, anchors.SEED0 + 1000))
