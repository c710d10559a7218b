"""Every registered ACNOMDP-* id, both interfaces: checker, determinism, pickle, spec, render.

Modelled on Minigrid's tests/test_envs.py. The full check runs on the classic-control
ids, Pong and Breakout; every other ALE game gets a make/reset/step smoke test here and
the full check under ``pytest -m slow``.
"""

from __future__ import annotations

import pickle
import re
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import EnvSpec
from gymnasium.utils.env_checker import check_env

import acnomdp_envs
from acnomdp_envs.defaults import TASKS
from tests.utils import ALL_IDS, CLASSIC_IDS, INTERFACES, assert_same, task_of, two_sensors

FULL_CHECK_IDS = [*CLASSIC_IDS, "ACNOMDP-Pong-v0", "ACNOMDP-Breakout-v0"]
OTHER_ATARI_IDS = [i for i in ALL_IDS if i not in FULL_CHECK_IDS]


def _normalise(message: str) -> str:
    """A checker warning without the env repr, so raw and wrapped warnings compare."""
    return re.sub(r"\(<.*?>\)", "(<env>)", message).split("(<env>)")[0]


def _checker_warnings(env: gym.Env[Any, Any]) -> set[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_close_check=False)
    return {
        _normalise(str(w.message))
        for w in caught
        if not issubclass(w.category, DeprecationWarning)  # SWIG import noise of Box2D
    }


def _rollout(env: gym.Env[Any, Any], seed: int, steps: int) -> list[Any]:
    env.action_space.seed(seed)
    out: list[Any] = [env.reset(seed=seed)]
    for _ in range(steps):
        step = env.step(env.action_space.sample())
        out.append(step)
        if step[2] or step[3]:
            out.append(env.reset())
    return out


@pytest.mark.parametrize("interface", INTERFACES)
@pytest.mark.parametrize("env_id", FULL_CHECK_IDS)
def test_check_env_warns_no_more_than_the_raw_env(env_id: str, interface: str) -> None:
    """check_env passes and adds no warning the raw base env does not get itself."""
    env = gym.make(env_id, interface=interface)
    wrapped = _checker_warnings(env)
    raw = _checker_warnings(gym.make(task_of(env_id).base_id))
    assert wrapped <= raw, wrapped - raw
    env.close()


@pytest.mark.parametrize("interface", INTERFACES)
@pytest.mark.parametrize("env_id", FULL_CHECK_IDS)
def test_seeded_rollouts_are_identical(env_id: str, interface: str) -> None:
    """Two envs reset with one seed and fed one action sequence return identical data."""
    a = gym.make(env_id, interface=interface, stale="random")
    b = gym.make(env_id, interface=interface, stale="random")
    assert_same(_rollout(a, 3, 60), _rollout(b, 3, 60))


@pytest.mark.parametrize("interface", INTERFACES)
@pytest.mark.parametrize("env_id", FULL_CHECK_IDS)
def test_build_acnomdp_is_gym_make_with_a_layer_under_the_wrapper(
    env_id: str, interface: str
) -> None:
    """``build_acnomdp`` (with a pass-through layer) plays exactly like ``gym.make``'s env.

    The layer sees every base step the wrapper takes, and nothing else changes: the
    tools that record or peek under the wrapper (scripts/) depend on it.
    """
    task = task_of(env_id).name
    base_steps: list[int] = []

    def counting(base: gym.Env[Any, Any]) -> gym.Env[Any, Any]:
        step = base.step

        def counted(action: Any) -> Any:
            base_steps.append(1)
            return step(action)

        base.step = counted  # type: ignore[method-assign]
        return base

    kwargs = {"interface": interface, "stale": "random", "cost": 0.125}
    built = acnomdp_envs.build_acnomdp(task, wrap_base=counting, **kwargs)
    made = gym.make(env_id, **kwargs)
    assert_same(_rollout(built, 5, 60), _rollout(made, 5, 60))
    assert built.get_wrapper_attr("config") == made.get_wrapper_attr("config")
    # the layer saw exactly the env steps the wrapper accounted for, episode by episode
    # (counted inside the wrapper's step only: LunarLander's own reset calls its step)
    accounted = seen = 0
    built.reset(seed=6)
    for _ in range(60):
        before = len(base_steps)
        *_, terminated, truncated, _ = built.step(built.action_space.sample())
        seen += len(base_steps) - before
        if terminated or truncated:
            accounted += built.get_wrapper_attr("ground_truth").env_steps
            built.reset()
    accounted += built.get_wrapper_attr("ground_truth").env_steps
    assert seen == accounted >= 60


def test_build_acnomdp_refuses_a_bad_wrap_base() -> None:
    """``wrap_base`` must be a callable returning an env; the error names the parameter."""
    with pytest.raises(TypeError, match="wrap_base must be a callable"):
        acnomdp_envs.build_acnomdp("CartPole", wrap_base=3)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match=r"wrap_base must return a gymnasium\.Env, got NoneType"):
        acnomdp_envs.build_acnomdp("CartPole", wrap_base=lambda base: None)  # type: ignore[arg-type,return-value]
    with pytest.raises(ValueError, match="interface"):
        acnomdp_envs.build_acnomdp("CartPole", interface="peek")


@pytest.mark.parametrize("interface", INTERFACES)
@pytest.mark.parametrize("env_id", FULL_CHECK_IDS)
def test_pickle_round_trip(env_id: str, interface: str) -> None:
    """The env pickles; the copy resets and steps exactly like the original."""
    env = gym.make(env_id, interface=interface)
    env.reset(seed=1)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.action_space == env.action_space
    assert clone.observation_space == env.observation_space
    assert_same(_rollout(clone, 5, 30), _rollout(env, 5, 30))


