"""Build the leaderboard from result files: tables (Markdown) and a static HTML page."""

from __future__ import annotations

import html
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from leaderboard.rasters import MACRO_COLOURS, MACRO_OTHER, MEASURE_COLOURS, raster_data_uri
from leaderboard.results import ResultFile, ResultFileError, read_results
from leaderboard.sensor_usage import SensorUsage, html_table, markdown_lines, sensor_usage
from leaderboard.stats import (
    Interval,
    performance_profile,
    stratified_bootstrap,
)
from leaderboard.tracks import Track

METRICS = ("costed_return", "extrinsic_return", "success")
REFERENCE_ENTRY = "always-measure"

#: The one definition of P(better), of the normalized score and of normalized regret,
#: stated at the top of LEADERBOARD.md and of the HTML page.
BOARD_NOTES = (
    "Every figure comes from the env-side ground truth. Intervals are 95% "
    "stratified-bootstrap percentile intervals; IQM is the interquartile mean over "
    "episodes (a method: over its runs x episodes). The ratio is written as in the "
    "paper's Table 1, measured:unmeasured = 1:x with x unmeasured env steps per measured "
    "one, pooled over episodes (1:inf when an entry never measures). "
    f"P(better than {REFERENCE_ENTRY}), in the Methods and the Runs tables alike, is the "
    "probability that the costed return of an episode drawn at random from the entry's "
    "episodes (a method: from all its runs' episodes) is higher than that of one drawn "
    f"from the {REFERENCE_ENTRY} reference's episodes, ties counting half. The normalized "
    "score is the costed mean on the track's scale: 0 = its lower reference (the best "
    "no-training agent), 1 = its upper reference. Regret is the track's optimal costed "
    "return minus the costed mean; normalized regret divides it by the optimum minus the "
    "lower reference's score (0 = optimal, 1 = no better than the best no-training "
    "agent). A failed episode counts as unsuccessful and scores the track's failure "
    "score in both returns. Only complete result files are ranked. Entries run without "
    "the sandbox, without a per-sandbox memory limit (a harness run as an unprivileged "
    "user) or on public seeds are labelled."
)


