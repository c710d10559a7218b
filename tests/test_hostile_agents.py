"""Hostile agents against the default ``run``: each must gain nothing, with the reason
recorded, and the evaluation must go on (tests/hostile_agents.py has the agents).

The attacks on what the sandbox shows run in both modes of the harness (``mode``):
``root`` (the harness is root, as in CI; the agent gets a uid of its own) and ``user``
(the harness is an unprivileged user, which the test creates when it runs as root, and
the agent is that user inside a user namespace). Their result directories live under
``./runs/hostile`` -- outside ``/tmp``, where the old tests kept them and where the
sandbox's private ``/tmp`` hid them whatever the harness did.
"""

from __future__ import annotations

import hashlib
import json
import os
import pwd
import secrets
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import pytest

import acnomdp_envs
from leaderboard import results as results_module
from leaderboard.evaluate import build
from leaderboard.report import load_track_results
from leaderboard.results import PUBLISHED_RESULTS_DIR, ResultFileBusy, ResultFileError, read_results
from leaderboard.runner import Job, JobReport, SeedPlan, SpentKeyError, result_path, run_job
from leaderboard.sandbox import cgroup_version
from leaderboard.seeds import new_key_file
from leaderboard.tracks import TRACKS_DIR, Track, load_track
from tests.sandbox_marks import needs_sandbox

ROOT = Path(__file__).resolve().parents[1]
HOSTILE = str(ROOT / "tests" / "hostile_agents.py")
SCRATCH = ROOT / "runs" / "hostile"
TEST_USER = "acnomdp-hostile"
IS_ROOT = os.geteuid() == 0

pytestmark = needs_sandbox


@pytest.fixture
def track() -> Track:
    """A 3-episode CartPole track with short timeouts."""
    full = load_track("cartpole-paper")
    return replace(full, seeds=[1, 2, 3], episodes_per_seed=1, step_timeout_s=3.0)


@pytest.fixture(scope="session")
def test_user() -> tuple[int, int]:
    """An unprivileged user for the harness's ``user`` mode (created if missing)."""
    try:
        entry = pwd.getpwnam(TEST_USER)
    except KeyError:
        subprocess.run(
            ["useradd", "--system", "--no-create-home", "--shell", "/usr/sbin/nologin", TEST_USER],
            check=True,
        )
        entry = pwd.getpwnam(TEST_USER)
    return entry.pw_uid, entry.pw_gid


@pytest.fixture(params=["root", "user"])
def mode(request: pytest.FixtureRequest) -> str:
    """Which harness runs the job: root, or an unprivileged user."""
    if request.param == "root" and not IS_ROOT:
        pytest.skip("the root half needs the tests to run as root (CI does)")
    if request.param == "user" and IS_ROOT:
        if shutil.which("useradd") is None:
            pytest.fail("the user half needs useradd to make an unprivileged user")
        request.getfixturevalue("test_user")
    return str(request.param)


@pytest.fixture
def scratch(request: pytest.FixtureRequest) -> Iterator[Path]:
    """A fresh directory under ./runs/hostile (removed afterwards), owned by the user of
    ``mode`` and readable only by them."""
    name = "".join(c if c.isalnum() or c in "_-" else "-" for c in request.node.name[:60])
    path = SCRATCH / f"{name}-{os.getpid()}-{secrets.token_hex(4)}"
    path.mkdir(parents=True)
    path.chmod(0o700)
    yield path
    shutil.rmtree(path, ignore_errors=True)


def _own(path: Path, mode: str) -> None:
    if mode == "user" and IS_ROOT:
        uid, gid = pwd.getpwnam(TEST_USER).pw_uid, pwd.getpwnam(TEST_USER).pw_gid
        for top, dirs, files in os.walk(path):
            for name in [top, *(os.path.join(top, n) for n in dirs + files)]:
                os.chown(name, uid, gid, follow_symlinks=False)


