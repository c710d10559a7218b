"""Every code block of the README and the docs runs as pasted, on its own.

Each ```python block runs in a fresh namespace, from an empty working directory (as
after a wheel install: no repository files at relative paths); each ```json block is a
track file that :func:`leaderboard.tracks.load_track` accepts. A block that needs an
optional extra which is not installed skips, naming it.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from acnomdp_envs import rules

ROOT = Path(__file__).resolve().parents[1]
FILES = [
    ROOT / "README.md",
    ROOT / "CONTRIBUTING.md",
    ROOT / "baselines" / "README.md",
    *sorted((ROOT / "docs").rglob("*.md")),
]
#: Modules of the optional extras: a block importing one skips where it is missing.
OPTIONAL = {"ale_py", "Box2D", "torch", "pettingzoo", "ray", "stable_baselines3", "matplotlib"}


def _blocks(language: str) -> list[tuple[str, int, str]]:
    found = []
    for path in FILES:
        text = path.read_text()
        for i, block in enumerate(re.findall(rf"```{language}\n(.*?)```", text, flags=re.S)):
            found.append((str(path.relative_to(ROOT)), i, block))
    return found


PYTHON = _blocks("python")
JSON = _blocks("json")


def test_the_docs_have_blocks() -> None:
    """The collection above finds the README's and the tutorials' examples."""
    names = {name for name, _, _ in PYTHON}
    assert {"README.md", "docs/getting-started.md", "docs/tutorials/plug-in-agent.md"} <= names
    assert len(PYTHON) >= 15 and JSON


@pytest.mark.parametrize(
    ("name", "index", "block"), PYTHON, ids=[f"{n}[{i}]" for n, i, _ in PYTHON]
)
def test_python_block_runs_on_its_own(
    name: str, index: int, block: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    # A block may register a rule (docs/ARCHITECTURE.md adds a toy reward mode): the
    # registries are restored afterwards, so no later test sees it.
    registries = (rules.COST_MODELS, rules.REWARD_MODES, rules.STALE_FILLS)
    saved = [dict(registry) for registry in registries]
    try:
        exec(compile(block, f"{name} block {index}", "exec"), {"__name__": "__main__"})
    except ModuleNotFoundError as e:
        if e.name is not None and e.name.split(".")[0] in OPTIONAL:
            pytest.skip(f"needs {e.name} (an optional extra)")
        raise
    finally:
        for registry, before in zip(registries, saved, strict=True):
            registry.clear()
            registry.update(before)
    assert os.listdir(tmp_path) == [], "a doc example wrote files into the working directory"


@pytest.mark.parametrize(("name", "index", "block"), JSON, ids=[f"{n}[{i}]" for n, i, _ in JSON])
def test_json_block_is_a_valid_track(name: str, index: int, block: str, tmp_path: Path) -> None:
    from leaderboard.tracks import load_track

    path = tmp_path / "track.json"
    path.write_text(block)
    track = load_track(str(path))
    assert track.episodes()
