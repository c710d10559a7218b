"""The package works once installed: a built wheel, installed non-editable into a fresh
venv, runs the README's main job from another directory and reproduces every published
episode."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from tests.sandbox_marks import needs_sandbox

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.integration  # ~50 s: a wheel build, a venv, the main job
@needs_sandbox
def test_wheel_runs_the_main_job_from_anywhere(tmp_path: Path) -> None:
    """pip wheel, a non-editable install, `acnomdp-leaderboard reference` from a temp dir."""
    # Build from a copy: an in-tree build would leave build/ and *.egg-info in the checkout.
    source = tmp_path / "source"
    shutil.copytree(
        ROOT,
        source,
        ignore=shutil.ignore_patterns(
            ".git", ".venv", "runs", "build", "dist", "*.egg-info", "__pycache__", ".*_cache"
        ),
    )
    dist = tmp_path / "dist"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(dist), str(source)],
        check=True,
        timeout=600,
    )
    (wheel,) = dist.glob("acnomdp_envs-*.whl")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    site = Path(
        subprocess.run(
            [
                str(venv / "bin" / "python"),
                "-c",
                "import sysconfig; print(sysconfig.get_path('purelib'))",
            ],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    )
    # The dependencies come from this test's environment, appended after the new venv's
    # own site-packages (a .pth path line is not a site dir: the checkout's editable
    # finder is not loaded), so the package itself is imported from the wheel.
    (site / "deps.pth").write_text(sysconfig.get_path("purelib") + "\n")
    pip = [str(venv / "bin" / "python"), "-m", "pip", "install", "-q", "--no-deps", str(wheel)]
    subprocess.run(pip, check=True, timeout=300)
    work = tmp_path / "work"
    work.mkdir()
    where = subprocess.run(
        [str(venv / "bin" / "python"), "-c", "import leaderboard; print(leaderboard.__file__)"],
        cwd=work,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert str(site) in where and str(ROOT) not in where
    done = subprocess.run(
        [str(venv / "bin" / "acnomdp-leaderboard"), "reference"],
        cwd=work,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    # every episode of every result file published for the default track, replayed
    from leaderboard.tracks import DEFAULT_TRACK, load_track

    default = load_track(DEFAULT_TRACK)
    files = list((ROOT / "leaderboard" / "results" / DEFAULT_TRACK).glob("*.jsonl"))
    n = len(files) * len(default.seeds) * default.episodes_per_seed
    assert f"reproduced: {n}/{n} episodes identical" in done.stdout, done.stdout[-2000:]
    assert (work / "runs" / "leaderboard" / "reference" / "LEADERBOARD.md").is_file()
    # every entry's weights are in the wheel, byte for byte those its published results
    # were played with (the main job above plays only the default track's entries)
    check = """
import hashlib, json
from leaderboard.evaluate import RESULTS_DIR, reference_entries, shipped_file
checked = 0
for e in reference_entries():
    if not e.get("weights"):
        continue
    digest = hashlib.sha256(open(shipped_file(e["weights"]), "rb").read()).hexdigest()
    for track in e["tracks"]:
        header = json.loads((RESULTS_DIR / track / (e["entry"] + ".jsonl")).open().readline())
        assert header["weights_sha256"] == digest, (e["entry"], track)
        checked += 1
print("weights checked:", checked)
"""
    weights = subprocess.run(
        [str(venv / "bin" / "python"), "-c", check],
        cwd=work,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert weights.returncode == 0, weights.stderr[-2000:]
    assert int(weights.stdout.split(":")[1]) >= 20, weights.stdout
    # every python block of the README and the docs, each in a fresh namespace, run by
    # the wheel's interpreter from the empty work dir (tests/test_doc_blocks.py runs them
    # from the checkout)
    from tests.test_doc_blocks import PYTHON

    runner = tmp_path / "run_blocks.py"
    runner.write_text(
        "import json, sys, traceback\n"
        "failed = []\n"
        "for name, block in json.load(open(sys.argv[1])):\n"
        "    try:\n"
        "        exec(compile(block, name, 'exec'), {'__name__': '__main__'})\n"
        "    except BaseException:\n"
        "        failed.append(name + ': ' + traceback.format_exc(limit=2))\n"
        "print('\\n'.join(failed) or 'all blocks ran')\n"
        "sys.exit(1 if failed else 0)\n"
    )
    blocks = tmp_path / "blocks.json"
    blocks.write_text(json.dumps([(f"{n} block {i}", b) for n, i, b in PYTHON]))
    docs = subprocess.run(
        [str(venv / "bin" / "python"), str(runner), str(blocks)],
        cwd=work,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert docs.returncode == 0, (docs.stdout + docs.stderr)[-3000:]
    assert not any(Path(site).glob("leaderboard/results/*/*.lock"))