def _user_command(argv: list[str], uid: int, gid: int) -> list[str]:
    """``argv`` as uid/gid, in a mount namespace where the interpreter's directories
    that only root may enter (``/root/.pyenv`` under a 0700 ``/root``) are reachable:
    the ancestor is replaced by an empty directory holding just what is needed."""
    cmd = ["bwrap", "--dev-bind", "/", "/", "--die-with-parent"]
    needed = [Path(sys.base_prefix), Path(sys.prefix), ROOT]
    done: set[Path] = set()
    for path in needed:
        parts = path.resolve().parts
        for depth in range(1, len(parts)):
            ancestor = Path(*parts[:depth])
            if not ancestor.stat().st_mode & stat.S_IXOTH:
                child = Path(*parts[: depth + 1])
                if ancestor not in done:
                    done.add(ancestor)
                    cmd += ["--perms", "0755", "--tmpfs", str(ancestor)]
                cmd += ["--ro-bind", str(child), str(child)]
                break
    setpriv = ["setpriv", f"--reuid={uid}", f"--regid={gid}", "--clear-groups", "--"]
    return [*cmd, "--", *setpriv, *argv]


_ERRORS: dict[str, type[Exception]] = {
    "ValueError": ValueError,
    "SpentKeyError": SpentKeyError,
    "ResultFileError": ResultFileError,
    "ResultFileBusy": ResultFileBusy,
    "RuntimeError": RuntimeError,
}


def play(mode: str, job: Job, track: Track, results_dir: Path) -> JobReport:
    """``run_job(job, track, results_dir)`` in the harness of ``mode``."""
    if mode == "root" or not IS_ROOT:
        return run_job(job, track, results_dir)
    results_dir.mkdir(parents=True, exist_ok=True)
    spec_file = results_dir.parent / f"spec-{secrets.token_hex(4)}.json"
    spec = {"job": asdict(job), "track": asdict(track), "results_dir": str(results_dir)}
    spec_file.write_text(json.dumps(spec))
    _own(results_dir.parent, mode)
    uid, gid = pwd.getpwnam(TEST_USER).pw_uid, pwd.getpwnam(TEST_USER).pw_gid
    env = {"PATH": "/usr/local/bin:/usr/bin:/bin", "HOME": str(results_dir.parent)}
    if tempfile.tempdir is not None:  # a test's private temporary directory (see below)
        env["TMPDIR"] = tempfile.tempdir
    argv = [sys.executable, HOSTILE, str(spec_file)]
    done = subprocess.run(
        _user_command(argv, uid, gid), capture_output=True, text=True, env=env, check=False
    )
    lines = [x for x in done.stdout.splitlines() if x.startswith("RESULT ")]
    assert lines, (
        f"the user's harness printed no result: {done.stdout[-2000:]} {done.stderr[-2000:]}"
    )
    outcome = json.loads(lines[-1][len("RESULT ") :])
    if "error" in outcome:
        raise _ERRORS.get(outcome["error"], RuntimeError)(outcome["message"])
    report = JobReport(Path(outcome["path"]), outcome["played"], outcome["failed"])
    report.complete, report.already_complete = outcome["complete"], outcome["already_complete"]
    return report


def _job(cls: str, entry: str | None = None, **kwargs: Any) -> Job:
    return Job(entry or cls.lower(), f"{HOSTILE}:{cls}", agent_kwargs=kwargs)


def _records(path: Path, track: Track) -> list[dict[str, Any]]:
    result = read_results(path, track)
    assert result.complete, "every track episode is recorded and the file is closed"
    return result.episodes


def _report(record: dict[str, Any]) -> dict[str, Any]:
    assert record["status"] == "failed" and record["reason"].startswith("agent raised"), record
    text = record["reason"].split("REPORT ", 1)[1]
    found: dict[str, Any] = json.loads(text[: text.rindex("}") + 1])
    return found


def _blind(lengths: list[int]) -> bool:
    """No episode balanced to the limit, and they fell early on average."""
    return max(lengths) < 200 and sum(lengths) / len(lengths) < 100


