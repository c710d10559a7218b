"""Shared test utilities: the registered ids, the settings' values, one equality helper,
the loader of ``scripts/`` modules, and the row-by-row comparison of a vector env with
single envs (:func:`compare_with_singles`, used by the vector and the sensor tests).

Modelled on Minigrid's ``tests/utils.py``: the ids come from the Gymnasium registry
(what a user can ``gym.make``), the settings' allowed values from the package's own
types, so a test file never redeclares them; the property tests share one set of
Hypothesis settings.

Example:
    >>> "ACNOMDP-CartPole-v0" in ALL_IDS, INTERFACES
    (True, ('measure', 'macro'))
    >>> assert_same({"obs": np.zeros(2), "n": (1, 2)}, {"obs": np.zeros(2), "n": (1, 2)})
"""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
from pathlib import Path
from types import ModuleType
from typing import Any, get_args

import gymnasium as gym
import numpy as np
from hypothesis import HealthCheck, settings

import acnomdp_envs  # noqa: F401  (registers the ids)
from acnomdp_envs import rules
from acnomdp_envs.config import Interface
from acnomdp_envs.defaults import TASKS, TaskDefaults
from acnomdp_envs.vector.wrapper import ground_truths

#: Every registered single-agent AC-NOMDP id.
ALL_IDS: list[str] = sorted(i for i in gym.registry if i.startswith("ACNOMDP-"))
#: The settings' allowed values: the interfaces' ``Literal`` type and the rules'
#: registries (a rule added to a registry is tested without an edit here).
INTERFACES: tuple[str, ...] = get_args(Interface)
COST_MODELS: tuple[str, ...] = tuple(rules.COST_MODELS)
REWARD_MODES: tuple[str, ...] = tuple(rules.REWARD_MODES)
STALE_FILLS: tuple[str, ...] = tuple(rules.STALE_FILLS)


def load_script(name: str) -> ModuleType:
    """The module ``scripts/<name>.py`` (scripts are not a package), freshly executed."""
    path = Path(__file__).resolve().parents[1] / "scripts" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses and pickle look their module up there
    spec.loader.exec_module(module)
    return module


def property_settings(max_examples: int) -> settings:
    """Hypothesis settings reproducible in CI: derandomized, no example database, no
    per-example deadline, ``max_examples`` examples.

    Example:
        >>> property_settings(40).max_examples
        40
    """
    return settings(
        max_examples=max_examples,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=[HealthCheck.too_slow],
    )


def task_of(env_id: str) -> TaskDefaults:
    """The task behind a registered id (its registry kwargs name it).

    Example:
        >>> task_of("ACNOMDP-CartPole-v0").base_id
        'CartPole-v1'
    """
    return TASKS[gym.spec(env_id).kwargs["task"]]


#: The ids over the classic-control and Box2D tasks (not the ALE games).
CLASSIC_IDS: list[str] = [i for i in ALL_IDS if task_of(i).extra != "atari"]


def assert_same(
    a: Any, b: Any, path: str = "", *, same_types: bool = False, equal_nan: bool = False
) -> None:
    """Assert that ``a`` and ``b`` are the same observation, info, trace or batch.

    Dicts need the same keys, lists and tuples the same length, dataclasses the same
    fields, compared recursively; every other value is compared as a numpy array: the
    same shape, the same dtype and equal elements. ``same_types`` also asks every leaf
    to be of the same Python type (``float`` is not ``np.float64``); ``equal_nan``
    counts NaN as equal to NaN. ``path`` names the first difference in the message.

    Example:
        >>> assert_same([1.0, np.float32(2)], (1.0, np.float32(2)))
        >>> assert_same({"r": 1.0}, {"r": np.float32(1.0)})  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        AssertionError: ('.r', (), (), dtype('float64'), dtype('float32'))...
    """
    flags = {"same_types": same_types, "equal_nan": equal_nan}
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), (path, set(a) ^ set(b))
        for key in a:
            assert_same(a[key], b[key], f"{path}.{key}", **flags)
    elif isinstance(a, (tuple, list)) and not isinstance(b, np.ndarray):
        assert isinstance(b, (tuple, list)) and len(a) == len(b), (path, len(a), b)
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{path}[{i}]", **flags)
    elif dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), (path, type(a), type(b))
        for f in dataclasses.fields(a):
            assert_same(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}", **flags)
    else:
        if same_types:
            assert type(a) is type(b), (path, type(a), type(b))
        x, y = np.asarray(a), np.asarray(b)
        assert x.shape == y.shape and x.dtype == y.dtype, (path, x.shape, y.shape, x.dtype, y.dtype)
        assert np.array_equal(x, y, equal_nan=equal_nan and x.dtype.kind in "fc"), path


