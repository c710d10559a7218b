"""Build the leaderboard from result files: tables (Markdown) and a static HTML page."""

from __future__ import annotations

import html
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from leaderboard.results import ResultFile, ResultFileError, read_results
from leaderboard.stats import (
    Interval,
    performance_profile,
    probability_of_improvement_ci,
    stratified_bootstrap,
)
from leaderboard.tracks import Track

METRICS = ("costed_return", "extrinsic_return", "success")
REFERENCE_ENTRY = "always-measure"


@dataclass
class EntrySummary:
    """One entry on one track: its episodes and their statistics."""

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
    improvement: Interval | None = None


def pooled_ratio(records: list[dict[str, Any]]) -> float:
    """Unmeasured env steps per measured one over all episodes (the paper's Table 1)."""
    measured = sum(r["measurements"] for r in records)
    unmeasured = sum(r["env_steps"] for r in records) - measured
    if measured == 0:
        return float("inf") if unmeasured else 0.0
    return float(unmeasured / measured)


def summarise(result: ResultFile, reps: int = 20_000) -> EntrySummary:
    """Statistics of one result file (failed episodes count as unsuccessful)."""
    ok = [r for r in result.episodes if r["status"] == "ok"]
    failed = [r for r in result.episodes if r["status"] == "failed"]
    stats: dict[str, dict[str, Interval]] = {}
    if ok:
        table = np.array(
            [[r["costed_return"], r["extrinsic_return"], float(r["success"])] for r in ok]
        )
        boot = stratified_bootstrap(table[:, None, :], reps=reps)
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
        costed=np.array([r["costed_return"] for r in ok], np.float64),
        stats=stats,
        success_rate=sum(bool(r["success"]) for r in ok) / total if total else 0.0,
        ratio=pooled_ratio(ok),
        decisions=float(np.mean([r["decisions"] for r in ok])) if ok else float("nan"),
        env_steps=float(np.mean([r["env_steps"] for r in ok])) if ok else float("nan"),
        rasters=[r.get("raster", "") for r in ok[:10]],
    )


def load_track_results(track: Track, results_dir: Path) -> tuple[list[EntrySummary], list[str]]:
    """Every valid entry of ``track``, best costed-return IQM first; plus the rejections."""
    summaries, rejected = [], []
    for path in sorted((Path(results_dir) / track.name).glob("*.jsonl")):
        try:
            summaries.append(summarise(read_results(path, track.sha256)))
        except ResultFileError as e:
            rejected.append(str(e))
    summaries.sort(
        key=lambda s: s.stats["costed_return"]["iqm"].estimate if s.stats else -np.inf,
        reverse=True,
    )
    reference = next((s for s in summaries if s.entry == REFERENCE_ENTRY), None)
    for s in summaries:
        if reference is not None and s is not reference and len(s.costed) and len(reference.costed):
            s.improvement = probability_of_improvement_ci(
                s.costed[:, None], reference.costed[:, None]
            )
    return summaries, rejected


