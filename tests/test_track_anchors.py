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
    """A macro run's control on the measure interface, measuring every env step."""
    env = gym.make(track.env_id, **track.env_kwargs)
    n = int(env.unwrapped.action_space.n)  # type: ignore[attr-defined]
    obs, _ = env.reset(seed=seed)
    agent.reset(seed)
    done = False
    while not done:
        assert obs[-1] == 1.0  # fresh: the previous step measured
        control = int(agent.act(np.asarray(obs[:-1], dtype=np.float32))) % n
        obs, _, terminated, truncated, _ = env.step(control + n)  # measure bit 1
        done = terminated or truncated
    return env.get_wrapper_attr("ground_truth")


@pytest.mark.parametrize("track_name", ["cartpole-sticky", "lunarlander-wind-defer"])
def test_always_measure_is_paid_the_clairvoyants_true_extrinsic_return(
    anchors: Any, track_name: str
) -> None:
    if "lunarlander" in track_name:
        pytest.importorskip("Box2D")
    track = load_track(track_name)
    player = anchors.Player(track, "clairvoyant-dmsoa-seed1")
    row = player.chunk(0, 2)
    assert row["measurements"] == [0, 0] and row["seeds"] == [anchors.SEED0, anchors.SEED0 + 1]
    for i, (extrinsic, steps) in enumerate(zip(row["extrinsic"], row["env_steps"], strict=True)):
        truth = play_always(track, player.policy, anchors.SEED0 + i)
        assert truth.env_steps == steps and truth.measurements == steps  # same trajectory
        assert truth.costed_return == pytest.approx(extrinsic)
        assert truth.extrinsic_return == pytest.approx(extrinsic)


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
    with pytest.raises(ValueError, match="no trained run 'dmsoa-seed9'"):
        anchors.check_agent(track, "clairvoyant-dmsoa-seed9")
    with pytest.raises(ValueError, match="no lean controller"):
        anchors.check_agent(load_track("trapchain-regret"), "clairvoyant")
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