def two_sensors(env_id: str) -> list[Any]:
    """A two-sensor setting that fits ``env_id``: an exact sensor at the id's cost and a
    cheap noisy one (a quarter of it) that reveals part of the observation.

    Vectors: Gaussian noise (5% of each finite range) on the even features; one-hot
    tabular states: a confusion matrix that mixes each state with the next; images:
    Gaussian noise on the whole frame.

    Example:
        >>> [s.name for s in two_sensors("ACNOMDP-CartPole-v0")]
        ['exact', 'cheap']
    """
    from acnomdp_envs.rules.sensors import Confusion, Gaussian, Sensor
    from acnomdp_envs.tabular.tasks import TabularTask

    env = gym.make(env_id)
    space = env.unwrapped.observation_space
    cost = float(env.get_wrapper_attr("config").cost)
    env.close()
    exact = Sensor("exact", cost)
    if isinstance(task_of(env_id), TabularTask):
        n = int(space.shape[0])
        matrix = 0.8 * np.eye(n) + 0.2 * np.roll(np.eye(n), 1, axis=1)
        return [exact, Sensor("cheap", cost / 4, Confusion(matrix))]
    if len(space.shape) > 1:  # an image: one feature
        return [exact, Sensor("cheap", cost / 4, Gaussian(8.0))]
    span = np.where(np.isfinite(space.high - space.low), space.high - space.low, 2.0)
    std = tuple(float(0.05 * s) for s in span)
    even = tuple(range(0, space.shape[0], 2))
    return [exact, Sensor("cheap", cost / 4, Gaussian(std), features=even)]


# ---------------------------------------------------------------- vector vs single envs
def row_of(batch: Any, i: int) -> Any:
    """Sub-env ``i``'s part of a batch (a dict, a tuple of batches or an array)."""
    if isinstance(batch, dict):
        return {k: row_of(v, i) for k, v in batch.items()}
    if isinstance(batch, tuple):
        return tuple(row_of(v, i) for v in batch)
    return batch[i]


def check_info_row(vinfo: dict[str, Any], i: int, single: dict[str, Any], k_max: int) -> None:
    """Row ``i`` of a vector info is the single env's info (present keys, values)."""
    shown = {k for k in vinfo if not k.startswith("_") and vinfo[f"_{k}"][i]}
    assert shown == set(single), shown ^ set(single)
    for key, value in single.items():
        if key == "base_info":
            got = vinfo[key]
            base = {
                k: got[k][i]
                for k in got
                if not k.startswith("_") and k != "env_id" and got[f"_{k}"][i]
            }
            assert base.keys() == value.keys()
            for k in base:
                assert np.array_equal(base[k], value[k]), (key, k)
            continue
        got = vinfo[key][i]
        if key == "step_rewards":
            assert tuple(got[: len(value)]) == value and not got[len(value) : k_max].any()
        else:
            assert got == value, (key, got, value)


def compare_with_singles(
    envs: Any, singles: list[gym.Env[Any, Any]], seed: int, steps: int, k_max: int
) -> int:
    """Drive ``envs`` and ``singles`` (NEXT_STEP autoreset by hand) and compare all rows:
    observations, rewards, flags, infos and ground truth, step for step.

    Returns how many autoresets happened (the tests want some).
    """
    n = envs.num_envs
    obs, info = envs.reset(seed=seed)
    outs = [s.reset(seed=seed + i) for i, s in enumerate(singles)]
    for i, (o, inf) in enumerate(outs):
        assert_same(row_of(obs, i), o, f"reset obs {i}")
        check_info_row(info, i, inf, k_max)
    envs.action_space.seed(seed)
    ended = [False] * n
    resets = 0
    for t in range(steps):
        actions = envs.action_space.sample()
        obs, reward, terminated, truncated, info = envs.step(actions)
        assert reward.dtype == np.float64 and terminated.dtype == np.bool_
        truths = ground_truths(envs)
        for i, single in enumerate(singles):
            if ended[i]:
                o, inf = single.reset()
                r, te, tr = 0.0, False, False
                resets += 1
            else:
                o, r, te, tr, inf = single.step(row_of(actions, i))
            assert_same(row_of(obs, i), o, f"obs t={t} i={i}")
            assert (reward[i], terminated[i], truncated[i]) == (r, te, tr), (t, i)
            check_info_row(info, i, inf, k_max)
            assert truths[i] == single.get_wrapper_attr("ground_truth"), (t, i)
            ended[i] = te or tr
    return resets
