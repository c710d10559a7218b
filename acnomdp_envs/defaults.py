"""The registered tasks and their defaults: base env, protocol, cost and time limit.

Costs come from the paper where it gives one (CartPole 1.1, Acrobot -0.85, LunarLander
0.1, Pong 0.001). Every other task's default cost is derived by the paper's heuristic,
the mean per-step extrinsic reward of random rollouts under the same protocol;
``scripts/derive_costs.py`` recomputes ``derived_costs.json`` and prints the table.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from typing import Any, Literal

import gymnasium as gym

from acnomdp_envs._atari_games import ATARI_GAMES
from acnomdp_envs.config import SETTING_DEFAULTS

Extra = Literal["box2d", "atari"]

#: The ALE v5 protocol, written out so it cannot drift with ale-py's defaults.
ATARI_V5_PROTOCOL: dict[str, Any] = {
    "obs_type": "rgb",
    "frameskip": 4,
    "repeat_action_probability": 0.25,
    "full_action_space": False,
    "max_num_frames_per_episode": 108_000,
}


@dataclass(frozen=True)
class TaskDefaults:
    """One registered task.

    Attributes:
        name: The ``<Name>`` of ``ACNOMDP-<Name>-v0``.
        base_id: The Gymnasium id of the base env.
        base_kwargs: Keyword arguments of the base env (its protocol), explicit.
        time_limit: Truncation in env steps (``None``: the base env's own ending).
        cost: The default measurement cost ``c`` (``cost_model="bonus"``).
        cost_source: ``"paper"`` or ``"derived"`` (random-rollout heuristic).
        extra: The optional dependency group the base env needs, if any.
    """

    name: str
    base_id: str
    time_limit: int | None
    cost: float | None = None
    cost_source: Literal["paper", "derived"] = "derived"
    base_kwargs: dict[str, Any] = field(default_factory=dict)
    extra: Extra | None = None

    @property
    def env_id(self) -> str:
        """The registered id, ``ACNOMDP-<Name>-v0``."""
        return f"ACNOMDP-{self.name}-v0"

    @property
    def settings(self) -> dict[str, Any]:
        """The id's default settings: the config's defaults, overridden by the task's own
        (its ``time_limit``; a tabular task's ``cost_model`` and ``reward_mode``).

        Example:
            >>> TASKS["CartPole"].settings["time_limit"], TASKS["CartPole"].settings["stale"]
            (200, 'last')
        """
        return {name: getattr(self, name, value) for name, value in SETTING_DEFAULTS.items()}


def _load_derived_costs() -> dict[str, dict[str, Any]]:
    path = resources.files("acnomdp_envs").joinpath("derived_costs.json")
    if not path.is_file():
        return {}
    table: dict[str, dict[str, Any]] = json.loads(path.read_text())["tasks"]
    return table


CLASSIC_TASKS: tuple[TaskDefaults, ...] = (
    TaskDefaults("CartPole", "CartPole-v1", 200, 1.1, "paper"),
    TaskDefaults("Acrobot", "Acrobot-v1", 200, -0.85, "paper"),
    TaskDefaults("MountainCar", "MountainCar-v0", 200),
    TaskDefaults("Pendulum", "Pendulum-v1", 200),
    TaskDefaults("LunarLander", "LunarLander-v3", 400, 0.1, "paper", extra="box2d"),
)

ATARI_TASKS: tuple[TaskDefaults, ...] = tuple(
    TaskDefaults(
        name,
        f"ALE/{name}-v5",
        None,
        0.001 if name == "Pong" else None,
        "paper" if name == "Pong" else "derived",
        {"game": game, **ATARI_V5_PROTOCOL},
        extra="atari",
    )
    for name, game in ATARI_GAMES.items()
)


def _with_derived_costs(tasks: tuple[TaskDefaults, ...]) -> tuple[TaskDefaults, ...]:
    """Fill in derived costs (a task missing from the table keeps ``cost=None``)."""
    derived = _load_derived_costs()
    return tuple(
        TaskDefaults(**{**t.__dict__, "cost": derived[t.name]["cost"]})
        if t.cost is None and t.name in derived
        else t
        for t in tasks
    )


#: Every registered task, by name, with its default cost filled in.
TASKS: dict[str, TaskDefaults] = {
    t.name: t for t in _with_derived_costs(CLASSIC_TASKS + ATARI_TASKS)
}


_INSTALL_HINT = {
    "atari": ("ale_py", "pip install 'acnomdp-envs[atari]'"),
    "box2d": ("Box2D", "pip install 'acnomdp-envs[box2d]'"),
}


def require_extra(task: TaskDefaults) -> None:
    """Import the optional dependency ``task`` needs, or raise with the install hint.

    Registers the ALE ids with Gymnasium for Atari tasks.

    Example:
        >>> require_extra(TASKS["CartPole"])  # no extra needed
    """
    if task.extra is None:
        return
    module, hint = _INSTALL_HINT[task.extra]
    try:
        imported = __import__(module)
    except ImportError as e:
        raise gym.error.DependencyNotInstalled(
            f"{task.env_id} needs the '{task.extra}' extra ({module} is not installed): {hint}"
        ) from e
    if task.extra == "atari":
        gym.register_envs(imported)


def resolve_cost(env_id: str, cost: float | None, default: float | None) -> float:
    """``cost``, or the task's ``default`` where it is ``None`` (every factory's rule).

    Example:
        >>> resolve_cost("ACNOMDP-X-v0", None, 0.5), resolve_cost("ACNOMDP-X-v0", 2.0, 0.5)
        (0.5, 2.0)
    """
    if cost is not None:
        return cost
    if default is None:
        raise ValueError(f"{env_id} has no default cost (none derived); pass cost=...")
    return default


def resolve_task(
    task: str, cost: float | None, settings: Mapping[str, Any]
) -> tuple[TaskDefaults, float, dict[str, Any]]:
    """A registered task's defaults applied to a factory's arguments (the one place).

    Checks the name and the extra the task needs, takes the task's default cost where
    ``cost`` is ``None`` and its default settings (:attr:`TaskDefaults.settings`) for
    every setting not given. ``make_acnomdp`` and ``make_acnomdp_vector`` both call it.

    Example:
        >>> task, cost, settings = resolve_task("CartPole", None, {"reward_mode": "defer"})
        >>> cost, settings["reward_mode"], settings["time_limit"]
        (1.1, 'defer', 200)
    """
    if task not in TASKS:
        raise ValueError(f"task must be one of {sorted(TASKS)}; got {task!r}")
    defaults = TASKS[task]
    require_extra(defaults)
    return (
        defaults,
        resolve_cost(defaults.env_id, cost, defaults.cost),
        {
            **defaults.settings,
            **settings,
        },
    )
