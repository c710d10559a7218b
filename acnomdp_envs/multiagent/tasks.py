"""The ready-made multi-agent AC-NOMDPs: base env, protocol, default cost, and their factory.

Each task is a PettingZoo env under its own default protocol, wrapped per agent.
Default costs are derived by the paper's heuristic, the mean per-step extrinsic reward
of seeded random rollouts (pooled over the agents, which are exchangeable in every
shipped env); ``scripts/derive_multiagent_costs.py`` recomputes ``_derived_costs.py``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import gymnasium as gym
import pettingzoo  # type: ignore[import-untyped]
from pettingzoo.env_registry.exceptions import FailedToImport  # type: ignore[import-untyped]

from acnomdp_envs.config import INTERFACES, check_choice
from acnomdp_envs.defaults import resolve_cost
from acnomdp_envs.multiagent._derived_costs import DERIVED_COSTS
from acnomdp_envs.multiagent.aec import AECACNOMDPWrapper, AECMacroWrapper, AECMeasureWrapper
from acnomdp_envs.multiagent.agents import TIME_LIMIT_MESSAGE
from acnomdp_envs.multiagent.parallel import (
    ParallelACNOMDPWrapper,
    ParallelMacroWrapper,
    ParallelMeasureWrapper,
)

Api = Literal["aec", "parallel"]

NAMESPACE = "acnomdp"


@dataclass(frozen=True)
class MultiAgentTask:
    """One ready-made multi-agent AC-NOMDP.

    Attributes:
        name: The module name under ``acnomdp_envs.multiagent`` (``"pong_v0"``).
        base_id: The PettingZoo registry id of the base env.
        base_kwargs: The base env's keyword arguments (its protocol), explicit.
        defaults: AC-NOMDP keyword defaults that differ from the wrappers' own.
        extra: The PettingZoo extra the base env needs.
        note: The protocol in words (for the docs).

    Example:
        >>> task = TASKS["pistonball_v0"]
        >>> task.pettingzoo_id, task.base_id, task.cost
        ('acnomdp/pistonball_v0', 'butterfly/pistonball_v6', -0.0854)
    """

    name: str
    base_id: str
    base_kwargs: dict[str, Any] = field(default_factory=dict)
    defaults: dict[str, Any] = field(default_factory=dict)
    extra: str = ""
    note: str = ""

    @property
    def pettingzoo_id(self) -> str:
        """The id in PettingZoo's registry: ``pettingzoo.make("parallel", "acnomdp/pong_v0")``."""
        return f"{NAMESPACE}/{self.name}"

    @property
    def cost(self) -> float | None:
        """The default cost (derived), or ``None`` if ``_derived_costs.py`` lacks it."""
        row = DERIVED_COSTS.get(self.name)
        return None if row is None else float(row["cost"])


TASKS: dict[str, MultiAgentTask] = {
    t.name: t
    for t in (
        MultiAgentTask(
            "pong_v0",
            "atari/pong_v3",
            {
                "game_version": "classic",
                "obs_type": "rgb_image",
                "full_action_space": False,
                "max_cycles": 100_000,
            },
            extra="atari",
            note="two-player Atari Pong (ale-py's bundled ROM), RGB, no frame skip",
        ),
        MultiAgentTask(
            "cooperative_pong_v0",
            "butterfly/cooperative_pong_v6",
            {"max_cycles": 900},
            extra="butterfly",
            note="two paddles keep one ball in play (shared reward)",
        ),
        MultiAgentTask(
            "pistonball_v0",
            "butterfly/pistonball_v6",
            {"n_pistons": 20, "continuous": True, "max_cycles": 125},
            extra="butterfly",
            note="20 pistons move a ball left, continuous control",
        ),
        MultiAgentTask(
            "rps_v0",
            "classic/rps_v2",
            {"num_actions": 3, "max_cycles": 15},
            # A Discrete observation cannot carry a flag column: the dict observation
            # carries "measured" instead.
            defaults={"obs_mode": "dict"},
            extra="classic",
            note="rock-paper-scissors, 15 rounds; observation: the opponent's last move",
        ),
        MultiAgentTask(
            "pursuit_v0",
            "sisl/pursuit_v5",
            {"max_cycles": 500},
            extra="sisl",
            note="8 pursuers chase 30 evaders on a grid, 7x7 local views",
        ),
    )
}


def _ale_rom_folder() -> str:
    """ale-py's bundled ROM folder, where PettingZoo's Atari envs find their ROMs offline."""
    try:
        import ale_py
    except ImportError as e:
        raise gym.error.DependencyNotInstalled(
            "the multi-agent Atari envs load ale-py's bundled ROMs: "
            "pip install 'acnomdp-envs[atari,multiagent]'"
        ) from e
    return os.path.join(os.path.dirname(ale_py.__file__), "roms")


def _native_parallel_pong(**kwargs: Any) -> Any:
    """PettingZoo's ``ParallelAtariEnv`` for two-player Pong, without the AEC round trip.

    ``pong_v3.parallel_env()`` converts its AEC env (itself a converted Parallel env)
    back to Parallel; this builds the same game, mode and observations directly.
    """
    from pettingzoo.atari.base_atari_env import ParallelAtariEnv  # type: ignore[import-untyped]
    from pettingzoo.atari.pong.pong import avaliable_2p_versions  # type: ignore[import-untyped]

    version = kwargs.pop("game_version", "classic")
    if version not in avaliable_2p_versions:
        raise ValueError(
            f"game_version must be one of {sorted(avaliable_2p_versions)}; got {version!r}"
        )
    return ParallelAtariEnv(
        game="pong",
        num_players=2,
        mode_num=avaliable_2p_versions[version],
        env_name="pong_v3",
        **kwargs,
    )


