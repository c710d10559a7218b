"""Hash seeded traces of many configurations, to prove a refactor changes nothing.

Each configuration (an id and its settings, a vector env, a multi-agent env) is reset
with fixed seeds and stepped with seeded actions; every observation, reward,
``terminated``/``truncated``, info (keys in order, values exactly) and the ground truth
are fed into one SHA-256 per configuration. The hashes go to a JSON file; ``--check``
compares a fresh run against a stored one and lists every configuration that differs.

The configurations: every cost model x reward mode x stale fill x interface on
CartPole, Acrobot, FrozenLake4x4 and LunarLander (``"noisy"`` on Box spaces only), the
dict / tuple / no-flag / flag / sticky variants, ``gym.make_vec`` (batched CartPole and
``"sync"`` Acrobot) and rock-paper-scissors (AEC and Parallel, both interfaces).

The sensor configurations (``sensor/...``, ``vec/.../sensors-...``, ``ma/.../sensors``):
three sensors (exact; noisy on some features; one feature with the reward hidden), one
noisy sensor of every feature and one exact sensor at a price, over every cost model x
reward mode, two stale fills and the variants, on the same tasks, the vector envs and
rock-paper-scissors.

Usage::

    python scripts/golden_traces.py --out runs/golden/base.json
    python scripts/golden_traces.py --check runs/golden/base.json
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import acnomdp_envs  # noqa: F401  (registers the ids)
from acnomdp_envs.rules.sensors import Confusion, Gaussian, Sensor
from acnomdp_envs.vector.wrapper import ground_truths

TASKS = ("CartPole", "Acrobot", "FrozenLake4x4", "LunarLander")
COST_MODELS = ("bonus", "penalty")
REWARD_MODES = ("withhold", "defer", "reveal")
STALES = ("last", "zeros", "random", "noisy")
INTERFACES = ("measure", "macro")
VARIANTS: dict[str, dict[str, Any]] = {
    "dict": {"obs_mode": "dict"},
    "tuple": {"action_encoding": "tuple"},
    "noflag": {"obs_flag": False},
    "flag": {"obs_flag": True},
    "sticky": {"sticky_actions": 0.1},
    "noisy-dict-sticky": {"stale": "noisy", "obs_mode": "dict", "sticky_actions": 0.2},
}
SENSOR_STALES = ("last", "random")
SENSOR_VARIANTS: dict[str, dict[str, Any]] = {
    "dict": {"obs_mode": "dict"},
    "tuple": {"action_encoding": "tuple"},
    "noflag": {"obs_flag": False},
    "flag": {"obs_flag": True},
    "sticky": {"sticky_actions": 0.1},
    "zeros-dict": {"stale": "zeros", "obs_mode": "dict"},
}
SEEDS = (3, 11)
STEPS = 60


def feed(h: Any, value: Any) -> None:
    """Feed ``value`` into the hash ``h`` exactly: types, dtypes, shapes and key order."""
    if isinstance(value, np.ndarray):
        h.update(f"nd{value.dtype.str}{value.shape}".encode())
        if value.dtype == object:
            for v in value.ravel():
                feed(h, v)
        else:
            h.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, np.generic):
        h.update(f"np{value.dtype.str}".encode())
        h.update(value.tobytes())
    elif isinstance(value, dict):
        h.update(b"{")
        for k, v in value.items():
            feed(h, k)
            feed(h, v)
        h.update(b"}")
    elif isinstance(value, (tuple, list)):
        h.update(b"(" if isinstance(value, tuple) else b"[")
        for v in value:
            feed(h, v)
        h.update(b")")
    elif isinstance(value, float):
        h.update(b"f" + value.hex().encode())
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        h.update(type(value).__name__.encode())
        feed(h, {f.name: getattr(value, f.name) for f in dataclasses.fields(value)})
    else:
        h.update(f"{type(value).__name__}:{value!r}".encode())


def single_trace(env_id: str, settings: dict[str, Any]) -> str:
    """The hash of a single env's seeded trace."""
    h = hashlib.sha256()
    env = gym.make(env_id, **settings)
    feed(h, (repr(env.observation_space), repr(env.action_space)))
    for seed in SEEDS:
        env.action_space.seed(seed)
        obs, info = env.reset(seed=seed)
        feed(h, (obs, info))
        for _ in range(STEPS):
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            feed(h, (obs, reward, terminated, truncated, info))
            if terminated or truncated:
                feed(h, env.ground_truth)
                obs, info = env.reset()
                feed(h, (obs, info))
        feed(h, env.ground_truth)
    env.close()
    return h.hexdigest()


