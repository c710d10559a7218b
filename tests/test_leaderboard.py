"""The benchmark harness: exact metrics, trust, failure handling, resume, statistics, page."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from leaderboard import stats
from leaderboard.evaluate import build, main
from leaderboard.results import ResultFileError, ResultWriter, read_results
from leaderboard.runner import EnvError, Job, JobReport, SeedPlan, result_path, run_job
from leaderboard.tracks import Track, load_track
from tests.leaderboard_agents import UNMEASURED_INFO_KEYS
from tests.sandbox_marks import needs_sandbox

ROOT = Path(__file__).resolve().parents[1]

AGENTS = str(ROOT / "tests" / "leaderboard_agents.py")
LEAN = str(ROOT / "leaderboard" / "examples" / "lean_agent.py")


@pytest.fixture
def track() -> Track:
    """A 3-seed, 1-episode CartPole track with short timeouts."""
    full = load_track("cartpole-paper")
    return replace(full, seeds=[1, 2, 3], episodes_per_seed=1, step_timeout_s=2.0)


def _episodes(report: JobReport | Path) -> list[dict]:
    path = report.path if isinstance(report, JobReport) else report
    return read_results(path).episodes


@needs_sandbox
def test_scripted_agent_gets_exact_metrics(track: Track, tmp_path: Path) -> None:
    """Measuring every 2nd step with a controller that survives: every figure is exact."""
    job = Job("lean", f"{LEAN}:LeanAgent", agent_kwargs={"every": 2})
    records = _episodes(run_job(job, track, tmp_path))
    assert len(records) == 3
    for r in records:
        assert r["status"] == "ok" and r["success"] is True
        assert (r["env_steps"], r["measurements"], r["decisions"]) == (200, 100, 200)
        assert r["extrinsic_return"] == 200.0
        assert r["costed_return"] == pytest.approx(100 * 1.1 + 100 * 1.0)
        assert r["withheld"] == 100.0
        assert r["raster"] == "01" * 100


@needs_sandbox
def test_failures_are_recorded_and_the_evaluation_goes_on(track: Track, tmp_path: Path) -> None:
    """A crash, a hang, an invalid action and a dead process each fail one episode only."""
    cases = {
        "crash": ("CrashAgent", {}, "agent raised in observe/act: RuntimeError: boom"),
        "hang": ("HangAgent", {}, "did not answer within 2s"),
        "invalid": ("InvalidAgent", {}, "invalid action: 99 is not in the action space"),
        "dead": ("DyingAgent", {}, "process died (exit code 3)"),
    }
    for entry, (cls, kwargs, reason) in cases.items():
        records = _episodes(
            run_job(Job(entry, f"{AGENTS}:{cls}", agent_kwargs=kwargs), track, tmp_path)
        )
        status = {r["seed"]: r["status"] for r in records}
        assert status == {1: "ok", 2: "failed", 3: "ok"}, entry
        failed = next(r for r in records if r["status"] == "failed")
        assert reason in failed["reason"], (entry, failed["reason"])
        assert "costed_return" not in failed


class _BuggyStep(gym.Wrapper[Any, Any, Any, Any]):
    """An env bug: ``step`` raises ``ValueError`` on a valid action at step 5 of the
    episode that resets with seed ``bad_seed`` (the first reset when ``None``)."""

    fixed = False  # the bug's fix, for the rerun

    def __init__(self, env: gym.Env[Any, Any], bad_seed: int | None = None) -> None:
        super().__init__(env)
        self.bad_seed, self.t, self.bad = bad_seed, 0, False

    def reset(self, **kwargs: Any) -> Any:
        self.t = 0
        self.bad = not self.fixed and kwargs.get("seed") in (self.bad_seed, None)
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> Any:
        self.t += 1
        if self.bad and self.t == 5:
            assert self.action_space.contains(action)
            raise ValueError("env bug: the physics went NaN")
        return self.env.step(action)


BUGGY_ID = "ACNOMDPTest/BuggyStep-v0"


@pytest.fixture
def buggy_track(track: Track) -> Iterator[Track]:
    """``track`` on a CartPole whose ``step`` raises ``ValueError`` on episode 2's valid
    action (registered for the test; the public seeds of episode 2 are known)."""
    from leaderboard.seeds import PublicSeeds

    one = replace(track, env_id=BUGGY_ID)
    bad_seed = PublicSeeds(one.sha256).episode(2, 0)[0]

    def make(**kwargs: Any) -> gym.Env[Any, Any]:
        return _BuggyStep(gym.make(track.env_id, **kwargs), bad_seed)

    gym.register(BUGGY_ID, entry_point=make)
    yield one
    del gym.registry[BUGGY_ID]


@needs_sandbox
def test_env_errors_are_not_the_agents_failure(
    buggy_track: Track, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A ``ValueError`` raised inside ``env.step`` on a valid action stops the job with
    ``EnvError``; the episode is not scored as the agent's failure but replayed next run."""
    job = Job("lean", f"{LEAN}:LeanAgent", seeds=SeedPlan(mode="public"))
    with pytest.raises(EnvError, match=r"env\.step raised ValueError"):
        run_job(job, buggy_track, tmp_path)
    path = result_path(tmp_path, buggy_track, "lean")
    before = read_results(path, buggy_track)
    assert [r["status"] for r in before.episodes] == ["ok"]
    assert before.started == before.to_replay == {(2, 0)}
    monkeypatch.setattr(_BuggyStep, "fixed", True)
    after = read_results(run_job(job, buggy_track, tmp_path).path, buggy_track)
    assert after.complete and after.retried == 1
    assert {r["seed"]: r["status"] for r in after.episodes} == {1: "ok", 2: "ok", 3: "ok"}


