"""Per-task success for the training logs, by the rules the leaderboard's tracks use.

The paper counts LunarLander *landings*; every task gets the success rule its
leaderboard track names (``"success"`` in ``leaderboard/tracks/*.json``), read from the
env-side ground truth, never from the agent's view, so training logs, baseline tables
and the leaderboard count success the same way:

* LunarLander: ``landed`` (terminated on the +100 landing reward; a crash ends on -100);
* CartPole: ``survive_time_limit``; Acrobot: ``reach_goal``; Pong: ``positive_return``.

The rules themselves live in the core package, beside the ground truth they read
(:func:`acnomdp_envs.success.is_success`, which the leaderboard's tracks use too: the
baselines do not import the harness that scores them); this module is the one place in
the baselines that reads them: :func:`success_rule` builds
the rule of a task once, and it is *passed* to :class:`~baselines.train.Trainer` and
:func:`~baselines.train.evaluate` (``success=``), which call it on every finished
episode's ground truth; a caller may pass any other rule.

Example:
    >>> import gymnasium as gym
    >>> import acnomdp_envs
    >>> env = gym.make("ACNOMDP-CartPole-v0")
    >>> _ = env.reset(seed=0)
    >>> done = False
    >>> while not done:
    ...     *_, terminated, truncated, _ = env.step(1)
    ...     done = terminated or truncated
    >>> rule = success_rule("ACNOMDP-CartPole-v0")
    >>> rule(env.get_wrapper_attr("ground_truth"))
    False
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

from acnomdp_envs.accounting import EpisodeGroundTruth
from acnomdp_envs.success import is_success

#: ``ground truth -> succeeded?`` (``None``: the task has no success rule).
SuccessRule = Callable[[EpisodeGroundTruth], "bool | None"]

#: Task -> the success rule of its leaderboard track (``leaderboard/tracks/*.json``).
TASK_RULES = {
    "LunarLander": "landed",
    "CartPole": "survive_time_limit",
    "Acrobot": "reach_goal",
    "Pong": "positive_return",
}


def task_name(env_id: str) -> str:
    """``"ACNOMDP-LunarLander-v0"`` -> ``"LunarLander"``."""
    return env_id.split(":")[-1].removeprefix("ACNOMDP-").rsplit("-v", 1)[0]


def _no_rule(gt: EpisodeGroundTruth) -> bool | None:
    return None


def success_rule(env_id: str) -> SuccessRule:
    """The success rule of ``env_id``'s task, as a function of an episode's ground
    truth (one that answers ``None`` for a task without a rule).

    Example:
        >>> success_rule("ACNOMDP-Breakout-v0")(None) is None
        True
    """
    rule = TASK_RULES.get(task_name(env_id))
    return _no_rule if rule is None else partial(is_success, rule)


def success(env_id: str, gt: EpisodeGroundTruth) -> bool | None:
    """Whether the finished episode succeeded (``None``: no rule for this task)."""
    return success_rule(env_id)(gt)
