"""Names that become paths: entry and track names, and paths kept inside a root.

An entry or track name is at most 64 characters from ``[A-Za-z0-9._-]``, starting with a
letter or digit (so never ``.``, ``..`` or a hidden file). Every output path is built
with :func:`inside`, which refuses a path that would leave its root.
"""

from __future__ import annotations

import re
from pathlib import Path

NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")


def check_name(value: str, what: str) -> str:
    """``value`` if it is a valid entry/track name, else ``ValueError`` naming ``what``.

    Example:
        >>> check_name("dmsoa-seed0", "entry")
        'dmsoa-seed0'
        >>> check_name("../x", "entry")  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        ValueError: entry must match [A-Za-z0-9][A-Za-z0-9._-]{0,63} ...; got '../x'
    """
    if not isinstance(value, str) or not NAME_PATTERN.fullmatch(value):
        raise ValueError(
            f"{what} must match {NAME_PATTERN.pattern} (letters, digits, '.', '_', '-'; "
            f"at most 64 characters, starting with a letter or digit); got {value!r}"
        )
    return value


def inside(root: str | Path, *parts: str) -> Path:
    """``root / parts``, refused with ``ValueError`` if it resolves outside ``root``.

    Example:
        >>> inside("/tmp/results", "cartpole-paper", "x.jsonl").as_posix()
        '/tmp/results/cartpole-paper/x.jsonl'
        >>> inside("/tmp/results", "..", "x")
        Traceback (most recent call last):
        ...
        ValueError: path /tmp/x leaves /tmp/results
    """
    base = Path(root).resolve()
    path = base.joinpath(*parts).resolve()
    if path != base and base not in path.parents:
        raise ValueError(f"path {path} leaves {base}")
    return path
