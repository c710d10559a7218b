"""Result files: one JSONL file per (track, agent entry), written per episode, atomically.

Line 1 is a header (agent, weights hash, track hash, package and dependency versions);
every further line is one episode. Each record carries the SHA-256 of its own canonical
JSON and of the record before it (a hash chain), so an edited, reordered, truncated-in-
the-middle or hand-made line is rejected on load with the line number. Appends are
flushed and fsync'ed one episode at a time; a killed evaluation loses at most the
episode it was running, and ``ResultWriter`` resumes after the last complete line.

The chain protects against accidental damage and casual edits, not against someone who
recomputes every hash: the leaderboard's trust comes from re-running submitted agents.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import platform
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

SCHEMA_VERSION = 1
GENESIS = "0" * 64

HEADER_FIELDS = {
    "type": str,
    "schema": int,
    "entry": str,
    "agent": str,
    "weights_sha256": (str, type(None)),
    "interface": str,
    "action_encoding": str,
    "track": str,
    "track_sha256": str,
    "versions": dict,
}
EPISODE_FIELDS = {
    "type": str,
    "seed": int,
    "episode": int,
    "status": str,
    "reason": (str, type(None)),
    "extrinsic_return": (int, float, type(None)),
    "costed_return": (int, float, type(None)),
    "measurements": (int, type(None)),
    "env_steps": (int, type(None)),
    "decisions": (int, type(None)),
    "success": (bool, type(None)),
    "wall_s": (int, float),
}


class ResultFileError(ValueError):
    """A result file is malformed, tampered with, or belongs to another entry."""


def sha256_file(path: str | Path) -> str:
    """SHA-256 of a file's bytes (weights)."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def dependency_versions() -> dict[str, str]:
    """The versions a result depends on (absent packages are left out)."""
    versions = {"python": platform.python_version()}
    for dist in ("acnomdp-envs", "gymnasium", "numpy", "ale-py", "box2d", "torch"):
        with contextlib.suppress(metadata.PackageNotFoundError):
            versions[dist] = metadata.version(dist)
    return versions


def _canonical(record: dict[str, Any]) -> str:
    return json.dumps(record, sort_keys=True, separators=(",", ":"))


def _seal(record: dict[str, Any], prev: str) -> dict[str, Any]:
    body = {k: v for k, v in record.items() if k not in ("prev", "sha256")}
    body["prev"] = prev
    body["sha256"] = hashlib.sha256(_canonical(body).encode()).hexdigest()
    return body


def _check_fields(record: dict[str, Any], fields: dict[str, Any], where: str) -> None:
    for name, types in fields.items():
        if name not in record:
            raise ResultFileError(f"{where}: missing field {name!r}")
        value = record[name]
        if isinstance(value, bool) and bool not in (
            types if isinstance(types, tuple) else (types,)
        ):
            raise ResultFileError(f"{where}: field {name!r} has type bool")
        if not isinstance(value, types):
            raise ResultFileError(f"{where}: field {name!r} has type {type(value).__name__}")


@dataclass
class ResultFile:
    """A validated result file: its header and episode records."""

    path: Path
    header: dict[str, Any]
    episodes: list[dict[str, Any]]

    @property
    def done(self) -> set[tuple[int, int]]:
        """The ``(seed, episode)`` pairs already recorded."""
        return {(r["seed"], r["episode"]) for r in self.episodes}


