"""The registered tabular tasks: ``ACNOMDP-<Name>-v0`` ids over :class:`TabularEnv`.

Their defaults (cost, cost model, reward mode, time limit) were chosen by running the
solver (``scripts/solve_tabular.py``; figures and reasons in ``docs/TABULAR.md``) so
that the optimum is not degenerate: the optimal policy reaches the goal with high
probability, measures on some steps but not all, and the capped optimum's lower and
upper bounds lie within 2% of each other at the task's ``horizon``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym

from acnomdp_envs.config import CostModel, RewardMode
from acnomdp_envs.defaults import TaskDefaults

#: The Gymnasium namespace of the tabular base envs.
BASE_NAMESPACE = "acnomdp"
BASE_ENTRY_POINT = "acnomdp_envs.tabular.envs:TabularEnv"


@dataclass(frozen=True)
class TabularTask(TaskDefaults):
    """A registered tabular task: :class:`~acnomdp_envs.defaults.TaskDefaults` plus the
    id's default cost model and reward mode, and the solver settings of its reference
    values.

    Attributes:
        source: The :class:`~acnomdp_envs.tabular.envs.TabularEnv` source.
        source_kwargs: The source's keyword arguments.
        cost_model: The id's default ``cost_model``.
        reward_mode: The id's default ``reward_mode``.
        horizon: ``H`` of the reference values (blind-step cap of the measure solver).
        discount: ``gamma`` of the reference values (1: the costed return itself).
    """

    source: str = "FrozenLake-v1"
    source_kwargs: dict[str, Any] | None = None
    cost_model: CostModel = "penalty"
    reward_mode: RewardMode = "withhold"
    horizon: int = 4
    discount: float = 1.0


def _task(
    name: str,
    source: str,
    time_limit: int,
    cost: float,
    cost_model: CostModel,
    reward_mode: RewardMode,
    horizon: int,
    source_kwargs: dict[str, Any] | None = None,
) -> TabularTask:
    return TabularTask(
        name=name,
        base_id=f"{BASE_NAMESPACE}/Tabular{name}-v0",
        time_limit=time_limit,
        cost=cost,
        cost_source="derived",
        base_kwargs={},
        source=source,
        source_kwargs=source_kwargs,
        cost_model=cost_model,
        reward_mode=reward_mode,
        horizon=horizon,
    )


#: The tabular tasks (defaults justified in docs/TABULAR.md).
TABULAR_TASKS: tuple[TabularTask, ...] = (
    _task("FrozenLake4x4", "FrozenLake-v1", 100, 0.01, "penalty", "withhold", 4),
    _task("FrozenLake8x8", "FrozenLake8x8-v1", 200, 0.001, "penalty", "withhold", 4),
    _task(
        "CliffWalking", "CliffWalking-v1", 200, 0.25, "penalty", "reveal", 3, {"is_slippery": True}
    ),
    _task("TrapChain", "TrapChain", 40, 0.05, "penalty", "withhold", 6),
)


def register_base_envs() -> None:
    """Register the tabular base envs (``acnomdp/Tabular<Name>-v0``); idempotent."""
    for task in TABULAR_TASKS:
        if task.base_id in gym.registry:
            continue
        gym.register(
            id=task.base_id,
            entry_point=BASE_ENTRY_POINT,
            kwargs={"source": task.source, "source_kwargs": task.source_kwargs or {}},
        )
