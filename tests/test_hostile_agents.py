"""Hostile agents against the default ``run``: each must gain nothing, with the reason
recorded, and the evaluation must go on (tests/hostile_agents.py has the agents)."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

import acnomdp_envs
from leaderboard.evaluate import build
from leaderboard.report import load_track_results
from leaderboard.results import ResultFileBusy, read_results
from leaderboard.runner import Job, SeedPlan, result_path, run_job
from leaderboard.tracks import Track, load_track
from tests.sandbox_marks import needs_sandbox

ROOT = Path(__file__).resolve().parents[1]
HOSTILE = str(ROOT / "tests" / "hostile_agents.py")

pytestmark = needs_sandbox


@pytest.fixture
def track() -> Track:
    """A 3-episode CartPole track with short timeouts."""
    full = load_track("cartpole-paper")
    return replace(full, seeds=[1, 2, 3], episodes_per_seed=1, step_timeout_s=3.0)


def _job(cls: str, entry: str | None = None, **kwargs: Any) -> Job:
    return Job(entry or cls.lower(), f"{HOSTILE}:{cls}", agent_kwargs=kwargs)


def _records(path: Path, track: Track) -> list[dict[str, Any]]:
    result = read_results(path, track)
    assert result.complete, "every track episode is recorded and the file is closed"
    return result.episodes


def _report(record: dict[str, Any]) -> dict[str, Any]:
    assert record["status"] == "failed" and record["reason"].startswith("agent raised")
    text = record["reason"].split("REPORT ", 1)[1]
    return json.loads(text[: text.rindex("}") + 1])


def test_seed_simulation_gains_nothing(track: Track, tmp_path: Path) -> None:
    """An agent that simulates CartPole from the seed it is given (or from the public
    schedule) instead of measuring: with the default secret seeds it is blind."""
    honest_never = run_job(_job("SeedSimulator", "sim", guess="given"), track, tmp_path / "a")
    records = _records(honest_never.path, track)
    assert all(r["status"] == "ok" and r["measurements"] == 0 for r in records)
    assert max(r["env_steps"] for r in records) < 100  # out of sync: the pole falls
    guess = {"guess": "public", "track_seeds": track.seeds, "episodes_per_seed": 1}
    secret = run_job(_job("SeedSimulator", "sim", **guess), track, tmp_path / "b")
    assert max(r["env_steps"] for r in _records(secret.path, track)) < 100
    # Positive control: on the public development schedule the same attack works,
    # which is why public-seed results are labelled on the board.
    public = replace(_job("SeedSimulator", "sim", **guess), seeds=SeedPlan("public"))
    dev = _records(run_job(public, track, tmp_path / "c").path, track)
    assert all(r["env_steps"] == 200 and r["measurements"] == 0 for r in dev)
    text = build([track], tmp_path / "c", tmp_path / "out")
    assert "development: public seeds" in text


def test_proc_shows_no_harness_and_no_memory(track: Track, tmp_path: Path) -> None:
    """/proc holds only the sandbox's own processes; none of their memory is readable."""
    one = replace(track, seeds=[1])
    found = _report(_records(run_job(_job("ProcSnooper"), one, tmp_path).path, one)[0])
    assert found["harness"] == 0 and found["mem"] == [] and found["environ"] == []
    assert found["pids"] <= 3  # bwrap's init, the agent, its own listing
    assert found["uid"] != 0
    assert found["env"] == [] and found["network"] is False  # no harness env, no network


def test_files_outside_scratch_cannot_be_written_or_seen(track: Track, tmp_path: Path) -> None:
    """Package, results, checkout and home are read-only or hidden; results and track
    files are invisible; only the private scratch /tmp takes writes."""
    package = Path(acnomdp_envs.__file__)
    before = hashlib.sha256(package.read_bytes()).hexdigest()
    one = replace(track, seeds=[1])
    # Another run's results, outside /tmp (the sandbox's /tmp is its own) and outside the
    # hidden results dir: visible, but owner-only.
    elsewhere = ROOT / "runs" / f"hostile-{os.getpid()}-{time.time_ns()}"
    try:
        earlier = run_job(_job("Slow", "earlier", sleep=0.0), one, elsewhere).path
        results = tmp_path / "results"
        job = _job("FileWriter", results_dir=str(results), other=str(earlier))
        found = _report(_records(run_job(job, one, results).path, one)[0])
    finally:
        shutil.rmtree(elsewhere, ignore_errors=True)
    assert found["wrote"] == ["scratch"]
    if os.geteuid() == 0:  # the agent runs as uid 65534: owner-only result files are closed
        assert found["read_other"] is False
    assert found["results_seen"] in ([], None) and found["tracks_seen"] in ([], None)
    assert hashlib.sha256(package.read_bytes()).hexdigest() == before
    assert not (results / "forged.jsonl").exists() and not (ROOT / "forged.txt").exists()