def read_results(path: str | Path, track_sha256: str | None = None) -> ResultFile:
    """Load and validate a result file; raise :class:`ResultFileError` on any defect.

    Args:
        path: The JSONL file.
        track_sha256: If given, the track hash the header must carry (a result of a
            changed track is rejected).
    """
    path = Path(path)
    lines = path.read_text().splitlines()
    # A last line without its newline is a write cut short by a kill: not yet a record.
    if lines and not path.read_bytes().endswith(b"\n"):
        lines = lines[:-1]
    if not lines:
        raise ResultFileError(f"{path}: empty result file")
    prev = GENESIS
    records = []
    for number, line in enumerate(lines, 1):
        where = f"{path}:{number}"
        try:
            record = json.loads(line)
        except json.JSONDecodeError as e:
            raise ResultFileError(f"{where}: not JSON ({e.msg})") from None
        if not isinstance(record, dict):
            raise ResultFileError(f"{where}: a record must be a JSON object")
        if record.get("prev") != prev or _seal(record, prev)["sha256"] != record.get("sha256"):
            raise ResultFileError(f"{where}: hash chain broken (edited or reordered record)")
        prev = record["sha256"]
        records.append(record)
    header, episodes = records[0], records[1:]
    _check_fields(header, HEADER_FIELDS, f"{path}:1")
    if header["type"] != "header" or header["schema"] != SCHEMA_VERSION:
        raise ResultFileError(f"{path}:1: not a schema-{SCHEMA_VERSION} header")
    if track_sha256 is not None and header["track_sha256"] != track_sha256:
        raise ResultFileError(
            f"{path}: produced on another version of track {header['track']} "
            f"(track hash {header['track_sha256'][:12]} != {track_sha256[:12]})"
        )
    seen = set()
    for number, record in enumerate(episodes, 2):
        _check_fields(record, EPISODE_FIELDS, f"{path}:{number}")
        key = (record["seed"], record["episode"])
        if record["type"] != "episode" or record["status"] not in ("ok", "failed"):
            raise ResultFileError(f"{path}:{number}: not an episode record")
        if key in seen:
            raise ResultFileError(f"{path}:{number}: episode {key} recorded twice")
        seen.add(key)
    return ResultFile(path, header, episodes)


class ResultWriter:
    """Appends episode records to a result file, creating or resuming it.

    A file that exists must carry the same header (entry, agent, weights, interface,
    track): one entry's file can never be overwritten or extended by another.

    Example:
        >>> import tempfile, pathlib
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "x.jsonl"
        >>> header = {"entry": "demo", "agent": "m:A", "weights_sha256": None,
        ...     "interface": "measure", "action_encoding": "flat", "track": "t",
        ...     "track_sha256": "0" * 64}
        >>> w = ResultWriter(path, header)
        >>> w.append({"seed": 1, "episode": 0, "status": "ok", "reason": None,
        ...     "extrinsic_return": 1.0, "costed_return": 1.0, "measurements": 1,
        ...     "env_steps": 1, "decisions": 1, "success": True, "wall_s": 0.1})
        >>> len(read_results(path).episodes)
        1
    """

    def __init__(self, path: str | Path, header: dict[str, Any]) -> None:
        self.path = Path(path)
        identity = {
            "type": "header",
            "schema": SCHEMA_VERSION,
            **header,
            "versions": header.get("versions", dependency_versions()),
        }
        if self.path.exists():
            existing = read_results(self.path)
            mine = {k: v for k, v in identity.items() if k != "versions"}
            theirs = {k: existing.header.get(k) for k in mine}
            if mine != theirs:
                diff = sorted(k for k in mine if mine[k] != theirs[k])
                raise ResultFileError(
                    f"{self.path} belongs to another entry or setting (differs in {diff}); "
                    f"use another --entry name"
                )
            self.done = existing.done
            self._prev = (existing.episodes or [existing.header])[-1]["sha256"]
            self._truncate_partial_line()
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.done = set()
            self._prev = GENESIS
            self._write(identity)

    def _truncate_partial_line(self) -> None:
        data = self.path.read_bytes()
        if data and not data.endswith(b"\n"):
            with open(self.path, "r+b") as fh:
                fh.truncate(data.rfind(b"\n") + 1)
                os.fsync(fh.fileno())

    def _write(self, record: dict[str, Any]) -> None:
        sealed = _seal(record, self._prev)
        with open(self.path, "a", encoding="utf-8") as fh:
            fh.write(_canonical(sealed) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        self._prev = sealed["sha256"]

    def append(self, episode: dict[str, Any]) -> None:
        """Record one finished episode (durably, before returning)."""
        key = (episode["seed"], episode["episode"])
        if key in self.done:
            raise ResultFileError(f"{self.path}: episode {key} already recorded")
        self._write({"type": "episode", **episode})
        self.done.add(key)
