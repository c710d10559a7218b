"""The maintainers' scripts whose outputs the board or the docs publish.

``scripts/reproduce_baselines.py`` must train each track's baselines on the track's
own env; ``scripts/clairvoyant_reference.py`` (a track's upper reference) must play a
trained policy on the true state and never pay a measurement; ``scripts/pong_raster.py``
must record the console's state once per env step, aligned with the ground truth.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import acnomdp_envs  # noqa: F401  (registers the ids)
from leaderboard.tracks import load_track
from tests.utils import load_script

ROOT = Path(__file__).resolve().parents[1]


# ------------------------------------------------------------- reproduce_baselines
def test_track_profiles_train_on_the_track_files_env() -> None:
    reproduce = load_script("reproduce_baselines")
    with_track = {k: p for k, p in reproduce.PROFILES.items() if "track" in p}
    assert with_track, "no profile reads its env from a track file"
    for task, profile in with_track.items():
        track = load_track(profile["track"])
        assert reproduce.profile_env_kwargs(profile) == track.env_kwargs, task
        published = sorted((ROOT / "baselines" / "results" / task).glob("*/seed*/summary.json"))
        # a profile whose runs are to come says so; published runs are checked regardless
        assert published or track.name in reproduce.UNTRAINED_TRACKS, f"{task}: no published run"
        assert not (published and track.name in reproduce.UNTRAINED_TRACKS), f"{task}: published"
        on_track = gym.make(track.env_id, **track.env_kwargs).spec
        for path in published:  # what the published runs trained on, defaults resolved
            trained = json.loads(path.read_text())["run"]["env_kwargs"]
            spec = gym.make(track.env_id, **trained).spec
            assert spec is not None and on_track is not None
            assert spec.kwargs == on_track.kwargs, path
    with pytest.raises(ValueError, match="env_id"):
        reproduce.profile_env_kwargs({"env_id": "ACNOMDP-Acrobot-v0", "track": "cartpole-sticky"})
    own = {"env_id": "ACNOMDP-CartPole-v0", "env_kwargs": {"cost": 2.0}}
    assert reproduce.profile_env_kwargs(own) == {"cost": 2.0}
    assert reproduce.profile_env_kwargs({"env_id": "ACNOMDP-CartPole-v0"}) == {}


# ------------------------------------------------------------ clairvoyant_reference
@pytest.fixture(scope="module")
def clairvoyant() -> Any:
    pytest.importorskip("torch")
    return load_script("clairvoyant_reference")


def test_clairvoyant_probe_settings_are_the_tracks_envs(clairvoyant: Any) -> None:
    for track in clairvoyant.TRACK_SETTINGS:
        clairvoyant.check_setting(track)  # raises SystemExit on any difference


def _probed_tracks() -> dict[str, str]:
    probe = load_script("probe_tracks")
    return {**probe.REFERENCE_SETTINGS, **probe.SUCCESSOR_SETTINGS}


@pytest.mark.parametrize("track_name", sorted(_probed_tracks()))
def test_probe_envs_behind_a_tracks_references_are_the_tracks_env(track_name: str) -> None:
    """The clairvoyant's env (a peeking base) and the reference agents' env have the
    track's settings and cost, as gym.make builds the track's env (a successor track:
    the probe setting it was chosen from)."""
    track = load_track(track_name)
    if "Pong" in track.env_id:
        pytest.importorskip("ale_py")
    if "LunarLander" in track.env_id:
        pytest.importorskip("Box2D")
    probe = load_script("probe_tracks")
    setting = next(s for s in probe.SETTINGS if s.key == _probed_tracks()[track_name])
    on_track = gym.make(track.env_id, **track.env_kwargs)
    want = on_track.get_wrapper_attr("config")
    for clairvoyant in (False, True):
        env = probe.make_env(setting, clairvoyant=clairvoyant)
        assert env.get_wrapper_attr("config") == want, (track_name, clairvoyant)
        assert type(env.unwrapped) is type(on_track.unwrapped)
        for name, value in track.env_kwargs.get("base_kwargs", {}).items():  # the base's own
            assert getattr(env.unwrapped, name) == getattr(on_track.unwrapped, name) == value
        if hasattr(on_track.unwrapped, "ale"):  # ALE's protocol: frame skip, sticky actions
            for get, key in (("getInt", "frame_skip"), ("getFloat", "repeat_action_probability")):
                assert getattr(env.unwrapped.ale, get)(key) == getattr(on_track.unwrapped.ale, get)(
                    key
                )
            assert env.unwrapped._frameskip == on_track.unwrapped._frameskip
    assert track.references, f"{track_name} has no references"


@pytest.mark.parametrize("own_k", [False, True])
def test_clairvoyant_plays_the_true_state_and_never_measures(clairvoyant: Any, own_k: bool) -> None:
    track = load_track("cartpole-sticky")
    entry = next(e for e in clairvoyant.trained_runs(track.name) if e["interface"] == "macro")
    row = clairvoyant.run(track.name, entry, 2, own_k)
    assert row["agent"] == ("clairvoyant-macro-" if own_k else "clairvoyant-") + entry["entry"]
    assert row["measurements"] == [0, 0]  # paid as an agent that never measures
    cost = track.env_kwargs["cost"]
    assert track.env_kwargs.get("reward_mode", "withhold") == "withhold"
    for costed, extrinsic, steps in zip(
        row["costed"], row["extrinsic"], row["env_steps"], strict=True
    ):
        # the bonus for every env step; of the extrinsic reward (+1 per step) only the
        # episode's last, whose state ends the episode, is paid
        assert costed == pytest.approx(cost * steps + 1.0) and extrinsic == steps
    # it controls: a policy that sees the true state keeps the pole up far longer than
    # one acting on the reset observation alone (never-measure falls within ~10-40 steps)
    assert min(row["env_steps"]) > 100


def test_clairvoyant_acts_on_the_true_state_not_the_stale_observation(clairvoyant: Any) -> None:
    track = load_track("cartpole-sticky")
    entry = next(e for e in clairvoyant.trained_runs(track.name) if e["interface"] == "macro")
    agent = clairvoyant.load_agent(entry, dict(track.env_kwargs), track.env_id)
    seen: list[np.ndarray] = []
    act = agent.act
    agent.act = lambda obs: seen.append(np.array(obs)) or act(obs)  # type: ignore[func-returns-value]
    setting = next(
        s
        for s in clairvoyant.probe_tracks.SETTINGS
        if s.key == clairvoyant.TRACK_SETTINGS[track.name]
    )
    env = clairvoyant.probe_tracks.make_env(setting, clairvoyant=True)
    clairvoyant.play(env, agent, "macro", 2, 20000, own_k=False)
    truth = env.get_wrapper_attr("ground_truth")
    assert len(seen) == truth.env_steps and truth.measurements == 0
    assert len({o.tobytes() for o in seen}) == len(seen)  # a new (true) state every step


# ---------------------------------------------------------------------- pong_raster
@pytest.fixture(scope="module")
def raster() -> Any:
    pytest.importorskip("ale_py")
    pytest.importorskip("matplotlib")
    return load_script("pong_raster")


@pytest.mark.parametrize("interface", ["measure", "macro"])
def test_pong_raster_records_one_console_state_per_env_step(raster: Any, interface: str) -> None:
    trace = raster.Trace()
    env = raster.pong_env(interface, trace)
    reference = gym.make("ACNOMDP-Pong-v0", interface=interface)
    obs, _ = env.reset(seed=3)
    ref_obs, _ = reference.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(60):  # the same env as gym.make builds: same observations, same payments
        action = int(rng.integers(env.action_space.n))
        out, ref = env.step(action), reference.step(action)
        np.testing.assert_array_equal(out[0], ref[0])
        assert out[1:4] == ref[1:4]
        # the state recorded last is the console's after this decision's last env step
        ram = reference.unwrapped.ale.getRAM()
        assert trace.paddle_y[-1] == float(ram[raster.PADDLE_Y]) - 40.0
        if ram[raster.BALL_X] and ram[raster.BALL_Y]:
            assert trace.ball_y[-1] == float(ram[raster.BALL_Y]) - 46.5
        else:
            assert np.isnan(trace.ball_y[-1])
    truth = env.get_wrapper_attr("ground_truth")
    assert len(trace.ball_y) == len(trace.paddle_y) == truth.env_steps > 60 - 1
    assert np.isfinite(trace.paddle_y).all() and len(set(trace.paddle_y)) > 1  # it moves


def test_pong_raster_summary_and_window() -> None:
    raster = load_script("pong_raster")
    trace = raster.Trace(
        ball_x=[10.0, 20.0, 30.0, 20.0, 10.0, np.nan],
        ball_y=[1.0] * 6,
        paddle_y=[2.0] * 6,
        measured=(True, False, True, True, False, True),
        extrinsic=(0.0, 0.0, -1.0, 0.0, 1.0, 0.0),
        repeats=(1,) * 6,
        score=0.0,
    )
    assert raster.point_window(trace, 1) == (0, 3) and raster.point_window(trace, 2) == (0, 5)
    assert raster.point_window(trace, 9) == (0, 5)  # fewer points played: up to the last
    assert raster.point_window(trace, 1, first=2) == (3, 5)
    with pytest.raises(ValueError, match="--first-point 3: the game has 2 points"):
        raster.point_window(trace, 1, first=3)
    assert raster.summary("x", trace, (3, 5))["points"] == [1]
    s = raster.summary("x", trace, (0, 5))
    assert (s["env_steps"], s["measurements"], s["points"]) == (5, 3, [-1, 1])
    assert s["game_points"] == "-+"
    assert s["measured_fraction_ball_towards"] == 0.5  # steps 2, 3 (x grows): F, T
    assert s["measured_fraction_ball_away"] == 0.5  # steps 4, 5: T, F
    with pytest.raises(Exception, match=r"--run must be NAME=package\.module:Class=WEIGHTS"):
        raster.parse_run("dmsoa=baselines.dmsoa:DMSOA")


# ---------------------------------------------------------------------- probe_tracks
def test_pong_clairvoyant_reads_the_ball_and_paddle_from_the_true_frame() -> None:
    """PongController.state_of (the Pong tracks' upper reference) against the console's
    RAM: the same heights as scripts/pong_raster.py reads, within two rows."""
    pytest.importorskip("ale_py")
    probe = load_script("probe_tracks")
    raster = load_script("pong_raster")
    setting = next(s for s in probe.SETTINGS if s.key == "Pong/defer")
    env = probe.make_env(setting, clairvoyant=True)
    env.reset(seed=0)
    peek, ale = env.env, env.unwrapped.ale
    ctrl, compared = probe.PongController(), 0
    for t in range(200):
        ball, paddle = ctrl.state_of(np.asarray(peek.true_obs))
        ram = ale.getRAM()
        if ram[raster.BALL_X] and ram[raster.BALL_Y] and not np.isnan(ball):
            assert abs(ball - (float(ram[raster.BALL_Y]) - 46.5)) <= 2, t
            assert abs(paddle - (float(ram[raster.PADDLE_Y]) - 40.0)) <= 2, t
            compared += 1
        env.step(ctrl.control((ball, paddle)))  # measure bit 0: never measures
    assert compared > 100
    assert env.get_wrapper_attr("ground_truth").measurements == 0
    assert probe.agent_names("Pong") == ["clairvoyant", *probe.REFERENCE_AGENTS]


def test_track_references_and_their_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """--write-references: lower = the best no-training agent's mean, upper = the
    clairvoyant's, with CIs and how; a pair that backs no track, or a setting without
    probes, is refused naming the flag; the track file is written, nothing else."""
    probe = load_script("probe_tracks")
    key = "Pong/defer"
    results = {
        (key, "never"): {
            "agent": "never",
            "episodes": 3,
            "seeds": [20000, 20002],
            "costed": [-20.0, -19.0, -18.0],
            "success": [False] * 3,
            "extrinsic": [-21.0] * 3,
            "env_steps": [900] * 3,
            "measurements": [0] * 3,
        },
        (key, "always"): {
            "agent": "always",
            "episodes": 3,
            "seeds": [20000, 20002],
            "costed": [-21.0] * 3,
            "success": [False] * 3,
            "extrinsic": [-21.0] * 3,
            "env_steps": [900] * 3,
            "measurements": [900] * 3,
        },
    }
    with pytest.raises(ValueError, match="needs the reference agents and the clairvoyant"):
        probe.track_references(results, key)
    results[(key, "clairvoyant")] = {
        **results[(key, "always")],
        "agent": "clairvoyant",
        "costed": [-8.0, -9.0, -10.0],
    }
    refs = probe.track_references(results, key)
    assert refs["lower"]["score"] == -19.0 and "never" in refs["lower"]["how"]
    assert refs["upper"]["score"] == -9.0 and refs["upper"]["how"].startswith("clairvoyant")
    assert refs["lower"]["ci"][0] <= -19.0 <= refs["lower"]["ci"][1]
    # written into <ROOT>/leaderboard/tracks/<track>.json, the rest of the file kept
    monkeypatch.setattr(probe, "ROOT", tmp_path)
    (tmp_path / "leaderboard" / "tracks").mkdir(parents=True)
    track_file = tmp_path / "leaderboard" / "tracks" / "pong-defer.json"
    track_file.write_text(json.dumps({"name": "pong-defer", "references": {}}))
    assert probe.write_references(results, "pong-defer", key) == track_file
    assert json.loads(track_file.read_text()) == {"name": "pong-defer", "references": refs}
    report = ["--report", "--out", str(tmp_path / "none"), "--tasks", "Pong"]
    for pair, says in (
        ("pong-defer", "must be one of"),
        ("pong-paper=Pong/paper", "must be one of"),
        ("pong-defer=Pong/paper", "must be one of"),
        ("pong-defer=Pong/defer", "run the probes first"),  # no probes there yet
    ):
        with pytest.raises(SystemExit):
            probe.main([*report, "--write-references", pair])
        err = capsys.readouterr().err
        assert "--write-references" in err and says in err
