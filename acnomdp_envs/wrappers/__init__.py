"""The AC-NOMDP wrappers: they work on any Gymnasium env."""

from acnomdp_envs.wrappers.base import ACNOMDPWrapper
from acnomdp_envs.wrappers.macro import MacroWrapper
from acnomdp_envs.wrappers.measure import MeasureWrapper

__all__ = ["ACNOMDPWrapper", "MacroWrapper", "MeasureWrapper"]