def vector_trace(env_id: str, mode: str, settings: dict[str, Any]) -> str:
    """The hash of a vector env's seeded trace (ground truth per sub-env where exposed)."""
    h = hashlib.sha256()
    envs = gym.make_vec(env_id, num_envs=3, vectorization_mode=mode, **settings)
    feed(h, (repr(envs.single_observation_space), repr(envs.action_space)))
    envs.action_space.seed(5)
    obs, info = envs.reset(seed=5)
    feed(h, (obs, info))
    for _ in range(STEPS):
        feed(h, envs.step(envs.action_space.sample()))
    feed(h, ground_truths(envs))
    envs.close()
    return h.hexdigest()


def multiagent_trace(api: str, settings: dict[str, Any]) -> str:
    """The hash of a seeded rock-paper-scissors trace (AEC or Parallel)."""
    from acnomdp_envs.multiagent import rps_v0

    h = hashlib.sha256()
    env: Any = (rps_v0.env if api == "aec" else rps_v0.parallel_env)(cost=0.1, **settings)
    for seed in SEEDS:
        if api == "aec":
            env.reset(seed=seed)
            for agent in env.agent_iter(max_iter=40):
                obs, reward, terminated, truncated, info = env.last()
                feed(h, (agent, obs, reward, terminated, truncated, info))
                space = env.action_space(agent)
                space.seed(seed)
                env.step(None if terminated or truncated else space.sample())
        else:
            obs, info = env.reset(seed=seed)
            feed(h, (obs, info))
            for t in range(20):
                if not env.agents:
                    break
                actions = {}
                for a in env.agents:
                    space = env.action_space(a)
                    space.seed(seed + t)
                    actions[a] = space.sample()
                feed(h, env.step(actions))
        feed(h, env.ground_truth)
    env.close()
    return h.hexdigest()


def sensor_sets(task: str) -> dict[str, list[Sensor]]:
    """The sensor settings hashed on ``task``: three sensors, one noisy, one exact."""
    if task.startswith("FrozenLake"):
        blur = Confusion(0.7 * np.eye(16) + 0.3 * np.roll(np.eye(16), 1, axis=1))
        three = [
            Sensor("exact", 0.3),
            Sensor("blur", 0.1, blur),
            Sensor("hidden", 0.05, reveals_reward=False),
        ]
        return {"three": three, "one-noisy": [Sensor("blur", 0.2, blur)]}
    three = [
        Sensor("exact", 0.3),
        Sensor("noisy", 0.1, Gaussian(0.05), features=(0, 2)),
        Sensor("blind", 0.05, features=(1,), reveals_reward=False),
    ]
    return {
        "three": three,
        "one-noisy": [Sensor("noisy", 0.2, Gaussian(0.1))],
        "one-exact": [Sensor("exact", 0.7)],
    }


def sensor_configurations() -> Iterator[tuple[str, Callable[[], str]]]:
    """The configurations with ``sensors=``: single envs, vector envs, multi-agent."""
    for task in TASKS:
        env_id = f"ACNOMDP-{task}-v0"
        sets = sensor_sets(task)
        for interface in INTERFACES:
            for cost_model in COST_MODELS:
                for mode in REWARD_MODES:
                    for stale in SENSOR_STALES:
                        settings: dict[str, Any] = {
                            "interface": interface,
                            "cost_model": cost_model,
                            "reward_mode": mode,
                            "stale": stale,
                            "sensors": sets["three"],
                        }
                        if cost_model == "penalty":
                            settings["cost"] = 0.3
                        name = f"sensor/{task}/{interface}/{cost_model}/{mode}/{stale}"
                        yield name, lambda e=env_id, s=settings: single_trace(e, s)
            for variant, extra in SENSOR_VARIANTS.items():
                if extra.get("obs_flag") and task.startswith("FrozenLake"):
                    continue
                for set_name, sensors in sets.items():
                    settings = {"interface": interface, "sensors": sensors, **extra}
                    name = f"sensor/{task}/{interface}/{variant}/{set_name}"
                    yield name, lambda e=env_id, s=settings: single_trace(e, s)
    vec_sets = sensor_sets("CartPole")
    for interface in INTERFACES:
        for set_name in ("three", "one-noisy"):
            for extra_name, extra in (("plain", {}), ("defer-noisy", VECTOR_EXTRA)):
                settings = {"interface": interface, "sensors": vec_sets[set_name], **extra}
                yield (
                    f"vec/CartPole/batched/{interface}/sensors-{set_name}/{extra_name}",
                    lambda s=settings: vector_trace("ACNOMDP-CartPole-v0", "vector_entry_point", s),
                )
                yield (
                    f"vec/Acrobot/sync/{interface}/sensors-{set_name}/{extra_name}",
                    lambda s=settings: vector_trace("ACNOMDP-Acrobot-v0", "sync", s),
                )
        dict_settings = {"interface": interface, "sensors": vec_sets["three"], "obs_mode": "dict"}
        yield (
            f"vec/CartPole/batched/{interface}/sensors-three/dict",
            lambda s=dict_settings: vector_trace("ACNOMDP-CartPole-v0", "vector_entry_point", s),
        )
    blurry = Confusion(0.7 * np.eye(4) + 0.1 * (1 - np.eye(4)))
    ma_sensors = {"player_0": [Sensor("exact", 0.1), Sensor("blurry", 0.02, blurry)]}
    for api in ("aec", "parallel"):
        for interface in INTERFACES:
            for extra_name, extra in (("plain", {}), ("dict-defer", MA_EXTRA)):
                settings = {"interface": interface, "sensors": ma_sensors, **extra}
                yield (
                    f"ma/rps/{api}/{interface}/sensors/{extra_name}",
                    lambda a=api, s=settings: multiagent_trace(a, s),
                )


