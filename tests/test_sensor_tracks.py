"""Tracks with sensors: reference agents choose sensors, the harness records per-sensor
usage from the ground truth, result files check it, the board shows it."""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import acnomdp_envs  # noqa: F401
from leaderboard.results import ResultFileError, _check_episode
from leaderboard.runner import episode_record
from leaderboard.sensor_usage import html_table, markdown_lines, sensor_usage
from leaderboard.tracks import available_tracks, load_track

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from baselines.reference_agents import (
    AlwaysMeasure,
    MeasureEveryK,
    NeverMeasure,
    RandomAgent,
)

SENSOR_TRACKS = [t for t in map(load_track, available_tracks()) if "sensors" in t.env_kwargs]


def test_there_is_a_tabular_sensor_track() -> None:
    names = {t.name for t in SENSOR_TRACKS}
    assert "frozenlake4x4-sensors" in names


def _play(env: gym.Env, agent: object, seed: int) -> object:  # type: ignore[type-arg]
    obs, _ = env.reset(seed=seed)
    agent.reset(seed)  # type: ignore[attr-defined]
    done = False
    while not done:
        obs, _, terminated, truncated, _ = env.step(agent.act(obs))  # type: ignore[attr-defined]
        done = terminated or truncated
    return env.get_wrapper_attr("ground_truth")


@pytest.mark.parametrize("encoding", ["flat", "tuple"])
def test_reference_agents_read_the_sensor_they_are_told(encoding: str) -> None:
    track = load_track("frozenlake4x4-sensors")
    env = gym.make(track.env_id, action_encoding=encoding, **track.env_kwargs)
    m = len(track.env_kwargs["sensors"])
    kw = {"sensors": m} if encoding == "flat" else {}
    always = _play(env, AlwaysMeasure(env.observation_space, env.action_space, **kw), 1)
    assert always.sensor_readings == (always.env_steps, 0)  # type: ignore[attr-defined]
    second = AlwaysMeasure(env.observation_space, env.action_space, sensor=2, **kw)
    truth = _play(env, second, 2)
    assert truth.sensor_readings == (0, truth.env_steps)  # type: ignore[attr-defined]
    never = _play(env, NeverMeasure(env.observation_space, env.action_space, **kw), 3)
    assert never.sensor_readings == (0, 0)  # type: ignore[attr-defined]
    every = _play(env, MeasureEveryK(env.observation_space, env.action_space, k=3, **kw), 4)
    assert every.sensor_readings[0] == every.env_steps // 3  # type: ignore[attr-defined]
    rnd = RandomAgent(env.observation_space, env.action_space, **kw)
    readings = np.sum([_play(env, rnd, s).sensor_readings for s in range(20)], axis=0)  # type: ignore[attr-defined]
    assert readings.min() > 0  # both sensors drawn


def test_a_flat_space_needs_the_sensor_count() -> None:
    space = gym.spaces.Discrete(12)  # 4 controls x (1 + 2 sensors)
    with pytest.raises(ValueError, match="sensors=4"):
        AlwaysMeasure(space, space, sensors=4)  # 12 is not n * 5
    with pytest.raises(ValueError, match=r"sensor must be one of 1\.\.2"):
        AlwaysMeasure(space, space, sensors=2, sensor=3)
    assert AlwaysMeasure(space, space, sensors=2, sensor=2, control=3).act(None) == 3 + 4 * 2


def test_the_episode_record_carries_per_sensor_usage_that_the_file_check_accepts() -> None:
    track = load_track("frozenlake4x4-sensors")
    env = gym.make(track.env_id, **track.env_kwargs)
    agent = RandomAgent(env.observation_space, env.action_space, sensors=2)
    truth = _play(env, agent, 5)
    record = {"type": "episode", **episode_record(track, truth, "measure", (0, 0), (5, 5), 0.1)}  # type: ignore[arg-type]
    names = [s["name"] for s in track.env_kwargs["sensors"]]
    assert list(record["sensor_readings"]) == names
    assert sum(record["sensor_readings"].values()) == record["measurements"]
    assert record["sensor_price_paid"]["exact"] == pytest.approx(
        0.01 * record["sensor_readings"]["exact"]
    )
    _check_episode(record, "measure", "here")
    bad = copy.deepcopy(record)
    bad["sensor_readings"]["exact"] += 1
    with pytest.raises(ResultFileError, match="add up to measurements"):
        _check_episode(bad, "measure", "here")
    half = {k: v for k, v in record.items() if k != "sensor_price_paid"}
    with pytest.raises(ResultFileError, match="come together"):
        _check_episode(half, "measure", "here")
    old = {k: v for k, v in record.items() if not k.startswith("sensor_")}
    _check_episode(old, "measure", "here")  # older files stay readable


def test_no_sensor_fields_without_sensors() -> None:
    track = load_track("cartpole-paper")
    env = gym.make(track.env_id, **track.env_kwargs)
    truth = _play(env, NeverMeasure(env.observation_space, env.action_space), 0)
    record = episode_record(track, truth, "measure", (0, 0), (0, 0), 0.1)  # type: ignore[arg-type]
    assert not any(k.startswith("sensor_") for k in record)


def test_the_board_shows_readings_and_price_per_sensor() -> None:
    records = [
        {
            "sensor_readings": {"exact": 1, "blurry": 4},
            "sensor_price_paid": {"exact": 0.01, "blurry": 0.004},
        },
        {
            "sensor_readings": {"exact": 3, "blurry": 0},
            "sensor_price_paid": {"exact": 0.03, "blurry": 0.0},
        },
    ]
    assert list(sensor_usage(records)) == ["blurry", "exact"]  # by name without an order
    usage = sensor_usage(records, ["exact", "blurry"])  # the track's order
    assert list(usage) == ["exact", "blurry"]
    assert usage["exact"].readings == 2.0 and usage["blurry"].readings == 2.0
    assert usage["blurry"].price_paid == pytest.approx(0.002)
    lines = markdown_lines([("oracle", usage), ("old", {})], str)
    assert "| oracle | 2.00 | 0.020 | 2.00 | 0.002 |" in lines
    assert not any(line.startswith("| old") for line in lines)
    assert markdown_lines([("old", {})], str) == []
    page = html_table([("oracle", usage)], "sensors-x")
    assert "<td>0.020</td>" in page and "blurry: readings/ep" in page
    assert html_table([("old", sensor_usage([{"costed_return": 0.0}]))], "x") == ""


def test_a_track_optimum_may_name_its_horizon(tmp_path: Path) -> None:
    from leaderboard.tracks import TRACKS_DIR

    doc = json.loads((TRACKS_DIR / "frozenlake4x4-sensors.json").read_text())
    assert load_track("frozenlake4x4-sensors").optimum["horizon"] == 2
    doc["optimum"]["horizon"] = -1
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=r"optimum\.horizon"):
        load_track(str(path))
