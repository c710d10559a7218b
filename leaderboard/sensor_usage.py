"""Per-sensor usage on the board: readings per episode and price paid, per sensor.

On a track with several sensors (the env's ``sensors=``) every ok episode record holds
``sensor_readings`` and ``sensor_price_paid`` (per sensor name, from the env-side
``SensorGroundTruth``; :func:`leaderboard.runner.episode_record`). This module turns
them into per-entry means and the board's table; result files without them (older
files, tracks without sensors) show no table.
"""

from __future__ import annotations

import html
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class SensorUsage:
    """One sensor's mean readings and mean price paid per episode (ok episodes).

    Example:
        >>> records = [
        ...     {"sensor_readings": {"exact": 2}, "sensor_price_paid": {"exact": 4.0}},
        ...     {
        ...         "sensor_readings": {"exact": 0, "cheap": 9},
        ...         "sensor_price_paid": {"exact": 0.0, "cheap": 7.0},
        ...     },
        ... ]
        >>> usage = sensor_usage(records)
        >>> usage["exact"].readings, usage["cheap"].price_paid  # a missing sensor read 0
        (1.0, 3.5)
    """

    readings: float
    price_paid: float


def sensor_usage(
    records: Sequence[dict[str, Any]], order: Sequence[str] = ()
) -> dict[str, SensorUsage]:
    """Per sensor, the mean readings and price paid per episode over the records that
    carry them (``{}`` when none does); the sensors named in ``order`` first, in that
    order (a track's sensor order), then the others by name."""
    rows = [r for r in records if "sensor_readings" in r]
    if not rows:
        return {}
    found = sorted({n for r in rows for n in r["sensor_readings"]})
    names = [n for n in order if n in found] + [n for n in found if n not in order]
    return {
        name: SensorUsage(
            readings=float(np.mean([r["sensor_readings"].get(name, 0) for r in rows])),
            price_paid=float(np.mean([r["sensor_price_paid"].get(name, 0.0) for r in rows])),
        )
        for name in names
    }


def _sensor_names(usages: Sequence[dict[str, SensorUsage]]) -> list[str]:
    names: list[str] = []
    for usage in usages:
        names += [n for n in usage if n not in names]
    return names


def usage_rows(
    entries: Sequence[tuple[str, dict[str, SensorUsage]]],
) -> tuple[list[str], list[list[str]]]:
    """The table's header and rows: per entry, readings/ep and price paid/ep per sensor.

    Example:
        >>> header, rows = usage_rows([("a", {"exact": SensorUsage(1.0, 2.0)})])
        >>> header, rows
        (['entry', 'exact: readings/ep', 'exact: price paid/ep'], [['a', '1.00', '2.000']])
    """
    names = _sensor_names([u for _, u in entries])
    header = ["entry"]
    for n in names:
        header += [f"{n}: readings/ep", f"{n}: price paid/ep"]
    rows = []
    for entry, usage in entries:
        if not usage:
            continue
        row = [entry]
        for n in names:
            u = usage.get(n)
            row += [f"{u.readings:.2f}", f"{u.price_paid:.3f}"] if u else ["-", "-"]
        rows.append(row)
    return header, rows


CAPTION = (
    "Per-sensor usage (mean over an entry's finished episodes, from the env-side ground "
    "truth): readings per episode and price paid per episode, per sensor."
)


def markdown_lines(
    entries: Sequence[tuple[str, dict[str, SensorUsage]]], escape: Callable[[Any], str]
) -> list[str]:
    """The Markdown table (a caption, then the table), or nothing without sensor data."""
    header, rows = usage_rows(entries)
    if not rows:
        return []
    lines = [CAPTION, "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(escape(c) for c in row) + " |" for row in rows]
    return lines


def html_table(entries: Sequence[tuple[str, dict[str, SensorUsage]]], table_id: str) -> str:
    """The HTML table (caption and table), or ``""`` without sensor data."""
    header, rows = usage_rows(entries)
    if not rows:
        return ""
    esc = html.escape
    head = "".join(f"<th>{esc(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in row) + "</tr>" for row in rows)
    return (
        f'<p>{esc(CAPTION)}</p><div class="wide"><table class="sensors" id="{esc(table_id)}">'
        f"<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>"
    )
