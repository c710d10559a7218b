"""Per-task success, read from the env-side ground truth (never from the agent's view).

The paper counts LunarLander *landings*; the other tasks get the analogous binary
outcome so every log and table can report a success rate:

* LunarLander: landed -- the episode terminated on the +100 landing bonus (a crash
  terminates on -100; the last step's extrinsic reward is the bonus plus a shaping
  difference far smaller than 100, so its sign tells the two apart);
* CartPole: balanced to the time limit (truncated, not terminated);
* Acrobot: swung up (terminated before the time limit);
* Pong: won the game (positive extrinsic return).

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

from collections.abc import Callable

from acnomdp_envs.accounting import EpisodeGroundTruth

_RULES: dict[str, Callable[[EpisodeGroundTruth], bool]] = {
    "LunarLander": lambda gt: (
        gt.terminated and bool(gt.step_extrinsic) and gt.step_extrinsic[-1] > 0
    ),
    "CartPole": lambda gt: gt.truncated and not gt.terminated,
    "Acrobot": lambda gt: gt.terminated,
    "Pong": lambda gt: gt.extrinsic_return > 0,
}


def task_name(env_id: str) -> str:
    """``"ACNOMDP-LunarLander-v0"`` -> ``"LunarLander"``."""
    return env_id.split(":")[-1].removeprefix("ACNOMDP-").rsplit("-v", 1)[0]


def success(env_id: str, gt: EpisodeGroundTruth) -> bool | None:
    """Whether the finished episode succeeded (``None``: no rule for this task)."""
    rule = _RULES.get(task_name(env_id))
    return None if rule is None else bool(rule(gt))
