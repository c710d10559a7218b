"""``scripts/cost_sweep.py``: the cost override reaches the env, and the report's
normalization, intervals and measured fractions are computed from the run files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from leaderboard.tracks import load_track
from tests.utils import load_script

sweep = load_script("cost_sweep")
probe = load_script("probe_tracks")
reproduce = load_script("reproduce_baselines")


def test_the_cost_override_changes_only_the_cost_of_the_tracks_env(tmp_path: Path) -> None:
    run, _ = reproduce._configs("CartPoleSticky", "dmsoa", 0, tmp_path, None, {"cost": 3.0})
    expected = {**load_track("cartpole-sticky").env_kwargs, "cost": 3.0}
    assert {k: run.env_kwargs[k] for k in expected} == expected
    plain, _ = reproduce._configs("CartPoleSticky", "dmsoa", 0, tmp_path, None)
    assert plain.env_kwargs["cost"] == load_track("cartpole-sticky").env_kwargs["cost"]


def _reference_rows(path: Path, cost: float, lower: float, upper: float) -> None:
    """One row per reference agent: ``never`` best at ``lower``, the others below it."""
    agents = [*probe.REFERENCE_AGENTS, "clairvoyant"]
    with path.open("a") as f:
        for name in agents:
            value = upper if name == "clairvoyant" else lower if name == "never" else lower - 5
            row = {"env_kwargs": {"cost": cost}, "agent": name, "episodes": 4}
            f.write(json.dumps({**row, "costed": [value - 1, value + 1, value, value]}) + "\n")


def _run(out: Path, cost: float, agent: str, seed: int, costed: list[float]) -> None:
    folder = reproduce.run_dir("CartPoleSticky", agent, seed, sweep.cost_dir(out, cost))
    folder.mkdir(parents=True)
    episodes = [
        {"costed_return": c, "measurements": 50, "length": 200, "success": c > 100} for c in costed
    ]
    (folder / "eval_best.json").write_text(json.dumps({"episodes": episodes}))


def test_report_normalizes_each_cost_on_its_own_anchors(tmp_path: Path) -> None:
    _reference_rows(tmp_path / "references.jsonl", 2.0, lower=40.0, upper=400.0)
    _reference_rows(tmp_path / "references.jsonl", 4.0, lower=80.0, upper=800.0)
    _run(tmp_path, 2.0, "dmsoa", 0, [220.0, 220.0])
    _run(tmp_path, 2.0, "dmsoa", 1, [400.0, 40.0])
    _run(tmp_path, 4.0, "dmsoa", 0, [800.0, 800.0])
    result = sweep.report(tmp_path, [2.0, 4.0], ["dmsoa", "osmboa"], [0, 1])

    at2 = result["costs"]["2"]
    assert (at2["lower"], at2["upper"], at2["lower_agent"]) == (40.0, 400.0, "never")
    dmsoa = at2["agents"]["dmsoa"]
    assert dmsoa["runs"] == 2 and "osmboa" not in at2["agents"]  # no osmboa files
    assert dmsoa["normalized"][0] == pytest.approx(0.5)  # mean 220 on [40, 400]
    low, high = dmsoa["normalized"][1:]
    assert 0.0 <= low <= 0.5 <= high <= 1.0
    assert dmsoa["measured_fraction"] == pytest.approx([0.25, 0.25, 0.25])
    assert dmsoa["success_rate"] == pytest.approx(0.75)
    at4 = result["costs"]["4"]["agents"]["dmsoa"]
    assert at4["runs"] == 1 and at4["normalized"][0] == pytest.approx(1.0)
    assert json.loads((tmp_path / "cost_sweep.json").read_text()) == result
    table = (tmp_path / "cost_sweep.md").read_text()
    assert "| 2 | 40.00 (never) | 400.00 | dmsoa | 2 | 220.00 | 0.50" in table
    assert (tmp_path / "cost_sweep.png").stat().st_size > 0


def test_a_cost_without_references_is_left_out(tmp_path: Path) -> None:
    _run(tmp_path, 3.0, "dmsoa", 0, [100.0])
    result = sweep.report(tmp_path, [3.0], ["dmsoa"], [0])
    assert result["costs"] == {}


@pytest.mark.parametrize("bad", ["--costs=1,x", "--costs=-1", "--agents=dqn"])
def test_bad_flags_are_refused_with_the_flag_named(
    bad: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit):
        sweep.main([bad, "--phase", "report"])
    assert bad.split("=")[0] in capsys.readouterr().err
