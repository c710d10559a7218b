"""DMSOA: ``Q_c(o)`` picks the control, ``Q_m(o, a_c)`` picks the repeat ``k``.

Both are double DQNs on the same transitions, as in the paper's equations::

    Y^c = R + d Q_c^-(o', argmax_a Q_c(o', a))
    Y^m = R + d Q_m^-((o', a_c'), argmax_k Q_m((o', a_c'), k)),  a_c' = argmax Q_c(o')

with the control entering ``Q_m`` one-hot (constant planes for images). With
``shared_torso`` both are heads of one network (:class:`~baselines.networks.TwoHeadQNetwork`:
the control one-hot joins the torso's features), trained with one optimiser on the sum
of the two losses; the targets are the same. ``R`` and
``d`` follow the semi-MDP: a k-step macro action pays ``sum_i gamma**i r_i`` and
bootstraps with ``gamma**k`` (``discount_mode="per_decision"`` reproduces the paper's
code: plain sum, ``gamma`` per decision). The flat macro action is
``a = control + n * (k - 1)``.

With ``m`` sensors (the macro env's ``sensors=``; ``sensors=m`` here) the sensor that
reads the k-th state is chosen with the control: ``Q_c`` values the ``n * m`` pairs
(control, sensor) and ``Q_m`` the repeat given the pair, so ``k`` can depend on how
good the closing reading will be. The flat action is the env's
``control + n * (k - 1) + n * K * (sensor - 1)``; ``m = 1`` is the action above.
An extra third head would make the sensor's value independent of the control; the
pair keeps DMSOA's two heads and its targets unchanged.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from baselines.dqn import DoubleQ, DQNAgent
from baselines.networks import TwoHeadQNetwork
from baselines.replay import Batch


class DMSOA(DQNAgent):
    """Dynamic multi-step observationless agent (double DQN, two heads).

    Args:
        max_repeat: ``K``; the flat action space is ``Discrete(n * K * sensors)``.
        sensors: ``m``, the number of the env's sensors (1 without ``sensors=``).
        **kwargs: As :class:`~baselines.dqn.DQNAgent`.

    Example:
        >>> import gymnasium as gym
        >>> import acnomdp_envs
        >>> env = gym.make("ACNOMDP-CartPole-v0", interface="macro")
        >>> agent = DMSOA(env.observation_space, env.action_space, max_repeat=3, seed=0)
        >>> agent.n_controls, agent.max_repeat
        (2, 3)
        >>> r, d = agent.transition(3.2, {"step_rewards": (1.1, 1.1, 1.0)})
        >>> round(r, 6), round(d, 6)  # 1.1 + 0.99 * 1.1 + 0.99**2 * 1.0, gamma**3
        (3.1691, 0.970299)
    """

    interface = "macro"

    def __init__(self, *args: Any, max_repeat: int = 3, sensors: int = 1, **kwargs: Any) -> None:
        if isinstance(sensors, bool) or not isinstance(sensors, int) or sensors < 1:
            raise ValueError(
                f"sensors must be the number of the env's sensors (>= 1); got {sensors!r}"
            )
        self.max_repeat = int(max_repeat)
        self.sensors = sensors
        super().__init__(*args, **kwargs)

    def _meta(self) -> dict[str, Any]:
        meta = {**super()._meta(), "max_repeat": self.max_repeat}
        if self.sensors > 1:
            meta["sensors"] = self.sensors
        return meta

    def _build(self) -> None:
        super()._build()
        n_flat = int(self.action_space.n)  # type: ignore[attr-defined]
        if n_flat % (self.max_repeat * self.sensors):
            raise ValueError(
                f"Discrete({n_flat}) is not n * max_repeat * sensors "
                f"(max_repeat={self.max_repeat}, sensors={self.sensors})"
            )
        #: ``Q_c``'s choices: the (control, sensor) pairs, ``n * m``.
        self.n_controls = n_flat // self.max_repeat
        #: The env's controls ``n``.
        self.n_base = self.n_controls // self.sensors
        cfg, shape = self.cfg, self.pipeline.shape
        if cfg.shared_torso:
            self.values = {
                "q": DoubleQ(
                    lambda: TwoHeadQNetwork(
                        shape, self.n_controls, self.max_repeat, cfg.network, cfg.hidden_sizes
                    ),
                    cfg,
                    self.device,
                )
            }
            self.q = self.values["q"]
        else:
            self.values = {
                "q_c": self._value("q_c", self._net(self.n_controls)),
                "q_m": self._value("q_m", self._net(self.max_repeat, self.n_controls)),
            }
            self.q_c, self.q_m = self.values["q_c"], self.values["q_m"]
        self._eye = torch.eye(self.n_controls, device=self.device)
        self._gammas = self.cfg.gamma ** np.arange(self.max_repeat + 1)

    @property
    def action_dims(self) -> int:
        """Stored action row: ``(control, k - 1)``."""
        return 2

    def _choose(self, x: np.ndarray, control: int | None) -> tuple[int, int]:
        with torch.no_grad():
            t = self._tensor(x).unsqueeze(0)
            if self.cfg.shared_torso:
                net = self._two_head(self.q.online)
                f = net(t)
                if control is None:
                    control = int(net.q_c(f).argmax())
                k_index = int(net.q_m(f, self._eye[control : control + 1]).argmax())
                return control, k_index
            if control is None:
                control = int(self.q_c.online(t).argmax())
            k_index = int(self.q_m.online(t, self._eye[control : control + 1]).argmax())
        return control, k_index

    def greedy(self, x: np.ndarray) -> int:
        """``a_c = argmax Q_c(x)``, ``k = argmax Q_m(x, a_c)`` as a flat action."""
        control, k_index = self._choose(x, None)
        return self.flat(control, k_index)

    def flat(self, choice: int, k_index: int) -> int:
        """The env's flat action of ``Q_c``'s choice (control, sensor) and ``k - 1``.

        Example:
            >>> import gymnasium as gym
            >>> import acnomdp_envs
            >>> from acnomdp_envs.rules.sensors import Sensor
            >>> two = [Sensor("a", 0.5), Sensor("b", 0.1, features=[0])]
            >>> env = gym.make("ACNOMDP-CartPole-v0", interface="macro", sensors=two)
            >>> agent = DMSOA(env.observation_space, env.action_space, sensors=2, seed=0)
            >>> agent.n_controls, agent.n_base, agent.flat(3, 2)  # control 1, sensor 2, k 3
            (4, 2, 11)
        """
        control, sensor_index = choice % self.n_base, choice // self.n_base
        return control + self.n_base * k_index + self.n_base * self.max_repeat * sensor_index

    def explore(self, x: np.ndarray, epsilon: float) -> tuple[int, np.ndarray]:
        """Control and ``k`` each random with probability ``epsilon``, else greedy."""
        rng = self.rng
        control = int(rng.integers(self.n_controls)) if rng.random() < epsilon else None
        random_k = rng.random() < epsilon
        if control is None or not random_k:
            control, k_index = self._choose(x, control)
        if random_k:
            k_index = int(rng.integers(self.max_repeat))
        return self.flat(control, k_index), np.array([control, k_index], np.int64)

    def transition(self, reward: float, info: dict[str, Any]) -> tuple[float, float]:
        """Semi-MDP ``(sum_i gamma**i r_i, gamma**k)`` or the paper's ``(sum r_i, gamma)``."""
        if self.cfg.discount_mode == "per_decision":
            return reward, self.cfg.gamma
        rewards = info["step_rewards"]
        k = len(rewards)
        return float(np.dot(self._gammas[:k], rewards)), float(self._gammas[k])

    def learn(self, batch: Batch) -> tuple[np.ndarray, float]:
        """One step of ``Q_c`` and one of ``Q_m``; priority: the mean of both ``|td|``."""
        obs, actions, returns, discounts, next_obs, weights = self._batch(batch)
        controls, k_index = actions[..., :1], actions[..., 1:]  # (B, 1) or (seeds, B, 1)
        if self.cfg.shared_torso:
            return self._learn_shared(obs, controls, k_index, returns, discounts, next_obs, weights)
        td_c, loss_c, next_controls = self.q_c.td_update(
            obs, controls, returns, discounts, next_obs, weights
        )
        td_m, loss_m, _ = self.q_m.td_update(
            obs,
            k_index,
            returns,
            discounts,
            next_obs,
            weights,
            self._eye[controls[..., 0]],
            self._eye[next_controls[..., 0]],
        )
        return (0.5 * (td_c + td_m)).cpu().numpy(), loss_c + loss_m

    @staticmethod
    def _two_head(module: torch.nn.Module) -> TwoHeadQNetwork:
        assert isinstance(module, TwoHeadQNetwork)
        return module

    def _learn_shared(
        self,
        obs: torch.Tensor,
        controls: torch.Tensor,
        k_index: torch.Tensor,
        returns: torch.Tensor,
        discounts: torch.Tensor,
        next_obs: torch.Tensor,
        weights: torch.Tensor,
    ) -> tuple[np.ndarray, float]:
        """The same two double-DQN targets, one torso: one step on the summed loss."""
        net, target = self._two_head(self.q.online), self._two_head(self.q.target)
        features = net(obs)
        q_c = net.q_c(features).gather(1, controls).squeeze(1)
        q_m = net.q_m(features, self._eye[controls[:, 0]]).gather(1, k_index).squeeze(1)
        with torch.no_grad():
            next_f = net(next_obs)
            next_c = net.q_c(next_f).argmax(1, keepdim=True)
            one_hot = self._eye[next_c[:, 0]]
            next_k = net.q_m(next_f, one_hot).argmax(1, keepdim=True)
            target_f = target(next_obs)
            y_c = returns + discounts * target.q_c(target_f).gather(1, next_c).squeeze(1)
            y_m = returns + discounts * target.q_m(target_f, one_hot).gather(1, next_k).squeeze(1)
        loss = self.q.loss(q_c, y_c, weights) + self.q.loss(q_m, y_m, weights)
        self.q.apply(loss)
        td = 0.5 * ((y_c - q_c).detach().abs() + (y_m - q_m).detach().abs())
        return td.cpu().numpy(), float(loss.detach())
