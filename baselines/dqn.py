"""The shared double-DQN core of OSMBOA and DMSOA.

:class:`DoubleQ` is one value function with its online and target networks and its
optimiser; its :meth:`~DoubleQ.td_update` is the double-DQN step on reduced
(n-step / semi-MDP) transitions::

    a*  = argmax_a Q(o', a; theta)               # online network picks
    y   = R + discount * Q(o', a*; theta^-)      # target network evaluates
    L   = mean_i  w_i (y_i - Q(o_i, a_i; theta))^2

where ``discount`` already holds ``gamma**(env steps)`` (0 after a termination).
:class:`DQNAgent` is the base of both agents: the leaderboard protocol (``reset``,
``act``, ``load``), the training API the trainer drives (``explore``, ``learn``,
``transition``), saving and checkpoint state.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces
from torch import nn

from baselines.config import DQNConfig, apply_overrides, from_dict, to_dict
from baselines.networks import ObsPipeline, QNetwork
from baselines.replay import Batch


class DoubleQ:
    """Online and target Q networks, Adam, and the double-DQN TD update.

    Args:
        make_net: Builds a fresh :class:`~baselines.networks.QNetwork`.
        cfg: The learner settings (lr, loss, clipping, target sync).
        device: Torch device.

    Example:
        >>> import torch
        >>> from baselines.config import DQNConfig
        >>> from baselines.networks import QNetwork
        >>> torch.manual_seed(0) and None
        >>> q = DoubleQ(lambda: QNetwork((3,), 2, hidden_sizes=(8,)), DQNConfig(), "cpu")
        >>> obs, act = torch.zeros(4, 3), torch.zeros(4, 1, dtype=torch.long)
        >>> ret, disc, w = torch.ones(4), torch.zeros(4), torch.ones(4)
        >>> td, loss, next_a = q.td_update(obs, act, ret, disc, obs, w)
        >>> td.shape, next_a.shape
        (torch.Size([4]), torch.Size([4, 1]))
    """

    def __init__(self, make_net: Callable[[], nn.Module], cfg: DQNConfig, device: str) -> None:
        self.cfg = cfg
        self.online = make_net().to(device)
        self.target = copy.deepcopy(self.online)
        self.target.requires_grad_(False)
        self.optimizer = torch.optim.Adam(self.online.parameters(), lr=cfg.lr, fused=True)
        self.updates = 0

    def td_update(
        self,
        obs: torch.Tensor,
        actions: torch.Tensor,
        returns: torch.Tensor,
        discounts: torch.Tensor,
        next_obs: torch.Tensor,
        weights: torch.Tensor,
        cond: torch.Tensor | None = None,
        next_cond: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, float, torch.Tensor]:
        """One gradient step; returns ``(|td|, loss, online argmax at o')``.

        Vector observations may carry a leading seed axis (``(seeds, B, d)``, actions
        ``(seeds, B, 1)``): every reduction is over the last axes, so the same step
        serves :class:`~baselines.stacked.StackedDoubleQ`.
        """
        # compute-bound (images, stacked seeds): no backward through o'
        if getattr(self.online, "is_image", False) or getattr(self.online, "stacked", False):
            q_all = self.online(obs, cond)
            with torch.no_grad():
                q_next_online = self.online(next_obs, next_cond)
        else:  # overhead-bound: one online forward over (o, o'), o' read without grad
            # dim -2 is the batch of vectors: (B, d), or (seeds, B, d) for a StackedDoubleQ
            n = obs.shape[-2]
            both_cond = (
                None if cond is None or next_cond is None else torch.cat((cond, next_cond), -2)
            )
            q_both = self.online(torch.cat((obs, next_obs), -2), both_cond)
            q_all, q_next_online = q_both[..., :n, :], q_both[..., n:, :].detach()
        q = q_all.gather(-1, actions).squeeze(-1)
        with torch.no_grad():
            next_actions = q_next_online.argmax(-1, keepdim=True)
            next_q = self.target(next_obs, next_cond).gather(-1, next_actions).squeeze(-1)
            y = returns + discounts * next_q
        td = y - q
        loss = self.loss(q, y, weights)
        self.apply(loss)
        return td.detach().abs(), self.loss_value(loss), next_actions

    def loss_value(self, loss: torch.Tensor) -> Any:
        """The loss as reported to the trainer (a float; one per seed when stacked)."""
        return float(loss.detach())

    def loss(self, q: torch.Tensor, y: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
        """The IS-weighted loss of values ``q`` against targets ``y`` (MSE or Huber)."""
        if self.cfg.loss == "huber":
            return (weights * F.smooth_l1_loss(q, y, reduction="none")).mean()
        return (weights * (y - q).square()).mean()

    def apply(self, loss: torch.Tensor) -> None:
        """One optimiser step on ``loss`` (clipping, update count, target sync)."""
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()  # type: ignore[no-untyped-call]
        if self.cfg.max_grad_norm > 0:
            torch.nn.utils.clip_grad_norm_(self.online.parameters(), self.cfg.max_grad_norm)
        self.optimizer.step()
        self.updates += 1
        if self.updates % self.cfg.target_update_interval == 0:
            self.sync()

    def sync(self) -> None:
        """Copy (``tau = 1``) or Polyak-average (``tau < 1``) online into target."""
        with torch.no_grad():
            if self.cfg.tau >= 1.0:
                self.target.load_state_dict(self.online.state_dict())
            else:
                for t, o in zip(self.target.parameters(), self.online.parameters(), strict=True):
                    t.lerp_(o, self.cfg.tau)

    def state_dict(self) -> dict[str, Any]:
        """Online, target, optimiser and update count."""
        return {
            "online": self.online.state_dict(),
            "target": self.target.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "updates": self.updates,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`."""
        self.online.load_state_dict(state["online"])
        self.target.load_state_dict(state["target"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.updates = int(state["updates"])


class DQNAgent:
    """Base of OSMBOA and DMSOA: leaderboard protocol plus the training API.

    Subclasses set ``interface``, build their :class:`DoubleQ` value functions in
    ``_build`` and implement ``greedy``, ``explore`` and ``learn``.

    Args:
        observation_space: The AC-NOMDP observation space.
        action_space: Its flat ``Discrete`` action space.
        config: A :class:`~baselines.config.DQNConfig` (default: the paper's).
        device: Torch device.
        seed: Seeds the exploration RNG.
        **overrides: Fields of ``config`` given as strings or values.
    """

    interface: ClassVar[str]
    action_encoding = "flat"
    value_names: ClassVar[tuple[str, ...]]
    #: The class name the saved weights carry (default: this class's; a training-only
    #: subclass saves weights its parent loads).
    weights_name: ClassVar[str | None] = None

    def __init__(
        self,
        observation_space: spaces.Space[Any],
        action_space: spaces.Space[Any],
        config: DQNConfig | None = None,
        device: str = "cpu",
        seed: int | None = None,
        flag_column: bool | None = None,
        **overrides: Any,
    ) -> None:
        if not isinstance(action_space, spaces.Discrete):
            raise ValueError(
                f"{type(self).__name__} needs the flat Discrete action encoding; got {action_space}"
            )
        cfg = config or DQNConfig()
        if overrides:
            cfg = apply_overrides(cfg, {k: str(v) for k, v in overrides.items()})
        self.cfg = cfg
        self.observation_space = observation_space
        self.action_space = action_space
        self.device = device
        self.flag_column = self.interface == "measure" if flag_column is None else flag_column
        self.rng = np.random.default_rng(seed)
        self._new_episode = True
        self._build()

    # -------------------------------------------------------------- building
    def _build(self) -> None:
        self.pipeline = ObsPipeline(
            self.observation_space, self.cfg.frame_stack, flag_column=self.flag_column
        )
        self.values: dict[str, DoubleQ] = {}

    def _value(self, name: str, make_net: Callable[[], nn.Module]) -> DoubleQ:
        """The value function ``name`` (a fresh :class:`DoubleQ`; a stacked agent
        builds a :class:`~baselines.stacked.StackedDoubleQ` of its members' instead)."""
        return DoubleQ(make_net, self.cfg, self.device)

    def _net(self, n_actions: int, n_cond: int = 0) -> Callable[[], QNetwork]:
        shape, cfg = self.pipeline.shape, self.cfg
        return lambda: QNetwork(shape, n_actions, n_cond, cfg.network, cfg.hidden_sizes)

    def _tensor(self, x: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(x, device=self.device)

    # ------------------------------------------------------ leaderboard API
    def reset(self, seed: int | None = None) -> None:
        """Start an episode (the next ``act`` observation is a reset observation)."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self._new_episode = True

    def act(self, observation: Any) -> int:
        """The greedy action for a raw AC-NOMDP observation."""
        if self._new_episode:
            x = self.pipeline.reset(observation)
            self._new_episode = False
        else:
            x = self.pipeline(observation)
        return self.greedy(x)

    def greedy(self, x: np.ndarray) -> int:
        """The greedy flat action for a preprocessed observation."""
        raise NotImplementedError

    # --------------------------------------------------------- training API
    def explore(self, x: np.ndarray, epsilon: float) -> tuple[int, np.ndarray]:
        """An epsilon-greedy flat action and the action row stored in replay."""
        raise NotImplementedError

    def learn(self, batch: Batch) -> tuple[np.ndarray, float]:
        """One update on ``batch``; returns new priorities' ``|td|`` and the loss."""
        raise NotImplementedError

    @property
    def action_dims(self) -> int:
        """Integers per stored action row."""
        return 1

    def transition(self, reward: float, info: dict[str, Any]) -> tuple[float, float]:
        """``(reward, discount)`` of one decision (a one-step decision: ``gamma``)."""
        return reward, self.cfg.gamma

    def _batch(self, b: Batch) -> tuple[torch.Tensor, ...]:
        t = self._tensor
        return (
            t(b.obs),
            t(b.actions),
            t(b.returns),
            t(b.discounts),
            t(b.next_obs),
            t(b.weights),
        )

    # ------------------------------------------------------------ weights
    def _meta(self) -> dict[str, Any]:
        return {"flag_column": self.flag_column}

    def save(self, path: str | Path) -> None:
        """Save the online networks and the settings (small: no optimiser, no target)."""
        torch.save(
            {
                "agent": self.weights_name or type(self).__name__,
                "dqn_config": to_dict(self.cfg),
                "meta": self._meta(),
                "online": {k: v.online.state_dict() for k, v in self.values.items()},
            },
            path,
        )

    def load(self, path: str | Path) -> None:
        """Load weights saved by :meth:`save` (rebuilds the networks from their settings)."""
        data = torch.load(path, map_location=self.device, weights_only=True)
        if data["agent"] != type(self).__name__:
            raise ValueError(f"{path} holds {data['agent']} weights, not {type(self).__name__}")
        self.cfg = from_dict(DQNConfig, data["dqn_config"])
        for key, value in data["meta"].items():
            setattr(self, key, value)
        self._build()
        for name, state in data["online"].items():
            self.values[name].online.load_state_dict(state)
            self.values[name].target.load_state_dict(state)
        for v in self.values.values():
            v.online.eval()

    # --------------------------------------------------------- checkpoints
    def state_dict(self) -> dict[str, Any]:
        """Everything to resume training: networks, optimisers, RNG."""
        return {
            "values": {k: v.state_dict() for k, v in self.values.items()},
            "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`."""
        for k, v in state["values"].items():
            self.values[k].load_state_dict(v)
        self.rng.bit_generator.state = state["rng"]
