"""The board states each track's evaluation season, and never pairs runs across seasons."""

from __future__ import annotations

import numpy as np

from leaderboard.report import EntrySummary, method_summaries, season_text
from leaderboard.tracks import available_tracks, load_track


def _entry(method: str, run: str, season: str | None, scores: list[float]) -> EntrySummary:
    return EntrySummary(
        entry=f"{method}-{run}",
        interface="measure",
        agent="a:A",
        weights_sha256=None,
        episodes=len(scores),
        failed=0,
        reasons=[],
        costed=np.array(scores),
        stats={},
        success_rate=1.0,
        ratio=1.0,
        decisions=1.0,
        env_steps=1.0,
        rasters=[],
        method=method,
        run=run,
        season=season,
    )


def test_one_season_is_named_and_keeps_one_row_per_method() -> None:
    track = load_track(available_tracks()[0])
    runs = [_entry("dmsoa", str(i), "aaaa", [1.0, 2.0, 3.0]) for i in range(3)]
    assert "Season: seed key aaaa" in season_text(runs)
    rows = method_summaries(track, runs, reps=200)
    assert [(m.method, m.label, len(m.runs)) for m in rows] == [("dmsoa", "", 3)]


def test_runs_of_different_seasons_are_never_stratified_together() -> None:
    """Two seasons played different episodes: one method row per season, said on the board."""
    track = load_track(available_tracks()[0])
    runs = [
        _entry("dmsoa", "0", "aaaa", [1.0, 2.0, 3.0]),
        _entry("dmsoa", "1", "bbbb", [4.0, 5.0, 6.0]),
        _entry("dmsoa", "2", "bbbb", [4.0, 5.0, 7.0]),
    ]
    text = season_text(runs)
    assert "2 seasons (aaaa, bbbb)" in text and "unpaired" in text
    rows = {m.label: len(m.runs) for m in method_summaries(track, runs, reps=200)}
    assert rows == {"season aaaa": 1, "season bbbb": 2}


def test_every_published_track_is_one_season() -> None:
    """The shipped results: each track's entries share one key (the board says which)."""
    import json

    from leaderboard.results import PUBLISHED_RESULTS_DIR

    for folder in sorted(p for p in PUBLISHED_RESULTS_DIR.iterdir() if p.is_dir()):
        keys = set()
        for path in folder.glob("*.jsonl"):
            with path.open() as f:
                keys.add(json.loads(f.readline())["key_fingerprint"])
        assert len(keys) == 1 and None not in keys, (folder.name, keys)
