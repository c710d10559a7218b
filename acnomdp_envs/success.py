"""Whether an episode succeeded, read from its env-side ground truth.

The success rules are facts about an episode's :class:`~acnomdp_envs.EpisodeGroundTruth`,
so they live beside it: the leaderboard's tracks name one (``"success"`` in
``leaderboard/tracks/*.json``) and the baselines' training logs count success by the
same functions, without either side importing the other.

Example:
    >>> from acnomdp_envs import RewardAccountant
    >>> accountant = RewardAccountant(1.0, "bonus", "withhold")
    >>> _ = accountant.pay(1.0, measured=True, done=True)
    >>> accountant.truncated = True
    >>> is_success("survive_time_limit", accountant.snapshot())
    True
"""

from __future__ import annotations

from acnomdp_envs.accounting import EpisodeGroundTruth

__all__ = ["SUCCESS_RULES", "is_success"]

#: How an episode counts as a success, from the env-side ground truth.
SUCCESS_RULES = {
    "survive_time_limit": "not terminated: the episode ran to its time limit (CartPole)",
    "reach_goal": "terminated: the goal was reached (Acrobot, MountainCar)",
    "landed": "terminated with the final extrinsic reward +100 (LunarLander)",
    "positive_return": "true extrinsic return > 0: the match was won (Pong)",
    "goal_reward": "terminated on a positive final extrinsic reward: the goal, not a hole "
    "or a trap (FrozenLake, TrapChain)",
}


def is_success(rule: str, truth: EpisodeGroundTruth) -> bool:
    """Whether an episode with ground truth ``truth`` succeeded under ``rule``.

    Example:
        >>> from types import SimpleNamespace
        >>> landing = SimpleNamespace(terminated=True, step_extrinsic=(0.5, 100.0))
        >>> is_success("landed", landing), is_success("reach_goal", landing)
        (True, True)
    """
    if rule == "survive_time_limit":
        return truth.truncated and not truth.terminated
    if rule == "reach_goal":
        return truth.terminated
    if rule == "landed":
        return truth.terminated and bool(truth.step_extrinsic) and truth.step_extrinsic[-1] >= 100
    if rule == "positive_return":
        return truth.extrinsic_return > 0
    if rule == "goal_reward":
        return truth.terminated and bool(truth.step_extrinsic) and truth.step_extrinsic[-1] > 0
    raise ValueError(f"success must be one of {sorted(SUCCESS_RULES)}; got {rule!r}")
