"""Versioned evaluation tracks: which env, which settings, which seeds, what success is.

A track is a JSON file in ``leaderboard/tracks/``. Its SHA-256 (of the canonical JSON)
is recorded with every result, so a result can never be scored against a track that
changed after it was produced.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from acnomdp_envs.accounting import EpisodeGroundTruth

TRACKS_DIR = Path(__file__).resolve().parent / "tracks"
DEFAULT_TRACK = "cartpole-paper"
PROTOCOL_VERSION = 1

#: How a track decides that an episode succeeded, from the env-side ground truth.
SUCCESS_RULES = {
    "survive_time_limit": "not terminated: the episode ran to its time limit (CartPole)",
    "reach_goal": "terminated: the goal was reached (Acrobot, MountainCar)",
    "landed": "terminated with the final extrinsic reward +100 (LunarLander)",
    "positive_return": "true extrinsic return > 0: the match was won (Pong)",
}


def is_success(rule: str, truth: EpisodeGroundTruth) -> bool:
    """Whether an episode with ground truth ``truth`` succeeded under ``rule``.

    Example:
        >>> from acnomdp_envs import RewardAccountant
        >>> acc = RewardAccountant(1.0, "bonus", "withhold")
        >>> _ = acc.pay(1.0, measured=True, done=True)
        >>> acc.truncated = True
        >>> is_success("survive_time_limit", acc.snapshot())
        True
    """
    if rule == "survive_time_limit":
        return truth.truncated and not truth.terminated
    if rule == "reach_goal":
        return truth.terminated
    if rule == "landed":
        return truth.terminated and bool(truth.step_extrinsic) and truth.step_extrinsic[-1] >= 100
    if rule == "positive_return":
        return truth.extrinsic_return > 0
    raise ValueError(f"success must be one of {sorted(SUCCESS_RULES)}; got {rule!r}")


@dataclass(frozen=True)
class Track:
    """One evaluation track (see ``leaderboard/tracks/*.json``).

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
    description: str = ""
    version: int = 1
    protocol_version: int = PROTOCOL_VERSION
    interfaces: list[str] = field(default_factory=lambda: ["measure", "macro"])
    step_timeout_s: float = 10.0
    episode_timeout_s: float = 600.0

    def __post_init__(self) -> None:
        if self.success not in SUCCESS_RULES:
            raise ValueError(
                f"track {self.name}: success must be one of {sorted(SUCCESS_RULES)}; "
                f"got {self.success!r}"
            )
        if self.episodes_per_seed < 1 or not self.seeds:
            raise ValueError(f"track {self.name}: needs seeds and episodes_per_seed >= 1")
        bad = [i for i in self.interfaces if i not in ("measure", "macro")]
        if bad or not self.interfaces:
            raise ValueError(f"track {self.name}: interfaces must be 'measure'/'macro'; got {bad}")
        if "interface" in self.env_kwargs:
            raise ValueError(f"track {self.name}: the agent picks the interface, not env_kwargs")

    @property
    def sha256(self) -> str:
        """SHA-256 of the canonical JSON of the track."""
        canonical = json.dumps(asdict(self), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()

    @staticmethod
    def episode_seed(seed: int, index: int) -> int:
        """The reset seed of episode ``index`` of ``seed``: ``seed * 1000 + index``."""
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
    data = json.loads(path.read_text())
    try:
        return Track(**data)
    except TypeError as e:
        raise ValueError(f"track file {path} is malformed: {e}") from None