def markdown_table(track: Track, summaries: list[EntrySummary]) -> str:
    """The Markdown table of one track."""
    lines = [
        f"### {track.name} (`{track.env_id}`, track sha256 {track.sha256[:12]})",
        "",
        track.description,
        "",
        "| rank | entry | interface | costed return IQM [95% CI] | costed mean [95% CI] | "
        "true extrinsic mean [95% CI] | success | unmeasured:measured | decisions/ep | "
        f"P(better than {REFERENCE_ENTRY}) | episodes (failed) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for rank, s in enumerate(summaries, 1):
        st = s.stats
        cells = (
            [
                str(st["costed_return"]["iqm"]),
                str(st["costed_return"]["mean"]),
                str(st["extrinsic_return"]["mean"]),
                f"{100 * s.success_rate:.0f}%",
                f"1:{s.ratio:.2f}",
                f"{s.decisions:.1f}",
            ]
            if st
            else ["-"] * 6
        )
        poi = str(s.improvement) if s.improvement else "-"
        lines.append(
            f"| {rank} | {s.entry} | {s.interface} | "
            + " | ".join(cells)
            + f" | {poi} | {s.episodes} ({s.failed}) |"
        )
    failures = [(s.entry, r) for s in summaries for r in s.reasons]
    if failures:
        lines += ["", "Failed episodes: " + "; ".join(f"{e}: {r}" for e, r in failures)]
    return "\n".join(lines)


def markdown(tracks: list[tuple[Track, list[EntrySummary], list[str]]]) -> str:
    """The whole LEADERBOARD.md."""
    parts = [
        "# acnomdp-envs leaderboard",
        "",
        "Generated by `leaderboard/evaluate.py`; every figure comes from the env-side "
        "ground truth. Intervals are 95% stratified-bootstrap percentile intervals; "
        "IQM is the interquartile mean over episodes. The ratio is the paper's Table 1 "
        "(unmeasured env steps per measured one, pooled over episodes; inf when an entry "
        "never measures). P(better) is the probability that an episode of the entry has "
        "a higher costed return than one of the always-measure reference. Failed "
        "episodes count as unsuccessful and are left out of the return statistics.",
        "",
    ]
    for track, summaries, rejected in tracks:
        parts += [markdown_table(track, summaries), ""]
        if rejected:
            parts += ["Rejected result files:", *[f"- {r}" for r in rejected], ""]
    return "\n".join(parts)


# ----------------------------------------------------------------- HTML and SVG plots
#: Raster colours as in the paper's Figure 4. Measure: orange measured, blue not.
#: Macro: one cell per decision, blue k=1, yellow k=2, red k>=3.
_MEASURE_COLOURS = {"1": "#ff7f0e", "0": "#1f77b4"}
_MACRO_COLOURS = {"1": "#1f77b4", "2": "#ffbf00"}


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


def _svg_raster(summary: EntrySummary) -> str:
    """The paper's Figure 4: one row per episode; measure: orange measured, blue not;
    macro: one cell per decision coloured by k (blue 1, yellow 2, red 3)."""
    rasters = [r for r in summary.rasters if r]
    if not rasters:
        return ""
    cell, length = 3, max(len(r) for r in rasters)
    parts = [f'<svg class="raster" width="{length * cell + 10}" height="{len(rasters) * 8 + 10}">']
    for row, raster in enumerate(rasters):
        for col, ch in enumerate(raster):
            colour = (
                _MEASURE_COLOURS[ch]
                if summary.interface == "measure"
                else _MACRO_COLOURS.get(ch, "#d62728")
            )
            parts.append(
                f'<rect x="{col * cell}" y="{row * 8}" width="{cell}" height="7" fill="{colour}"/>'
            )
    parts.append("</svg>")
    return "".join(parts)


def _svg_profile(summaries: list[EntrySummary]) -> str:
    values = [s.costed for s in summaries if len(s.costed)]
    if not values:
        return ""
    all_scores = np.concatenate(values)
    taus = np.linspace(all_scores.min(), all_scores.max(), 50)
    width, height, pad = 640, 220, 40
    span = (taus[-1] - taus[0]) or 1.0
    palette = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2"]
    parts = [
        f'<svg class="plot" width="{width}" height="{height + 30}" role="img" '
        'aria-label="performance profile">',
        '<text x="4" y="14" font-size="13">Performance profile: fraction of episodes with '
        "costed return &gt; tau</text>",
    ]
    for i, s in enumerate(x for x in summaries if len(x.costed)):
        profile = performance_profile(s.costed, taus)
        points = " ".join(
            f"{pad + (t - taus[0]) / span * (width - 2 * pad):.1f},"
            f"{20 + (1 - p) * (height - 20):.1f}"
            for t, p in zip(taus, profile, strict=True)
        )
        colour = palette[i % len(palette)]
        parts += [
            f'<polyline fill="none" stroke="{colour}" stroke-width="2" points="{points}"/>',
            f'<text x="{width - 150}" y="{30 + 14 * i}" font-size="11" fill="{colour}">'
            f"{html.escape(s.entry)}</text>",
        ]
    parts += [
        f'<line x1="{pad}" x2="{width - pad}" y1="{height}" y2="{height}" stroke="#888"/>',
        f'<line x1="{pad}" x2="{pad}" y1="20" y2="{height}" stroke="#888"/>',
        f'<text x="{pad}" y="{height + 14}" font-size="11">{taus[0]:.1f}</text>',
        f'<text x="{width - pad - 30}" y="{height + 14}" font-size="11">{taus[-1]:.1f}</text>',
        f'<text x="{width / 2 - 60}" y="{height + 26}" font-size="11">tau (costed return)</text>',
        '<text x="4" y="28" font-size="11">1.0</text>',
        f'<text x="4" y="{height}" font-size="11">0.0</text>',
        "</svg>",
    ]
    return "\n".join(parts)


def html_page(tracks: list[tuple[Track, list[EntrySummary], list[str]]]) -> str:
    """The static leaderboard page (no scripts, no external resources)."""
    body = ["<h1>acnomdp-envs leaderboard</h1>"]
    for track, summaries, _ in tracks:
        body.append(f"<h2>{html.escape(track.name)}</h2><p>{html.escape(track.description)}</p>")
        body.append(f'<table class="leaderboard" id="table-{html.escape(track.name)}">')
        body.append(
            "<thead><tr><th>rank</th><th>entry</th><th>interface</th><th>costed IQM [95% CI]</th>"
            "<th>true extrinsic mean</th><th>success</th><th>unmeasured:measured</th>"
            "<th>episodes (failed)</th></tr></thead><tbody>"
        )
        for rank, s in enumerate(summaries, 1):
            st = s.stats
            body.append(
                f"<tr><td>{rank}</td><td>{html.escape(s.entry)}</td><td>{s.interface}</td>"
                f"<td>{st['costed_return']['iqm'] if st else '-'}</td>"
                f"<td>{st['extrinsic_return']['mean'] if st else '-'}</td>"
                f"<td>{100 * s.success_rate:.0f}%</td>"
                f"<td>1:{s.ratio:.2f}</td>"
                f"<td>{s.episodes} ({s.failed})</td></tr>"
            )
        body.append("</tbody></table>")
        costed = [(s.entry, s.stats["costed_return"]["iqm"]) for s in summaries if s.stats]
        ratios = [
            (s.entry, Interval(s.ratio, s.ratio, s.ratio))
            for s in summaries
            if s.stats and np.isfinite(s.ratio)
        ]
        body.append(_svg_bars(costed, "Costed return, IQM, 95% CI"))
        body.append(_svg_bars(ratios, "Unmeasured env steps per measured one (pooled)"))
        body.append(_svg_profile(summaries))
        for s in summaries:
            raster = _svg_raster(s)
            if raster:
                body.append(f"<h3>Measurement raster: {html.escape(s.entry)}</h3>{raster}")
    style = (
        "body{font-family:sans-serif;margin:2em;max-width:1100px}"
        "table{border-collapse:collapse;margin:1em 0}"
        "td,th{border:1px solid #ccc;padding:4px 8px;font-size:13px}"
        "svg{display:block;margin:1em 0}"
    )
    return (
        '<!doctype html><html lang="en"><head><meta charset="utf-8">'
        f"<title>acnomdp-envs leaderboard</title><style>{style}</style></head>"
        f"<body>{''.join(body)}</body></html>\n"
    )
