"""Adapters that turn common kinds of policies into protocol agents.

* :class:`CallableAgent`: any importable function ``observation -> action``.
* :class:`SB3Agent`: a saved Stable-Baselines3 model (``model.predict``, deterministic).

Both are scored like any other agent, e.g.::

    python -m leaderboard.evaluate run --agent leaderboard.adapters:SB3Agent \\
        --weights dqn_cartpole.zip --agent-kwargs '{"algo": "DQN"}' --entry my-dqn
"""

from __future__ import annotations

import importlib
from typing import Any

from gymnasium import spaces

from leaderboard.protocol import load_agent_class


class CallableAgent:
    """A protocol agent around a plain function ``observation -> action``.

    Args:
        observation_space: The env's observation space.
        action_space: The env's action space.
        policy: ``"package.module:function"`` (or ``"file.py:function"``).
        interface: The interface the function plays (``"measure"`` or ``"macro"``).
        action_encoding: ``"flat"`` or ``"tuple"``.

    Example:
        >>> agent = CallableAgent(spaces.Box(-1, 1, (5,)), spaces.Discrete(4),
        ...     policy="leaderboard.examples.policies:push_right_and_measure")
        >>> agent.reset(seed=0)
        >>> agent.act([0.0] * 5)
        3
    """

    def __init__(
        self,
        observation_space: spaces.Space[Any],
        action_space: spaces.Space[Any],
        policy: str,
        interface: str = "measure",
        action_encoding: str = "flat",
    ) -> None:
        self.policy = load_agent_class(policy)  # any attribute loads the same way
        if not callable(self.policy):
            raise ValueError(f"policy {policy!r} is not callable")
        self.interface = interface
        self.action_encoding = action_encoding

    def reset(self, seed: int | None) -> None:
        """Nothing to reset: the function is stateless."""

    def act(self, observation: Any) -> Any:
        return self.policy(observation)


class SB3Agent:
    """A protocol agent around a saved Stable-Baselines3 model.

    Args:
        observation_space: The env's observation space.
        action_space: The env's action space.
        algo: The SB3 class name (``"DQN"``, ``"PPO"``, ...).
        interface: The interface the model was trained on.
        action_encoding: SB3 needs ``"flat"`` for DQN (it rejects Tuple spaces).

    The weights (``--weights model.zip``) are loaded by :meth:`load`.
    """

    def __init__(
        self,
        observation_space: spaces.Space[Any],
        action_space: spaces.Space[Any],
        algo: str = "DQN",
        interface: str = "measure",
        action_encoding: str = "flat",
    ) -> None:
        sb3 = importlib.import_module("stable_baselines3")
        if not hasattr(sb3, algo):
            raise ValueError(f"algo must be a stable_baselines3 class; got {algo!r}")
        self._cls = getattr(sb3, algo)
        self.model: Any = None
        self.interface = interface
        self.action_encoding = action_encoding

    def load(self, path: str) -> None:
        """Load the saved model (CPU)."""
        self.model = self._cls.load(path, device="cpu")

    def reset(self, seed: int | None) -> None:
        if self.model is None:
            raise RuntimeError("SB3Agent needs --weights (a saved model .zip)")

    def act(self, observation: Any) -> Any:
        action, _ = self.model.predict(observation, deterministic=True)
        return action
