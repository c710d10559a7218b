"""Per-task success for the training logs, by the leaderboard's own rules.

The paper counts LunarLander *landings*; every task gets the success rule its
leaderboard track uses (``leaderboard.tracks.is_success``, read from the env-side
ground truth, never from the agent's view), so training logs, baseline tables and the
leaderboard count success the same way:

* LunarLander: ``landed`` (terminated on the +100 landing reward; a crash ends on -100);
* CartPole: ``survive_time_limit``; Acrobot: ``reach_goal``; Pong: ``positive_return``.

Example:
    >>> import gymnasium as gym
    >>> import acnomdp_envs
    >>> env = gym.make("ACNOMDP-CartPole-v0")
    >>> _ = env.reset(seed=0)
    >>> done = False
    >>> while not done:
    ...     *_, terminated, truncated, _ = env.step(1)
    ...     done = terminated or truncated
    >>> success("ACNOMDP-CartPole-v0", env.get_wrapper_attr("ground_truth"))
    False
"""

from __future__ import annotations

from acnomdp_envs.accounting import EpisodeGroundTruth
from leaderboard.tracks import is_success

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


def success(env_id: str, gt: EpisodeGroundTruth) -> bool | None:
    """Whether the finished episode succeeded (``None``: no rule for this task)."""
    rule = TASK_RULES.get(task_name(env_id))
    return None if rule is None else is_success(rule, gt)
