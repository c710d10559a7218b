"""``python -m baselines.train``: bad numbers are usage errors naming their flag, a
folder that holds a run is never replaced silently, the progress bar reaches its total."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

pytest.importorskip("torch", reason="the baselines extra is not installed")

from baselines.configs import get_config
from baselines.train import Trainer, main

#: A run of a few seconds (CartPole, DMSOA).
TINY = [
    "--total-env-steps",
    "300",
    "--eval-episodes",
    "1",
    "--learning-starts",
    "50",
    "--batch-size",
    "16",
    "--checkpoint-interval",
    "100",
    "--progress",
    "false",
]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--total-env-steps", "-5"], "argument --total-env-steps: must be >= 1; got -5"),
        (["--total-env-steps", "0"], "argument --total-env-steps: must be >= 1; got 0"),
        (["--seed", "-1"], "argument --seed: must be >= 0"),
        (["--lr", "0"], "argument --lr: must be > 0"),
        (["--gamma", "1.5"], "argument --gamma: must be in [0, 1]"),
        (["--eps-final", "-0.1"], "argument --eps-final: must be in [0, 1]"),
        (["--batch-size", "0"], "argument --batch-size: must be >= 1"),
        (["--hidden-sizes", "64,0"], "argument --hidden-sizes: must be >= 1"),
        (["--resume", "--overwrite"], "--resume and --overwrite exclude each other"),
    ],
)
def test_bad_numbers_are_usage_errors_naming_the_flag(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main([*argv, "--out-dir", str(tmp_path / "run")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert f"error: {message}" in err and "Traceback" not in err
    assert not (tmp_path / "run").exists()  # nothing was started


def _episodes(run: Path) -> list[str]:
    return (run / "episodes.jsonl").read_text().splitlines()


def test_a_folder_holding_a_run_needs_resume_or_overwrite(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "run"
    main([*TINY, "--out-dir", str(run)])
    first = _episodes(run)
    assert first
    before = {p.name: p.read_bytes() for p in run.iterdir()}
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_info:  # the same command again
        main([*TINY, "--out-dir", str(run)])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "holds a run (episodes.jsonl" in err and "--resume" in err and "--overwrite" in err
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before  # untouched
    # --resume continues it (a larger budget: more episodes, the first ones kept)
    main([*TINY[:1], "600", *TINY[2:], "--out-dir", str(run), "--resume"])
    resumed = _episodes(run)
    assert resumed[: len(first)] == first and len(resumed) > len(first)
    # --overwrite starts afresh: the same episodes as the first run, nothing appended
    main([*TINY, "--out-dir", str(run), "--overwrite"])
    assert [json.loads(line)["env_steps"] for line in _episodes(run)] == [
        json.loads(line)["env_steps"] for line in first
    ]


def test_progress_bar_reaches_its_total(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The last episode cut short by the budget is counted too (the bar used to stop at
    the last finished episode, e.g. 2989/3000)."""
    run, dqn = get_config("ACNOMDP-CartPole-v0", "dmsoa")
    run = dataclasses.replace(
        run, total_env_steps=333, eval_episodes=1, progress=True, out_dir=str(tmp_path)
    )
    dqn = dataclasses.replace(dqn, learning_starts=50, batch_size=16)
    trainer = Trainer(run, dqn)
    trainer.train()
    err = capsys.readouterr().err
    final = err.replace("\r", "\n").strip().splitlines()[-1]
    done, total = final.split("|")[2].split()[0].split("/")
    assert int(total) == 333 and int(done) == trainer.env_steps >= 333, final