def _p_greater(xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Row by row, P(x > y) for x drawn from a row of ``xs`` and y from the same row of
    ``ys`` (ties count half); integer codes, ``(reps, n)`` and ``(reps, m)``. Exact, in
    O(reps (n + m) log m): one sorted search, not the n x m comparisons."""
    reps, m = ys.shape
    span = int(max(xs.max(), ys.max())) + 1
    offset = (np.arange(reps, dtype=np.int64) * span)[:, None]
    ykeys = np.sort(ys + offset, axis=1).ravel()
    xkeys = (xs + offset).ravel()
    start = (np.arange(reps, dtype=np.int64) * m)[:, None]
    below = np.searchsorted(ykeys, xkeys, "left").reshape(reps, -1) - start
    equal = np.searchsorted(ykeys, xkeys, "right").reshape(reps, -1) - start - below
    out: np.ndarray = (below.sum(axis=1) + 0.5 * equal.sum(axis=1)) / (xs.shape[1] * m)
    return out


def p_better(
    scores: np.ndarray, reference: np.ndarray, reps: int = 2_000, seed: int = 0
) -> Interval:
    """P(better than the reference) as the board defines it (:data:`BOARD_NOTES`): every
    episode of every run pooled on both sides (so one run and a method of one run get
    the same value), with a 95% percentile bootstrap interval (both sides resampled).
    The estimate is :func:`leaderboard.stats.probability_of_improvement` of the pooled
    scores.

    Example:
        >>> p_better(np.array([[2.0, 3.0]]), np.array([[1.0, 2.0], [2.0, 5.0]])).estimate
        0.625
    """
    x = np.asarray(scores, np.float64).ravel()
    y = np.asarray(reference, np.float64).ravel()
    _, codes = np.unique(np.concatenate([x, y]), return_inverse=True)
    cx, cy = codes[: len(x)].astype(np.int64), codes[len(x) :].astype(np.int64)
    estimate = float(_p_greater(cx[None], cy[None])[0])
    rng = np.random.default_rng(seed)
    xs = cx[rng.integers(0, len(cx), size=(reps, len(cx)))]
    ys = cy[rng.integers(0, len(cy), size=(reps, len(cy)))]
    low, high = np.quantile(_p_greater(xs, ys), [0.025, 0.975])
    return Interval(estimate, float(low), float(high))


@dataclass
class EntrySummary:
    """One entry on one track: its episodes and their statistics.

    ``costed`` holds every episode's costed return, failed ones at the track's
    ``failure_score``; ``label`` says why an entry is not official (no sandbox, public
    seeds), empty when it is.
    """

    entry: str
    interface: str
    agent: str
    weights_sha256: str | None
    episodes: int
    failed: int
    reasons: list[str]
    costed: np.ndarray
    stats: dict[str, dict[str, Interval]]
    success_rate: float
    ratio: float
    decisions: float
    env_steps: float
    rasters: list[str]
    complete: bool = True
    expected: int = 0
    retried: int = 0
    label: str = ""
    method: str = ""
    run: str = "0"
    normalized: Interval | None = None
    improvement: Interval | None = None
    #: The evaluation season: the fingerprint of the seed key (``None``: public seeds).
    season: str | None = None
    #: Per sensor, mean readings and price paid per episode (tracks with sensors).
    sensors: dict[str, SensorUsage] = field(default_factory=dict)


@dataclass
class MethodSummary:
    """One method on one track, over its runs (complete entries only).

    ``stats`` are over runs x episodes: IQM and mean with 95% stratified-bootstrap
    intervals in which runs are resampled within each episode (every run of a track
    plays the same episodes, so episodes are the strata, as tasks are in rliable).
    """

    method: str
    label: str
    runs: list[EntrySummary]
    stats: dict[str, Interval]
    success_rate: float
    normalized: Interval | None = None
    improvement: Interval | None = None

    @property
    def scores(self) -> np.ndarray:
        """Costed returns, ``(runs, episodes)``."""
        return np.stack([r.costed for r in self.runs])


def _normalized(track: Track, interval: Interval) -> Interval | None:
    low, est, high = (track.normalize(v) for v in (interval.low, interval.estimate, interval.high))
    if low is None or est is None or high is None:
        return None
    return Interval(est, low, high)


def method_summaries(
    track: Track, summaries: list[EntrySummary], reps: int = 20_000
) -> list[MethodSummary]:
    """The complete entries grouped by method (and label), best costed IQM first."""
    groups: dict[tuple[str, str], list[EntrySummary]] = {}
    ranked = [s for s in summaries if s.complete and len(s.costed)]
    # Runs of a method are strata-matched by episode, so they must share a season (the
    # same episodes): a track holding several seasons gets one row per method and season.
    several = len({s.season for s in ranked}) > 1
    for s in ranked:
        label = s.label
        if several:
            label = "; ".join(x for x in (label, f"season {s.season or 'public seeds'}") if x)
        groups.setdefault((s.method or s.entry, label), []).append(s)
    methods = []
    for (method, label), runs in groups.items():
        runs.sort(key=lambda r: r.run)
        scores = np.stack([r.costed for r in runs])
        boot = stratified_bootstrap(scores, reps=reps)
        assert isinstance(boot["mean"], Interval) and isinstance(boot["iqm"], Interval)
        successes = sum(r.success_rate * r.episodes for r in runs)
        methods.append(
            MethodSummary(
                method=method,
                label=label,
                runs=runs,
                stats={"mean": boot["mean"], "iqm": boot["iqm"]},
                success_rate=successes / sum(r.episodes for r in runs),
                normalized=_normalized(track, boot["mean"]),
            )
        )
    methods.sort(key=lambda m: m.stats["iqm"].estimate, reverse=True)
    reference = next((m for m in methods if m.method == REFERENCE_ENTRY and not m.label), None)
    for m in methods:
        if reference is not None and m is not reference:
            m.improvement = p_better(m.scores, reference.scores)
    return methods


def pooled_ratio(records: list[dict[str, Any]]) -> float:
    """Unmeasured env steps per measured one over all episodes (the paper's Table 1)."""
    measured = sum(r["measurements"] for r in records)
    unmeasured = sum(r["env_steps"] for r in records) - measured
    if measured == 0:
        return float("inf") if unmeasured else 0.0
    return float(unmeasured / measured)


def official_label(header: dict[str, Any]) -> str:
    """Why a result is not official ("" when it is: sandboxed with per-sandbox limits,
    secret or replayed seeds).

    A sandbox whose memory limit was per process (no cgroup: a harness run as an
    unprivileged user) let an entry's processes together take more than the limit, so
    its results are labelled unofficial.

    Example:
        >>> official_label({"sandbox": "bubblewrap 0.8.0; userns nproc, memory per process",
        ...                 "seed_mode": "secret"})
        'unofficial: memory limit per process, not per sandbox'
    """
    notes = []
    if header["sandbox"] == "none":
        notes.append("unofficial: no sandbox")
    elif "memory per process" in header["sandbox"]:
        notes.append("unofficial: memory limit per process, not per sandbox")
    if header["seed_mode"] == "public":
        notes.append("development: public seeds")
    return "; ".join(notes)


def track_sensor_names(track: Track) -> list[str]:
    """The names of a track's sensors (its ``env_kwargs["sensors"]``), in order."""
    return [s["name"] for s in track.env_kwargs.get("sensors", []) if isinstance(s, dict)]


def summarise(result: ResultFile, track: Track, reps: int = 20_000) -> EntrySummary:
    """Statistics of one result file. Failed episodes count: as unsuccessful, and at the
    track's ``failure_score`` in both returns (so failing on purpose never pays)."""
    episodes = sorted(result.episodes, key=lambda r: (r["seed"], r["episode"]))
    ok = [r for r in episodes if r["status"] == "ok"]
    failed = [r for r in episodes if r["status"] == "failed"]
    floor = float(track.failure_score)
    rows = [
        [r["costed_return"], r["extrinsic_return"], float(r["success"])]
        if r["status"] == "ok"
        else [floor, floor, 0.0]
        for r in episodes
    ]
    stats: dict[str, dict[str, Interval]] = {}
    if rows:
        boot = stratified_bootstrap(np.array(rows, np.float64)[:, None, :], reps=reps)
        assert isinstance(boot["mean"], list)
        for i, metric in enumerate(METRICS):
            stats[metric] = {name: intervals[i] for name, intervals in boot.items()}  # type: ignore[index]
    total = len(result.episodes)
    return EntrySummary(
        entry=result.header["entry"],
        interface=result.header["interface"],
        agent=result.header["agent"],
        weights_sha256=result.header["weights_sha256"],
        episodes=total,
        failed=len(failed),
        reasons=sorted({r["reason"] for r in failed}),
        costed=np.array([row[0] for row in rows], np.float64),
        stats=stats,
        success_rate=sum(bool(r["success"]) for r in ok) / total if total else 0.0,
        ratio=pooled_ratio(ok),
        decisions=float(np.mean([r["decisions"] for r in ok])) if ok else float("nan"),
        env_steps=float(np.mean([r["env_steps"] for r in ok])) if ok else float("nan"),
        rasters=[r["raster"] for r in ok],
        complete=result.complete,
        expected=len(track.episodes()),
        retried=result.retried,
        label=official_label(result.header),
        method=result.header["method"],
        run=result.header["run"],
        normalized=_normalized(track, stats["costed_return"]["mean"]) if stats else None,
        season=result.header.get("key_fingerprint"),
        sensors=sensor_usage(ok, track_sensor_names(track)),
    )


def load_track_results(
    track: Track, results_dir: Path, reps: int = 20_000
) -> tuple[list[EntrySummary], list[str]]:
    """Every valid entry of ``track``: complete ones ranked by costed-return IQM, then the
    incomplete ones (not ranked); plus the rejected files with their reasons (``reps``:
    the bootstrap resamples of each entry's intervals)."""
    summaries, rejected = [], []
    for path in sorted((Path(results_dir) / track.name).glob("*.jsonl")):
        try:
            summaries.append(summarise(read_results(path, track), track, reps=reps))
        except (ResultFileError, OSError) as e:
            rejected.append(str(e))
    summaries.sort(
        key=lambda s: (
            s.complete,
            s.stats["costed_return"]["iqm"].estimate if s.stats else -np.inf,
        ),
        reverse=True,
    )
    reference = next((s for s in summaries if s.entry == REFERENCE_ENTRY and s.complete), None)
    for s in summaries:
        if reference is not None and s is not reference and s.complete and len(s.costed):
            s.improvement = p_better(s.costed, reference.costed)
    return summaries, rejected


_MD_SPECIAL = re.compile(r"([\\`*_{}\[\]()|~])")


def md(text: Any, limit: int = 200) -> str:
    r"""Text from a result file made inert in Markdown: HTML-escaped, Markdown syntax
    backslash-escaped, one line, at most ``limit`` characters.

    Example:
        >>> md("<script>x</script> | **bold**")
        '&lt;script&gt;x&lt;/script&gt; \\| \\*\\*bold\\*\\*'
    """
    line = " ".join(str(text).split())
    if len(line) > limit:
        line = line[: limit - 3] + "..."
    return _MD_SPECIAL.sub(r"\\\1", html.escape(line, quote=False))


def ratio_text(ratio: float) -> str:
    """The paper's Table 1 notation, measured:unmeasured = 1:x."""
    return "1:inf" if ratio == float("inf") else f"1:{ratio:.2f}"


def entry_name(s: EntrySummary) -> str:
    """The entry's name with its label, if it is not official."""
    return s.entry + (f" ({s.label})" if s.label else "")


def regret_text(track: Track, interface: str, mean: float) -> str:
    """Regret of a mean costed return against the track's optimum interval for
    ``interface``, and normalized by the gap between the optimum and the best
    no-training reference (0 = optimal, 1 = no better than that reference).

    Example:
        >>> from leaderboard.tracks import load_track
        >>> regret_text(load_track("trapchain-regret"), "measure", 0.9)  # doctest: +ELLIPSIS
        '0.0371-0.0375 (...)'
    """
    bounds = track.regret(mean, interface)
    if bounds is None:
        return "n/a"
    low, high = bounds
    text = f"{low:.4f}" if abs(high - low) < 5e-5 else f"{low:.4f}-{high:.4f}"
    if track.references:
        gap = float(track.optimum[interface]["lower"]) - float(track.references["lower"]["score"])
        if gap > 0:
            nl, nh = low / gap, high / gap
            return text + (f" ({nl:.3f})" if abs(nh - nl) < 5e-4 else f" ({nl:.3f}-{nh:.3f})")
    return text + " (n/a)"


def normalized_text(interval: Interval | None) -> str:
    """A normalized score with its interval, or why there is none."""
    return str(interval) if interval is not None else "n/a"


def season_text(summaries: list[EntrySummary]) -> str:
    """Which evaluation season(s) a track's ranked entries come from, and what that means.

    Example:
        >>> season_text([])
        'No ranked entries.'
    """
    seasons = sorted({s.season or "public seeds" for s in summaries if s.complete})
    if not seasons:
        return "No ranked entries."
    if len(seasons) == 1:
        return (
            f"Season: seed key {seasons[0]}; every entry played the same episodes (the "
            "methods' intervals resample runs within each episode)."
        )
    return (
        f"Entries from {len(seasons)} seasons ({', '.join(seasons)}): entries of different "
        "seasons played different episodes, so they are compared unpaired (P(better) pools "
        "episodes) and each method gets one row per season."
    )


def _md_long(value: Any) -> str:
    return md(value, 300)


def references_text(track: Track, escape: Callable[[Any], str] = _md_long) -> str:
    """What 0 and 1 mean on the track's normalized scale (``escape`` makes the track's
    strings safe for the output format: :func:`md` or ``html.escape``)."""
    if not track.references:
        return (
            "Normalized score: n/a (this track stores no reference scores: 0 = the best "
            "no-training agent, 1 = a clairvoyant controller)."
        )
    low, high = track.references["lower"], track.references["upper"]
    return (
        f"Normalized score (of the costed mean): 0 = {escape(low['score'])} "
        f"({escape(low['how'])}), 1 = {escape(high['score'])} ({escape(high['how'])})."
    )


#: The track's anchors, in the order the board lists them: (references key, what it is).
ANCHORS = (
    ("lower", "0: lower reference"),
    ("always", "always-measure, best controller"),
    ("upper", "1: upper reference"),
)

ANCHORS_CAPTION = (
    "Anchors (the track's stored references; always-measure with the best controller "
    "is the best trained control measuring every env step, what the task pays an agent "
    "that never chooses when to measure):"
)


def anchor_rows(track: Track) -> tuple[list[str], list[list[str]]]:
    """The track's anchors as plain-text cells, ``(header, rows)``: costed return with
    its 95% interval, normalized score, and how it was measured; no rows without
    references.

    Example:
        >>> from leaderboard.tracks import load_track
        >>> header, rows = anchor_rows(load_track("cartpole-paper"))
        >>> [row[0] for row in rows][::2], rows[-1][2]
        (['0: lower reference', '1: upper reference'], '1.00')
    """
    header = ["anchor", "costed return [95% CI]", "normalized", "how"]
    rows = []
    for key, name in ANCHORS:
        if key == "always" and track.no_always_reason is not None:
            rows.append([name, "n/a", "n/a", track.no_always_reason])
            continue
        ref = track.references.get(key)
        if not isinstance(ref, dict):
            continue
        low, high = ref["ci"]
        normalized = track.normalize(float(ref["score"]))
        rows.append(
            [
                name,
                f"{ref['score']} [{low}, {high}]",
                f"{normalized:.2f}" if normalized is not None else "n/a",
                str(ref["how"]),
            ]
        )
    return header, rows


def anchors_table(track: Track) -> list[str]:
    """The Markdown lines of the anchors table (none without references)."""
    header, rows = anchor_rows(track)
    if not rows:
        return []
    lines = [ANCHORS_CAPTION, "", "| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
    # The how text comes from the track file: made inert like any other text.
    lines += ["| " + " | ".join([*row[:3], md(row[3], 400)]) + " |" for row in rows]
    return lines


METHODS_CAPTION = (
    "Methods (IQM and mean over runs x episodes; 95% stratified-bootstrap intervals "
    "resample runs within each episode):"
)


def method_rows(
    track: Track, summaries: list[EntrySummary], methods: list[MethodSummary] | None = None
) -> tuple[list[str], list[list[str]]]:
    """The methods table as plain-text cells: ``(header, rows)``, best method first
    (``methods``: :func:`method_summaries` of ``summaries``, computed if not given)."""
    header = [
        "rank",
        "method",
        "runs",
        "costed return IQM [95% CI]",
        "costed mean [95% CI]",
        "normalized [95% CI]",
        "success",
        f"P(better than {REFERENCE_ENTRY})",
    ] + (["regret vs optimum (normalized)"] if track.optimum else [])
    rows = []
    if methods is None:
        methods = method_summaries(track, summaries)
    for rank, m in enumerate(methods, 1):
        cells = [m.stats["iqm"], m.stats["mean"], m.normalized, m.improvement]
        if len(m.runs) == 1:  # no interval over runs from a single run
            texts = [f"{c.estimate:.2f} (1 run)" if c else "n/a" for c in cells]
        else:
            texts = [str(c) if c else "n/a" for c in cells]
        if m.improvement is None:
            texts[3] = "-"
        row = [
            str(rank),
            m.method + (f" ({m.label})" if m.label else ""),
            str(len(m.runs)),
            *texts[:3],
            f"{100 * m.success_rate:.0f}%",
            texts[3],
        ]
        if track.optimum:
            row.append(regret_text(track, m.runs[0].interface, m.stats["mean"].estimate))
        rows.append(row)
    return header, rows


def methods_table(track: Track, summaries: list[EntrySummary]) -> list[str]:
    """The Markdown lines ranking methods over their runs."""
    header, rows = method_rows(track, summaries)
    lines = [METHODS_CAPTION, "", "| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
    # Only the method name comes from result files; the other cells are our figures.
    lines += ["| " + " | ".join([row[0], md(row[1]), *row[2:]]) + " |" for row in rows]
    return lines


def markdown_table(track: Track, summaries: list[EntrySummary]) -> str:
    """The Markdown table of one track."""
    lines = [
        f"### {md(track.name)} (`{md(track.env_id)}`, track sha256 {track.sha256[:12]})",
        "",
        md(track.description, 1000),
        "",
    ]
    ranked = [s for s in summaries if s.complete]
    if not ranked:
        lines.append("No complete entries on this track yet.")
    else:
        lines += [references_text(track), ""]
        anchors = anchors_table(track)
        lines += [*anchors, ""] if anchors else []
        lines += [season_text(summaries), ""]
        lines += [*methods_table(track, summaries), ""]
        lines += [
            "Runs (one row per result file):",
            "",
            "| rank | entry | interface | costed return IQM [95% CI] | costed mean [95% CI] | "
            "true extrinsic mean [95% CI] | success | measured:unmeasured | decisions/ep | "
            f"P(better than {REFERENCE_ENTRY}) | episodes (failed) |"
            + (" regret vs optimum (normalized) |" if track.optimum else ""),
            "|---|---|---|---|---|---|---|---|---|---|---|" + ("---|" if track.optimum else ""),
        ]
    for rank, s in enumerate(ranked, 1):
        st = s.stats
        cells = [
            str(st["costed_return"]["iqm"]),
            str(st["costed_return"]["mean"]),
            str(st["extrinsic_return"]["mean"]),
            f"{100 * s.success_rate:.0f}%",
            ratio_text(s.ratio),
            f"{s.decisions:.1f}",
        ]
        poi = str(s.improvement) if s.improvement else "-"
        retried = f", {s.retried} retried" if s.retried else ""
        lines.append(
            f"| {rank} | {md(entry_name(s))} | {md(s.interface)} | "
            + " | ".join(cells)
            + f" | {poi} | {s.episodes} ({s.failed}{retried}) |"
            + (
                f" {regret_text(track, s.interface, st['costed_return']['mean'].estimate)} |"
                if track.optimum
                else ""
            )
        )
    incomplete = [s for s in summaries if not s.complete]
    if incomplete:
        lines += ["", "Incomplete entries (not ranked):"]
        lines += [
            f"- {md(entry_name(s))}: {s.episodes} of {s.expected} episodes" for s in incomplete
        ]
    failures = [(s.entry, r) for s in summaries for r in s.reasons]
    if failures:
        lines += ["", "Failed episodes:"]
        lines += [f"- {md(e)}: {md(r)}" for e, r in failures[:50]]
    usage = markdown_lines([(entry_name(s), s.sensors) for s in ranked], md)
    if usage:
        lines += ["", *usage]
    return "\n".join(lines)


def markdown(tracks: list[tuple[Track, list[EntrySummary], list[str]]]) -> str:
    """The whole LEADERBOARD.md."""
    parts = [
        "# acnomdp-envs leaderboard",
        "",
        "Generated by `leaderboard/evaluate.py`. " + md(BOARD_NOTES, 5000),
        "",
    ]
    for track, summaries, rejected in tracks:
        parts += [markdown_table(track, summaries), ""]
        if rejected:
            parts += ["Rejected result files:", *[f"- {md(r, 300)}" for r in rejected], ""]
    return "\n".join(parts)


# ----------------------------------------------------------------- HTML and SVG plots


def _svg_bars(rows: list[tuple[str, Interval]], title: str) -> str:
    """Horizontal bars with CI whiskers, one per entry."""
    if not rows:
        return ""
    width, bar_h, left = 680, 22, 170
    lo = min(0.0, *(iv.low for _, iv in rows))
    hi = max(0.0, *(iv.high for _, iv in rows)) or 1.0
    span = hi - lo or 1.0

    def x(v: float) -> float:
        return left + (v - lo) / span * (width - left - 70)

    parts = [
        f'<svg class="plot" width="{width}" height="{bar_h * len(rows) + 40}" '
        f'role="img" aria-label="{html.escape(title)}">',
        f'<text x="4" y="14" font-size="13">{html.escape(title)}</text>',
    ]
    for i, (name, iv) in enumerate(rows):
        y = 24 + i * bar_h
        x0, x1 = sorted((x(0.0), x(iv.estimate)))
        parts += [
            f'<text x="4" y="{y + 15}" font-size="12">{html.escape(name)}</text>',
            f'<rect x="{x0:.1f}" y="{y + 3}" width="{max(x1 - x0, 1):.1f}" height="{bar_h - 8}"'
            ' fill="#8fb8de"/>',
            f'<line x1="{x(iv.low):.1f}" x2="{x(iv.high):.1f}" y1="{y + bar_h / 2:.1f}" '
            f'y2="{y + bar_h / 2:.1f}" stroke="black" stroke-width="2"/>',
            f'<text x="{x(iv.high) + 4:.1f}" y="{y + 15}" font-size="11">{iv.estimate:.2f}</text>',
        ]
    parts.append("</svg>")
    return "\n".join(parts)


def palette(n: int) -> list[str]:
    """``n`` distinct colours (evenly spaced hues, alternating lightness): no colour
    repeats however many entries a track has.

    Example:
        >>> len(set(palette(25)))
        25
    """
    return [f"hsl({round(360 * i / max(n, 1))}, 70%, {38 if i % 2 else 50}%)" for i in range(n)]


def _svg_profile(summaries: list[EntrySummary]) -> str:
    """Performance profiles, one line per entry, with a legend beside the plot (one row
    per entry, so it never overlaps the curves and grows with the number of entries)."""
    shown = [s for s in summaries if len(s.costed)]
    if not shown:
        return ""
    all_scores = np.concatenate([s.costed for s in shown])
    taus = np.linspace(all_scores.min(), all_scores.max(), 50)
    plot_w, plot_h, pad, legend_w, row = 520, 220, 40, 260, 14
    width = plot_w + legend_w
    height = max(plot_h, 24 + row * len(shown)) + 30
    span = (taus[-1] - taus[0]) or 1.0
    colours = palette(len(shown))
    dashes = ["", "6,3", "2,2"]
    parts = [
        f'<svg class="plot" width="{width}" height="{height}" role="img" '
        'aria-label="performance profile">',
        '<text x="4" y="14" font-size="13">Performance profile: fraction of episodes with '
        "costed return &gt; tau</text>",
    ]
    for i, s in enumerate(shown):
        profile = performance_profile(s.costed, taus)
        points = " ".join(
            f"{pad + (t - taus[0]) / span * (plot_w - 2 * pad):.1f},"
            f"{20 + (1 - p) * (plot_h - 20):.1f}"
            for t, p in zip(taus, profile, strict=True)
        )
        colour, dash = colours[i], dashes[(i // 2) % len(dashes)]
        style = f' stroke-dasharray="{dash}"' if dash else ""
        y = 30 + row * i
        parts += [
            f'<polyline fill="none" stroke="{colour}" stroke-width="2"{style} points="{points}"/>',
            f'<line x1="{plot_w + 4}" x2="{plot_w + 28}" y1="{y - 4}" y2="{y - 4}" '
            f'stroke="{colour}" stroke-width="2"{style}/>',
            f'<text x="{plot_w + 34}" y="{y}" font-size="11">{html.escape(entry_name(s))}</text>',
        ]
    parts += [
        f'<line x1="{pad}" x2="{plot_w - pad}" y1="{plot_h}" y2="{plot_h}" stroke="#888"/>',
        f'<line x1="{pad}" x2="{pad}" y1="20" y2="{plot_h}" stroke="#888"/>',
        f'<text x="{pad}" y="{plot_h + 14}" font-size="11">{taus[0]:.1f}</text>',
        f'<text x="{plot_w - pad - 30}" y="{plot_h + 14}" font-size="11">{taus[-1]:.1f}</text>',
        f'<text x="{plot_w / 2 - 60}" y="{plot_h + 26}" font-size="11">tau (costed return)</text>',
        '<text x="4" y="28" font-size="11">1.0</text>',
        f'<text x="4" y="{plot_h}" font-size="11">0.0</text>',
        "</svg>",
    ]
    return "\n".join(parts)


def _html_methods(track: Track, summaries: list[EntrySummary], methods: list[MethodSummary]) -> str:
    """The methods table as HTML."""
    esc = html.escape
    header, rows = method_rows(track, summaries, methods)
    out = [f'<table class="methods" id="methods-{esc(track.name)}"><thead><tr>']
    out += [f"<th>{esc(h)}</th>" for h in header]
    out.append("</tr></thead><tbody>")
    for row in rows:
        out.append("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in row) + "</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def _html_anchors(track: Track) -> str:
    """The anchors table as HTML ("" without references)."""
    esc = html.escape
    header, rows = anchor_rows(track)
    if not rows:
        return ""
    out = [f'<p>{esc(ANCHORS_CAPTION)}</p><div class="wide">']
    out.append(f'<table class="anchors" id="anchors-{esc(track.name)}"><thead><tr>')
    out += [f"<th>{esc(h)}</th>" for h in header]
    out.append("</tr></thead><tbody>")
    for row in rows:
        out.append("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in row) + "</tr>")
    out.append("</tbody></table></div>")
    return "".join(out)


def _raster_key(summary: EntrySummary) -> str:
    """The colour key of a raster."""
    if summary.interface == "measure":
        keys = [("measured step", MEASURE_COLOURS["1"]), ("unmeasured step", MEASURE_COLOURS["0"])]
    else:
        keys = [("k=1", MACRO_COLOURS["1"]), ("k=2", MACRO_COLOURS["2"]), ("k>=3", MACRO_OTHER)]
    cells = "".join(
        f'<span class="swatch" style="background:{c}"></span> {html.escape(label)} &nbsp; '
        for label, c in keys
    )
    unit = "env step" if summary.interface == "measure" else "decision"
    return (
        f'<p class="key">{cells}(one row per episode, all {len(summary.rasters)}; '
        f"one column per {unit})</p>"
    )


def _html_raster(summary: EntrySummary) -> str:
    """The paper's Figure 4 as one PNG (:mod:`leaderboard.rasters`), scaled up crisply:
    2 to 8 CSS pixels per column (about 1,000 pixels wide where the episodes allow it;
    a wider one scrolls sideways inside the page), 8 per episode."""
    rasters = [r for r in summary.rasters if r]
    if not rasters:
        return ""
    length = max(len(r) for r in rasters)
    scale = min(8, max(2, 1000 // length))
    alt = f"measurement raster of {summary.entry}: {len(rasters)} episodes"
    return (
        f'<div class="wide"><img class="raster" src="{raster_data_uri(rasters, summary.interface)}"'
        f' width="{scale * length}" height="{8 * len(rasters)}" alt="{html.escape(alt)}"></div>'
    )


def _anchor(track: Track) -> str:
    return "track-" + re.sub(r"[^A-Za-z0-9_-]", "-", track.name)


def _html_track(
    track: Track,
    summaries: list[EntrySummary],
    rejected: list[str],
    methods: list[MethodSummary],
) -> str:
    """One track's section of the page."""
    esc = html.escape
    ranked = [s for s in summaries if s.complete]
    body = [
        f'<section class="track" id="{_anchor(track)}"><h2>{esc(track.name)}</h2>'
        f"<p><code>{esc(track.env_id)}</code>, track sha256 {track.sha256[:12]}. "
        f"{esc(track.description)}</p>"
    ]
    if not ranked:
        body.append("<p><em>No complete entries on this track yet.</em></p>")
    else:
        body.append(f"<p>{references_text(track, lambda v: esc(str(v)))}</p>")
        body.append(_html_anchors(track))
        body.append(f"<p>{esc(season_text(summaries))}</p>")
        body.append(f'<p>{esc(METHODS_CAPTION)}</p><div class="wide">')
        body.append(_html_methods(track, summaries, methods) + "</div>")
        body.append('<p>Runs (one row per result file):</p><div class="wide">')
        body.append(f'<table class="leaderboard" id="table-{esc(track.name)}">')
        body.append(
            "<thead><tr><th>rank</th><th>entry</th><th>interface</th>"
            "<th>costed IQM [95% CI]</th><th>true extrinsic mean</th><th>success</th>"
            f"<th>measured:unmeasured</th><th>P(better than {REFERENCE_ENTRY})</th>"
            "<th>episodes (failed)</th></tr></thead><tbody>"
        )
    for rank, s in enumerate(ranked, 1):
        st = s.stats
        body.append(
            f"<tr><td>{rank}</td><td>{esc(entry_name(s))}</td><td>{esc(s.interface)}</td>"
            f"<td>{st['costed_return']['iqm']}</td>"
            f"<td>{st['extrinsic_return']['mean']}</td>"
            f"<td>{100 * s.success_rate:.0f}%</td>"
            f"<td>{ratio_text(s.ratio)}</td>"
            f"<td>{s.improvement if s.improvement else '-'}</td>"
            f"<td>{s.episodes} ({s.failed})</td></tr>"
        )
    if ranked:
        body.append("</tbody></table></div>")
        usage = [(entry_name(s), s.sensors) for s in ranked]
        body.append(html_table(usage, f"sensors-{track.name}"))
    incomplete = [s for s in summaries if not s.complete]
    if incomplete:
        items = "".join(
            f"<li>{esc(entry_name(s))}: {s.episodes} of {s.expected} episodes</li>"
            for s in incomplete
        )
        body.append(f"<p>Incomplete entries (not ranked):</p><ul>{items}</ul>")
    failures = [(s.entry, r) for s in summaries for r in s.reasons][:50]
    if failures:
        items = "".join(f"<li>{esc(e)}: {esc(r)}</li>" for e, r in failures)
        body.append(f"<p>Failed episodes:</p><ul>{items}</ul>")
    if rejected:
        items = "".join(f"<li>{esc(r[:300])}</li>" for r in rejected)
        body.append(f"<p>Rejected result files:</p><ul>{items}</ul>")
    costed = [(s.entry, s.stats["costed_return"]["iqm"]) for s in ranked if s.stats]
    ratios = [
        (s.entry, Interval(s.ratio, s.ratio, s.ratio)) for s in ranked if np.isfinite(s.ratio)
    ]
    never = [s.entry for s in ranked if not np.isfinite(s.ratio)]
    for svg in (
        _svg_bars(costed, "Costed return, IQM, 95% CI"),
        _svg_bars(ratios, "Unmeasured env steps per measured one (pooled)"),
    ):
        if svg:
            body.append(f'<div class="wide">{svg}</div>')
    if never:
        body.append("<p>Never measured (ratio 1:inf, not drawn): " + esc(", ".join(never)) + "</p>")
    profile = _svg_profile(ranked)
    if profile:
        body.append(f'<div class="wide">{profile}</div>')
    rasters = [(s, _html_raster(s)) for s in ranked]
    if any(r for _, r in rasters):
        body.append("<details><summary>Measurement rasters (the paper's Figure 4)</summary>")
        for s, raster in rasters:
            if raster:
                body.append(f"<h3>{esc(s.entry)}</h3>{_raster_key(s)}{raster}")
        body.append("</details>")
    body.append('<p class="top"><a href="#contents">back to the contents</a></p></section>')
    return "".join(body)


#: The page's style: one readable column on a phone and a wide screen; tables, plots
#: and rasters wider than the column scroll sideways inside it; sections off screen are
#: not laid out until they are scrolled to.
PAGE_STYLE = (
    "body{font-family:system-ui,sans-serif;margin:0 auto;padding:0 1em 2em;max-width:1100px;"
    "line-height:1.45}"
    ".wide{overflow-x:auto;max-width:100%}"
    "table{border-collapse:collapse;margin:.5em 0}"
    "td,th{border:1px solid #ccc;padding:4px 8px;font-size:13px;white-space:nowrap}"
    "th{background:#f4f4f4}"
    "svg{display:block;margin:1em 0}"
    "img.raster{display:block;image-rendering:pixelated;max-width:none;margin:.3em 0 1em}"
    ".swatch{display:inline-block;width:10px;height:10px}"
    "section.track{content-visibility:auto;contain-intrinsic-size:auto 2500px;"
    "border-top:1px solid #ddd;margin-top:2em}"
    "nav li{margin:.2em 0}details{margin:1em 0}summary{cursor:pointer;font-weight:600}"
)


def html_page(tracks: list[tuple[Track, list[EntrySummary], list[str]]]) -> str:
    """The static leaderboard page: one self-contained file (no scripts, no external
    resources; rasters are PNG ``data:`` images), a table of contents with one line per
    track, then one section per track. Every string from a result file is HTML-escaped.
    """
    esc = html.escape
    contents, sections = [], []
    for track, summaries, rejected in tracks:
        methods = method_summaries(track, summaries)
        sections.append(_html_track(track, summaries, rejected, methods))
        best = (
            f"best: {esc(methods[0].method)} (costed IQM {methods[0].stats['iqm'].estimate:.2f})"
            if methods
            else "no complete entries"
        )
        contents.append(
            f'<li><a href="#{_anchor(track)}">{esc(track.name)}</a> '
            f"(<code>{esc(track.env_id)}</code>): {best}</li>"
        )
    body = [
        "<h1>acnomdp-envs leaderboard</h1>",
        f"<p>{esc(BOARD_NOTES)}</p>",
        f'<nav id="contents"><h2>Tracks</h2><ul>{"".join(contents)}</ul></nav>',
        *sections,
    ]
    return (
        '<!doctype html><html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>acnomdp-envs leaderboard</title><style>{PAGE_STYLE}</style></head>"
        f"<body>{''.join(body)}</body></html>\n"
    )
