"""The AC-NOMDP's rules as plain objects, each in its scalar and its batched form.

* :mod:`~acnomdp_envs.rules.payment`: what an env step pays (cost model x reward mode),
  also as the shares the exact tabular solver uses;
* :mod:`~acnomdp_envs.rules.stale`: what an unmeasured step shows;
* :mod:`~acnomdp_envs.rules.measurement`: which env steps of a decision are measured;
* :mod:`~acnomdp_envs.rules.sensors`: the measurement channels (price, noise, features).

Every layer (single-env wrappers, vector, multi-agent, tabular solver) drives these
objects; none restates a rule. The registries are the allowed values of the settings.

Example:
    >>> sorted(REWARD_MODES), sorted(COST_MODELS), sorted(STALE_FILLS)
    (['defer', 'reveal', 'withhold'], ['bonus', 'penalty'], ['last', 'noisy', 'random', 'zeros'])
"""

from acnomdp_envs.rules.measurement import MEASUREMENT_RULES, MeasurementRule
from acnomdp_envs.rules.payment import (
    COST_MODELS,
    REWARD_MODES,
    CostModel,
    PaymentRule,
    RewardMode,
    payment_table,
    sensor_payment_table,
)
from acnomdp_envs.rules.sensors import (
    Confusion,
    Exact,
    Gaussian,
    NoiseModel,
    Sensor,
    SensorSuite,
)
from acnomdp_envs.rules.stale import STALE_FILLS, StaleFill

__all__ = [
    "COST_MODELS",
    "MEASUREMENT_RULES",
    "REWARD_MODES",
    "STALE_FILLS",
    "Confusion",
    "CostModel",
    "Exact",
    "Gaussian",
    "MeasurementRule",
    "NoiseModel",
    "PaymentRule",
    "RewardMode",
    "Sensor",
    "SensorSuite",
    "StaleFill",
    "payment_table",
    "sensor_payment_table",
]
