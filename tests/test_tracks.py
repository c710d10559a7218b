"""Every shipped track: valid, and its stored figures re-derived (solver optima, references)."""

from __future__ import annotations

import pytest

from leaderboard.tracks import available_tracks, load_track

TRACKS = [load_track(name) for name in available_tracks()]


@pytest.mark.parametrize("track", TRACKS, ids=lambda t: t.name)
def test_track_loads_and_its_env_is_registered(track) -> None:  # type: ignore[no-untyped-def]
    """Each track names a registered id and env kwargs the id accepts."""
    import gymnasium as gym

    import acnomdp_envs  # noqa: F401

    if "Pong" in track.env_id:
        pytest.importorskip("ale_py")
    if "LunarLander" in track.env_id:
        pytest.importorskip("Box2D")
    env = gym.make(track.env_id, **track.env_kwargs)
    env.close()
    assert track.failure_score <= 0 or track.name.startswith("cartpole")


@pytest.mark.parametrize("track", [t for t in TRACKS if t.optimum], ids=lambda t: t.name)
def test_stored_optimum_is_the_solvers(track) -> None:  # type: ignore[no-untyped-def]
    """The optimum interval stored in a regret track equals the exact solver's, re-solved."""
    from acnomdp_envs.tabular import reference_values

    ref = reference_values(track.env_id, track.optimum.get("horizon"), **track.env_kwargs)
    assert track.optimum["measure"]["lower"] == pytest.approx(ref["measure"]["lower"], abs=1e-9)
    assert track.optimum["measure"]["upper"] == pytest.approx(ref["measure"]["upper"], abs=1e-9)
    assert track.optimum["macro"]["lower"] == pytest.approx(ref["macro"]["value"], abs=1e-9)
    gap = (ref["measure"]["upper"] - ref["measure"]["lower"]) / abs(ref["measure"]["lower"])
    assert gap <= 0.02  # the bound: the optimum is known within 2%
    assert 0 < ref["measure"]["measurement_rate"] < 1  # measuring sparsely is optimal


@pytest.mark.parametrize("track", [t for t in TRACKS if t.references], ids=lambda t: t.name)
def test_references_are_ordered_and_published_lower_references_match(track) -> None:  # type: ignore[no-untyped-def]
    """0 < 1 on the normalized scale; a lower reference taken from the published results
    ("on this track's published episodes") is their best no-training costed mean."""
    from leaderboard.evaluate import RESULTS_DIR
    from leaderboard.results import read_results

    assert track.normalize(track.references["lower"]["score"]) == pytest.approx(0.0)
    assert track.normalize(track.references["upper"]["score"]) == pytest.approx(1.0)
    if "published episodes" not in track.references["lower"]["how"]:
        return
    means = []
    for entry in ("never-measure", "always-measure", "measure-every-3", "random"):
        path = RESULTS_DIR / track.name / f"{entry}.jsonl"
        episodes = read_results(path, track).episodes
        means.append(sum(r["costed_return"] for r in episodes) / len(episodes))
    assert track.references["lower"]["score"] == pytest.approx(max(means), abs=0.005)


@pytest.mark.parametrize("track", [t for t in TRACKS if t.always], ids=lambda t: t.name)
def test_the_always_anchor_lies_between_the_lower_and_the_upper_reference(track) -> None:  # type: ignore[no-untyped-def]
    """lower < always <= upper: measuring every env step with the best controller beats
    the best no-training agent and is paid no more than the clairvoyant."""
    lower, upper = (float(track.references[k]["score"]) for k in ("lower", "upper"))
    assert track.always is not None
    assert lower < float(track.always["score"]) <= upper


