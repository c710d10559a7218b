"""``scripts/publish_runs.py``: what is copied, what is refused, how the entries change;
``scripts/compare_runs.py``: the statistics it compares."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("torch")

from scripts.publish_runs import (
    ENTRIES,
    PUBLISHED_FILES,
    copy_runs,
    rewrite_entries,
    write_entries,
)


def _run(folder: Path, finished: bool = True) -> None:
    folder.mkdir(parents=True)
    for name in PUBLISHED_FILES:
        if finished or name != "summary.json":
            (folder / name).write_text(name)
    (folder / "checkpoint.pt").write_text("resume state")


def test_copy_runs_ships_the_published_files_and_never_a_resume_state(tmp_path: Path) -> None:
    for seed in (0, 2, 10):
        _run(tmp_path / "src" / f"seed{seed}")
    old = tmp_path / "dst" / "seed7"
    old.mkdir(parents=True)
    assert copy_runs(tmp_path / "src", tmp_path / "dst") == [0, 2, 10]
    assert sorted(p.name for p in (tmp_path / "dst").iterdir()) == ["seed0", "seed10", "seed2"]
    for seed in (0, 2, 10):
        shipped = sorted(p.name for p in (tmp_path / "dst" / f"seed{seed}").iterdir())
        assert shipped == sorted(PUBLISHED_FILES)


def test_copy_runs_refuses_an_unfinished_run(tmp_path: Path) -> None:
    _run(tmp_path / "src" / "seed0")
    _run(tmp_path / "src" / "seed1", finished=False)
    with pytest.raises(SystemExit, match=r"not finished.*seed1"):
        copy_runs(tmp_path / "src", tmp_path / "dst")
    assert not (tmp_path / "dst").exists()


def test_rewrite_entries_keeps_the_template_and_the_order() -> None:
    def entry(name: str, weights: str | None = None) -> dict[str, object]:
        e: dict[str, object] = {"entry": name, "agent": "a:B", "tracks": ["t"]}
        if weights:
            e.update(run=name[-5:], weights=weights, interface="macro")
        return e

    entries = [
        entry("random"),
        entry("dmsoa-seed0", "baselines/results/X/dmsoa/seed0/best.pt"),
        entry("dmsoa-seed1", "baselines/results/X/dmsoa/seed1/best.pt"),
        entry("dmsoa-seed0", "baselines/results/Y/dmsoa/seed0/best.pt"),
    ]
    out = rewrite_entries(entries, "X", "dmsoa", [0, 1, 2])
    assert [e["entry"] for e in out] == [
        "random",
        *(f"dmsoa-seed{s}" for s in range(3)),
        "dmsoa-seed0",
    ]
    assert out[3] == {
        "entry": "dmsoa-seed2",
        "agent": "a:B",
        "tracks": ["t"],
        "run": "seed2",
        "weights": "baselines/results/X/dmsoa/seed2/best.pt",
        "interface": "macro",
    }
    assert out[4] == entries[3]
    with pytest.raises(SystemExit, match="add the first one by hand"):
        rewrite_entries(entries, "Z", "dmsoa", [0])


def test_write_entries_keeps_the_shipped_layout(tmp_path: Path) -> None:
    target = tmp_path / "entries.json"
    write_entries(json.loads(ENTRIES.read_text()), target)
    assert target.read_text() == ENTRIES.read_text()


def test_compare_runs_reads_both_sets_and_tests_each_statistic(tmp_path: Path) -> None:
    pytest.importorskip("scipy")
    from scripts.compare_runs import STATISTICS, compare, summaries

    def write(folder: Path, costed: list[float]) -> None:
        for seed, value in enumerate(costed):
            (folder / f"seed{seed}").mkdir(parents=True)
            section = {"mean_costed_return": value, "unmeasured_per_measured": 1.0}
            doc = {"eval_best": section, "train_last_10pct": section}
            (folder / f"seed{seed}" / "summary.json").write_text(json.dumps(doc))

    write(tmp_path / "a", [1.0, 2.0, 3.0])
    write(tmp_path / "b", [10.0, 11.0, 12.0, 13.0])
    rows = compare(summaries(tmp_path / "a"), summaries(tmp_path / "b"))
    assert [r["statistic"] for r in rows] == [label for _, _, label in STATISTICS]
    assert rows[0]["a"] == (2.0, pytest.approx(0.816496580927726), 3)
    assert rows[0]["b"][0] == 11.5 and rows[0]["b"][2] == 4
    assert rows[0]["mann_whitney_p"] == pytest.approx(2 / 35)  # exact: 1 of C(7,3) orders, twice
    assert rows[1]["mann_whitney_p"] == pytest.approx(1.0)  # identical values


def test_compare_runs_names_a_missing_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from scripts.compare_runs import main

    with pytest.raises(SystemExit):
        main([str(tmp_path), str(tmp_path / "nowhere")])
    assert "b: no results folder at" in capsys.readouterr().err
