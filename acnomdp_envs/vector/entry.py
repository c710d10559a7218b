"""The ``vector_entry_point`` of the registered ids that have a batched implementation.

``gym.make_vec("ACNOMDP-<Name>-v0", num_envs=N, vectorization_mode="vector_entry_point")``
(the default mode for these ids) calls :func:`make_acnomdp_vector` with the id's kwargs:
CartPole over :class:`~acnomdp_envs.vector.CartPoleBatchVectorEnv`; every ALE game in
ale-py's 84x84 grayscale frame-stack protocol, over one ``AtariVectorEnv(num_envs=N)``
for the measure interface (every sub-env steps on every call, so ale-py's own thread
pool is the fastest base) and over :class:`~acnomdp_envs.vector.AtariBatchVectorEnv`
lanes, which can wait, for the macro interface or a time limit; all under
:class:`~acnomdp_envs.vector.ACNOMDPVectorWrapper` (with ``sensors=``:
:class:`~acnomdp_envs.vector.SensorVectorWrapper`). Lane ``i`` plays exactly like sub-env
``i`` of ``AtariVectorEnv``, so both give the same trajectories. The time limit is the
layer's, in env steps, as for the single env.
"""

from __future__ import annotations

from typing import Any

from gymnasium.vector import VectorEnv

from acnomdp_envs.config import INTERFACES, ACNOMDPSettings, Unpack, check_choice
from acnomdp_envs.defaults import TASKS, resolve_task
from acnomdp_envs.registration import has_batched_implementation
from acnomdp_envs.vector.sensor_wrapper import vector_layer
from acnomdp_envs.vector.wrapper import ACNOMDPVectorWrapper


def make_acnomdp_vector(
    task: str,
    num_envs: int = 1,
    interface: str = "measure",
    cost: float | None = None,
    render_mode: str | None = None,
    base_kwargs: dict[str, Any] | None = None,
    **settings: Unpack[ACNOMDPSettings],
) -> ACNOMDPVectorWrapper:
    """Build the batched AC-NOMDP vector env of ``task`` (call it through ``make_vec``).

    Args:
        task: The task name (``"CartPole"``, ``"Pong"``, ...).
        num_envs: Number of sub-envs.
        interface: ``"measure"`` or ``"macro"``.
        cost: The measurement cost; ``None`` takes the task's default.
        render_mode: ``None`` or ``"rgb_array"`` (CartPole only).
        base_kwargs: Overrides of the batched base env's keyword arguments
            (CartPole: ``sutton_barto_reward``; Atari: the fields of
            :data:`~acnomdp_envs.envs.atari.ATARI_VECTOR_PROTOCOL`).
        **settings: Every other :class:`~acnomdp_envs.config.ACNOMDPConfig` field.

    Example:
        >>> import gymnasium as gym
        >>> import acnomdp_envs
        >>> envs = gym.make_vec("ACNOMDP-CartPole-v0", num_envs=4)
        >>> envs.action_space, envs.single_observation_space.shape
        (MultiDiscrete([4 4 4 4]), (5,))
    """
    if task not in TASKS or not has_batched_implementation(TASKS[task]):
        batched = [t for t in TASKS.values() if has_batched_implementation(t)]
        raise ValueError(
            f"no batched implementation of {task!r}: use vectorization_mode='sync' or "
            f"'async' (batched: CartPole and the {len(batched) - 1} ALE games)"
        )
    check_choice("interface", interface, INTERFACES)
    defaults, cost, resolved = resolve_task(task, cost, settings)
    base: VectorEnv  # type: ignore[type-arg]
    if task == "CartPole":
        from acnomdp_envs.envs.cartpole import CartPoleBatchVectorEnv

        extra = dict(base_kwargs or {})
        base = CartPoleBatchVectorEnv(
            num_envs, max_episode_steps=None, render_mode=render_mode, **extra
        )
    else:
        from acnomdp_envs.envs.atari import (
            AtariBatchVectorEnv,
            import_atari_vector_env,
            vector_protocol,
        )

        if render_mode is not None:
            raise ValueError("the vector Atari envs do not render; use render_mode=None")
        protocol = vector_protocol(defaults.base_kwargs, dict(base_kwargs or {}))
        game = protocol.pop("game")
        if interface == "measure" and resolved["time_limit"] is None:
            # Every sub-env steps on every call: ale-py's own vector env (one thread pool).
            base = import_atari_vector_env()(game, num_envs, **protocol)
        else:  # sub-envs must be able to wait (macro) or be reset alone (a time limit)
            base = AtariBatchVectorEnv(game, num_envs, **protocol)
    return vector_layer(base, cost, interface=interface, **resolved)  # type: ignore[arg-type]
