"""The leaderboard entry of a trained Stable-Baselines3 policy (DQN, PPO, RecurrentPPO).

Training (:mod:`baselines.sb3.train`) ends by writing ``policy.pt``: the policy's weights
(torch tensors) and a small spec of plain values (method, layer sizes, the spaces'
shapes) that rebuilds it. :class:`SB3PolicyAgent` reads that one file with
``torch.load(weights_only=True)`` (no pickled code, no SB3 ``.zip``), rebuilds the SB3
policy class for the harness's spaces and plays greedily; RecurrentPPO carries its LSTM
state through the episode and starts it afresh at every ``reset``. The agent reads
nothing but the weights file it is given.

Score a run through the harness like any third-party agent::

    acnomdp-leaderboard run --agent baselines.sb3.agent:SB3PolicyAgent \\
        --weights baselines/results/SB3/cartpole-sticky/ppo/seed0/policy.pt \\
        --entry sb3-ppo-seed0 --method sb3-ppo --run-id seed0 --track cartpole-sticky

Example (an untrained PPO policy, saved and played):
    >>> import tempfile, numpy as np
    >>> from gymnasium import spaces
    >>> from baselines.sb3.config import config_for
    >>> obs, act = spaces.Box(-5, 5, (5,), np.float32), spaces.Discrete(4)
    >>> spec = policy_spec(config_for("cartpole-sticky", "ppo"))
    >>> tmp = tempfile.TemporaryDirectory()
    >>> path = f"{tmp.name}/policy.pt"
    >>> save_policy(build_policy(spec, obs, act), spec, path)
    >>> agent = SB3PolicyAgent(obs, act)
    >>> agent.load(path)
    >>> agent.reset(seed=0)
    >>> int(agent.act([0.0, 0.0, 0.1, 0.0, 1.0])) in range(4)
    True
    >>> tmp.cleanup()
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces

if TYPE_CHECKING:
    from baselines.sb3.config import SB3Config

FORMAT = "acnomdp-sb3-policy/1"
METHODS = ("dqn", "ppo", "recurrent_ppo")


def policy_spec(cfg: SB3Config) -> dict[str, Any]:
    """What rebuilds a trained policy: plain values only (``weights_only`` loads them)."""
    return {
        "format": FORMAT,
        "method": cfg.method,
        "net_arch": list(cfg.params.net_arch),
        "lstm_hidden_size": cfg.lstm_size(),
        "track": cfg.track.name,
    }


def _constant(_: float) -> float:
    return 0.0


def build_policy(
    spec: dict[str, Any], observation_space: spaces.Space[Any], action_space: spaces.Space[Any]
) -> Any:
    """The SB3 policy module ``spec`` describes, for these spaces (untrained weights)."""
    method = spec.get("method")
    if method not in METHODS:
        raise ValueError(f"policy spec method must be one of {METHODS}; got {method!r}")
    if not isinstance(observation_space, spaces.Box) or not isinstance(
        action_space, spaces.Discrete
    ):
        raise ValueError(
            "SB3PolicyAgent plays a Box observation and flat Discrete actions (the measure "
            f"interface, flat encoding); got {observation_space} and {action_space}"
        )
    arch = [int(n) for n in spec["net_arch"]]
    if method == "dqn":
        from stable_baselines3.dqn.policies import DQNPolicy

        return DQNPolicy(observation_space, action_space, _constant, net_arch=arch)
    heads = {"pi": arch, "vf": arch}
    if method == "ppo":
        from stable_baselines3.common.policies import ActorCriticPolicy

        return ActorCriticPolicy(observation_space, action_space, _constant, net_arch=heads)
    from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy

    return RecurrentActorCriticPolicy(
        observation_space,
        action_space,
        _constant,
        net_arch=heads,
        lstm_hidden_size=int(spec["lstm_hidden_size"]),
    )


def _kept(key: str) -> bool:
    return not key.startswith("q_net_target.")  # DQN's target net: not needed to play


def save_policy(policy: Any, spec: dict[str, Any], path: str | Path) -> None:
    """Write ``policy.pt``: the spec, the spaces' shapes and the weights (no target net)."""
    import torch

    state = {k: v.detach().cpu().clone() for k, v in policy.state_dict().items() if _kept(k)}
    shapes = {
        "observation_shape": list(policy.observation_space.shape),
        "n_actions": int(policy.action_space.n),
    }
    torch.save({"spec": {**spec, **shapes}, "state_dict": state}, str(path))


class SB3PolicyAgent:
    """A trained SB3 DQN / PPO / RecurrentPPO policy on the measure interface (flat).

    Args:
        observation_space: The track's observation space (a ``Box``).
        action_space: The track's flat ``Discrete(2n)`` action space.
        deterministic: Greedy actions (default); ``False`` samples from PPO's policy with
            a generator seeded by ``reset(seed)`` (DQN is always greedy).

    The weights come from :meth:`load` (``--weights policy.pt``). Example: the module's.
    """

    interface = "measure"
    action_encoding = "flat"

    def __init__(
        self,
        observation_space: spaces.Space[Any],
        action_space: spaces.Space[Any],
        deterministic: bool = True,
    ) -> None:
        if not isinstance(deterministic, bool):
            raise ValueError(f"deterministic must be true or false; got {deterministic!r}")
        self.observation_space = observation_space
        self.action_space = action_space
        self.deterministic = deterministic
        self.policy: Any = None
        self.recurrent = False
        self._state: Any = None
        self._start = True

    def load(self, path: str) -> None:
        """Rebuild the policy from ``policy.pt`` (weights only; a clear error otherwise)."""
        import torch

        torch.set_num_threads(1)
        saved = torch.load(path, map_location="cpu", weights_only=True)
        if not isinstance(saved, dict) or saved.get("spec", {}).get("format") != FORMAT:
            raise ValueError(f"{path} is not a policy.pt written by baselines.sb3 ({FORMAT})")
        spec = saved["spec"]
        shape = list(getattr(self.observation_space, "shape", ()) or ())
        n = int(getattr(self.action_space, "n", -1))
        if spec["observation_shape"] != shape or spec["n_actions"] != n:
            raise ValueError(
                f"{path} was trained for observations {spec['observation_shape']} and "
                f"{spec['n_actions']} actions; this track has {shape} and {n}"
            )
        policy = build_policy(spec, self.observation_space, self.action_space)
        missing, unexpected = policy.load_state_dict(saved["state_dict"], strict=False)
        if unexpected or any(_kept(k) for k in missing):
            raise ValueError(f"{path}: weights do not fit the policy ({missing}, {unexpected})")
        if spec["method"] == "dqn":
            policy.q_net_target.load_state_dict(policy.q_net.state_dict())
        policy.set_training_mode(False)
        self.policy = policy
        self.recurrent = spec["method"] == "recurrent_ppo"

    def reset(self, seed: int | None) -> None:
        if self.policy is None:
            raise RuntimeError("SB3PolicyAgent needs --weights (a policy.pt)")
        if not self.deterministic:
            import torch

            torch.manual_seed(0 if seed is None else seed % 2**63)
        self._state = None
        self._start = True

    def act(self, observation: Any) -> int:
        obs = np.asarray(observation, dtype=np.float32)
        if self.recurrent:
            action, self._state = self.policy.predict(
                obs,
                state=self._state,
                episode_start=np.array([self._start]),
                deterministic=self.deterministic,
            )
        else:
            action, _ = self.policy.predict(obs, deterministic=self.deterministic)
        self._start = False
        return int(action)