@pytest.mark.parametrize("interface", INTERFACES)
@pytest.mark.parametrize("env_id", FULL_CHECK_IDS)
def test_two_sensors_check_replay_and_pickle(env_id: str, interface: str) -> None:
    """With two sensors (exact; cheap, noisy, part of the observation): check_env adds no
    warning the raw env does not get, seeded rollouts repeat, a pickled copy replays."""
    sensors = two_sensors(env_id)
    env = gym.make(env_id, interface=interface, sensors=sensors, stale="random")
    wrapped = _checker_warnings(env)
    raw = _checker_warnings(gym.make(task_of(env_id).base_id))
    assert wrapped <= raw, wrapped - raw
    again = gym.make(env_id, interface=interface, sensors=sensors, stale="random")
    assert_same(_rollout(env, 3, 40), _rollout(again, 3, 40))
    env.reset(seed=1)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.action_space == env.action_space
    assert_same(_rollout(clone, 5, 30), _rollout(env, 5, 30))


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_spec_json_round_trip_and_overrides(env_id: str) -> None:
    """Specs survive JSON; gym.make overrides are recorded in spec.kwargs and reapplied."""
    spec = gym.spec(env_id)
    assert EnvSpec.from_json(spec.to_json()) == spec
    assert spec.max_episode_steps is None, "time limits are the wrapper's, in env steps"
    if env_id in OTHER_ATARI_IDS:
        return  # making every ALE game is the smoke test's job
    env = gym.make(env_id, cost=0.25, reward_mode="defer", interface="macro")
    assert env.spec is not None
    assert env.spec.kwargs["cost"] == 0.25
    assert env.spec.kwargs["reward_mode"] == "defer"
    remade = gym.make(EnvSpec.from_json(env.spec.to_json()))
    inner = remade.unwrapped  # the base env; the AC-NOMDP wrapper sits above it
    assert remade.get_wrapper_attr("config") == env.get_wrapper_attr("config")
    assert remade.action_space == env.action_space
    assert inner is not None


@pytest.mark.parametrize("env_id", FULL_CHECK_IDS)
def test_render_while_unmeasured_shows_the_last_measured_frame(env_id: str) -> None:
    """rgb_array render: fresh after a measurement, frozen while unmeasured."""
    env = gym.make(env_id, render_mode="rgb_array")
    codec = env.get_wrapper_attr("_codec")
    env.reset(seed=0)
    control = env.unwrapped.action_space.sample()
    env.step(codec.encode(control, True))
    measured_frame = env.render()
    assert isinstance(measured_frame, np.ndarray) and measured_frame.ndim == 3
    for _ in range(3):
        _, _, term, trunc, _ = env.step(codec.encode(control, False))
        if term or trunc:
            break
        frame = env.render()
        assert np.array_equal(frame, measured_frame)
        assert frame is not measured_frame
    env.close()


@pytest.mark.parametrize("interface", INTERFACES)
@pytest.mark.parametrize("env_id", OTHER_ATARI_IDS)
def test_every_ale_game_makes_resets_and_steps(env_id: str, interface: str) -> None:
    """Every ALE game ale-py ships is registered and runs under both interfaces."""
    env = gym.make(env_id, interface=interface)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    env.action_space.seed(0)
    for _ in range(5):
        obs, reward, term, trunc, _ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        assert isinstance(reward, float)
        if term or trunc:
            break
    env.close()


@pytest.mark.slow
@pytest.mark.parametrize("interface", INTERFACES)
@pytest.mark.parametrize("env_id", OTHER_ATARI_IDS)
def test_check_env_every_ale_game(env_id: str, interface: str) -> None:
    """The full checker on every other ALE game (``pytest -m slow``)."""
    env = gym.make(env_id, interface=interface)
    assert _checker_warnings(env) <= _checker_warnings(gym.make(task_of(env_id).base_id))


def test_registry_covers_the_paper_tasks_and_every_ale_game() -> None:
    """The paper's tasks carry the paper's defaults; every ALE game has an id."""
    expected = {
        "CartPole": (1.1, 200),
        "Acrobot": (-0.85, 200),
        "LunarLander": (0.1, 400),
        "Pong": (0.001, None),
    }
    for name, (cost, limit) in expected.items():
        kwargs = gym.spec(f"ACNOMDP-{name}-v0").kwargs
        assert (kwargs["cost"], kwargs["time_limit"]) == (cost, limit)
    pong = TASKS["Pong"].base_kwargs
    assert pong["frameskip"] == 4 and pong["repeat_action_probability"] == 0.25
    assert pong["full_action_space"] is False
    assert len(OTHER_ATARI_IDS) + 2 == len(acnomdp_envs._atari_games.ATARI_GAMES)
    assert all(t.cost is not None for t in TASKS.values()), "run scripts/derive_costs.py"
    for key in ("interface", "max_repeat", "cost_model", "reward_mode", "stale", "obs_flag"):
        assert all(key in gym.spec(i).kwargs for i in ALL_IDS)


def test_missing_atari_extra_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without ale-py, making an Atari id says which extra to install."""
    import sys

    monkeypatch.setitem(sys.modules, "ale_py", None)  # makes `import ale_py` fail
    with pytest.raises(gym.error.DependencyNotInstalled, match=r"acnomdp-envs\[atari\]"):
        gym.make("ACNOMDP-Pong-v0")
