"""Where ``build`` writes: the Markdown board to the out-dir, the page to its site dir."""

from __future__ import annotations

from pathlib import Path

from leaderboard.evaluate import build
from leaderboard.results import PUBLISHED_RESULTS_DIR
from leaderboard.tracks import load_track


def test_the_page_goes_to_the_site_dir_and_nowhere_else(tmp_path: Path) -> None:
    """``--publish`` passes a site dir under ./runs, so the package gets only the tracked
    LEADERBOARD.md, never a generated page."""
    track = load_track("trapchain-regret")
    out, site = tmp_path / "package", tmp_path / "runs" / "site"
    text = build([track], PUBLISHED_RESULTS_DIR, out, site)
    assert sorted(p.name for p in out.iterdir()) == ["LEADERBOARD.md"]
    assert (site / "index.html").read_text().lower().startswith("<!doctype html>")
    assert text.startswith("# acnomdp-envs leaderboard")


def test_without_a_site_dir_the_page_sits_beside_the_board(tmp_path: Path) -> None:
    build([load_track("trapchain-regret")], PUBLISHED_RESULTS_DIR, tmp_path)
    assert (tmp_path / "site" / "index.html").is_file()
