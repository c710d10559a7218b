"""Tabular AC-NOMDPs with exact optimal values: tasks, solver, oracle agent.

The solver (numpy only) computes, for a tabular base env (``P[s][a]`` tables), the
optimal costed value and an optimal policy of both interfaces under the payment rules
of :mod:`acnomdp_envs.accounting`: the measure interface with blind runs capped at
``H`` (plus an upper bound on the uncapped optimum), the macro interface exactly, the
always-measure value and a clairvoyant bound. See docs/TABULAR.md.

Example:
    >>> import acnomdp_envs
    >>> from acnomdp_envs.tabular import reference_values
    >>> ref = reference_values("ACNOMDP-FrozenLake4x4-v0")
    >>> 0 < ref["measure"]["measurement_rate"] < 1
    True
"""

from acnomdp_envs.tabular.agent import MacroOracleAgent, OracleAgent
from acnomdp_envs.tabular.api import reference_values, regret, solve_env, solver_config
from acnomdp_envs.tabular.config import SolverConfig
from acnomdp_envs.tabular.envs import TabularEnv, trap_chain
from acnomdp_envs.tabular.evaluate import evaluate
from acnomdp_envs.tabular.mdp import TabularMDP, tables_from_env
from acnomdp_envs.tabular.solver import (
    MacroPolicy,
    MeasurePolicy,
    Solution,
    clairvoyant_value,
    solve_macro,
    solve_measure,
)
from acnomdp_envs.tabular.tasks import TABULAR_TASKS, TabularTask

__all__ = [
    "TABULAR_TASKS",
    "MacroOracleAgent",
    "MacroPolicy",
    "MeasurePolicy",
    "OracleAgent",
    "Solution",
    "SolverConfig",
    "TabularEnv",
    "TabularMDP",
    "TabularTask",
    "clairvoyant_value",
    "evaluate",
    "reference_values",
    "regret",
    "solve_env",
    "solve_macro",
    "solve_measure",
    "solver_config",
    "tables_from_env",
    "trap_chain",
]