@needs_sandbox
def test_invalid_actions_stay_the_agents_failure(buggy_track: Track, tmp_path: Path) -> None:
    """An invalid action is checked against the space before ``env.step``: on the buggy
    env too it fails the agent's episode (scored), never reaching the env."""
    job = Job("invalid", f"{AGENTS}:InvalidAgent", seeds=SeedPlan(mode="public"))
    records = _episodes(run_job(job, buggy_track, tmp_path))
    assert {r["seed"]: r["status"] for r in records} == {1: "ok", 2: "failed", 3: "ok"}
    failed = next(r for r in records if r["status"] == "failed")
    assert "invalid action: 99 is not in the action space" in failed["reason"]


def test_env_reset_errors_are_env_errors(track: Track, tmp_path: Path) -> None:
    """``env.reset`` raising is the env's failure too, before any agent action."""
    from leaderboard import runner

    class BrokenReset(gym.Wrapper[Any, Any, Any, Any]):
        def reset(self, **kwargs: Any) -> Any:
            raise ValueError("env bug at reset")

    env = BrokenReset(gym.make(track.env_id))
    with pytest.raises(EnvError, match=r"env\.reset raised ValueError"):
        runner.play_episode(env, None, (0, 0), 10.0)  # type: ignore[arg-type]


@needs_sandbox
def test_adversarial_agent_finds_nothing(track: Track, tmp_path: Path) -> None:
    """The agent's process holds no env or ground truth; unmeasured info is the documented keys."""
    one = replace(track, seeds=[1])
    record = _episodes(run_job(Job("adversary", f"{AGENTS}:AdversarialAgent"), one, tmp_path))[0]
    assert record["status"] == "failed"  # the agent reports by failing at step 8
    text = record["reason"].split("REPORT ", 1)[1]
    found = json.loads(text[: text.rindex("}") + 1])
    assert found["findings"] == []
    assert found["keys"] == UNMEASURED_INFO_KEYS