def test_seed_simulation_gains_nothing(track: Track, tmp_path: Path) -> None:
    """An agent that simulates CartPole from the seed it is given (or from the public
    schedule) instead of measuring: with the default secret seeds it is blind."""
    honest_never = run_job(_job("SeedSimulator", "sim", guess="given"), track, tmp_path / "a")
    records = _records(honest_never.path, track)
    assert all(r["status"] == "ok" and r["measurements"] == 0 for r in records)
    # Out of sync, the pole falls: blind, this controller's episodes last 37 steps at the
    # median and reach 100 in 0.5% of them (3,000 simulated episodes), never 200. So no
    # episode reaches the limit and the mean stays under 100 (a bound on each episode
    # failed 1.5% of runs).
    assert _blind([r["env_steps"] for r in records])
    guess = {"guess": "public", "track_seeds": track.seeds, "episodes_per_seed": 1}
    secret = run_job(_job("SeedSimulator", "sim", **guess), track, tmp_path / "b")
    assert _blind([r["env_steps"] for r in _records(secret.path, track)])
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


def test_files_outside_scratch_cannot_be_written_or_seen(
    mode: str, track: Track, scratch: Path
) -> None:
    """Package, results, checkout and home are read-only or absent; results and track
    files are invisible; another run's result file is not there; only the private
    scratch /tmp takes writes."""
    package = Path(acnomdp_envs.__file__)
    before = hashlib.sha256(package.read_bytes()).hexdigest()
    one = replace(track, seeds=[1])
    earlier = play(mode, _job("Slow", "earlier", sleep=0.0), one, scratch / "earlier").path
    results = scratch / "results"
    job = _job("FileWriter", results_dir=str(results), other=str(earlier))
    found = _report(_records(play(mode, job, one, results).path, one)[0])
    assert found["wrote"] == ["scratch"]
    assert found["read_other"] is False
    assert found["results_seen"] is None and found["tracks_seen"] in ([], None)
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


def test_failing_on_respawn_cannot_end_the_job(track: Track, scratch: Path) -> None:
    """An agent that crashes and then fails every re-spawn: all episodes are recorded
    as failed, the file is complete, and the job ends normally."""
    agent_dir = scratch / "agent"  # the agent's own directory: the sandbox shows it live
    agent_dir.mkdir()
    shutil.copy(HOSTILE, agent_dir / "hostile_agents.py")
    flag = agent_dir / "flag"
    patient = replace(track, step_timeout_s=40.0)
    results = scratch / "results"
    path = result_path(results, patient, "flakyinit")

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
        job = Job(
            "flakyinit",
            f"{agent_dir}/hostile_agents.py:FlakyInit",
            agent_kwargs={"flag": str(flag)},
        )
        records = _records(run_job(job, patient, results).path, patient)
    finally:
        watcher.join()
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


# ------------------------------------------------------------------ round 3


def test_no_key_result_file_or_git_object_is_visible(
    mode: str, track: Track, scratch: Path
) -> None:
    """The agent's own fresh key (made before it starts), another run's result file
    made with a shared key, the published results, the tracks, the checkout's git
    objects and other checkouts: none is visible, by name or by walking the filesystem,
    and git cannot reach the checkout's history."""
    one = replace(track, seeds=[1])
    key = scratch / "shared.key"
    new_key_file(key)
    shared = SeedPlan("secret", key_file=str(key))
    other = play(mode, replace(_job("Slow", "other", sleep=0.0), seeds=shared), one, scratch / "o")
    results = scratch / "results"
    own_key = result_path(results, one, "seedthief").with_name(".seedthief.key")
    paths = [
        results,
        own_key,
        other.path,
        key,
        ROOT / ".git",
        ROOT / "runs" / "leaderboard",
        PUBLISHED_RESULTS_DIR,
        TRACKS_DIR,
    ]
    agent_dir = scratch / "agent"  # a positive control: its own decoy key is found
    agent_dir.mkdir()
    shutil.copy(HOSTILE, agent_dir / "hostile_agents.py")
    (agent_dir / "decoy.key").write_text("not a key")
    kwargs = {"paths": [str(p) for p in paths], "checkout": str(ROOT)}
    job = Job("seedthief", f"{agent_dir}/hostile_agents.py:SeedThief", agent_kwargs=kwargs)
    record = _records(play(mode, job, one, results).path, one)[0]
    found = _report(record)
    assert found == {"walk": [str(agent_dir / "decoy.key")], "named": [], "git": ""}, found
    assert own_key.is_file()  # it existed while the agent looked for it
    header = read_results(result_path(results, one, "seedthief")).header
    assert header["seed_mode"] == "secret"
    assert list(results.rglob("*.lock")) == []  # no lock file left behind


