"""The ``ACNOMDP-<Name>-v0`` registry and its entry point."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym

from acnomdp_envs.config import INTERFACES, ACNOMDPSettings, Unpack, check_choice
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
    env = build_acnomdp(
        task, interface, cost, render_mode=render_mode, base_kwargs=base_kwargs, **settings
    )
    env._registered_spec = True
    return env


def build_acnomdp(
    task: str,
    interface: str = "measure",
    cost: float | None = None,
    *,
    render_mode: str | None = None,
    base_kwargs: dict[str, Any] | None = None,
    wrap_base: Callable[[gym.Env[Any, Any]], gym.Env[Any, Any]] | None = None,
    **settings: Unpack[ACNOMDPSettings],
) -> ACNOMDPWrapper:
    """Build what :func:`make_acnomdp` builds, with an optional layer under the wrapper.

    For tools that must see or record what the agent cannot (a reference that reads
    the true state, a trace of the emulator's RAM): ``wrap_base`` receives the
    unwrapped base env, configured exactly as ``gym.make`` configures it, and returns
    the env the AC-NOMDP wrapper is put over. The result is not a registered env (its
    ``spec`` is the base id's with the layer's and the wrapper's entries, not an
    ``ACNOMDP-*`` id: a callable cannot go into a spec); agents are evaluated on
    ``gym.make``'s env only.

    Args:
        task: The task name (``"CartPole"``, ``"Pong"``, ...).
        interface: ``"measure"`` or ``"macro"``.
        cost: The measurement cost; ``None`` takes the task's default.
        render_mode: Passed to the base env.
        base_kwargs: Overrides of the base env's keyword arguments.
        wrap_base: Called once with the unwrapped base env; its return value is wrapped.
        **settings: Every other :class:`~acnomdp_envs.config.ACNOMDPConfig` field.

    Example:
        >>> import gymnasium as gym
        >>> from acnomdp_envs import build_acnomdp
        >>> seen = []
        >>> env = build_acnomdp("CartPole", wrap_base=lambda base: seen.append(base) or base)
        >>> type(seen[0]).__name__, env.unwrapped is seen[0], env.spec.id
        ('CartPoleEnv', True, 'CartPole-v1')
    """
    check_choice("interface", interface, INTERFACES)
    if wrap_base is not None and not callable(wrap_base):
        raise TypeError(f"wrap_base must be a callable taking the base env, got {wrap_base!r}")
    defaults, cost, resolved = resolve_task(task, cost, settings)
    kwargs = {**defaults.base_kwargs, **(base_kwargs or {})}
    base: gym.Env[Any, Any] = gym.make(
        defaults.base_id, render_mode=render_mode, disable_env_checker=True, **kwargs
    ).unwrapped
    if wrap_base is not None:
        layered = wrap_base(base)
        if not isinstance(layered, gym.Env):
            base.close()
            raise TypeError(f"wrap_base must return a gymnasium.Env, got {type(layered).__name__}")
        base = layered
    wrapper_cls = MeasureWrapper if interface == "measure" else MacroWrapper
    return wrapper_cls(base, cost, **resolved)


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
