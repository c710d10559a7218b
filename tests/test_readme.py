"""The README's Python examples run as written."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_has_examples() -> None:
    """The README shows at least the quick example and the any-env example."""
    assert len(BLOCKS) >= 2


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_example_runs(index: int) -> None:
    """Each ```python block executes (blocks share a namespace, in order)."""
    namespace: dict[str, object] = {}
    for block in BLOCKS[: index + 1]:
        exec(compile(block, f"README.md block {index}", "exec"), namespace)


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
