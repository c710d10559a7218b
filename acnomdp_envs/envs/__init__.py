"""Batched base envs: many copies of a base env stepped as one, whose sub-envs can wait.

They sit beside Gymnasium's (and ale-py's) base envs, below the AC-NOMDP layer: they know
nothing of measurements or costs. Each implements :class:`PausableVectorEnv`, what the
vector layer (:class:`~acnomdp_envs.vector.ACNOMDPVectorWrapper`) needs beyond a plain
vector env for macro steps and time limits of its own.

* :class:`CartPoleBatchVectorEnv`: Gymnasium's CartPoleVectorEnv dynamics, sub-env ``i``
  of a reset with seed ``s`` equal to a single ``CartPole-v1`` reset with ``s + i``.
* :class:`AtariBatchVectorEnv`: lanes of ale-py's ``AtariVectorEnv`` (ale-py is imported
  only when one is made).
"""

from acnomdp_envs.envs.atari import ATARI_VECTOR_PROTOCOL, AtariBatchVectorEnv
from acnomdp_envs.envs.cartpole import CartPoleBatchVectorEnv
from acnomdp_envs.envs.protocol import PausableVectorEnv

__all__ = [
    "ATARI_VECTOR_PROTOCOL",
    "AtariBatchVectorEnv",
    "CartPoleBatchVectorEnv",
    "PausableVectorEnv",
]
