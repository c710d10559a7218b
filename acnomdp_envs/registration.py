"""The ``ACNOMDP-<Name>-v0`` registry and its entry point."""

from __future__ import annotations

from typing import Any, Unpack

import gymnasium as gym

from acnomdp_envs.config import INTERFACES, ACNOMDPSettings, check_choice
from acnomdp_envs.defaults import TASKS, TaskDefaults, resolve_task
from acnomdp_envs.tabular.tasks import TABULAR_TASKS, register_base_envs
from acnomdp_envs.wrappers import ACNOMDPWrapper, MacroWrapper, MeasureWrapper

# The tabular tasks (acnomdp_envs.tabular) are registered like every other task.
TASKS.update({t.name: t for t in TABULAR_TASKS})

ENTRY_POINT = "acnomdp_envs.registration:make_acnomdp"
#: The batched implementation ``gym.make_vec`` uses by default where one exists.
VECTOR_ENTRY_POINT = "acnomdp_envs.vector.entry:make_acnomdp_vector"


def make_acnomdp(
    task: str,
    interface: str = "measure",
    cost: float | None = None,
    render_mode: str | None = None,
    base_kwargs: dict[str, Any] | None = None,
    **settings: Unpack[ACNOMDPSettings],
) -> ACNOMDPWrapper:
    """Build a registered AC-NOMDP: the base env of ``task`` under the chosen interface.

    This is the entry point behind every ``ACNOMDP-<Name>-v0`` id; call it through
    ``gym.make``. The base env is made with Gymnasium's own registry and used
    unwrapped: the AC-NOMDP wrapper applies the task's time limit in env steps.

    Args:
        task: The task name (``"CartPole"``, ``"Pong"``, ...).
        interface: ``"measure"`` (:class:`MeasureWrapper`) or ``"macro"``
            (:class:`MacroWrapper`).
        cost: The measurement cost; ``None`` takes the task's default.
        render_mode: Passed to the base env.
        base_kwargs: Overrides of the base env's keyword arguments (its protocol).
        **settings: Every other :class:`~acnomdp_envs.config.ACNOMDPConfig` field.

    Example:
        >>> import gymnasium as gym
        >>> import acnomdp_envs
        >>> env = gym.make("ACNOMDP-CartPole-v0", interface="macro", max_repeat=3)
        >>> env.action_space, env.spec.kwargs["interface"]
        (Discrete(6), 'macro')
    """
    check_choice("interface", interface, INTERFACES)
    defaults, cost, resolved = resolve_task(task, cost, settings)
    kwargs = {**defaults.base_kwargs, **(base_kwargs or {})}
    base = gym.make(
        defaults.base_id, render_mode=render_mode, disable_env_checker=True, **kwargs
    ).unwrapped
    wrapper_cls = MeasureWrapper if interface == "measure" else MacroWrapper
    env = wrapper_cls(base, cost, **resolved)
    env._registered_spec = True
    return env


def has_batched_implementation(task: TaskDefaults) -> bool:
    """Whether ``task`` has a batched ``vector_entry_point`` (CartPole and every ALE game)."""
    return task.name == "CartPole" or task.extra == "atari"


def register_envs() -> None:
    """Register every ``ACNOMDP-<Name>-v0`` id (idempotent; done on import)."""
    register_base_envs()
    for task in TASKS.values():
        if task.env_id in gym.registry:
            continue
        gym.register(
            id=task.env_id,
            entry_point=ENTRY_POINT,
            vector_entry_point=VECTOR_ENTRY_POINT if has_batched_implementation(task) else None,
            kwargs={"task": task.name, "interface": "measure", "cost": task.cost, **task.settings},
            # The AC-NOMDP wrapper validates every action (with a clear error) and
            # enforces reset-before-step itself, and check_env runs on every id in the
            # test suite: Gymnasium's passive checker and order enforcer would only add
            # two layers to every step (~0.3 us, 5% of a CartPole step).
            # gym.make(..., disable_env_checker=False) still turns the checker on.
            disable_env_checker=True,
            order_enforce=False,
        )