def configurations() -> Iterator[tuple[str, Callable[[], str]]]:
    """Every configuration's name and the function that hashes its trace."""
    yield from plain_configurations()
    yield from sensor_configurations()


def plain_configurations() -> Iterator[tuple[str, Callable[[], str]]]:
    """The configurations without sensors (the set of the first golden file)."""
    for task in TASKS:
        env_id = f"ACNOMDP-{task}-v0"
        for interface in INTERFACES:
            for cost_model in COST_MODELS:
                for mode in REWARD_MODES:
                    for stale in STALES:
                        if stale == "noisy" and task.startswith("FrozenLake"):
                            continue
                        settings: dict[str, Any] = {
                            "interface": interface,
                            "cost_model": cost_model,
                            "reward_mode": mode,
                            "stale": stale,
                        }
                        if cost_model == "penalty":
                            settings["cost"] = 0.3
                        name = f"{task}/{interface}/{cost_model}/{mode}/{stale}"
                        yield name, lambda e=env_id, s=settings: single_trace(e, s)
            for variant, extra in VARIANTS.items():
                if "noisy" in variant and task.startswith("FrozenLake"):
                    continue
                if extra.get("obs_flag") and task.startswith("FrozenLake"):
                    continue
                settings = {"interface": interface, **extra}
                name = f"{task}/{interface}/{variant}"
                yield name, lambda e=env_id, s=settings: single_trace(e, s)
    for interface in INTERFACES:
        for extra_name, extra in (("plain", {}), ("defer-noisy", VECTOR_EXTRA)):
            settings = {"interface": interface, **extra}
            yield (
                f"vec/CartPole/batched/{interface}/{extra_name}",
                lambda s=settings: vector_trace("ACNOMDP-CartPole-v0", "vector_entry_point", s),
            )
            yield (
                f"vec/Acrobot/sync/{interface}/{extra_name}",
                lambda s=settings: vector_trace("ACNOMDP-Acrobot-v0", "sync", s),
            )
    for api in ("aec", "parallel"):
        for interface in INTERFACES:
            for extra_name, extra in (("plain", {}), ("dict-defer", MA_EXTRA)):
                settings = {"interface": interface, **extra}
                yield (
                    f"ma/rps/{api}/{interface}/{extra_name}",
                    lambda a=api, s=settings: multiagent_trace(a, s),
                )


VECTOR_EXTRA: dict[str, Any] = {"reward_mode": "defer", "stale": "noisy", "sticky_actions": 0.1}
MA_EXTRA: dict[str, Any] = {"reward_mode": "defer", "stale": "random", "cost_model": "penalty"}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="write the hashes to this JSON file")
    parser.add_argument("--check", type=Path, help="compare with the hashes in this file")
    parser.add_argument("--only", default="", help="only configurations whose name has this")
    parser.add_argument(
        "--plain", action="store_true", help="only the configurations without sensors"
    )
    args = parser.parse_args(argv)
    hashes = {}
    for name, trace in plain_configurations() if args.plain else configurations():
        if args.only in name:
            hashes[name] = trace()
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(hashes, indent=1) + "\n")
    print(f"{len(hashes)} configurations hashed")
    if args.check:
        stored = json.loads(args.check.read_text())
        differ = [n for n in hashes if stored.get(n) != hashes[n]]
        for n in differ:
            print(f"DIFFERS: {n}")
        print(f"{len(hashes) - len(differ)}/{len(hashes)} identical")
        return 1 if differ else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