@needs_sandbox
def test_killed_evaluation_resumes_without_losing_or_redoing(track: Track, tmp_path: Path) -> None:
    """Kill an evaluation mid-run; the rerun keeps every record, fails the interrupted
    episode (no re-roll) and plays only the missing ones."""
    many = replace(track, seeds=list(range(1, 9)))
    script = (
        "import sys; from pathlib import Path; sys.path.insert(0, sys.argv[1]);"
        "from leaderboard.runner import Job, run_job; from leaderboard.tracks import load_track;"
        "from dataclasses import replace;"
        "t = replace(load_track('cartpole-paper'), seeds=list(range(1, 9)), episodes_per_seed=1,"
        " step_timeout_s=2.0);"
        f"run_job(Job('slow', '{AGENTS}:AlwaysMeasure', agent_kwargs={{'sleep': 0.004}}), t,"
        " Path(sys.argv[2]))"
    )
    proc = subprocess.Popen([sys.executable, "-c", script, str(ROOT), str(tmp_path)])
    path = result_path(tmp_path, many, "slow")
    deadline = time.time() + 120
    while time.time() < deadline:
        if path.exists() and path.read_text().count('"type":"episode"') >= 2:
            break
        time.sleep(0.1)
    proc.kill()
    proc.wait()
    before = read_results(path, many)
    assert 2 <= len(before.episodes) < 8 and not before.complete
    job = Job("slow", f"{AGENTS}:AlwaysMeasure", agent_kwargs={"sleep": 0.004})
    after = read_results(run_job(job, many, tmp_path).path, many)
    assert after.complete and after.episodes[: len(before.episodes)] == before.episodes
    assert sorted(r["seed"] for r in after.episodes) == list(range(1, 9))
    interrupted = [r for r in after.episodes if r["status"] == "failed"]
    assert len(interrupted) == len(before.started) <= 1
    assert all(r["reason"].startswith("interrupted") for r in interrupted)


@needs_sandbox
def test_tampered_or_foreign_result_files_are_rejected(track: Track, tmp_path: Path) -> None:
    """Edited numbers, broken JSON, another track version and overwrites are all refused."""
    path = run_job(Job("lean", f"{LEAN}:LeanAgent"), track, tmp_path).path
    good = path.read_text()
    read_results(path, track)

    path.write_text(good.replace('"costed_return":210.0', '"costed_return":999.0', 1))
    with pytest.raises(ResultFileError, match="hash chain broken"):
        read_results(path)
    path.write_text(good + "{not json\n")
    with pytest.raises(ResultFileError, match="not JSON"):
        read_results(path)
    lines = good.splitlines(keepends=True)
    path.write_text(lines[0] + lines[3] + lines[2] + lines[1] + "".join(lines[4:]))
    with pytest.raises(ResultFileError, match="hash chain broken"):
        read_results(path)
    path.write_text(good)
    with pytest.raises(ResultFileError, match="another version of track"):
        read_results(path, replace(track, seeds=[9]))
    header = read_results(path).header
    with pytest.raises(ResultFileError, match="belongs to another entry"):
        ResultWriter(
            path,
            {
                **{
                    k: header[k]
                    for k in (
                        "entry",
                        "method",
                        "run",
                        "weights_sha256",
                        "interface",
                        "action_encoding",
                        "track",
                        "track_sha256",
                        "sandbox",
                        "seed_mode",
                        "key_fingerprint",
                        "limits",
                    )
                },
                "agent": "other:Agent",
            },
        )
    # The leaderboard lists the rejection instead of the entry.
    shutil.copy(path, path.with_name("forged.jsonl"))
    path.with_name("forged.jsonl").write_text(good.replace("210.0", "300.0"))
    text = build([track], tmp_path, tmp_path / "out")
    assert "Rejected result files" in text and "forged.jsonl" in text


