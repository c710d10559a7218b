"""Result files: one JSONL file per (track, agent entry), one writer, append-only.

Line 1 is a header (agent, weights hash, track hash, sandbox, seed mode and key
fingerprint, limits, versions). Then, per episode, a ``start`` record written *before*
its first step and an ``episode`` record when it ends (``status`` ``ok`` with every
figure from the env-side ground truth, or ``failed`` with a reason). A resumed run
first records every episode that started and never finished as failed
(``interrupted``), unless asked to retry them (a ``resume`` record lists them). A
``close`` record ends a complete file: exactly the track's episodes, each once.

Every record carries the SHA-256 of its canonical JSON and of the record before it (a
hash chain), so a file edited by accident, truncated, reordered or spliced is rejected
with the line number. **The chain is not a signature**: whoever can write the file can
recompute it. What makes a result trustworthy is who produced it: the agents run in a
sandbox that cannot reach the results directory, and official results are produced by
whoever holds the seed key (see ``leaderboard.seeds``) by running the agent.

Appends are flushed and fsync'ed one record at a time under an exclusive lock
(:class:`EntryLock`, a ``<file>.lock`` removed when released): a second writer is
refused, and a killed evaluation loses nothing but the episode it was running (recorded
as interrupted on resume).

The header identifies what produced the file: besides the entry, agent, weights hash,
interface, track, sandbox and seeds, the agent's constructor kwargs (``agent_kwargs``)
and the SHA-256 of its source (``agent_sha256``). Files written before those two fields
existed are read without them.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import math
import os
import platform
import re
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

from leaderboard.names import NAME_PATTERN

if TYPE_CHECKING:
    from leaderboard.tracks import Track

SCHEMA_VERSION = 2
#: The published results shipped with the package.
PUBLISHED_RESULTS_DIR = Path(__file__).resolve().parent / "results"
GENESIS = "0" * 64
MAX_LINE_BYTES = 64 * 1024
MAX_REASON = 500
_HEX64 = re.compile(r"[0-9a-f]{64}")
AGENT_PATTERN = re.compile(r"[A-Za-z0-9_./:+-]{1,300}")
_NULL = type(None)

HEADER_FIELDS: dict[str, Any] = {
    "type": str,
    "schema": int,
    "entry": str,
    "method": str,
    "run": str,
    "agent": str,
    "weights_sha256": (str, _NULL),
    "interface": str,
    "action_encoding": str,
    "track": str,
    "track_sha256": str,
    "sandbox": str,
    "seed_mode": str,
    "key_fingerprint": (str, _NULL),
    "limits": dict,
    "versions": dict,
}
#: Header fields of newer files (checked when present).
OPTIONAL_HEADER_FIELDS: dict[str, Any] = {"agent_kwargs": dict, "agent_sha256": str}
NUMBER = (int, float)
OK_FIELDS: dict[str, Any] = {
    "extrinsic_return": NUMBER,
    "costed_return": NUMBER,
    "intrinsic_paid": NUMBER,
    "withheld": NUMBER,
    "measurements": int,
    "env_steps": int,
    "decisions": int,
    "success": bool,
    "terminated": bool,
    "truncated": bool,
    "raster": str,
}
#: Fields of an ok episode on a track with sensors (checked when present; older files
#: and tracks without sensors have none): per sensor name, its readings and the price
#: paid for them in the episode, from the env-side ``SensorGroundTruth``.
SENSOR_FIELDS: dict[str, Any] = {"sensor_readings": dict, "sensor_price_paid": dict}
EPISODE_FIELDS: dict[str, Any] = {
    "type": str,
    "seed": int,
    "episode": int,
    "status": str,
    "reason": (str, _NULL),
    "reset_seed": int,
    "agent_seed": int,
    "wall_s": NUMBER,
}


class ResultFileError(ValueError):
    """A result file is malformed, tampered with, or belongs to another entry."""


class ResultFileBusy(ResultFileError):
    """Another run is writing this result file."""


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
    return json.dumps(record, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _seal(record: dict[str, Any], prev: str) -> dict[str, Any]:
    body = {k: v for k, v in record.items() if k not in ("prev", "sha256")}
    body["prev"] = prev
    body["sha256"] = hashlib.sha256(_canonical(body).encode()).hexdigest()
    return body


def _is_type(value: Any, types: Any) -> bool:
    allowed = types if isinstance(types, tuple) else (types,)
    if isinstance(value, bool) and bool not in allowed:
        return False
    return isinstance(value, allowed)


def _check_fields(record: dict[str, Any], fields: dict[str, Any], where: str) -> None:
    for name, types in fields.items():
        if name not in record:
            raise ResultFileError(f"{where}: missing field {name!r}")
        value = record[name]
        if not _is_type(value, types):
            raise ResultFileError(f"{where}: field {name!r} has type {type(value).__name__}")
        if isinstance(value, float) and not math.isfinite(value):
            raise ResultFileError(f"{where}: field {name!r} is not a finite number")


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a finite number")


def _check_header(header: dict[str, Any], where: str) -> None:
    _check_fields(header, HEADER_FIELDS, where)
    present = {k: v for k, v in OPTIONAL_HEADER_FIELDS.items() if k in header}
    _check_fields(header, present, where)
    if "agent_sha256" in header and not _HEX64.fullmatch(header["agent_sha256"]):
        raise ResultFileError(f"{where}: invalid header field(s) ['agent_sha256']")
    if header["type"] != "header" or header["schema"] != SCHEMA_VERSION:
        raise ResultFileError(f"{where}: not a schema-{SCHEMA_VERSION} header")
    for name in ("entry", "method", "run", "track"):
        if not NAME_PATTERN.fullmatch(header[name]):
            raise ResultFileError(f"{where}: {name} {header[name][:80]!r} is not a valid name")
    if not AGENT_PATTERN.fullmatch(header["agent"]):
        raise ResultFileError(f"{where}: agent {header['agent'][:80]!r} is not a valid agent name")
    checks = {
        "interface": header["interface"] in ("measure", "macro"),
        "action_encoding": header["action_encoding"] in ("flat", "tuple"),
        "seed_mode": header["seed_mode"] in ("secret", "public", "replay"),
        "track_sha256": bool(_HEX64.fullmatch(header["track_sha256"])),
        "weights_sha256": header["weights_sha256"] is None
        or bool(_HEX64.fullmatch(header["weights_sha256"])),
        "key_fingerprint": header["key_fingerprint"] is None
        or bool(re.fullmatch(r"[0-9a-f]{16}", header["key_fingerprint"])),
        "sandbox": len(header["sandbox"]) <= 64 and header["sandbox"].isprintable(),
        "limits": all(isinstance(k, str) and _is_type(v, int) for k, v in header["limits"].items()),
        "versions": all(
            isinstance(k, str) and isinstance(v, str) and len(v) <= 64
            for k, v in header["versions"].items()
        ),
    }
    bad = [name for name, ok in checks.items() if not ok]
    if bad:
        raise ResultFileError(f"{where}: invalid header field(s) {bad}")


def _check_sensor_fields(record: dict[str, Any], where: str) -> None:
    """Per-sensor readings and price paid, when present: both or neither, the same
    sensor names, readings non-negative integers summing to ``measurements``."""
    present = [name for name in SENSOR_FIELDS if name in record]
    if not present:
        return
    if len(present) != len(SENSOR_FIELDS):
        raise ResultFileError(f"{where}: fields {sorted(SENSOR_FIELDS)} come together")
    _check_fields(record, SENSOR_FIELDS, where)
    readings, paid = record["sensor_readings"], record["sensor_price_paid"]
    if not readings or set(readings) != set(paid):
        raise ResultFileError(f"{where}: sensor readings and price paid name other sensors")
    if any(not _is_type(n, int) or n < 0 for n in readings.values()):
        raise ResultFileError(f"{where}: sensor readings must be non-negative integers")
    if any(not _is_type(v, NUMBER) or not math.isfinite(v) for v in paid.values()):
        raise ResultFileError(f"{where}: sensor price paid must be finite numbers")
    if sum(readings.values()) != record["measurements"]:
        raise ResultFileError(f"{where}: sensor readings do not add up to measurements")


def _check_episode(record: dict[str, Any], interface: str, where: str) -> None:
    _check_fields(record, EPISODE_FIELDS, where)
    if record["status"] == "ok":
        _check_fields(record, OK_FIELDS, where)
        if record["reason"] is not None:
            raise ResultFileError(f"{where}: an ok episode has a failure reason")
        raster, steps = record["raster"], record["env_steps"]
        if interface == "measure":
            valid = len(raster) == steps and set(raster) <= {"0", "1"}
        else:
            valid = len(raster) == record["decisions"] and set(raster) <= set("123456789")
        if not valid:
            raise ResultFileError(f"{where}: raster does not match the episode")
        if not 0 <= record["measurements"] <= steps or not 0 < record["decisions"] <= steps:
            raise ResultFileError(f"{where}: inconsistent counts")
        _check_sensor_fields(record, where)
    elif record["status"] == "failed":
        reason = record["reason"]
        if not isinstance(reason, str) or not reason or len(reason) > MAX_REASON:
            raise ResultFileError(
                f"{where}: a failed episode needs a reason of 1-{MAX_REASON} chars"
            )
        if any(record.get(name) is not None for name in (*OK_FIELDS, *SENSOR_FIELDS)):
            raise ResultFileError(f"{where}: a failed episode carries scores")
    else:
        raise ResultFileError(f"{where}: status must be 'ok' or 'failed'")


@dataclass
class ResultFile:
    """A validated result file: its header, episodes and progress.

    Attributes:
        started: Episodes that started and have no end record yet (interrupted).
        complete: A ``close`` record ends the file and every track episode is in it.
        retried: How many interrupted episodes were replayed (``--retry-interrupted``).
        to_replay: Interrupted episodes a ``resume`` record marks for a replay that has
            not started yet (an --retry-interrupted run killed early, or an env error).
    """

    path: Path
    header: dict[str, Any]
    episodes: list[dict[str, Any]]
    started: set[tuple[int, int]] = field(default_factory=set)
    complete: bool = False
    retried: int = 0
    to_replay: set[tuple[int, int]] = field(default_factory=set)
    last_sha256: str = GENESIS

    @property
    def done(self) -> set[tuple[int, int]]:
        """The ``(seed, episode)`` pairs already recorded."""
        return {(r["seed"], r["episode"]) for r in self.episodes}


def _lines(path: Path) -> list[bytes]:
    data = path.read_bytes()
    lines = data.split(b"\n")
    # A last line without its newline is a write cut short by a kill: not yet a record.
    return lines[:-1]


def read_results(path: str | Path, track: Track | None = None) -> ResultFile:
    """Load and validate a result file; raise :class:`ResultFileError` on any defect.

    Args:
        path: The JSONL file.
        track: If given, the track the file must belong to: same hash, and only its
            ``(seed, episode)`` pairs; ``complete`` also requires all of them.
    """
    path = Path(path)
    lines = _lines(path)
    if not lines:
        raise ResultFileError(f"{path}: empty result file")
    prev = GENESIS
    records = []
    for number, line in enumerate(lines, 1):
        where = f"{path}:{number}"
        if len(line) > MAX_LINE_BYTES:
            raise ResultFileError(f"{where}: line longer than {MAX_LINE_BYTES} bytes")
        try:
            record = json.loads(line, parse_constant=_reject_constant)
        except (ValueError, RecursionError) as e:
            raise ResultFileError(f"{where}: not JSON ({str(e)[:100]})") from None
        if not isinstance(record, dict) or not isinstance(record.get("type"), str):
            raise ResultFileError(f"{where}: not a record")
        if record.get("prev") != prev:
            raise ResultFileError(f"{where}: hash chain broken (record moved, removed or added)")
        if _seal(record, prev)["sha256"] != record.get("sha256"):
            raise ResultFileError(f"{where}: hash chain broken (record altered)")
        prev = record["sha256"]
        records.append(record)
    header = records[0]
    _check_header(header, f"{path}:1")
    if track is not None:
        if header["track_sha256"] != track.sha256:
            raise ResultFileError(
                f"{path}: produced on another version of track {header['track']} "
                f"(track hash {header['track_sha256'][:12]} != {track.sha256[:12]})"
            )
        pairs = set(track.episodes())
    result = ResultFile(path, header, [], last_sha256=prev)
    finished: set[tuple[int, int]] = set()
    retry: set[tuple[int, int]] = set()
    for number, record in enumerate(records[1:], 2):
        where = f"{path}:{number}"
        if result.complete:
            raise ResultFileError(f"{where}: record after the closing record")
        kind = record["type"]
        if kind in ("start", "episode"):
            if not (_is_type(record.get("seed"), int) and _is_type(record.get("episode"), int)):
                raise ResultFileError(f"{where}: seed and episode must be integers")
            key = (record["seed"], record["episode"])
            if track is not None and key not in pairs:
                raise ResultFileError(f"{where}: episode {key} is not on track {track.name}")
            if key in finished:
                raise ResultFileError(f"{where}: episode {key} recorded twice")
        if kind == "start":
            if key in result.started and key not in retry:
                raise ResultFileError(f"{where}: episode {key} started twice without a retry")
            retry.discard(key)
            result.started.add(key)
        elif kind == "episode":
            if key not in result.started:
                raise ResultFileError(f"{where}: episode {key} has no start record")
            _check_episode(record, header["interface"], where)
            result.started.discard(key)
            finished.add(key)
            result.episodes.append(record)
        elif kind == "resume":
            listed = record.get("retried")
            if not isinstance(listed, list) or not all(
                isinstance(k, list) and len(k) == 2 and all(_is_type(v, int) for v in k)
                for k in listed
            ):
                raise ResultFileError(f"{where}: a resume record lists [seed, episode] pairs")
            keys = {(k[0], k[1]) for k in listed}
            if not keys <= result.started:
                raise ResultFileError(f"{where}: retried episodes that were not interrupted")
            retry |= keys
            result.retried += len(keys)
        elif kind == "close":
            if result.started or record.get("episodes") != len(result.episodes):
                raise ResultFileError(f"{where}: closing record does not match the episodes")
            if track is not None and finished != pairs:
                raise ResultFileError(f"{where}: closed without every track episode")
            result.complete = True
        else:
            raise ResultFileError(f"{where}: unknown record type {kind[:40]!r}")
    result.to_replay = retry
    if header["seed_mode"] == "secret" and follows_public_schedule(result.episodes):
        raise ResultFileError(
            f"{path}: labelled secret seeds, but its reset seeds follow the public schedule "
            "(seed * 1000 + episode): development results relabelled as official"
        )
    return result


def follows_public_schedule(episodes: list[dict[str, Any]]) -> bool:
    """Whether every episode's reset seed is the public one (``seed * 1000 + episode``);
    a keyed (HMAC) seed is one of 2**63 values, so a keyed file never does."""
    return bool(episodes) and all(
        r["reset_seed"] == r["seed"] * 1000 + r["episode"] for r in episodes
    )


def published_fingerprints(directory: Path | None = None) -> dict[str, Path]:
    """The key fingerprints recorded in the published result files (default: the
    package's, :data:`PUBLISHED_RESULTS_DIR`) -> one such file.

    A key whose results are published is spent: its episodes' seeds are in those files.
    """
    found: dict[str, Path] = {}
    for path in sorted(Path(directory or PUBLISHED_RESULTS_DIR).glob("*/*.jsonl")):
        try:
            with open(path, "rb") as fh:
                header = json.loads(fh.readline(MAX_LINE_BYTES))
        except (OSError, ValueError):
            continue
        fingerprint = header.get("key_fingerprint") if isinstance(header, dict) else None
        if isinstance(fingerprint, str):
            found.setdefault(fingerprint, path)
    return found


class EntryLock:
    """An exclusive lock on one result file, held from before its agent starts until the
    job ends: ``<file>.lock``, removed on release (no lock file is left behind).

    The lock is ``flock`` on the lock file; after locking, the path is checked to still
    name the locked file (a releasing holder may have just removed it), else it retries.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(str(path) + ".lock")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fd: int | None = None
        for _ in range(100):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as e:
                os.close(fd)
                if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
                    raise ResultFileBusy(
                        f"{path} is being written by another run (lock {self.path} is held); "
                        "wait for it to finish or use another --results-dir or --entry"
                    ) from None
                raise
            try:
                same = os.stat(self.path, follow_symlinks=False).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self._fd = fd
                return
            os.close(fd)
        raise ResultFileBusy(f"{path}: could not take its lock {self.path}")

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        """Remove the lock file and unlock."""
        if self._fd is not None:
            with contextlib.suppress(FileNotFoundError):
                self.path.unlink()
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> EntryLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


class ResultWriter:
    """The one writer of a result file: creates or resumes it under an exclusive lock.

    A file that exists must carry the same header (entry, agent, weights, interface,
    track, sandbox, seed mode and key): one entry's file can never be overwritten or
    extended by another. Call :meth:`close` (or use it as a context manager).

    Example:
        >>> import tempfile, pathlib
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "x.jsonl"
        >>> header = {"entry": "demo", "method": "demo", "run": "0", "agent": "m:A",
        ...     "weights_sha256": None,
        ...     "interface": "measure", "action_encoding": "flat", "track": "t",
        ...     "track_sha256": "0" * 64, "sandbox": "none", "seed_mode": "public",
        ...     "key_fingerprint": None, "limits": {}}
        >>> with ResultWriter(path, header) as w:
        ...     w.start(1, 0)
        ...     w.finish({"seed": 1, "episode": 0, "status": "failed", "reason": "x",
        ...         "reset_seed": 1000, "agent_seed": 7, "wall_s": 0.1})
        >>> len(read_results(path).episodes)
        1
    """

    def __init__(
        self, path: str | Path, header: dict[str, Any], lock: EntryLock | None = None
    ) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._own_lock = lock is None
        self._lock = EntryLock(self.path) if lock is None else lock
        if not self._lock.held:
            raise ResultFileError(f"{self.path}: its lock is not held")
        try:
            self._open(header)
        except BaseException:
            self.close()
            raise

    def _open(self, header: dict[str, Any]) -> None:
        identity = {
            "type": "header",
            "schema": SCHEMA_VERSION,
            **header,
            "versions": header.get("versions", dependency_versions()),
        }
        if self.path.exists() and self.path.stat().st_size:
            existing = read_results(self.path)
            mine = {k: v for k, v in identity.items() if k != "versions"}
            theirs = {k: existing.header.get(k) for k in mine}
            if mine != theirs:
                diff = sorted(k for k in mine if mine[k] != theirs[k])
                what = {
                    "agent_kwargs": "other agent kwargs",
                    "agent_sha256": "another agent source",
                    "weights_sha256": "other weights",
                }
                named = [what[k] for k in diff if k in what]
                whose = (
                    f"results exist for {' and '.join(named)}"
                    if named
                    else "belongs to another entry or setting"
                )
                raise ResultFileError(
                    f"{self.path}: {whose} (differs in {diff}); use another --entry"
                )
            self.existing: ResultFile | None = existing
            self.done = existing.done
            self.complete = existing.complete
            self._prev = existing.last_sha256
            self._truncate_partial_line()
        else:
            self.existing = None
            self.done = set()
            self.complete = False
            self._prev = GENESIS
            self._write(identity)

    def __enter__(self) -> ResultWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Release the lock (if this writer took it)."""
        if self._own_lock:
            self._lock.release()

    def _truncate_partial_line(self) -> None:
        data = self.path.read_bytes()
        if data and not data.endswith(b"\n"):
            with open(self.path, "r+b") as fh:
                fh.truncate(data.rfind(b"\n") + 1)
                os.fsync(fh.fileno())

    def _write(self, record: dict[str, Any]) -> None:
        sealed = _seal(record, self._prev)
        # Owner-only: an agent sandboxed as another uid cannot read results (and their
        # recorded seeds) kept outside the directory its sandbox hides.
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o600)
        with open(fd, "a", encoding="utf-8") as fh:
            fh.write(_canonical(sealed) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        self._prev = sealed["sha256"]

    def start(self, seed: int, episode: int) -> None:
        """Record that an episode starts (before its first step)."""
        if (seed, episode) in self.done:
            raise ResultFileError(f"{self.path}: episode {(seed, episode)} already recorded")
        self._write({"type": "start", "seed": seed, "episode": episode})

    def finish(self, record: dict[str, Any]) -> None:
        """Record one finished (or failed) episode, durably, before returning."""
        key = (record["seed"], record["episode"])
        if key in self.done:
            raise ResultFileError(f"{self.path}: episode {key} already recorded")
        self._write({"type": "episode", **record})
        self.done.add(key)

    def resume(self, retried: list[tuple[int, int]]) -> None:
        """Record that interrupted episodes are replayed (``--retry-interrupted``)."""
        self._write({"type": "resume", "retried": [list(k) for k in sorted(retried)]})

    def seal(self, failed: int) -> None:
        """The closing record of a complete file."""
        self._write({"type": "close", "episodes": len(self.done), "failed": failed})
        self.complete = True
