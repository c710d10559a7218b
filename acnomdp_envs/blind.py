"""Stepping a base env without producing an observation, where the base env allows it.

Nothing is observed on an unmeasured step, so nothing should be rendered or copied for
it. Most Gymnasium envs build their observation as a by-product of the step (CartPole
packs four floats) and gain nothing; ALE fetches and converts the whole screen on every
step (about 18 us for Pong's RGB frame, 3-6% of a frameskip-4 step), which an
unmeasured step can skip and a k-step macro action needs only once.

:func:`blind_stepper` returns a :class:`BlindStepper` for base envs it knows how to step
blind (the unwrapped ``ale_py`` ``AtariEnv``), else ``None``. The stepper runs the base
env's own ``step`` (its frameskip, sticky actions, rewards, termination and info are
untouched) with the screen fetch turned off for that call only.
"""

from __future__ import annotations

import sys
from typing import Any


class BlindStepper:
    """Step an ALE ``AtariEnv`` without fetching the screen; fetch it on demand.

    Args:
        env: An unwrapped ``ale_py.env.AtariEnv``.

    Example:
        >>> import gymnasium as gym, ale_py
        >>> gym.register_envs(ale_py)
        >>> env = gym.make("ALE/Pong-v5").unwrapped
        >>> _ = env.reset(seed=0)
        >>> stepper = BlindStepper(env)
        >>> obs, reward, terminated, truncated, info = stepper.step(0)
        >>> obs is None, stepper.observe().shape
        (True, (210, 160, 3))
    """

    def __init__(self, env: Any) -> None:
        self.env = env

    @staticmethod
    def _no_observation() -> None:
        return None

    def step(self, action: Any) -> tuple[None, Any, Any, Any, dict[str, Any]]:
        """One base step whose observation is ``None`` (the screen is not fetched)."""
        env = self.env
        env._get_obs = self._no_observation  # shadows the method for this call only
        try:
            result: tuple[None, Any, Any, Any, dict[str, Any]] = env.step(action)
        finally:
            del env._get_obs
        return result

    def observe(self) -> Any:
        """The observation of the current state (as the base env's step would give it)."""
        return self.env._get_obs()


def blind_stepper(env: Any) -> BlindStepper | None:
    """A :class:`BlindStepper` for ``env`` if it can be stepped blind, else ``None``.

    Only an *unwrapped* ALE env qualifies: a wrapper above it may need every
    observation (frame stacking, preprocessing), so it is stepped normally.
    """
    ale_env = sys.modules.get("ale_py.env")  # never import ale_py just to ask
    if ale_env is not None and type(env) is ale_env.AtariEnv:
        return BlindStepper(env)
    return None