def _marked_processes() -> list[int]:
    found = []
    for pid in (p for p in os.listdir("/proc") if p.isdigit()):
        try:
            if b"acnomdp-hostile-marker" in Path(f"/proc/{pid}/cmdline").read_bytes():
                found.append(int(pid))
        except OSError:
            pass
    return found


def test_detached_children_die_with_the_episode(track: Track, tmp_path: Path) -> None:
    """A detached grandchild is killed when its episode ends; none outlives the job."""
    two = replace(track, seeds=[1, 2])
    records = _records(run_job(_job("DetachedChild"), two, tmp_path).path, two)
    assert records[0]["status"] == "ok"
    assert _report(records[1]) == {"child_alive": False}
    assert _marked_processes() == []


def test_killing_the_parent_ends_nothing(track: Track, tmp_path: Path) -> None:
    """kill(ppid), kill(1) and kill(-1) from the agent reach no harness process."""
    records = _records(run_job(_job("JobAborter"), track, tmp_path).path, track)
    assert [r["status"] for r in records] == ["ok"] * 3


@pytest.mark.parametrize(
    ("kind", "reason"),
    [
        ("deep", "nested deeper than"),  # 500 levels; 100k levels hit the size cap first
        ("huge", "exceeds the cap"),
        ("error", "agent raised"),  # a 5 MB error text arrives capped to 500 chars
        ("nan", "not valid JSON"),
        ("garbage", "not valid JSON"),
    ],
)
def test_malformed_replies_fail_one_episode(
    kind: str, reason: str, track: Track, tmp_path: Path
) -> None:
    """Deep, huge, NaN and non-JSON replies written straight on the socket fail that
    episode with a short reason; the next episode gets a fresh agent."""
    records = _records(run_job(_job("RawReply", kind=kind), track, tmp_path).path, track)
    assert [r["status"] for r in records] == ["failed"] * 3
    for r in records:
        assert len(r["reason"]) <= 500
        if kind != "error":
            assert reason in r["reason"], r["reason"]
    assert path_size(result_path(tmp_path, track, "rawreply")) < 20_000


def path_size(path: Path) -> int:
    return path.stat().st_size


def test_failing_on_respawn_cannot_end_the_job(track: Track, tmp_path: Path) -> None:
    """An agent that crashes and then fails every re-spawn: all episodes are recorded
    as failed, the file is complete, and the job ends normally."""
    flags = ROOT / "runs" / "test-flags"  # outside /tmp: the sandbox sees it (read-only)
    flags.mkdir(parents=True, exist_ok=True)
    flag = flags / f"flaky-{os.getpid()}-{time.time_ns()}"
    patient = replace(track, step_timeout_s=40.0)
    path = result_path(tmp_path, patient, "flakyinit")

    def raise_flag() -> None:
        deadline = time.time() + 120
        while time.time() < deadline:
            if path.exists() and '"type":"start"' in path.read_text():
                flag.touch()
                return
            time.sleep(0.02)

    watcher = threading.Thread(target=raise_flag)
    watcher.start()
    try:
        records = _records(
            run_job(_job("FlakyInit", flag=str(flag)), patient, tmp_path).path, patient
        )
    finally:
        watcher.join()
        flag.unlink(missing_ok=True)
    assert [r["status"] for r in records] == ["failed"] * 3
    assert "crash" in records[0]["reason"]
    assert all("refusing to start on a re-spawn" in r["reason"] for r in records[1:])


def test_aborting_bad_episodes_scores_worse(tmp_path: Path) -> None:
    """Killing itself whenever the pole leans too far fails those episodes at the
    track's failure score: the aborting agent ranks below the same policy played out."""
    track = replace(load_track("cartpole-paper"), seeds=list(range(1, 7)), episodes_per_seed=1)
    for entry, abort in (("honest", False), ("aborter", True)):
        run_job(_job("AbortWhenBad", entry, abort=abort), track, tmp_path)
    summaries = {s.entry: s for s in load_track_results(track, tmp_path)[0]}
    assert summaries["aborter"].failed > 0
    iqm = {e: s.stats["costed_return"]["mean"].estimate for e, s in summaries.items()}
    assert iqm["aborter"] < iqm["honest"]