def test_references_may_hold_the_always_anchor_and_nothing_else() -> None:
    """``references`` takes lower, upper and optionally always, each with a score, an
    interval and how it was measured; anything else is refused by name."""
    from dataclasses import replace

    track = load_track("cartpole-sticky")
    refs = dict(track.references)
    with pytest.raises(ValueError, match="may have 'always'"):
        replace(track, references={**refs, "middle": refs["lower"]})
    with pytest.raises(ValueError, match=r"references\.always"):
        replace(track, references={**refs, "always": {"score": 1.0}})
    assert (
        replace(track, references={"lower": refs["lower"], "upper": refs["upper"]}).always is None
    )
    # a track may say why it has no always anchor: shown as n/a with the reason
    from leaderboard.overview import track_row
    from leaderboard.report import anchor_rows

    none = replace(track, references={**refs, "always": {"none": "no full reading"}})
    assert none.always is None and none.no_always_reason == "no full reading"
    assert anchor_rows(none)[1][1] == [
        "always-measure, best controller",
        "n/a",
        "n/a",
        "no full reading",
    ]
    assert "| n/a: no full reading |" in track_row(none, [])
    with pytest.raises(ValueError, match=r"references\.always\.none"):
        replace(track, references={**refs, "always": {"none": " "}})


@pytest.fixture(scope="module")
def published_methods() -> dict[str, list]:  # type: ignore[type-arg]
    """Every track's methods on the published results (the tables' resample count)."""
    from leaderboard.report import load_track_results, method_summaries
    from leaderboard.results import PUBLISHED_RESULTS_DIR

    out = {}
    for track in TRACKS:
        summaries, rejected = load_track_results(track, PUBLISHED_RESULTS_DIR, reps=2_000)
        assert not rejected, rejected
        out[track.name] = method_summaries(track, summaries, reps=2_000)
    return out


@pytest.mark.parametrize("track", [t for t in TRACKS if t.references], ids=lambda t: t.name)
def test_upper_reference_bounds_every_published_method(track, published_methods) -> None:  # type: ignore[no-untyped-def]
    """No published method is above 1 beyond noise: its normalized mean's 95% interval
    reaches below the normalized top of the upper reference's 95% interval. A method of
    one run has no spread over runs, so its episodes' interval is its noise (an exact
    optimum can be beaten by a finite sample's luck)."""
    top = track.normalize(float(track.references["upper"]["ci"][1]))
    for method in published_methods[track.name]:
        assert method.normalized is not None
        low = method.normalized.low
        if len(method.runs) == 1:
            low = track.normalize(method.runs[0].stats["costed_return"]["mean"].low)
        assert low <= top, (method.method, str(method.normalized), low, top)


def test_tracks_page_holds_the_table_the_data_gives(published_methods) -> None:  # type: ignore[no-untyped-def]
    """docs/TRACKS.md's table of anchors, best entries and headroom is the generated one."""
    from leaderboard.overview import render, track_row
    from tests.utils import load_script

    table = load_script("tracks_table")
    page = table.PAGE.read_text()
    rows = [track_row(t, published_methods[t.name]) for t in TRACKS]
    assert table.with_table(page, render(rows)) == page, "run scripts/tracks_table.py"
    assert all(row in page for row in rows)


def test_the_wind_defer_successor_is_the_old_env_with_a_dearer_measurement() -> None:
    """``lunarlander-wind-defer-v2`` steps ``lunarlander-wind-defer``'s env (same id, wind,
    payment rule and time limit) with c = 0.5 instead of 0.1, under its own name (so the
    old track's hash and published results are untouched), and stores the three anchors,
    the lower one from at least 1,000 episodes."""
    old, new = load_track("lunarlander-wind-defer"), load_track("lunarlander-wind-defer-v2")
    assert new.env_id == old.env_id and new.sha256 != old.sha256
    assert {**new.env_kwargs, "cost": 0.1} == old.env_kwargs
    assert new.env_kwargs["cost"] == 0.5 and old.env_kwargs["cost"] == 0.1
    assert set(new.references) == {"lower", "upper", "always"}
    assert new.references["lower"]["episodes"] >= 1000
    lower, always, upper = (new.references[k]["score"] for k in ("lower", "always", "upper"))
    assert lower < always <= upper
    assert (new.seeds, new.episodes_per_seed, new.success) == (
        old.seeds,
        old.episodes_per_seed,
        old.success,
    )
