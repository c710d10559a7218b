"""What the repository tracks: no large file, no resume state, no generated site.

See CONTRIBUTING.md ("Large artifacts"). Skipped outside a git checkout (an sdist or a
wheel install has no index to read).
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MAX_BYTES = 8 * 1024 * 1024


@pytest.fixture(scope="module")
def tracked() -> list[str]:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    out = subprocess.run(
        ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True
    ).stdout
    return [name for name in out.decode().split("\0") if name]


def test_no_tracked_file_is_over_8_mb(tracked: list[str]) -> None:
    big = {
        name: size
        for name in tracked
        if (ROOT / name).is_file() and (size := (ROOT / name).stat().st_size) > MAX_BYTES
    }
    assert not big, f"tracked files over 8 MB (CONTRIBUTING.md, Large artifacts): {big}"


def test_no_resume_state_or_generated_site_is_tracked(tracked: list[str]) -> None:
    """Resume states are what a run writes under ./runs; the site is built, not kept."""
    resume = [n for n in tracked if Path(n).name.startswith("checkpoint") and n.endswith(".pt")]
    assert not resume, resume
    site = [n for n in tracked if n.startswith("leaderboard/site/")]
    assert not site, site
    assert any(n.endswith("/best.pt") for n in tracked)  # the published weights stay


#: Mentions a user cannot look up: internal issue numbers, files outside the repository.
#: (Built from pieces so that this file does not match itself.)
INTERNAL = re.compile(
    "|".join(
        [
            r"\bissue " + r"1[23]\b",
            r"\bthe issue" + "'s",
            r"REFERENCE" + r"\.md",
            r"\.\./" + "shared",
        ]
    ),
    re.IGNORECASE,
)


def test_no_mention_of_internal_issues_or_files(tracked: list[str]) -> None:
    found = {}
    for name in tracked:
        path = ROOT / name
        if not path.is_file() or path.suffix in {".pt", ".png", ".npz", ".jsonl"}:
            continue
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        hits = INTERNAL.findall(text)
        if hits:
            found[name] = sorted(set(hits))
    assert not found, found