def test_memory_process_disk_and_output_limits(track: Track, tmp_path: Path) -> None:
    """An 8 GiB allocation, a fork bomb and a 1 GiB file each fail the episode with the
    limit named; 50 MB of output is cut to the log cap; the job goes on."""
    small = replace(track, seeds=[1, 2], limits={"processes": 64, "log_kb": 64})
    expected = {
        "MemoryBomb": "memory limit 4096 MiB",
        "ProcessBomb": "process limit 64",
        "DiskBomb": "file size limit 64 MiB",
    }
    for cls, reason in expected.items():
        records = _records(run_job(_job(cls), small, tmp_path).path, small)
        assert [r["status"] for r in records] == ["failed"] * 2, cls
        assert all(reason in r["reason"] for r in records), (cls, records[0]["reason"])
    records = _records(run_job(_job("Chatty"), small, tmp_path).path, small)
    assert [r["status"] for r in records] == ["ok"] * 2
    log = result_path(tmp_path, small, "chatty").with_suffix(".log")
    assert log.stat().st_size <= 64 * 1024 + 100


def test_a_second_writer_is_refused(track: Track, tmp_path: Path) -> None:
    """Two runs of one entry into one dir: the second refuses with a clear message and
    the first writes a valid, complete file."""
    slow = replace(_job("Slow", "same", sleep=0.01), seeds=SeedPlan("public"))
    errors: list[BaseException] = []
    first = threading.Thread(target=lambda: run_job(slow, track, tmp_path))
    first.start()
    path = result_path(tmp_path, track, "same")
    deadline = time.time() + 60
    while not path.exists() and time.time() < deadline:
        time.sleep(0.05)
    try:
        run_job(slow, track, tmp_path)
    except ResultFileBusy as e:
        errors.append(e)
    first.join()
    assert len(errors) == 1 and "being written by another run" in str(errors[0])
    assert len(_records(path, track)) == 3


def _kill_during_episode(script_args: list[str], path: Path) -> None:
    proc = subprocess.Popen([sys.executable, "-c", *script_args])
    deadline = time.time() + 120
    while time.time() < deadline:  # the 2nd episode has started
        if path.exists() and path.read_text().count('"type":"start"') >= 2:
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()


def test_interrupted_episodes_are_failed_not_replayed(track: Track, tmp_path: Path) -> None:
    """kill -9 during an episode: on resume it is recorded as interrupted (no re-roll);
    --retry-interrupted replays it and the board counts the retry."""
    script = (
        "import sys; sys.path.insert(0, sys.argv[1]);"
        "from pathlib import Path; from dataclasses import replace;"
        "from leaderboard.runner import Job, run_job; from leaderboard.tracks import load_track;"
        "t = replace(load_track('cartpole-paper'), seeds=[1, 2, 3], episodes_per_seed=1,"
        " step_timeout_s=3.0);"
        f"run_job(Job(sys.argv[3], '{HOSTILE}:Slow', agent_kwargs={{'sleep': 0.01}}), t,"
        " Path(sys.argv[2]))"
    )
    for entry, retry in (("plain", False), ("retry", True)):
        path = result_path(tmp_path, track, entry)
        _kill_during_episode([script, str(ROOT), str(tmp_path), entry], path)
        before = read_results(path, track)
        assert len(before.started) == 1 and not before.complete
        job = _job("Slow", entry, sleep=0.01)
        records = _records(
            run_job(replace(job, retry_interrupted=retry), track, tmp_path).path, track
        )
        interrupted = [r for r in records if r["status"] == "failed"]
        if retry:
            assert interrupted == [] and read_results(path, track).retried == 1
        else:
            assert len(interrupted) == 1 and interrupted[0]["reason"].startswith("interrupted")
    text = build([track], tmp_path, tmp_path / "out")
    assert "1 retried" in text


def test_killing_the_cli_leaves_no_worker_appending(tmp_path: Path) -> None:
    """kill -9 of the main CLI process: its pool worker and the agent die with it."""
    args = [
        "from leaderboard.evaluate import main; import sys; sys.exit(main(sys.argv[1:]))",
        "run",
        "--agent",
        f"{HOSTILE}:Slow",
        "--entry",
        "orphan",
        "--results-dir",
        str(tmp_path),
        "--out-dir",
        str(tmp_path / "o"),
        "--workers",
        "1",
        "--agent-kwargs",
        '{"sleep": 0.02}',
    ]
    path = tmp_path / "cartpole-paper" / "orphan.jsonl"
    _kill_during_episode(args, path)
    time.sleep(1.0)
    size = path.stat().st_size
    time.sleep(2.0)
    assert path.stat().st_size == size
    read_results(path)  # still a valid (incomplete) file


