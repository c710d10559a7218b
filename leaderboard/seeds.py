"""Where episode seeds come from, and why an agent cannot predict them.

Each episode has two seeds: the env's reset seed, which the agent never sees, and an
agent seed for ``agent.reset(seed)``, drawn from an independent stream (so an agent
may seed its own randomness reproducibly without learning anything about the env).

* :class:`KeyedSeeds` (official): both seeds are HMAC-SHA256 of a secret key, the track
  hash, the track seed and the episode index. Without the key they are unpredictable;
  with it (or with the result file, which records both per episode) every episode
  replays exactly. The header records the key's fingerprint, never the key.
* :class:`RecordedSeeds` (reproduction): the seeds a result file recorded, so anyone
  holding the file replays its episodes (``acnomdp-leaderboard reference`` does this).
* :class:`PublicSeeds` (development): the documented public schedule
  ``reset seed = seed * 1000 + episode``. An agent that knows the track can predict
  these; results are labelled as development results on the board.

A key is single-use per publication: once a result file with its ``reset_seed`` values is
public, an agent could look those seeds up, so later official runs need a new key.

Example:
    >>> seeds = KeyedSeeds(b"k" * 32, "0" * 64)
    >>> env_seed, agent_seed = seeds.episode(10000, 0)
    >>> env_seed != agent_seed and env_seed == seeds.episode(10000, 0)[0]
    True
    >>> PublicSeeds("0" * 64).episode(10000, 1)[0]
    10000001
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
from pathlib import Path
from typing import Protocol

KEY_BYTES = 32


class SeedSource(Protocol):
    """Gives ``(env reset seed, agent seed)`` for episode ``index`` of track seed ``seed``."""

    mode: str
    key_fingerprint: str | None

    def episode(self, seed: int, index: int) -> tuple[int, int]: ...


def _hmac_int(key: bytes, message: str) -> int:
    digest = hmac.new(key, message.encode(), hashlib.sha256).digest()
    return int.from_bytes(digest[:8], "big") >> 1  # a non-negative 63-bit int


def fingerprint(key: bytes) -> str:
    """A public name for a key (16 hex digits of SHA-256 of a domain-separated key)."""
    return hashlib.sha256(b"acnomdp-leaderboard-key:" + key).hexdigest()[:16]


class KeyedSeeds:
    """Seeds from a secret key (see the module docstring)."""

    mode = "secret"

    def __init__(self, key: bytes, track_sha256: str) -> None:
        if len(key) < 16:
            raise ValueError(f"seed key must be at least 16 bytes; got {len(key)}")
        self._key = key
        self._track = track_sha256
        self.key_fingerprint: str | None = fingerprint(key)

    def episode(self, seed: int, index: int) -> tuple[int, int]:
        base = f"{self._track}|{seed}|{index}"
        return _hmac_int(self._key, "env|" + base), _hmac_int(self._key, "agent|" + base)


class PublicSeeds:
    """The public development schedule (see the module docstring)."""

    mode = "public"
    key_fingerprint: str | None = None

    def __init__(self, track_sha256: str) -> None:
        self._track = track_sha256

    def episode(self, seed: int, index: int) -> tuple[int, int]:
        agent = hashlib.sha256(f"agent|{self._track}|{seed}|{index}".encode()).digest()
        return seed * 1000 + index, int.from_bytes(agent[:8], "big") >> 1


class RecordedSeeds:
    """The seeds recorded in a result file's episodes (replays that file exactly)."""

    mode = "replay"

    def __init__(self, seeds: dict[tuple[int, int], tuple[int, int]], key_fingerprint: str | None):
        self._seeds = seeds
        self.key_fingerprint = key_fingerprint

    def episode(self, seed: int, index: int) -> tuple[int, int]:
        try:
            return self._seeds[(seed, index)]
        except KeyError:
            raise ValueError(
                f"the recorded results have no seeds for episode {(seed, index)}"
            ) from None


def read_key(path: str | Path) -> bytes:
    """A key file: hex text (64 hex digits from :func:`new_key_file`)."""
    text = Path(path).read_text().strip()
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise ValueError(f"seed key file {path} must hold hex digits") from None
    if len(key) < 16:
        raise ValueError(f"seed key file {path} holds {len(key)} bytes; at least 16 needed")
    return key


def new_key_file(path: str | Path) -> bytes:
    """Create a fresh random key file readable by its owner only; return the key."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    key = secrets.token_bytes(KEY_BYTES)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write(key.hex() + "\n")
    return key
