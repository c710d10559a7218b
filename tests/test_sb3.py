"""The Stable-Baselines3 entries (baselines/sb3): configs, saved policies, the harness."""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")

from baselines.sb3.agent import SB3PolicyAgent
from baselines.sb3.config import CONFIGS, TRACKS, config_for
from baselines.sb3.train import build_model, main, train
from leaderboard.results import read_results
from leaderboard.runner import Job, run_job
from leaderboard.tracks import load_track
from tests.sandbox_marks import needs_sandbox

ROOT = Path(__file__).resolve().parents[1]
AGENT_FILE = f"{ROOT / 'baselines' / 'sb3' / 'agent.py'}:SB3PolicyAgent"


def test_configs_train_on_exactly_the_tracks_env() -> None:
    """Each config's env id and kwargs are its leaderboard track's (copied, not imported)."""
    for name, settings in TRACKS.items():
        track = load_track(name)
        assert (settings.env_id, settings.env_kwargs) == (track.env_id, track.env_kwargs)
    assert {m for _, m in CONFIGS} == {"dqn", "ppo", "recurrent_ppo"}
    assert {t for t, _ in CONFIGS} == set(TRACKS)


def test_bad_settings_are_named() -> None:
    cfg = config_for("cartpole-sticky", "ppo")
    with pytest.raises(ValueError, match="total_env_steps"):
        replace(cfg, total_env_steps=0)
    with pytest.raises(ValueError, match="params of method 'dqn'"):
        replace(cfg, method="dqn")
    with pytest.raises(ValueError, match="lstm_hidden_size"):
        replace(cfg, method="recurrent_ppo")
    with pytest.raises(ValueError, match="track must be one of"):
        config_for("pong-paper", "ppo")
    with pytest.raises(SystemExit):
        main(["--track", "cartpole-sticky", "--method", "ppo", "--total-env-steps", "-5"])


@pytest.mark.parametrize("method", ["dqn", "ppo", "recurrent_ppo"])
def test_saved_policy_plays_what_the_sb3_model_plays(method: str, tmp_path: Path) -> None:
    """policy.pt rebuilt by the agent gives the trained model's greedy actions (and
    RecurrentPPO's memory restarts at every reset)."""
    cfg = config_for("cartpole-sticky", method)
    params = replace(cfg.params, learning_starts=0) if method == "dqn" else cfg.params
    cfg = replace(cfg, params=params, total_env_steps=300, checkpoint_every=100)
    out = train(cfg, seed=0, out_dir=tmp_path / method)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["env_steps"] >= 300 and (out / "checkpoint.zip").is_file()

    import gymnasium as gym

    env = gym.make(cfg.track.env_id, interface="measure", **cfg.track.env_kwargs)
    agent = SB3PolicyAgent(env.observation_space, env.action_space)
    agent.load(str(out / "policy.pt"))
    rng = np.random.default_rng(0)
    observations = [
        np.append(rng.normal(0, 0.5, 4), rng.integers(0, 2)).astype(np.float32) for _ in range(20)
    ]
    agent.reset(seed=1)
    first = [agent.act(o.tolist()) for o in observations]
    agent.reset(seed=2)
    assert [agent.act(o.tolist()) for o in observations] == first

    # the reference: SB3's own model, never saved through policy.pt
    model = build_model(cfg, env, seed=1)
    model.policy.load_state_dict(agent.policy.state_dict())
    state, start, expected = None, np.array([True]), []
    for o in observations:
        action, state = model.predict(o, state=state, episode_start=start, deterministic=True)
        start = np.array([False])
        expected.append(int(action))
    assert first == expected


def test_a_policy_for_other_spaces_is_refused(tmp_path: Path) -> None:
    from gymnasium import spaces

    cfg = replace(config_for("cartpole-sticky", "ppo"), total_env_steps=64)
    out = train(cfg, seed=0, out_dir=tmp_path / "ppo")
    agent = SB3PolicyAgent(spaces.Box(0, 1, (17,), np.float32), spaces.Discrete(8))
    with pytest.raises(ValueError, match=r"trained for observations \[5\] and 4 actions"):
        agent.load(str(out / "policy.pt"))


@needs_sandbox
def test_a_trained_sb3_entry_plays_through_the_harness(tmp_path: Path) -> None:
    """A tiny PPO run scored like any third-party agent: the agent file in the sandbox,
    its policy.pt as the weights, on the track it was trained for."""
    cfg = replace(config_for("cartpole-sticky", "ppo"), total_env_steps=256)
    # the weights are read as the agent's uid: not from pytest's owner-only /tmp dir
    shared = ROOT / "runs" / f"sb3-entry-{time.time_ns()}"
    try:
        out = train(cfg, seed=0, out_dir=shared)
        track = replace(load_track("cartpole-sticky"), seeds=[1, 2], episodes_per_seed=1)
        job = Job("sb3-ppo", AGENT_FILE, method="sb3-ppo", weights=str(out / "policy.pt"))
        report = run_job(job, track, tmp_path)
    finally:
        shutil.rmtree(shared, ignore_errors=True)
    results = read_results(report.path, track)
    assert results.header["sandbox"] != "none" and results.header["interface"] == "measure"
    assert [r["status"] for r in results.episodes] == ["ok", "ok"]
    for r in results.episodes:
        assert r["env_steps"] == len(r["raster"]) > 0
        assert r["measurements"] == r["raster"].count("1")