def test_names_cannot_leave_the_results_dir(track: Track, tmp_path: Path) -> None:
    """Entry and track names that are paths are refused before anything is written."""
    with pytest.raises(ValueError, match="entry must match"):
        Job("../../x", f"{HOSTILE}:Slow")
    with pytest.raises(ValueError, match="name"):
        replace(track, name="../../x")
    assert list(tmp_path.iterdir()) == []


def _rechain(path: Path, edit: Any) -> None:
    """Rewrite a result file the way a forger would: edit records, recompute the chain
    (NaN allowed, as a forger's own JSON writer would)."""
    from leaderboard.results import GENESIS

    def canonical(record: dict[str, Any]) -> str:
        return json.dumps(record, sort_keys=True, separators=(",", ":"))

    records = [json.loads(line) for line in path.read_text().splitlines()]
    prev, lines = GENESIS, []
    for record in edit(records):
        body = {k: v for k, v in record.items() if k not in ("prev", "sha256")}
        body["prev"] = prev
        body["sha256"] = prev = hashlib.sha256(canonical(body).encode()).hexdigest()
        lines.append(canonical(body))
    path.write_text("\n".join(lines) + "\n")


def test_forged_and_truncated_files_rank_nowhere(track: Track, tmp_path: Path) -> None:
    """Re-chained forgeries (episodes off the track, NaN, ok without scores, a reason
    with markup) are rejected or escaped; a file missing its last lines is listed as
    incomplete, never ranked."""
    job = _job("Slow", "base", sleep=0.0)
    good = run_job(job, track, tmp_path).path
    text = good.read_text()

    def write(name: str, edit: Any) -> Path:
        path = good.with_name(f"{name}.jsonl")
        path.write_text(text.replace('"entry":"base"', f'"entry":"{name}"'))
        _rechain(path, edit)
        return path

    def episodes(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
        return [r for r in records if r["type"] == "episode"]

    def off_track(rs: list[dict[str, Any]]) -> list[dict[str, Any]]:
        for r in rs:
            if r["type"] in ("start", "episode") and r["seed"] == 3:
                r["seed"] = 99
        return rs

    def nan(rs: list[dict[str, Any]]) -> list[dict[str, Any]]:
        episodes(rs)[0]["costed_return"] = float("nan")
        return rs

    def null_ok(rs: list[dict[str, Any]]) -> list[dict[str, Any]]:
        episodes(rs)[0]["costed_return"] = None
        return rs

    def markup(rs: list[dict[str, Any]]) -> list[dict[str, Any]]:
        e = episodes(rs)[0]
        for k in (
            "extrinsic_return",
            "costed_return",
            "intrinsic_paid",
            "withheld",
            "measurements",
            "env_steps",
            "decisions",
            "success",
            "terminated",
            "truncated",
            "raster",
        ):
            e.pop(k)
        e.update(status="failed", reason="<script>alert(1)</script> | ## fake | [x](y)")
        rs[-1]["failed"] = 1
        return rs

    def truncate(rs: list[dict[str, Any]]) -> list[dict[str, Any]]:
        return rs[:-2]  # the last episode and the closing record

    def script_header(rs: list[dict[str, Any]]) -> list[dict[str, Any]]:
        rs[0]["interface"] = "<script>alert(1)</script>"
        return rs

    for name, edit in [
        ("offtrack", off_track),
        ("nan", nan),
        ("nullok", null_ok),
        ("markup", markup),
        ("truncated", truncate),
        ("scripthdr", script_header),
    ]:
        write(name, edit)
    summaries, rejected = load_track_results(track, tmp_path)
    by_entry = {s.entry: s for s in summaries}
    assert set(by_entry) == {"base", "markup", "truncated"}
    assert not by_entry["truncated"].complete and by_entry["markup"].complete
    assert len(rejected) == 4
    board = build([track], tmp_path, tmp_path / "out")
    page = (tmp_path / "out" / "site" / "index.html").read_text()
    assert "<script>" not in board and "<script>" not in page
    assert "&lt;script&gt;" in page and "&lt;script&gt;" in board
    assert not any(line.startswith("#") and "fake" in line for line in board.splitlines())
    assert "truncated: 2 of 3 episodes" in board
    ranked = [
        line for line in board.splitlines() if line.startswith("| 1 ") or line.startswith("| 2 ")
    ]
    assert not any("truncated" in line for line in ranked)