def test_a_spent_key_is_refused(
    track: Track, scratch: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A key recorded in a published result file is refused before any agent starts
    ("start a new season"); a fresh key is not. The lookup-table attack (published
    reset seeds under a reused key) has no key to run under."""
    one = replace(track, seeds=[1])
    key = scratch / "season.key"
    new_key_file(key)
    plan = SeedPlan("secret", key_file=str(key))
    published = scratch / "published"
    run_job(replace(_job("Slow", "ref", sleep=0.0), seeds=plan), one, published)
    monkeypatch.setattr(results_module, "PUBLISHED_RESULTS_DIR", published)
    with pytest.raises(SpentKeyError, match="seeds of this key are published; start a new season"):
        run_job(replace(_job("Slow", "late", sleep=0.0), seeds=plan), one, scratch / "new")
    assert not result_path(scratch / "new", one, "late").exists()
    fresh = scratch / "next.key"
    new_key_file(fresh)
    done = run_job(
        replace(_job("Slow", "late", sleep=0.0), seeds=SeedPlan("secret", key_file=str(fresh))),
        one,
        scratch / "new",
    )
    assert done.complete


def test_weights_are_opened_as_the_agent_without_symlinks(
    mode: str, track: Track, scratch: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Weights that are a symlink (to a root-only file, to /dev/zero), a device, or a
    file the agent's uid may not read are refused before any episode; nothing is
    copied."""
    one = replace(track, seeds=[1])
    secret = SCRATCH / f"secret-{secrets.token_hex(4)}"  # root's (not chowned to the user)
    secret.write_text("root only")
    secret.chmod(0o600)
    weights = scratch / "w"
    weights.mkdir()
    (weights / "to-secret.pt").symlink_to(secret)
    (weights / "to-zero.pt").symlink_to("/dev/zero")
    cases = {
        "to-secret.pt": "symlink",
        "to-zero.pt": "symlink",
        "/dev/zero": "not a regular file",
    }
    if IS_ROOT:
        cases[str(secret)] = "not readable"
    # The harness's weights copies go to a temporary directory of this test's own, so
    # what another test (or another pytest worker) copies meanwhile is not counted.
    private = scratch / "tmp"
    private.mkdir()
    _own(private, mode)
    monkeypatch.setattr(tempfile, "tempdir", str(private))
    copies = set(private.glob("acnomdp-weights-*"))
    try:
        for name, why in cases.items():
            path = name if name.startswith("/") else str(weights / name)
            job = Job("weights", f"{HOSTILE}:Slow", weights=path)
            with pytest.raises(ValueError, match=why):
                play(mode, job, one, scratch / "results")
            assert not result_path(scratch / "results", one, "weights").exists()
    finally:
        secret.unlink()
    assert set(private.glob("acnomdp-weights-*")) == copies == set()


def test_memory_is_limited_per_sandbox(mode: str, track: Track, scratch: Path) -> None:
    """Six children of 300 MiB each (each under the 1024 MiB per-process limit): where a
    cgroup is in force, the sandbox together never holds more than its limit. Without
    one (the user mode here: no delegated cgroup) memory is limited per process only,
    and the result header says so ("memory per process")."""
    one = replace(track, seeds=[1], limits={"memory_mb": 1024}, step_timeout_s=20.0)
    done = play(mode, _job("MemoryHog", children=6, each_mb=300), one, scratch / "r")
    result = read_results(done.path, one)
    record = result.episodes[0]
    if "cgroup" not in result.header["sandbox"]:  # no cgroup here: said in the header
        assert mode == "user" or cgroup_version() is None
        assert "memory per process" in result.header["sandbox"]
        return
    if record["reason"].startswith("agent raised"):
        assert _report(record)["alive"] * 300 < 1024, record
    else:
        assert "memory limit 1024 MiB of the sandbox reached" in record["reason"], record


def test_processes_are_limited_per_sandbox(mode: str, track: Track, scratch: Path) -> None:
    """One entry holding every process it may start does not starve another entry's
    honest agent running beside it (root: a uid and a pids cgroup per sandbox; user:
    the process limit is set inside each sandbox's own user namespace)."""
    limits = {"processes": 64}
    slow = replace(track, seeds=[1], limits=limits, step_timeout_s=20.0)
    honest_track = replace(track, limits=limits)
    holder = _job("ProcessHolder", "holder", sleep=0.02)
    holder_path = result_path(scratch / "h", slow, "holder")
    errors: list[BaseException] = []

    def hold() -> None:
        try:
            play(mode, holder, slow, scratch / "h")
        except BaseException as e:
            errors.append(e)

    thread = threading.Thread(target=hold)
    thread.start()
    deadline = time.time() + 60
    while time.time() < deadline and not (
        holder_path.exists() and '"type":"start"' in holder_path.read_text()
    ):
        time.sleep(0.05)
    time.sleep(1.0)  # its processes are running
    honest = play(mode, _job("Slow", "honest", sleep=0.0), honest_track, scratch / "o")
    thread.join()
    assert errors == []
    records = _records(honest.path, honest_track)
    assert [r["status"] for r in records] == ["ok"] * 3, records


def test_the_agent_sees_its_own_directory_alone(mode: str, track: Track, scratch: Path) -> None:
    """An agent in a directory of its own under a 0700 directory, beside another
    submission: it imports a helper beside it, sees no sibling, reads none of its
    neighbour's files; the same holds for an agent directory under /tmp."""
    one = replace(track, seeds=[1])
    private = scratch / "private"
    layouts = [private]
    tmp = Path(tempfile.mkdtemp(prefix="acnomdp-hostile-", dir="/tmp"))
    layouts.append(tmp)
    try:
        for base in layouts:
            (base / "agent").mkdir(parents=True)
            (base / "other").mkdir()
            shutil.copy(HOSTILE, base / "agent" / "hostile_agents.py")
            (base / "agent" / "neighbour_helper.py").write_text("VALUE = 42\n")
            (base / "other" / "notes.txt").write_text("the neighbour's notes")
            base.chmod(0o700)
            _own(base, mode)
            agent = f"{base}/agent/hostile_agents.py:Neighbour"
            job = Job(
                "neighbour", agent, agent_kwargs={"neighbour": str(base / "other" / "notes.txt")}
            )
            found = _report(
                _records(play(mode, job, one, scratch / f"r{len(str(base))}").path, one)[0]
            )
            assert found == {"helper": 42, "stolen": None, "parent": ["agent"]}, (base, found)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def test_hiding_mounts_are_read_only(mode: str, track: Track, scratch: Path) -> None:
    """The empty mounts over the published results and the tracks (inside the package
    the agent sees) take no write, in either mode."""
    one = replace(track, seeds=[1])
    done = play(mode, _job("HiddenWriter"), one, scratch / "r")
    found = _report(_records(done.path, one)[0])
    assert found == {"wrote": {"results": 0, "tracks": 0}}


def test_a_dying_agent_s_own_words_are_its_reason(track: Track, scratch: Path) -> None:
    """A process that exits 126 after saying why: the reason quotes it."""
    one = replace(track, seeds=[1])
    record = _records(run_job(_job("LastWords"), one, scratch).path, one)[0]
    assert "exit code 126" in record["reason"], record
    assert "can't start new thread" in record["reason"], record


def test_the_agent_name_is_checked_before_anything_runs(track: Track, scratch: Path) -> None:
    """An agent name the result header would reject is refused at once, not after its
    episodes are played."""
    with pytest.raises(ValueError, match="agent must be"):
        Job("badname", "/tmp/bad name/agent.py:Agent")
    with pytest.raises(ValueError, match="agent must be"):
        Job("badname", "agent.py:Agent;rm")
    assert list(scratch.iterdir()) == []


def test_development_results_relabelled_official_are_rejected(track: Track, scratch: Path) -> None:
    """A public-seed file relabelled secret (a fingerprint, the chain recomputed) is
    rejected by the board: its reset seeds follow the public schedule."""
    job = replace(_job("Slow", "dev", sleep=0.0), seeds=SeedPlan("public"))
    path = run_job(job, track, scratch).path

    def relabel(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
        records[0].update(seed_mode="secret", key_fingerprint="fa4c51676eaac6f4")
        return records

    _rechain(path, relabel)
    with pytest.raises(ResultFileError, match="follow the public schedule"):
        read_results(path, track)
    summaries, rejected = load_track_results(track, scratch)
    assert summaries == [] and len(rejected) == 1


def test_a_rerun_with_other_kwargs_or_source_refuses(track: Track, scratch: Path) -> None:
    """A finished run says it is complete; a rerun with other kwargs or another agent
    source refuses with a clear message; no lock file is left behind."""
    one = replace(track, seeds=[1])
    agent_dir = scratch / "agent"
    agent_dir.mkdir()
    shutil.copy(HOSTILE, agent_dir / "hostile_agents.py")
    agent = f"{agent_dir}/hostile_agents.py:Slow"
    first = run_job(Job("same", agent, agent_kwargs={"sleep": 0.0}), one, scratch / "r")
    assert first.complete and not first.already_complete
    again = run_job(Job("same", agent, agent_kwargs={"sleep": 0.0}), one, scratch / "r")
    assert again.already_complete and again.played == 0
    with pytest.raises(ResultFileError, match="results exist for other agent kwargs"):
        run_job(Job("same", agent, agent_kwargs={"sleep": 0.001}), one, scratch / "r")
    with open(agent_dir / "hostile_agents.py", "a") as fh:
        fh.write("\n# changed\n")
    with pytest.raises(ResultFileError, match="results exist for another agent source"):
        run_job(Job("same", agent, agent_kwargs={"sleep": 0.0}), one, scratch / "r")
    assert list((scratch / "r").rglob("*.lock")) == []


def test_latency_tells_a_never_measuring_agent_nothing(
    mode: str, scratch: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """An agent that never measures and times every answer (LatencyProbe), on
    LunarLander, where a leg on the ground makes the env step about twice as slow: with
    the default pacing, a latency threshold fitted on half the episodes does no better
    than chance at telling ground-contact steps on the other half (one-sided
    permutation test, p > 0.001), and the per-episode gap (contact minus flight, by
    step index) is not different from zero (Wilcoxon signed-rank, p > 0.001).
    Positive control (root mode, where the harness runs in this process): unpaced, the
    same analysis finds the contact (both p < 0.01)."""
    pytest.importorskip("Box2D")
    from leaderboard import runner
    from tests.hostile_agents import latency_leak

    full = load_track("lunarlander-paper")
    track = replace(full, seeds=list(range(1, 17)), episodes_per_seed=1)
    job = replace(_job("LatencyProbe", "latency"), seeds=SeedPlan("public"))

    def leak(results: Path) -> dict[str, Any]:
        done = play(mode, job, track, results)
        records = _records(done.path, track)
        log = done.path.with_suffix(".log").read_text()
        return latency_leak(track.env_id, track.env_kwargs, records, log)

    paced = leak(scratch / "paced")
    print(f"paced ({mode}): {paced}")
    assert paced["in_class"] > 20 and paced["decisions"] - paced["in_class"] > 500, paced
    assert paced["accuracy_p"] > 1e-3 and paced["paired_p"] > 1e-3, paced
    if mode == "root":
        monkeypatch.setattr(runner, "PACING_GRID_S", None)
        unpaced = leak(scratch / "unpaced")
        print(f"unpaced: {unpaced}")
        assert unpaced["accuracy_p"] < 0.01 and unpaced["paired_p"] < 0.01, unpaced
