"""The name of the batched AC-NOMDP vector layer with sensors, and the function that picks.

The steps with sensors are :class:`~acnomdp_envs.vector.ACNOMDPVectorWrapper`'s own
(one code path: without sensors a step's choice is its measured bit).
:class:`SensorVectorWrapper` is that layer under the name that says it has sensors
that change anything (more than one sensor, or one that is noisy, reveals only some
features or hides the reward); :func:`vector_layer` and ``make_vec`` pick it.
"""

from __future__ import annotations

from gymnasium.vector import VectorEnv

from acnomdp_envs.config import ACNOMDPConfig, ACNOMDPSettings, Interface, Unpack
from acnomdp_envs.rules.sensors import SensorSuite
from acnomdp_envs.vector.wrapper import ACNOMDPVectorWrapper


def vector_layer(
    env: VectorEnv,  # type: ignore[type-arg]
    cost: float,
    *,
    interface: Interface = "measure",
    **settings: Unpack[ACNOMDPSettings],
) -> ACNOMDPVectorWrapper:
    """The AC-NOMDP vector layer of these settings over ``env``: a
    :class:`SensorVectorWrapper` for sensors that change anything, else an
    :class:`~acnomdp_envs.vector.ACNOMDPVectorWrapper` (as ``build_layer`` picks).

    Example:
        >>> from acnomdp_envs.rules.sensors import Gaussian, Sensor
        >>> from acnomdp_envs.vector import CartPoleBatchVectorEnv
        >>> sensors = [Sensor("exact", 1.1), Sensor("cheap", 0.2, Gaussian(0.1), features=[0])]
        >>> envs = vector_layer(CartPoleBatchVectorEnv(2, None), 0.0, sensors=sensors)
        >>> type(envs).__name__, envs.single_action_space, envs.single_observation_space.shape
        ('SensorVectorWrapper', Discrete(6), (6,))
        >>> type(vector_layer(CartPoleBatchVectorEnv(2, None), 0.0, sensors=sensors[:1])).__name__
        'ACNOMDPVectorWrapper'
    """
    sensors = settings.get("sensors")
    if sensors is not None:
        config = ACNOMDPConfig(cost=cost, **settings)
        assert config.sensors is not None
        if not SensorSuite(config.sensors, env.single_observation_space).plain:
            return SensorVectorWrapper(env, cost, interface=interface, **settings)
    return ACNOMDPVectorWrapper(env, cost, interface=interface, **settings)


class SensorVectorWrapper(ACNOMDPVectorWrapper):
    """The AC-NOMDP vector layer of an env whose sensors change anything.

    Args:
        env: As for :class:`~acnomdp_envs.vector.ACNOMDPVectorWrapper`.
        cost: The config's ``cost`` (the sensors' prices replace it in the payment).
        interface: ``"measure"`` or ``"macro"``.
        **settings: Every other :class:`~acnomdp_envs.config.ACNOMDPConfig` field;
            ``sensors`` is required and must not be one exact sensor of every feature
            (that env is :class:`~acnomdp_envs.vector.ACNOMDPVectorWrapper` at
            ``cost = price``; :func:`vector_layer` picks for you).

    Example:
        >>> import numpy as np
        >>> from acnomdp_envs.rules.sensors import Gaussian, Sensor
        >>> from acnomdp_envs.vector import CartPoleBatchVectorEnv
        >>> sensors = [Sensor("exact", 1.1), Sensor("cheap", 0.2, Gaussian(0.1), features=[0])]
        >>> envs = SensorVectorWrapper(CartPoleBatchVectorEnv(3, None), 0.0, sensors=sensors)
        >>> obs, info = envs.reset(seed=0)
        >>> obs, reward, terminated, truncated, info = envs.step(np.array([0, 2, 1 + 2 * 2]))
        >>> info["sensor"].tolist(), obs[:, 4:].tolist()  # one flag per sensor
        ([None, 'exact', 'cheap'], [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
        >>> [round(float(r), 6) for r in reward]  # bonus: P - price_s (P = 1.1) + r_ext if read
        [1.1, 1.0, 1.9]
        >>> envs.ground_truth[2].sensor_readings
        (0, 1)
    """

    def _build_parts(self, cfg: ACNOMDPConfig) -> None:
        if cfg.sensors is None:
            raise ValueError("SensorVectorWrapper needs sensors=[...]; got sensors=None")
        if SensorSuite(cfg.sensors, self.env.single_observation_space).plain:
            raise ValueError(
                "one exact sensor of every feature is the env at cost = its price: use "
                "ACNOMDPVectorWrapper (acnomdp_envs.vector.sensor_wrapper.vector_layer picks)"
            )
        super()._build_parts(cfg)