def make_base(
    task: MultiAgentTask,
    api: Api,
    render_mode: str | None = None,
    max_cycles: int | None = None,
    base_kwargs: Mapping[str, Any] | None = None,
) -> Any:
    """The raw PettingZoo env of ``task`` under its protocol (AEC or Parallel)."""
    kwargs: dict[str, Any] = {**task.base_kwargs, **(base_kwargs or {})}
    if max_cycles is not None:
        kwargs["max_cycles"] = max_cycles
    if render_mode is not None:
        kwargs["render_mode"] = render_mode
    if task.extra == "atari":
        kwargs.setdefault("auto_rom_install_path", _ale_rom_folder())
        if api == "parallel":
            return _native_parallel_pong(**kwargs)
    try:
        return pettingzoo.make(api, task.base_id, **kwargs)
    except FailedToImport as e:
        raise gym.error.DependencyNotInstalled(
            f"{task.name} needs PettingZoo's '{task.extra}' extra: pip install "
            f"'acnomdp-envs[multiagent]' (or 'pettingzoo[{task.extra}]')"
        ) from e


def make(
    task: str,
    api: Api,
    *,
    interface: str = "measure",
    cost: Any = None,
    render_mode: str | None = None,
    max_cycles: int | None = None,
    base_kwargs: Mapping[str, Any] | None = None,
    **acnomdp_kwargs: Any,
) -> AECACNOMDPWrapper | ParallelACNOMDPWrapper:
    """Build a ready-made multi-agent AC-NOMDP (what ``pong_v0.env()`` etc. call).

    Args:
        task: A name in :data:`TASKS` (``"pong_v0"``, ...).
        api: ``"aec"`` or ``"parallel"``.
        interface: ``"measure"`` or ``"macro"``.
        cost: ``None`` (the task's default for every agent), one value, or a dict
            ``{agent: cost}`` (agents missing from it take the default).
        render_mode: Passed to the base env.
        max_cycles: The base env's episode length (overrides its protocol's).
        base_kwargs: Other overrides of the base env's keyword arguments.
        **acnomdp_kwargs: The wrappers' other keywords (``cost_model``, ``reward_mode``,
            ``stale``, ``noise_std``, ``obs_flag``, ``obs_mode``, ``action_encoding``,
            ``max_repeat``, ``sensors``, ``expose_state``), each one value or a dict per agent.
            ``time_limit`` raises ``ValueError``: use ``max_cycles``.

    Example:
        >>> env = make("rps_v0", "parallel", cost=0.05)
        >>> env.possible_agents, env.configs["player_0"].cost
        (['player_0', 'player_1'], 0.05)
    """
    if task not in TASKS:
        raise ValueError(f"task must be one of {sorted(TASKS)}; got {task!r}")
    if "time_limit" in acnomdp_kwargs:
        raise ValueError(TIME_LIMIT_MESSAGE)
    check_choice("api", api, ("aec", "parallel"))
    check_choice("interface", interface, INTERFACES)
    spec = TASKS[task]
    base = make_base(spec, api, render_mode, max_cycles, base_kwargs)
    if cost is None or isinstance(cost, Mapping):  # agents not given take the default
        given = dict(cost or {})
        missing = [a for a in base.possible_agents if a not in given]
        cost = {**{a: resolve_cost(f"{task} ({a})", None, spec.cost) for a in missing}, **given}
    kwargs = {**spec.defaults, **acnomdp_kwargs}
    if api == "aec":
        aec_cls = AECMeasureWrapper if interface == "measure" else AECMacroWrapper
        return aec_cls(base, cost, **kwargs)
    par_cls = ParallelMeasureWrapper if interface == "measure" else ParallelMacroWrapper
    return par_cls(base, cost, **kwargs)


def make_aec(task: str, **kwargs: Any) -> AECACNOMDPWrapper:
    """:func:`make` with ``api="aec"``: a task module's ``env()`` (agents act in turn).

    Example:
        >>> type(make_aec("rps_v0", cost=0.05)).__name__
        'AECMeasureWrapper'
    """
    out = make(task, "aec", **kwargs)
    assert isinstance(out, AECACNOMDPWrapper)
    return out


def make_parallel(task: str, **kwargs: Any) -> ParallelACNOMDPWrapper:
    """:func:`make` with ``api="parallel"``: a task module's ``parallel_env()``.

    Example:
        >>> type(make_parallel("rps_v0", cost=0.05, interface="macro")).__name__
        'ParallelMacroWrapper'
    """
    out = make(task, "parallel", **kwargs)
    assert isinstance(out, ParallelACNOMDPWrapper)
    return out


def register_envs() -> None:
    """Register every task in PettingZoo's AEC and Parallel registries (idempotent).

    Example:
        >>> import pettingzoo
        >>> register_envs()
        >>> env = pettingzoo.make("parallel", "acnomdp/rps_v0", cost=0.05)
        >>> type(env).__name__
        'ParallelMeasureWrapper'
    """
    for name in TASKS:
        for api, fn in (("aec", "env"), ("parallel", "parallel_env")):
            registry = pettingzoo.aec_registry if api == "aec" else pettingzoo.parallel_registry
            env_id = f"{NAMESPACE}/{name[: -len('_v0')]}-v0"
            if env_id not in registry:
                pettingzoo.register(
                    api, f"{NAMESPACE}/{name}", entry_point=f"acnomdp_envs.multiagent.{name}:{fn}"
                )
