"""Versioned evaluation tracks: which env, which settings, which seeds, what success is.

A track is a JSON file in ``leaderboard/tracks/``. Its SHA-256 (of the canonical JSON)
is recorded with every result, so a result can never be scored against a track that
changed after it was produced.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import MISSING, asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from acnomdp_envs.success import SUCCESS_RULES, is_success
from leaderboard.names import check_name

#: ``leaderboard.tracks.is_success`` and ``SUCCESS_RULES`` stay importable from here.
__all__ = ["SUCCESS_RULES", "Track", "available_tracks", "is_success", "load_track"]

TRACKS_DIR = Path(__file__).resolve().parent / "tracks"
DEFAULT_TRACK = "cartpole-paper"
PROTOCOL_VERSION = 2

_FIELD_TYPES: dict[str, Any] = {
    "name": str,
    "env_id": str,
    "env_kwargs": dict,
    "seeds": list,
    "episodes_per_seed": int,
    "success": str,
    "failure_score": (int, float),
    "description": str,
    "version": int,
    "protocol_version": int,
    "interfaces": list,
    "step_timeout_s": (int, float),
    "episode_timeout_s": (int, float),
    "limits": dict,
    "references": dict,
    "optimum": dict,
}


#: Track fields that only change how the board presents results, not the episodes.
BOARD_ONLY_FIELDS = ("description", "references", "optimum")


def _is_number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)


def _type_name(types: Any) -> str:
    names = [t.__name__ for t in (types if isinstance(types, tuple) else (types,))]
    return " or ".join(names)


@dataclass(frozen=True)
class Track:
    """One evaluation track (see ``leaderboard/tracks/*.json``).

    ``failure_score`` is what a failed episode (crash, hang, invalid action, limit hit,
    interruption) scores on the board: at or below the worst return any finished
    episode can reach, so failing on purpose never pays. ``limits`` overrides the
    agent process's resource limits (:class:`leaderboard.sandbox.Limits`).

    Example:
        >>> track = load_track("cartpole-paper")
        >>> track.env_id, len(track.seeds) * track.episodes_per_seed
        ('ACNOMDP-CartPole-v0', 20)
    """

    name: str
    env_id: str
    env_kwargs: dict[str, Any]
    seeds: list[int]
    episodes_per_seed: int
    success: str
    failure_score: float
    description: str = ""
    version: int = 1
    protocol_version: int = PROTOCOL_VERSION
    interfaces: list[str] = field(default_factory=lambda: ["measure", "macro"])
    step_timeout_s: float = 10.0
    episode_timeout_s: float = 600.0
    limits: dict[str, int] = field(default_factory=dict)
    references: dict[str, Any] = field(default_factory=dict)
    optimum: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        where = f"track {self.name!r}"
        for name, types in _FIELD_TYPES.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, types):
                raise ValueError(
                    f"{where}: field {name!r} must be {_type_name(types)}; got {value!r}"
                )
        check_name(self.name, f"{where}: field 'name'")
        if self.success not in SUCCESS_RULES:
            raise ValueError(
                f"{where}: field 'success' must be one of {sorted(SUCCESS_RULES)}; "
                f"got {self.success!r}"
            )
        if not self.seeds or any(isinstance(s, bool) or not isinstance(s, int) for s in self.seeds):
            raise ValueError(f"{where}: field 'seeds' must be a non-empty list of integers")
        if len(set(self.seeds)) != len(self.seeds) or min(self.seeds) < 0:
            raise ValueError(f"{where}: field 'seeds' must be distinct non-negative integers")
        if self.episodes_per_seed < 1:
            raise ValueError(f"{where}: field 'episodes_per_seed' must be >= 1")
        for name in ("step_timeout_s", "episode_timeout_s"):
            if not math.isfinite(getattr(self, name)) or getattr(self, name) <= 0:
                raise ValueError(f"{where}: field {name!r} must be a positive number of seconds")
        if not math.isfinite(self.failure_score):
            raise ValueError(f"{where}: field 'failure_score' must be a finite number")
        bad = [i for i in self.interfaces if i not in ("measure", "macro")]
        if bad or not self.interfaces:
            raise ValueError(
                f"{where}: field 'interfaces' must list 'measure' and/or 'macro'; got {bad}"
            )
        if "interface" in self.env_kwargs:
            raise ValueError(f"{where}: the agent picks the interface, not env_kwargs")
        try:
            from leaderboard.sandbox import Limits

            Limits(**self.limits)
        except TypeError as e:
            raise ValueError(f"{where}: field 'limits': {e}") from None
        except ValueError as e:
            raise ValueError(f"{where}: field {e}") from None

        self._check_references(where)
        self._check_optimum(where)

    def _check_optimum(self, where: str) -> None:
        if not self.optimum:
            return
        for interface, bounds in self.optimum.items():
            if interface == "how":
                if not isinstance(bounds, str):
                    raise ValueError(f"{where}: field 'optimum.how' must be a text")
                continue
            if interface == "horizon":  # the solver's cap, when not the task's default
                if isinstance(bounds, bool) or not isinstance(bounds, int) or bounds < 0:
                    raise ValueError(f"{where}: field 'optimum.horizon' must be an integer >= 0")
                continue
            ok = (
                interface in ("measure", "macro")
                and isinstance(bounds, dict)
                and _is_number(bounds.get("lower"))
                and _is_number(bounds.get("upper"))
                and bounds["lower"] <= bounds["upper"]
            )
            if not ok:
                raise ValueError(
                    f"{where}: field 'optimum.{interface}' must be an interface with finite "
                    "'lower' <= 'upper' bounds of the optimal costed return"
                )

    def _check_references(self, where: str) -> None:
        if not self.references:
            return
        names = set(self.references)
        if not {"lower", "upper"} <= names <= {"lower", "upper", "always"}:
            raise ValueError(
                f"{where}: field 'references' needs 'lower' and 'upper' and may have "
                f"'always'; got {sorted(names)}"
            )
        for name in sorted(names):
            ref = self.references[name]
            if name == "always" and isinstance(ref, dict) and set(ref) == {"none"}:
                if not isinstance(ref["none"], str) or not ref["none"].strip():
                    raise ValueError(
                        f"{where}: field 'references.always.none' must be the reason the "
                        "track has no always anchor (a non-empty text)"
                    )
                continue
            ok = (
                isinstance(ref, dict)
                and _is_number(ref.get("score"))
                and isinstance(ref.get("ci"), list)
                and len(ref["ci"]) == 2
                and all(_is_number(v) for v in ref["ci"])
                and isinstance(ref.get("how"), str)
            )
            if not ok:
                raise ValueError(
                    f"{where}: field 'references.{name}' needs a finite 'score', a 'ci' "
                    "[low, high] and a 'how' text"
                )
        if not self.references["upper"]["score"] > self.references["lower"]["score"]:
            raise ValueError(f"{where}: field 'references': upper score must exceed lower")

    def regret(self, value: float, interface: str) -> tuple[float, float] | None:
        """Regret of a mean costed return ``value`` against the optimum interval of
        ``interface`` (``(optimum lower - value, optimum upper - value)``), or ``None``.

        Example:
            >>> track = load_track("trapchain-regret")
            >>> low, high = track.regret(0.5, "measure")
            >>> 0.43 < low <= high < 0.44
            True
        """
        bounds = self.optimum.get(interface)
        if not isinstance(bounds, dict):
            return None
        return float(bounds["lower"]) - value, float(bounds["upper"]) - value

    @property
    def always(self) -> dict[str, Any] | None:
        """The third anchor, ``references.always`` (``None`` when the track stores none,
        or stores why it has none: :attr:`no_always_reason`):
        always-measure with the best controller, the best trained control measuring
        every env step, i.e. what the task pays an agent that never chooses when to
        measure. Its normalized score shows how much measuring less can gain.

        Example:
            >>> track = load_track("cartpole-sticky")
            >>> 0 < track.normalize(track.always["score"]) < 1
            True
        """
        always = self.references.get("always")
        return always if isinstance(always, dict) and "none" not in always else None

    @property
    def no_always_reason(self) -> str | None:
        """Why the track has no always anchor, where it says so (``references.always``
        is ``{"none": "<reason>"}``: e.g. no single reading shows the whole state), else
        ``None``.

        Example:
            >>> load_track("cartpole-sticky").no_always_reason is None
            True
        """
        always = self.references.get("always")
        return str(always["none"]) if isinstance(always, dict) and "none" in always else None

    def normalize(self, value: float) -> float | None:
        """``value`` on the track's normalized scale (0 = lower, 1 = upper reference), or
        ``None`` when the track has no references.

        Example:
            >>> load_track("cartpole-paper").normalize(221.0)
            1.0
        """
        if not self.references:
            return None
        low = float(self.references["lower"]["score"])
        high = float(self.references["upper"]["score"])
        return (value - low) / (high - low)

    @property
    def sha256(self) -> str:
        """SHA-256 of the canonical JSON of what defines the evaluation: every field but
        ``description`` and ``references`` (board-only: refining them keeps results valid
        and episodes the same)."""
        defining = {k: v for k, v in asdict(self).items() if k not in BOARD_ONLY_FIELDS}
        canonical = json.dumps(defining, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()

    @staticmethod
    def episode_seed(seed: int, index: int) -> int:
        """The *public* reset seed of episode ``index``: ``seed * 1000 + index``.

        Used only in development mode (``--public-seeds``); official evaluations draw
        reset seeds from a secret key (:mod:`leaderboard.seeds`).
        """
        return seed * 1000 + index

    def episodes(self) -> list[tuple[int, int]]:
        """Every ``(seed, episode_index)`` of the track, in evaluation order."""
        return [(s, e) for s in self.seeds for e in range(self.episodes_per_seed)]


def available_tracks() -> list[str]:
    """The names of the shipped tracks."""
    return sorted(p.stem for p in TRACKS_DIR.glob("*.json"))


def load_track(name_or_path: str) -> Track:
    """Load a shipped track by name, or a track file by path."""
    path = Path(name_or_path)
    if not path.suffix:
        path = TRACKS_DIR / f"{name_or_path}.json"
    if not path.is_file():
        raise ValueError(
            f"track must be one of {available_tracks()} or a file; got {name_or_path!r}"
        )
    try:
        data = json.loads(path.read_text())
    except ValueError as e:
        raise ValueError(f"track file {path} is not JSON: {e}") from None
    if not isinstance(data, dict):
        raise ValueError(f"track file {path} must hold a JSON object")
    known = {f.name for f in fields(Track)}
    unknown = sorted(set(data) - known)
    missing = sorted(
        f.name
        for f in fields(Track)
        if f.name not in data and f.default is MISSING and f.default_factory is MISSING
    )
    if unknown or missing:
        raise ValueError(
            f"track file {path}: unknown field(s) {unknown}, missing field(s) {missing}"
        )
    return Track(**data)
