"""The board's definitions are single: P(better) means the same in the Methods and the
Runs tables, and both outputs state it (with the normalized score and regret)."""

from __future__ import annotations

import html

import numpy as np
import pytest

from leaderboard.report import (
    BOARD_NOTES,
    REFERENCE_ENTRY,
    html_page,
    load_track_results,
    markdown,
    method_summaries,
    p_better,
)
from leaderboard.results import PUBLISHED_RESULTS_DIR
from leaderboard.stats import probability_of_improvement
from leaderboard.tracks import load_track


def test_p_better_is_the_pooled_probability_of_improvement() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        x = rng.integers(-3, 3, size=(int(rng.integers(1, 4)), int(rng.integers(1, 40))))
        y = rng.integers(-3, 3, size=(2, 25))
        got = p_better(x, y, reps=200)
        expected = probability_of_improvement(x.reshape(-1, 1), y.reshape(-1, 1))
        assert got.estimate == pytest.approx(expected, abs=1e-12)
        assert got.low <= got.estimate <= got.high


@pytest.mark.parametrize("name", ["acrobot-paper", "frozenlake4x4-regret"])
def test_one_run_gets_the_same_p_better_as_its_method(name: str) -> None:
    """A method of one run and that run: the same P(better) (it was 1.00 vs 0.59 for
    never-measure on acrobot-paper when the tables used two definitions)."""
    track = load_track(name)
    summaries, rejected = load_track_results(track, PUBLISHED_RESULTS_DIR)
    assert not rejected
    methods = method_summaries(track, summaries, reps=200)
    single = [m for m in methods if len(m.runs) == 1 and m.method != REFERENCE_ENTRY]
    assert single
    for m in single:
        assert m.improvement is not None and m.runs[0].improvement is not None
        assert m.improvement.estimate == m.runs[0].improvement.estimate, m.method
    text = markdown([(track, summaries, rejected)])
    page = html_page([(track, summaries, rejected)])
    assert "always-measure\\), in the Methods and the Runs tables alike" in text
    assert html.escape(BOARD_NOTES) in page
    assert "normalized regret divides it by the optimum minus the" in page


def test_both_outputs_show_the_three_anchors_with_their_normalized_scores() -> None:
    """A track that stores lower, always and upper references lists them, in that order,
    with their normalized scores (0, the always anchor's, 1) in the Markdown and the page;
    a track without references shows no anchors table."""
    track = load_track("cartpole-sticky")
    always = track.always
    assert always is not None
    summaries, rejected = load_track_results(track, PUBLISHED_RESULTS_DIR, reps=200)
    loaded = [(track, [s for s in summaries if s.entry == "never-measure"], rejected)]
    lines = markdown(loaded).splitlines()
    rows = [line for line in lines if line.startswith(("| 0: lower", "| always-measure", "| 1: "))]
    assert [row.split(" | ")[0] for row in rows] == [
        "| 0: lower reference",
        "| always-measure, best controller",
        "| 1: upper reference",
    ]
    normalized = [float(row.split(" | ")[2]) for row in rows]
    assert normalized[0] == 0.0 and normalized[2] == 1.0
    assert normalized[1] == pytest.approx(track.normalize(always["score"]), abs=0.005)
    page = html_page(loaded)
    assert f'id="anchors-{track.name}"' in page
    assert f"<td>{always['score']} [{always['ci'][0]}, {always['ci'][1]}]</td>" in page
    bare = load_track("pong-paper")  # no references
    summaries, rejected = load_track_results(bare, PUBLISHED_RESULTS_DIR, reps=200)
    text = markdown([(bare, summaries[:1], rejected)])
    assert "always-measure, best controller" not in text and "Anchors" not in text
