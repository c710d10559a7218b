"""The agent-visible info of an AC-NOMDP step: its keys, written once, and their builders.

Every interface (single env, vector, multi-agent) gives the same keys with the same
meaning:

=========================  ================================================================
key                        value
=========================  ================================================================
``measured``               whether the decision's last state is measured
``reward_intrinsic``       the intrinsic part of the reward paid (not at a reset)
``reward_extrinsic``       the extrinsic part of the reward paid (not at a reset)
``env_steps``              env steps the decision took (not at a reset)
``episode_measurements``   measured env steps so far this episode (the reset is free)
``episode_decisions``      decisions so far this episode
``episode_env_steps``      env steps so far this episode
``base_info``              the base env's info, for measured states only
``step_rewards``           macro interface: the reward paid per env step of the decision
``repeat``                 macro interface: the decision's ``k``
``sensor``                 with sensors: the name of the sensor that read the decision's
                           last state, ``None`` for none (not with one sensor of every
                           feature, whose layout is the env's without sensors)
=========================  ================================================================

A reset has only :data:`RESET_KEYS`. Nothing of the ground truth is in an info.

**``step_rewards`` in a vector env** has two layouts, both Gymnasium's own: the batched
implementation (``gym.make_vec``'s default for CartPole and the ALE games) gives a float
array of shape ``(num_envs, max_repeat)``, row ``i`` zero-padded after sub-env ``i``'s
``env_steps[i]`` entries; ``vectorization_mode="sync"``/``"async"`` stack the single
envs' tuples into an object array of shape ``(num_envs,)``. :func:`step_rewards_matrix`
reads either as the padded float array (``tests/test_info_layouts.py`` checks both
modes give the same one).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

MEASURED = "measured"
REWARD_INTRINSIC = "reward_intrinsic"
REWARD_EXTRINSIC = "reward_extrinsic"
ENV_STEPS = "env_steps"
EPISODE_MEASUREMENTS = "episode_measurements"
EPISODE_DECISIONS = "episode_decisions"
EPISODE_ENV_STEPS = "episode_env_steps"
BASE_INFO = "base_info"
STEP_REWARDS = "step_rewards"
REPEAT = "repeat"
SENSOR = "sensor"

#: The running counts of the episode, in every info.
COUNT_KEYS: tuple[str, ...] = (EPISODE_MEASUREMENTS, EPISODE_DECISIONS, EPISODE_ENV_STEPS)
#: What a decision paid: absent from a reset's info (and masked at a NEXT_STEP reset).
PAID_KEYS: tuple[str, ...] = (REWARD_INTRINSIC, REWARD_EXTRINSIC, ENV_STEPS)
#: The keys of every decision's info, ``base_info`` aside, in order.
DECISION_KEYS: tuple[str, ...] = (MEASURED, *PAID_KEYS, *COUNT_KEYS)
#: The extra keys of a macro decision (absent at a NEXT_STEP reset).
MACRO_KEYS: tuple[str, ...] = (STEP_REWARDS, REPEAT)
#: The keys of a reset's info, in order.
RESET_KEYS: tuple[str, ...] = (MEASURED, *COUNT_KEYS, BASE_INFO)

#: Gymnasium's vector-info mask key of every key (``"_measured"`` for ``"measured"``):
#: a vector env's info holds each key's per-sub-env array and its boolean mask.
MASK: dict[str, str] = {
    key: f"_{key}" for key in (*DECISION_KEYS, BASE_INFO, STEP_REWARDS, REPEAT, SENSOR)
}

#: The info templates of a measured and an unmeasured decision, for the hot paths to
#: ``.copy()`` and fill in (a dict copy and a few stores beat a dict literal). Never
#: mutate them.
MEASURED_TEMPLATE: dict[str, Any] = {**dict.fromkeys(DECISION_KEYS), MEASURED: True}
UNMEASURED_TEMPLATE: dict[str, Any] = {**dict.fromkeys(DECISION_KEYS), MEASURED: False}


def reset_info(base_info: Any) -> dict[str, Any]:
    """The info of a reset: measured, free, every count 0.

    Example:
        >>> list(reset_info({"lives": 3})) == list(RESET_KEYS)
        True
    """
    return {
        MEASURED: True,
        EPISODE_MEASUREMENTS: 0,
        EPISODE_DECISIONS: 0,
        EPISODE_ENV_STEPS: 0,
        BASE_INFO: base_info,
    }


def decision_info(
    measured: bool,
    intrinsic: float,
    extrinsic: float,
    env_steps: int,
    measurements: int,
    decisions: int,
    episode_env_steps: int,
) -> dict[str, Any]:
    """The info of a decision (the caller adds ``base_info`` for a measured one).

    Example:
        >>> info = decision_info(False, 1.1, 0.0, 1, 0, 1, 1)
        >>> list(info) == list(DECISION_KEYS), info["reward_intrinsic"]
        (True, 1.1)
    """
    info = MEASURED_TEMPLATE.copy() if measured else UNMEASURED_TEMPLATE.copy()
    info[REWARD_INTRINSIC] = intrinsic
    info[REWARD_EXTRINSIC] = extrinsic
    info[ENV_STEPS] = env_steps
    info[EPISODE_MEASUREMENTS] = measurements
    info[EPISODE_DECISIONS] = decisions
    info[EPISODE_ENV_STEPS] = episode_env_steps
    return info


def step_rewards_matrix(info: dict[str, Any], max_repeat: int) -> npt.NDArray[np.float64]:
    """A vector macro info's ``step_rewards`` as a ``(num_envs, max_repeat)`` float array.

    Accepts both layouts (the batched implementation's padded array, the sync/async
    modes' object array of tuples); rows are zero-padded after each sub-env's steps.

    Example:
        >>> rows = np.empty(2, dtype=object)
        >>> rows[:] = [(1.1, 1.0), (1.0,)]
        >>> step_rewards_matrix({"step_rewards": rows}, 3).tolist()
        [[1.1, 1.0, 0.0], [1.0, 0.0, 0.0]]
    """
    rewards = np.asarray(info[STEP_REWARDS])
    if rewards.dtype != object:
        return rewards.astype(np.float64).reshape(len(rewards), max_repeat)
    out = np.zeros((len(rewards), max_repeat))
    for i, row in enumerate(rewards):
        if row is not None and row is not False and len(row):
            out[i, : len(row)] = row
    return out