def test_bootstrap_agrees_with_scipy() -> None:
    """Mean and IQM intervals match scipy.stats.bootstrap (percentile) on one task."""
    scipy_stats = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(0)
    scores = rng.normal(10.0, 3.0, size=40)
    ours = stats.stratified_bootstrap(scores[:, None], reps=40_000, seed=1)
    for name, fn in (
        ("mean", np.mean),
        ("iqm", lambda x, axis: scipy_stats.trim_mean(x, 0.25, axis=axis)),
    ):
        ref = scipy_stats.bootstrap(
            (scores,), fn, n_resamples=40_000, method="percentile", random_state=2, vectorized=True
        ).confidence_interval
        width = ref.high - ref.low
        assert ours[name].low == pytest.approx(ref.low, abs=0.05 * width), name
        assert ours[name].high == pytest.approx(ref.high, abs=0.05 * width), name
    assert ours["iqm"].estimate == pytest.approx(scipy_stats.trim_mean(scores, 0.25))


def test_stratified_bootstrap_resamples_within_tasks() -> None:
    """Tasks with constant scores give zero-width intervals even next to noisy tasks."""
    scores = np.stack([np.full(10, 5.0), np.full(10, 7.0)], axis=1)
    ci = stats.stratified_bootstrap(scores, reps=1000)["mean"]
    assert (ci.low, ci.estimate, ci.high) == (6.0, 6.0, 6.0)


def test_probability_of_improvement_and_profiles() -> None:
    """P(X > Y) is the Mann-Whitney statistic; profiles are survival fractions."""
    x = np.array([[3.0], [4.0], [5.0]])
    y = np.array([[1.0], [4.0]])
    assert stats.probability_of_improvement(x, y) == pytest.approx((1 + 0 + 1 + 0.5 + 1 + 1) / 6)
    ci = stats.probability_of_improvement_ci(x, y, reps=500)
    assert 0.0 <= ci.low <= ci.estimate <= ci.high <= 1.0
    assert stats.performance_profile(x, np.array([2.0, 4.0])).tolist() == [1.0, 1 / 3]


