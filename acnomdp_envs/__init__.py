"""acnomdp-envs: reinforcement learning with observation costs (AC-NOMDPs).

Importing the package registers the ``ACNOMDP-<Name>-v0`` ids with Gymnasium:

Example:
    >>> import gymnasium as gym
    >>> import acnomdp_envs
    >>> env = gym.make("ACNOMDP-CartPole-v0")
    >>> env.action_space, env.observation_space.shape
    (Discrete(4), (5,))
"""

from acnomdp_envs.accounting import EpisodeGroundTruth, RewardAccountant
from acnomdp_envs.actions import InvalidActionError, MacroActionCodec, MeasureActionCodec
from acnomdp_envs.config import ACNOMDPConfig
from acnomdp_envs.defaults import TASKS, TaskDefaults
from acnomdp_envs.observations import ObservationFormatter
from acnomdp_envs.registration import build_acnomdp, make_acnomdp, register_envs
from acnomdp_envs.wrappers import ACNOMDPWrapper, MacroWrapper, MeasureWrapper

__version__ = "0.1.0"

register_envs()

__all__ = [
    "TASKS",
    "ACNOMDPConfig",
    "ACNOMDPWrapper",
    "EpisodeGroundTruth",
    "InvalidActionError",
    "MacroActionCodec",
    "MacroWrapper",
    "MeasureActionCodec",
    "MeasureWrapper",
    "ObservationFormatter",
    "RewardAccountant",
    "TaskDefaults",
    "__version__",
    "build_acnomdp",
    "make_acnomdp",
    "register_envs",
]
