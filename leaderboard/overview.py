"""One table of every track: its three anchors, its best entry and the headroom left.

The figures come from the track files (``references``: lower, always, upper) and the
published results (the best method's normalized costed mean, as the board computes
it); ``scripts/tracks_table.py`` writes the table into ``docs/TRACKS.md`` and
``tests/test_tracks.py`` checks that the page holds the table the data gives.
"""

from __future__ import annotations

from pathlib import Path

from leaderboard.report import MethodSummary, load_track_results, method_summaries
from leaderboard.tracks import Track, available_tracks, load_track

#: Entries that plan with the exact model (the tabular solver's oracles): shown on the
#: board, but not what "the best entry" means here (they reach the optimum by design).
ORACLE_PREFIX = "oracle-"

HEADER = (
    "| track | 0: lower reference | always-measure, best controller (normalized) | "
    "1: upper reference | best entry: normalized mean [95% CI] | headroom |"
)

NOTES = (
    "Costed returns; normalized = (score - lower) / (upper - lower). The best entry is "
    "the method with the highest normalized costed mean over its runs x episodes "
    "(official results only; the tabular solver's oracles left out), with a 95% "
    "stratified-bootstrap interval over runs (2,000 resamples; the board's use "
    "20,000; none for a single run); "
    "headroom = 1 - its normalized mean. A track "
    "without references has no normalized score (n/a): its best entry's costed mean is "
    "given instead."
)


def best_method(methods: list[MethodSummary]) -> MethodSummary | None:
    """The official, non-oracle method with the highest costed mean (``None``: none)."""
    shown = [m for m in methods if not m.label and not m.method.startswith(ORACLE_PREFIX)]
    return max(shown, key=lambda m: m.stats["mean"].estimate, default=None)


def number(value: float) -> str:
    """A score as the table writes it: 2 decimals, 4 significant digits below 1.

    Example:
        >>> number(-220.5655), number(0.3196), number(0.013)
        ('-220.57', '0.3196', '0.013')
    """
    return f"{value:.2f}" if abs(value) >= 1 else f"{value:.4g}"


def _score(track: Track, key: str, normalized: bool = False) -> str:
    if key == "always" and track.no_always_reason is not None:
        return f"n/a: {track.no_always_reason}"
    ref = track.references.get(key)
    if not isinstance(ref, dict):
        return "n/a"
    text = number(float(ref["score"]))
    value = track.normalize(float(ref["score"]))
    return text + (f" ({value:.2f})" if normalized and value is not None else "")


def track_row(track: Track, methods: list[MethodSummary]) -> str:
    """One Markdown row of the table."""
    best = best_method(methods)
    if best is None:
        entry, headroom = "no entries", "n/a"
    elif best.normalized is None:
        entry, headroom = (
            f"{best.method}: n/a (costed mean {best.stats['mean'].estimate:.2f})",
            "n/a",
        )
    else:
        n = best.normalized
        if len(best.runs) == 1:  # no interval over runs from a single run (as on the board)
            entry = f"{best.method} (1 run): {n.estimate:.2f}"
        else:
            interval = f"[{n.low:.2f}, {n.high:.2f}]"
            entry = f"{best.method} ({len(best.runs)} runs): {n.estimate:.2f} {interval}"
        headroom = f"{1 - n.estimate:.2f}"
    return (
        f"| `{track.name}` | {_score(track, 'lower')} | {_score(track, 'always', True)} | "
        f"{_score(track, 'upper')} | {entry} | {headroom} |"
    )


def render(rows: list[str]) -> str:
    """The table (Markdown) from its rows (:func:`track_row`), with its notes."""
    return "\n".join([HEADER, "|---|---|---|---|---|---|", *rows, "", NOTES]) + "\n"


def overview(results_dir: Path, names: list[str] | None = None, reps: int = 2_000) -> str:
    """The table of the tracks ``names`` (default: every shipped track) on the results
    under ``results_dir``."""
    rows = []
    for name in names or available_tracks():
        track = load_track(name)
        summaries, _ = load_track_results(track, results_dir, reps=reps)
        rows.append(track_row(track, method_summaries(track, summaries, reps=reps)))
    return render(rows)