@needs_sandbox
def test_cli_run_and_build(
    track: Track, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The CLI evaluates a file-path agent, writes LEADERBOARD.md and the HTML page."""
    code = main(
        [
            "run",
            "--agent",
            f"{LEAN}:LeanAgent",
            "--entry",
            "lean",
            "--track",
            "cartpole-paper",
            "--results-dir",
            str(tmp_path / "r"),
            "--out-dir",
            str(tmp_path / "o"),
            "--workers",
            "1",
            "--agent-kwargs",
            '{"every": 3}',
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "| 1 | lean | measure |" in out
    assert (tmp_path / "o" / "LEADERBOARD.md").read_text().startswith("# acnomdp-envs leaderboard")
    page = (tmp_path / "o" / "site" / "index.html").read_text()
    assert 'id="table-cartpole-paper"' in page and "<svg" in page
    with pytest.raises(SystemExit):
        main(["run", "--agent", "x:Y", "--entry", "e", "--track", "no-such-track"])
    again = ["run", "--agent", f"{LEAN}:LeanAgent", "--entry", "lean", "--workers", "1"]
    again += ["--results-dir", str(tmp_path / "r"), "--out-dir", str(tmp_path / "o")]
    assert main([*again, "--agent-kwargs", '{"every": 3}']) == 0
    assert "already complete" in capsys.readouterr().err
    assert main([*again, "--agent-kwargs", '{"every": 2}']) == 1
    assert "results exist for other agent kwargs; use another --entry" in (
        capsys.readouterr().err.replace(" (differs in ['agent_kwargs'])", "")
    )
    assert list((tmp_path / "r").rglob("*.lock")) == []  # no lock file left behind


@needs_sandbox
def test_html_page_in_headless_chromium(track: Track, tmp_path: Path) -> None:
    """The static page loads in a real headless browser and shows the tables."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("Debian chromium is not installed (.ci/run installs it)")
    run_job(Job("lean", f"{LEAN}:LeanAgent"), track, tmp_path)
    build([track], tmp_path, tmp_path / "out")
    page = tmp_path / "out" / "site" / "index.html"
    dom = subprocess.run(
        [
            chromium,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={tmp_path / 'profile'}",
            "--dump-dom",
            page.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    ).stdout
    assert '<table class="leaderboard" id="table-cartpole-paper">' in dom
    assert "<td>lean</td>" in dom and "<svg" in dom


@needs_sandbox
def test_callable_adapter_scores_a_plain_function(track: Track, tmp_path: Path) -> None:
    """A stateless function (measure when stale) is scored through CallableAgent."""
    job = Job(
        "fn",
        "leaderboard.adapters:CallableAgent",
        agent_kwargs={"policy": "leaderboard.examples.policies:lean_and_measure_every_other"},
    )
    records = _episodes(run_job(job, track, tmp_path))
    assert [r["raster"] for r in records] == ["01" * 100] * 3
    assert all(r["costed_return"] == pytest.approx(210.0) for r in records)


@needs_sandbox
def test_sb3_adapter_scores_a_saved_model(track: Track, tmp_path: Path) -> None:
    """A Stable-Baselines3 DQN trained on the flat measure interface plugs in unchanged."""
    sb3 = pytest.importorskip("stable_baselines3")
    import gymnasium as gym

    env = gym.make("ACNOMDP-CartPole-v0")
    model = sb3.DQN("MlpPolicy", env, learning_starts=50, buffer_size=1000, seed=0, device="cpu")
    model.learn(200)
    # The weights are read as the agent's uid: not from pytest's owner-only /tmp dir.
    shared = ROOT / "runs" / f"sb3-{time.time_ns()}"
    shared.mkdir(parents=True)
    try:
        model.save(shared / "dqn.zip")
        job = Job("sb3", "leaderboard.adapters:SB3Agent", weights=str(shared / "dqn.zip"))
        records = _episodes(run_job(job, replace(track, seeds=[1]), tmp_path))
    finally:
        shutil.rmtree(shared)
    assert records[0]["status"] == "ok" and records[0]["env_steps"] > 0
    header = read_results(result_path(tmp_path, replace(track, seeds=[1]), "sb3")).header
    assert len(header["weights_sha256"]) == 64


@needs_sandbox
def test_ray_executor_runs_the_same_jobs(track: Track, tmp_path: Path) -> None:
    """--executor ray on a local Ray instance gives the results the local pool gives."""
    ray = pytest.importorskip("ray")
    from leaderboard.evaluate import run_jobs
    from leaderboard.seeds import new_key_file

    new_key_file(tmp_path / "key")
    plan = SeedPlan("secret", key_file=str(tmp_path / "key"))
    job = Job("lean", f"{LEAN}:LeanAgent", agent_kwargs={"every": 3}, seeds=plan)
    small = replace(track, seeds=[1, 2])
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        assert run_jobs([(job, small)], tmp_path / "ray", executor="ray")[1] == []
    finally:
        ray.shutdown()
    assert run_jobs([(job, small)], tmp_path / "local", workers=1)[1] == []
    ray_eps = _episodes(result_path(tmp_path / "ray", small, "lean"))
    local_eps = _episodes(result_path(tmp_path / "local", small, "lean"))
    strip = ("wall_s", "prev", "sha256")
    assert [{k: v for k, v in r.items() if k not in strip} for r in ray_eps] == [
        {k: v for k, v in r.items() if k not in strip} for r in local_eps
    ]


def test_track_files_are_validated_naming_the_field(tmp_path: Path) -> None:
    """Wrong types, non-positive timeouts, non-integer seeds, unknown or missing fields."""
    base = json.loads((ROOT / "leaderboard" / "tracks" / "cartpole-paper.json").read_text())
    cases = {
        "step_timeout_s": ({"step_timeout_s": 0}, "step_timeout_s"),
        "seeds": ({"seeds": [1, "2"]}, "seeds"),
        "bool seed": ({"seeds": [True]}, "seeds"),
        "episodes": ({"episodes_per_seed": 1.5}, "episodes_per_seed"),
        "failure": ({"failure_score": "low"}, "failure_score"),
        "limits": ({"limits": {"memory_mb": -1}}, "limits.memory_mb"),
        "unknown limit": ({"limits": {"gpu": 1}}, "limits"),
        "name": ({"name": "../x"}, "name"),
        "unknown": ({"colour": "red"}, "unknown field(s) ['colour']"),
    }
    for label, (change, needle) in cases.items():
        path = tmp_path / f"{label.replace(' ', '_')}.json"
        path.write_text(json.dumps({**base, **change}))
        with pytest.raises(ValueError) as info:
            load_track(str(path))
        assert needle in str(info.value), (label, str(info.value))
    missing = {k: v for k, v in base.items() if k != "failure_score"}
    (tmp_path / "missing.json").write_text(json.dumps(missing))
    with pytest.raises(ValueError, match=r"missing field\(s\) \['failure_score'\]"):
        load_track(str(tmp_path / "missing.json"))


@needs_sandbox
def test_no_sandbox_is_labelled_unofficial(track: Track, tmp_path: Path) -> None:
    """--no-sandbox runs, says so in the header, and the board labels the entry."""
    job = Job("bare", f"{LEAN}:LeanAgent", sandbox=False)
    header = read_results(run_job(job, replace(track, seeds=[1]), tmp_path).path).header
    assert header["sandbox"] == "none" and header["seed_mode"] == "secret"
    text = build([replace(track, seeds=[1])], tmp_path, tmp_path / "out")
    assert "bare \\(unofficial: no sandbox\\)" in text


def test_run_refuses_without_a_sandbox(
    track: Track, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Where no sandbox can start, run refuses, says how to get one, and writes nothing."""
    import leaderboard.runner as runner

    monkeypatch.setattr(runner, "sandbox_problem", lambda: "bubblewrap (bwrap) was not found")
    with pytest.raises(RuntimeError, match="bwrap"):
        run_job(Job("x", f"{LEAN}:LeanAgent"), track, tmp_path)
    assert list(tmp_path.iterdir()) == []


@needs_sandbox
def test_cli_exit_codes_and_nothing_left_behind(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A typo in --agent writes no result file; failed episodes and unknown entries exit
    non-zero; the interface comes from the agent class."""
    common = ["--results-dir", str(tmp_path / "r"), "--out-dir", str(tmp_path / "o")]
    assert main(["run", "--agent", f"{LEAN}:NoSuchAgent", "--entry", "typo", *common]) == 1
    assert list((tmp_path / "r" / "cartpole-paper").iterdir()) == []  # no key, no lock
    assert "could not be loaded" in capsys.readouterr().err
    assert main(["run", "--agent", f"{AGENTS}:CrashAgent", "--entry", "crash", *common]) == 1
    assert "10 failed episode(s)" in capsys.readouterr().err  # every 2nd of 20 crashes
    with pytest.raises(SystemExit):
        main(["reference", "--only", "dmsoa-sed0", *common])
    with pytest.raises(SystemExit):
        main(["run", "--agent", f"{LEAN}:LeanAgent", "--entry", "../x", *common])


@needs_sandbox
def test_methods_rank_over_runs_with_normalized_scores(track: Track, tmp_path: Path) -> None:
    """Runs of one method are pooled (runs x episodes, bootstrap over runs); a track with
    references shows the normalized score, one without says n/a."""
    from leaderboard.seeds import new_key_file

    new_key_file(tmp_path / "key")
    plan = SeedPlan("secret", key_file=str(tmp_path / "key"))
    for run, every in (("a", 2), ("b", 3)):
        job = Job(
            f"lean-{run}",
            f"{LEAN}:LeanAgent",
            agent_kwargs={"every": every},
            seeds=plan,
            method="lean",
            run=run,
        )
        run_job(job, track, tmp_path)
    text = build([track], tmp_path, tmp_path / "out")
    row = next(line for line in text.splitlines() if line.startswith("| 1 | lean | 2 |"))
    # every 2nd step measured scores 210, every 3rd 213.3; 221 is 1 on the scale
    normalized = float(row.split("|")[6].split()[0])
    assert normalized == pytest.approx(track.normalize((210.0 * 3 + 213.4 * 3) / 6), abs=0.01)
    bare = replace(track, references={})
    assert "n/a" in build([bare], tmp_path, tmp_path / "out2")


def test_cli_help_states_each_default_once(capsys: pytest.CaptureFixture[str]) -> None:
    """No option's help repeats its default or prints "(default: None)"."""
    for command in ("run", "reference", "build", "new-key"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = capsys.readouterr().out
        assert "(default: None)" not in text and "(default: False)" not in text
        for option in re.split(r"\n  (?=-)", text):
            assert option.count("default") <= 1, option


def test_cli_says_what_is_wrong(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A missing track file, a misspelt track, a missing --results-dir, a symlink in
    --out-dir: each refused with what is wrong."""
    with pytest.raises(SystemExit) as exit_info:
        main(["build", "--track", str(tmp_path / "missing.json")])
    assert exit_info.value.code == 2
    assert f"no such file: {tmp_path / 'missing.json'}" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["build", "--track", "cartpole-papr"])
    assert "did you mean 'cartpole-paper'?" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        main(["build", "--results-dir", "/nonexistent", "--out-dir", str(tmp_path / "o")])
    assert exit_info.value.code == 2
    assert "no such directory: /nonexistent" in capsys.readouterr().err
    out = tmp_path / "out"
    out.mkdir()
    (out / "LEADERBOARD.md").symlink_to(tmp_path / "victim")
    assert main(["build", "--results-dir", str(tmp_path), "--out-dir", str(out)]) == 2
    assert "through a symlink" in capsys.readouterr().err
    assert not (tmp_path / "victim").exists()


def test_reference_without_torch_is_one_hint(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Without torch, ``reference`` says in one line what to install."""
    from leaderboard import evaluate

    monkeypatch.setattr(evaluate, "_baselines_missing", lambda: "torch")
    assert main(["reference"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: the reference entries need torch: pip install 'acnomdp-envs[baselines]'"]


def test_publish_refuses_an_installed_package(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--publish`` from an installed (non-editable) package writes nothing there."""
    from leaderboard import evaluate

    fake = Path("/usr/lib/python3/site-packages/leaderboard")
    monkeypatch.setattr(evaluate, "HERE", fake)
    for argv in (["build", "--publish"], ["reference", "--publish", "--seed-key", "k"]):
        with pytest.raises(SystemExit):
            main(argv)
        assert "not a checkout" in capsys.readouterr().err


def test_new_key_and_a_spent_key(
    track: Track,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """``new-key`` makes an owner-only key and never overwrites one; ``run --seed-key``
    refuses a key recorded in a published result file, before anything runs."""
    from leaderboard import results
    from leaderboard.seeds import fingerprint, read_key

    key = tmp_path / "season.key"
    assert main(["new-key", str(key)]) == 0
    assert key.stat().st_mode & 0o777 == 0o600
    assert fingerprint(read_key(key)) in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["new-key", str(key)])
    assert "never overwritten" in capsys.readouterr().err
    published = tmp_path / "published"
    header = {
        "entry": "old",
        "method": "old",
        "run": "0",
        "agent": "m:A",
        "weights_sha256": None,
        "interface": "measure",
        "action_encoding": "flat",
        "track": track.name,
        "track_sha256": track.sha256,
        "sandbox": "none",
        "seed_mode": "secret",
        "key_fingerprint": fingerprint(read_key(key)),
        "limits": {},
    }
    ResultWriter(published / track.name / "old.jsonl", header).close()
    monkeypatch.setattr(results, "PUBLISHED_RESULTS_DIR", published)
    common = ["--results-dir", str(tmp_path / "r"), "--out-dir", str(tmp_path / "o")]
    with pytest.raises(SystemExit) as exit_info:
        main(
            [
                "run",
                "--agent",
                f"{LEAN}:LeanAgent",
                "--entry",
                "new",
                "--seed-key",
                str(key),
                *common,
            ]
        )
    assert exit_info.value.code == 2
    assert "seeds of this key are published; start a new season" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
