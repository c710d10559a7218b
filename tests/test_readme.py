"""The README's Python examples run as written."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_has_examples() -> None:
    """The README shows at least the quick example and the any-env example (each block
    runs on its own: tests/test_doc_blocks.py)."""
    assert len(BLOCKS) >= 2


@pytest.mark.parametrize(
    ("argv", "flag", "allowed"),
    [
        (["--reward-mode", "withold"], "--reward-mode", "'withhold', 'defer', 'reveal'"),
        (["--every", "0"], "--every", ">= 1"),
        (["--every", "two"], "--every", ">= 1"),
        (["--episodes", "0"], "--episodes", ">= 1"),
        (["--seed", "-1"], "--seed", ">= 0"),
    ],
)
def test_demo_bad_value_is_a_usage_error(
    argv: list[str], flag: str, allowed: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """``python -m acnomdp_envs.demo`` rejects a bad value with argparse's usage error."""
    from acnomdp_envs.demo import main

    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: python -m acnomdp_envs.demo")
    assert f"error: argument {flag}: " in err and allowed in err
    assert "Traceback" not in err


def test_demo_rejects_prefixes_and_runs(capsys: pytest.CaptureFixture[str]) -> None:
    """No prefix matching (``--reward`` is not ``--reward-mode``); a good run prints its table."""
    from acnomdp_envs.demo import main

    with pytest.raises(SystemExit):
        main(["--reward", "defer"])
    assert "unrecognized arguments: --reward" in capsys.readouterr().err
    main(["--episodes", "1", "--reward-mode", "defer"])
    out = capsys.readouterr().out
    assert "bonus, defer" in out and out.count("\n") == 3


def _leaderboard_commands() -> list[list[str]]:
    """The README's ``acnomdp-leaderboard run`` / ``build`` examples, as argv lists."""
    import shlex

    text = README.read_text()
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        joined = block.replace("\\\n", " ")
        for line in joined.splitlines():
            line = line.split("#", 1)[0].strip()
            if line.startswith("acnomdp-leaderboard run") or line.startswith(
                "acnomdp-leaderboard build"
            ):
                commands.append(shlex.split(line)[1:])
    return commands


def test_readme_leaderboard_examples_leave_the_tree_clean() -> None:
    """The README's plug-in example and build run from the checkout as written, write only
    under ./runs/ (ignored), and leave `git status` as it was."""
    import shutil
    import subprocess

    from leaderboard.evaluate import main
    from tests.sandbox_marks import PROBLEM

    if PROBLEM is not None:
        pytest.skip(f"no agent sandbox: {PROBLEM}")
    root = README.parent
    if shutil.which("git") is None or not (root / ".git").exists():
        pytest.skip("not a git checkout")
    commands = _leaderboard_commands()
    assert [c[0] for c in commands] == ["run", "build"]

    def status() -> str:
        return subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=all"],
            cwd=root,
            capture_output=True,
            text=True,
            check=True,
        ).stdout

    before = status()
    entry = commands[0][commands[0].index("--entry") + 1]
    produced = root / "runs" / "leaderboard" / "results" / "cartpole-paper"
    cwd = Path.cwd()
    try:
        import os

        os.chdir(root)
        for stale in produced.glob(f"*{entry}*"):
            stale.unlink()
        assert main([*commands[0], "--workers", "1"]) == 0
        assert main(commands[1]) == 0
    finally:
        os.chdir(cwd)
    assert (produced / f"{entry}.jsonl").is_file()
    assert (root / "runs" / "leaderboard" / "LEADERBOARD.md").is_file()
    assert status() == before
