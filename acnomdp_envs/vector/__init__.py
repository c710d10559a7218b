"""Vectorised AC-NOMDP envs: the layer over any vector env, and batched base envs.

* :class:`ACNOMDPVectorWrapper`: the AC-NOMDP layer (both interfaces, every cost model,
  reward mode, stale fill and flag) over a Gymnasium vector env, NEXT_STEP autoreset.
* :class:`CartPoleBatchVectorEnv` (over Gymnasium's CartPoleVectorEnv) and
  :class:`AtariBatchVectorEnv` (over ale-py's AtariVectorEnv, imported lazily): batched
  base envs whose sub-envs can wait (:class:`PausableVectorEnv`); they live in
  :mod:`acnomdp_envs.envs`, beside the base envs, and are re-exported here.
* :class:`SensorVectorWrapper`: the same layer with ``sensors=``; :func:`vector_layer`
  picks the class for a setting.
* :func:`make_acnomdp_vector`: the ``vector_entry_point`` of ``gym.make_vec``.
* :class:`BatchAccountant`, :class:`BatchObservationFormatter`, the batched codecs: the
  array forms of the core's accountant, formatter and codecs.

Example:
    >>> import gymnasium as gym
    >>> import acnomdp_envs
    >>> envs = gym.make_vec("ACNOMDP-CartPole-v0", num_envs=8)  # the batched CartPole
    >>> obs, info = envs.reset(seed=0)
    >>> obs.shape, type(envs).__name__
    ((8, 5), 'ACNOMDPVectorWrapper')
"""

from acnomdp_envs.envs import (
    ATARI_VECTOR_PROTOCOL,
    AtariBatchVectorEnv,
    CartPoleBatchVectorEnv,
    PausableVectorEnv,
)
from acnomdp_envs.streams import StreamPool
from acnomdp_envs.vector.accounting import BatchAccountant, BatchSensorAccountant
from acnomdp_envs.vector.actions import (
    BatchMacroCodec,
    BatchMacroSensorCodec,
    BatchMeasureCodec,
    BatchMeasureSensorCodec,
)
from acnomdp_envs.vector.entry import make_acnomdp_vector
from acnomdp_envs.vector.observations import BatchObservationFormatter
from acnomdp_envs.vector.sensor_observations import BatchSensorObservationFormatter
from acnomdp_envs.vector.sensor_wrapper import SensorVectorWrapper, vector_layer
from acnomdp_envs.vector.wrapper import ACNOMDPVectorWrapper, ground_truths

__all__ = [
    "ATARI_VECTOR_PROTOCOL",
    "ACNOMDPVectorWrapper",
    "AtariBatchVectorEnv",
    "BatchAccountant",
    "BatchMacroCodec",
    "BatchMacroSensorCodec",
    "BatchMeasureCodec",
    "BatchMeasureSensorCodec",
    "BatchObservationFormatter",
    "BatchSensorAccountant",
    "BatchSensorObservationFormatter",
    "CartPoleBatchVectorEnv",
    "PausableVectorEnv",
    "SensorVectorWrapper",
    "StreamPool",
    "ground_truths",
    "make_acnomdp_vector",
    "vector_layer",
]
