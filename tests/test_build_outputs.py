"""Where ``build`` writes: the Markdown board to the out-dir, the page to its site dir."""

from __future__ import annotations

from pathlib import Path

import pytest

import leaderboard.evaluate as evaluate
from leaderboard.results import PUBLISHED_RESULTS_DIR
from leaderboard.tracks import load_track


@pytest.fixture
def no_entries(monkeypatch: pytest.MonkeyPatch) -> None:
    """Tracks with no results: the board and page are built in milliseconds (the paths
    are under test here, not the statistics)."""
    monkeypatch.setattr(evaluate, "load_track_results", lambda track, results_dir: ([], []))


@pytest.mark.usefixtures("no_entries")
def test_the_page_goes_to_the_site_dir_and_nowhere_else(tmp_path: Path) -> None:
    """``--publish`` passes a site dir under ./runs, so the package gets only the tracked
    LEADERBOARD.md, never a generated page."""
    out, site = tmp_path / "package", tmp_path / "runs" / "site"
    text = evaluate.build([load_track("trapchain-regret")], PUBLISHED_RESULTS_DIR, out, site)
    assert sorted(p.name for p in out.iterdir()) == ["LEADERBOARD.md"]
    assert (site / "index.html").read_text().lower().startswith("<!doctype html>")
    assert text.startswith("# acnomdp-envs leaderboard")


@pytest.mark.usefixtures("no_entries")
def test_without_a_site_dir_the_page_sits_beside_the_board(tmp_path: Path) -> None:
    evaluate.build([load_track("trapchain-regret")], PUBLISHED_RESULTS_DIR, tmp_path)
    assert (tmp_path / "site" / "index.html").is_file()
    assert (tmp_path / "LEADERBOARD.md").is_file()
