"""N seeds' Q networks stacked on a leading axis and updated in one step.

A :class:`StackedMLP` holds the weights of ``N`` :class:`~baselines.networks.QNetwork`
MLPs as ``(N, in, out)`` tensors and evaluates them with batched matrix products, one
seed per slice; :class:`StackedAdam` is Adam over those tensors with a step count per
seed (seeds start learning at different times); :class:`StackedDoubleQ` is a
:class:`~baselines.dqn.DoubleQ` made of them. It runs the *same*
:meth:`~baselines.dqn.DoubleQ.td_update` on ``(N, B, ...)`` batches: only the loss (one
mean per seed), the optimiser step (only the seeds marked ``active``) and the target
sync (per seed, on its own update count) are its own.

:class:`StackedOSMBOA` and :class:`StackedDMSOA` are the two agents over stacked value
functions: their ``learn`` is the agents' own method, fed ``(N, B, ...)`` batches.
:class:`CachedOSMBOA` and :class:`CachedDMSOA` are the per-seed agents of a batched run:
their ``explore`` is the agents' own, its greedy choices read from the values the
stacked networks computed for all seeds at once (:meth:`StackedOSMBOA.greedy_values`).

Only MLP value functions stack (``network="mlp"``, ``shared_torso=False``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from baselines.config import DQNConfig
from baselines.dmsoa import DMSOA
from baselines.dqn import DoubleQ, DQNAgent
from baselines.networks import QNetwork
from baselines.osmboa import OSMBOA


def _linears(net: nn.Module) -> list[nn.Linear]:
    layers = [m for m in net.modules() if isinstance(m, nn.Linear)]
    if not isinstance(net, QNetwork) or net.is_image:
        raise ValueError(f"only MLP QNetworks stack; got {type(net).__name__}")
    return layers


class StackedMLP(nn.Module):
    """``N`` MLP Q networks of one shape, evaluated at once on ``(N, M, d)`` inputs.

    Args:
        members: The networks to stack (their current weights are copied).

    Example:
        >>> import torch
        >>> torch.manual_seed(0) and None
        >>> nets = [QNetwork((3,), 2, n_cond=2, hidden_sizes=(8,)) for _ in range(4)]
        >>> stacked = StackedMLP(nets)
        >>> x, c = torch.randn(4, 5, 3), torch.eye(2)[torch.randint(2, (4, 5))]
        >>> out = stacked(x, c)
        >>> out.shape
        torch.Size([4, 5, 2])
        >>> bool(torch.allclose(out[2], nets[2](x[2], c[2]), atol=1e-6))
        True
    """

    is_image = False
    #: :meth:`~baselines.dqn.DoubleQ.td_update` evaluates ``o'`` in a forward of its
    #: own, without grad: with many seeds the step is compute-bound.
    stacked = True

    def __init__(self, members: list[QNetwork]) -> None:
        super().__init__()
        if not members:
            raise ValueError("StackedMLP needs at least one member network")
        layers = [_linears(m) for m in members]
        #: (in, out) of each layer; all weights and biases of a seed are one row of
        #: ``flat`` (weight ``(in, out)`` then bias ``(out,)``, layer after layer), so the
        #: optimiser and the target sync are a few operations on one tensor.
        self.shapes = [(layer.in_features, layer.out_features) for layer in layers[0]]
        rows = [torch.cat([t.detach().reshape(-1) for t in _member_layout(ls)]) for ls in layers]
        self.flat = nn.Parameter(torch.stack(rows).contiguous())

    @property
    def n(self) -> int:
        """Networks stacked."""
        return int(self.flat.shape[0])

    def layers(self, flat: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """``(weight (N, in, out), bias (N, 1, out))`` views of ``flat``, layer by layer."""
        out, start, n = [], 0, flat.shape[0]
        for fan_in, fan_out in self.shapes:
            w = flat[:, start : start + fan_in * fan_out].view(n, fan_in, fan_out)
            start += fan_in * fan_out
            b = flat[:, start : start + fan_out].view(n, 1, fan_out)
            start += fan_out
            out.append((w, b))
        return out

    def forward(self, obs: torch.Tensor, cond: torch.Tensor | None = None) -> torch.Tensor:
        """``(N, M, d)`` observations (and ``(N, M, c)`` one-hots) -> ``(N, M, actions)``."""
        x = obs if cond is None else torch.cat((obs, cond), dim=-1)
        layers = self.layers(self.flat)
        for i, (w, b) in enumerate(layers):
            x = torch.baddbmm(b, x, w)
            if i < len(layers) - 1:
                x = x.relu()
        return x

    def member_state(self, i: int, flat: torch.Tensor | None = None) -> list[torch.Tensor]:
        """Row ``i`` of ``flat`` (default: the weights) in ``nn.Linear`` layout."""
        rows = (self.flat if flat is None else flat).detach()[i : i + 1]
        out: list[torch.Tensor] = []
        for w, b in self.layers(rows):
            out += [w[0].T.contiguous(), b[0, 0].clone()]
        return out

    def member_row(self, tensors: list[torch.Tensor]) -> torch.Tensor:
        """One row of ``flat`` from tensors in ``nn.Linear`` layout (weight, bias, ...)."""
        return torch.cat([(t.T if j % 2 == 0 else t).reshape(-1) for j, t in enumerate(tensors)])

    def copy_to(self, i: int, net: nn.Module) -> None:
        """Write network ``i``'s weights into ``net`` (a member-shaped QNetwork)."""
        with torch.no_grad():
            for p, value in zip(_params(net), self.member_state(i), strict=True):
                p.copy_(value)


def _member_layout(layers: list[nn.Linear]) -> list[torch.Tensor]:
    out: list[torch.Tensor] = []
    for layer in layers:
        out += [layer.weight.T, layer.bias]
    return out


def _params(net: nn.Module) -> list[torch.Tensor]:
    """``net``'s Linear parameters in order (weight, bias, weight, bias, ...)."""
    out: list[torch.Tensor] = []
    for layer in _linears(net):
        out += [layer.weight, layer.bias]
    return out


class StackedAdam:
    """Adam on stacked ``(N, ...)`` parameters, one step count per seed, masked steps.

    The update is ``torch.optim.Adam``'s (no weight decay, no amsgrad): ``m <- lerp(m,
    g, 1 - b1)``, ``v <- b2 v + (1 - b2) g^2``, ``p -= lr / (1 - b1^t) * m / (sqrt(v) /
    sqrt(1 - b2^t) + eps)`` with ``t`` the seed's own step. Seeds not in ``active`` are
    left exactly as they were (parameters, moments and step).

    Example:
        >>> import torch
        >>> p = torch.nn.Parameter(torch.zeros(3, 2))
        >>> opt = StackedAdam([p], lr=0.1)
        >>> p.grad = torch.ones(3, 2)
        >>> opt.step(torch.tensor([True, False, True]))
        >>> p.detach()[:, 0].tolist(), opt.steps.tolist()
        ([-0.09999998658895493, 0.0, -0.09999998658895493], [1.0, 0.0, 1.0])
    """

    def __init__(
        self,
        params: list[nn.Parameter],
        lr: float,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = 1e-8,
    ) -> None:
        self.params = params
        self.lr, (self.beta1, self.beta2), self.eps = lr, betas, eps
        n = int(params[0].shape[0])
        self.steps = torch.zeros(n, dtype=torch.float32)
        self.exp_avg = [torch.zeros_like(p.detach()) for p in params]
        self.exp_avg_sq = [torch.zeros_like(p.detach()) for p in params]

    def step(self, active: torch.Tensor) -> None:
        """One Adam step of the seeds in ``active`` (a bool tensor of length ``N``)."""
        everyone = bool(active.all())
        self.steps += active.to(self.steps.dtype)
        steps = self.steps.to(torch.float64)
        bc1_all = (1 - self.beta1**steps).to(torch.float32)
        bc2_all = (1 - self.beta2**steps).sqrt().to(torch.float32)
        if not everyone:  # no division by 0 in the rows left alone
            bc1_all = torch.where(active, bc1_all, 1.0)
            bc2_all = torch.where(active, bc2_all, 1.0)
        with torch.no_grad():
            for p, m, v in zip(self.params, self.exp_avg, self.exp_avg_sq, strict=True):
                grad = p.grad
                if grad is None:
                    continue
                shape = (-1,) + (1,) * (p.dim() - 1)
                bc1, bc2_sqrt = bc1_all.view(shape), bc2_all.view(shape)
                if everyone:
                    m.lerp_(grad, 1 - self.beta1)
                    v.mul_(self.beta2).addcmul_(grad, grad, value=1 - self.beta2)
                    p.sub_(self.lr * (m / bc1) / ((v.sqrt() / bc2_sqrt).add_(self.eps)))
                    continue
                mask = active.view(shape)
                new_m = torch.lerp(m, grad, 1 - self.beta1)
                new_v = (v * self.beta2).addcmul_(grad, grad, value=1 - self.beta2)
                delta = self.lr * (new_m / bc1) / ((new_v.sqrt() / bc2_sqrt).add_(self.eps))
                m.copy_(torch.where(mask, new_m, m))
                v.copy_(torch.where(mask, new_v, v))
                p.sub_(torch.where(mask, delta, 0.0))

    def zero_grad(self) -> None:
        """Drop the gradients."""
        for p in self.params:
            p.grad = None


class StackedDoubleQ(DoubleQ):
    """``N`` seeds' :class:`~baselines.dqn.DoubleQ` as one, stepped together.

    Built from the members' current online and target networks and Adam state (so a
    run resumed from single-run checkpoints continues); :meth:`export` writes seed
    ``i``'s state back into its member, in the single run's format. ``active`` (a bool
    tensor) names the seeds whose update counts: the others' networks, moments and
    update counts stay as they were.

    Example:
        >>> import torch
        >>> from baselines.config import DQNConfig
        >>> torch.manual_seed(0) and None
        >>> cfg = DQNConfig(hidden_sizes=(8,))
        >>> members = [DoubleQ(lambda: QNetwork((3,), 2, hidden_sizes=(8,)), cfg, "cpu")
        ...            for _ in range(3)]
        >>> q = StackedDoubleQ(members, cfg)
        >>> q.active = torch.tensor([True, True, False])
        >>> obs, act = torch.zeros(3, 4, 3), torch.zeros(3, 4, 1, dtype=torch.long)
        >>> ret, disc, w = torch.ones(3, 4), torch.zeros(3, 4), torch.ones(3, 4)
        >>> td, loss, _ = q.td_update(obs, act, ret, disc, obs, w)
        >>> td.shape, loss.shape, q.seed_updates.tolist()
        (torch.Size([3, 4]), (3,), [1, 1, 0])
    """

    def __init__(self, members: list[DoubleQ], cfg: DQNConfig) -> None:
        if cfg.max_grad_norm > 0:
            raise ValueError("a batched run needs max_grad_norm = 0 (no per-seed clipping)")
        self.cfg = cfg
        self.online = StackedMLP([m.online for m in members])  # type: ignore[misc]
        self.target = StackedMLP([m.target for m in members])  # type: ignore[misc]
        self.target.requires_grad_(False)
        self.optimizer = StackedAdam(list(self.online.parameters()), lr=cfg.lr)  # type: ignore[assignment]
        #: Each seed's update count (``updates``, the single count, stays 0).
        self.seed_updates = np.array([m.updates for m in members], dtype=np.int64)
        self.updates = 0
        self.active = torch.ones(len(members), dtype=torch.bool)
        for i, member in enumerate(members):
            self._import_adam(i, member)

    # ----------------------------------------------------------- the step
    def loss(self, q: torch.Tensor, y: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
        """Each seed's IS-weighted mean loss, shape ``(N,)``."""
        if self.cfg.loss == "huber":
            per = torch.nn.functional.smooth_l1_loss(q, y, reduction="none")
        else:
            per = (y - q).square()
        return (weights * per).mean(-1)

    def loss_value(self, loss: torch.Tensor) -> Any:
        """The per-seed losses as a numpy array."""
        return loss.detach().numpy()

    def apply(self, loss: torch.Tensor) -> None:
        """One Adam step of the active seeds on their own losses; per-seed target sync."""
        opt: StackedAdam = self.optimizer  # type: ignore[assignment]
        opt.zero_grad()
        loss.sum().backward()  # type: ignore[no-untyped-call]
        opt.step(self.active)
        active = self.active.numpy()
        self.seed_updates[active] += 1
        due = active & (self.seed_updates % self.cfg.target_update_interval == 0)
        if due.any():
            self.sync_rows(torch.from_numpy(due))

    def sync(self) -> None:
        """Target sync of every seed."""
        online: StackedMLP = self.online  # type: ignore[assignment]
        self.sync_rows(torch.ones(online.n, dtype=torch.bool))

    def sync_rows(self, rows: torch.Tensor) -> None:
        """Copy (``tau = 1``) or Polyak-average the online weights of ``rows`` into the
        targets."""
        with torch.no_grad():
            for t, o in zip(self.target.parameters(), self.online.parameters(), strict=True):
                mix = o if self.cfg.tau >= 1.0 else torch.lerp(t, o, self.cfg.tau)
                t[rows] = mix[rows]

    # ----------------------------------------------------- member states
    def _import_adam(self, i: int, member: DoubleQ) -> None:
        opt: StackedAdam = self.optimizer  # type: ignore[assignment]
        online: StackedMLP = self.online  # type: ignore[assignment]
        states = [member.optimizer.state.get(p, {}) for p in _params(member.online)]
        if not any(states):
            return
        opt.steps[i] = float(states[0]["step"])
        opt.exp_avg[0][i] = online.member_row([s["exp_avg"] for s in states])
        opt.exp_avg_sq[0][i] = online.member_row([s["exp_avg_sq"] for s in states])

    def export(self, i: int, member: DoubleQ, optimizer: bool = True) -> None:
        """Write seed ``i``'s networks, update count (and Adam state) into ``member``."""
        online: StackedMLP = self.online  # type: ignore[assignment]
        target: StackedMLP = self.target  # type: ignore[assignment]
        online.copy_to(i, member.online)
        target.copy_to(i, member.target)
        member.updates = int(self.seed_updates[i])
        opt: StackedAdam = self.optimizer  # type: ignore[assignment]
        if not optimizer or opt.steps[i] == 0:
            return
        step = float(opt.steps[i])
        moments = zip(
            online.member_state(i, opt.exp_avg[0]),
            online.member_state(i, opt.exp_avg_sq[0]),
            strict=True,
        )
        for p, (m, v) in zip(_params(member.online), moments, strict=True):
            member.optimizer.state[p] = {
                "step": torch.tensor(step, dtype=torch.float32),
                "exp_avg": m,
                "exp_avg_sq": v,
            }


class _Stacked:
    """A stacked agent: its value functions are its members', stacked (mixin)."""

    members: list[DQNAgent]
    values: dict[str, DoubleQ]
    cfg: DQNConfig

    def _value(self, name: str, make_net: Any) -> DoubleQ:
        return StackedDoubleQ([m.values[name] for m in self.members], self.cfg)

    def set_active(self, active: np.ndarray) -> None:
        """The seeds whose updates count in the next :meth:`learn`."""
        mask = torch.as_tensor(active, dtype=torch.bool)
        for v in self.values.values():
            assert isinstance(v, StackedDoubleQ)
            v.active = mask

    def export(self, i: int, optimizer: bool = True) -> None:
        """Write seed ``i``'s state into its member agent (for saving, validating)."""
        for name, v in self.values.items():
            assert isinstance(v, StackedDoubleQ)
            v.export(i, self.members[i].values[name], optimizer)

    def export_updates(self, i: int) -> None:
        """Only the update counts of seed ``i`` (cheap: read by the logs every step)."""
        for name, v in self.values.items():
            assert isinstance(v, StackedDoubleQ)
            self.members[i].values[name].updates = int(v.seed_updates[i])


def _check_members(members: list[DQNAgent]) -> DQNConfig:
    if not members:
        raise ValueError("a stacked agent needs at least one member")
    cfg = members[0].cfg
    if cfg.network != "mlp" or cfg.shared_torso:
        raise ValueError(
            "batched training stacks MLP value functions only (network='mlp', "
            f"shared_torso=False); got network={cfg.network!r}, shared_torso={cfg.shared_torso}"
        )
    if any(m.cfg != cfg for m in members):
        raise ValueError("the members of a stacked agent must share one DQNConfig")
    return cfg


class StackedOSMBOA(_Stacked, OSMBOA):
    """The OSMBOA members of a batched run as one learner (``learn``: OSMBOA's own).

    Example:
        >>> import gymnasium as gym
        >>> import acnomdp_envs
        >>> env = gym.make("ACNOMDP-CartPole-v0")
        >>> members = [OSMBOA(env.observation_space, env.action_space, seed=s) for s in range(3)]
        >>> stacked = StackedOSMBOA(members)
        >>> stacked.greedy_values(np.zeros((3, 5), np.float32)).shape
        (3, 4)
    """

    def __init__(self, members: list[DQNAgent]) -> None:
        self.members = members
        first = members[0]
        super().__init__(
            first.observation_space,
            first.action_space,
            config=_check_members(members),
            flag_column=first.flag_column,
        )

    def greedy_values(self, x: np.ndarray) -> np.ndarray:
        """``Q(x_i, .)`` of every seed ``i`` for ``x`` of shape ``(N, d)``: ``(N, 2n)``."""
        with torch.no_grad():
            q = self.values["q"].online(torch.as_tensor(x)[:, None, :])
        out: np.ndarray = q[:, 0].numpy()
        return out


class StackedDMSOA(_Stacked, DMSOA):
    """The DMSOA members of a batched run as one learner (``learn``: DMSOA's own).

    Example:
        >>> import gymnasium as gym
        >>> import acnomdp_envs
        >>> env = gym.make("ACNOMDP-CartPole-v0", interface="macro")
        >>> members = [DMSOA(env.observation_space, env.action_space, seed=s) for s in range(2)]
        >>> q_c, q_m = StackedDMSOA(members).greedy_values(np.zeros((2, 4), np.float32))
        >>> q_c.shape, q_m.shape  # Q_c(x), and Q_m(x, c) for every control c
        ((2, 2), (2, 2, 3))
    """

    def __init__(self, members: list[DQNAgent]) -> None:
        self.members = members
        first = members[0]
        assert isinstance(first, DMSOA)
        super().__init__(
            first.observation_space,
            first.action_space,
            config=_check_members(members),
            flag_column=first.flag_column,
            max_repeat=first.max_repeat,
            sensors=first.sensors,
        )

    def greedy_values(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``Q_c(x_i)`` ``(N, n)`` and ``Q_m(x_i, c)`` for every control ``(N, n, K)``."""
        n, nc = x.shape[0], self.n_controls
        with torch.no_grad():
            t = torch.as_tensor(x)[:, None, :]
            q_c = self.values["q_c"].online(t)[:, 0]
            cond = self._eye[None].expand(n, nc, nc)
            q_m = self.values["q_m"].online(t.expand(n, nc, t.shape[-1]), cond)
        return q_c.numpy(), q_m.numpy()


class CachedOSMBOA(OSMBOA):
    """OSMBOA whose greedy action during training is read from ``cached`` (its row of
    :meth:`StackedOSMBOA.greedy_values`); ``explore`` is OSMBOA's own.

    Example:
        >>> import gymnasium as gym
        >>> import acnomdp_envs
        >>> env = gym.make("ACNOMDP-CartPole-v0")
        >>> agent = CachedOSMBOA(env.observation_space, env.action_space, seed=0)
        >>> agent.cached = np.array([0.0, 3.0, 1.0, 2.0])
        >>> agent.explore(np.zeros(5, np.float32), epsilon=0.0)[0]
        1
    """

    cached: np.ndarray
    weights_name = "OSMBOA"

    def greedy(self, x: np.ndarray) -> int:
        """``argmax`` of the cached values."""
        return int(np.argmax(self.cached))


class CachedDMSOA(DMSOA):
    """DMSOA whose greedy choices during training are read from ``cached`` (its rows of
    :meth:`StackedDMSOA.greedy_values`); ``explore`` is DMSOA's own.

    Example:
        >>> import gymnasium as gym
        >>> import acnomdp_envs
        >>> env = gym.make("ACNOMDP-CartPole-v0", interface="macro")
        >>> agent = CachedDMSOA(env.observation_space, env.action_space, seed=0)
        >>> agent.cached = (np.array([0.0, 1.0]), np.array([[0, 0, 1.0], [0, 2.0, 1]]))
        >>> agent.explore(np.zeros(4, np.float32), epsilon=0.0)  # control 1, k = 2
        (3, array([1, 1]))
    """

    cached: tuple[np.ndarray, np.ndarray]
    weights_name = "DMSOA"

    def _choose(self, x: np.ndarray, control: int | None) -> tuple[int, int]:
        q_c, q_m = self.cached
        if control is None:
            control = int(np.argmax(q_c))
        return control, int(np.argmax(q_m[control]))


#: The stacked learner and the per-seed agent class of each agent name.
STACKED: dict[str, tuple[type[Any], type[DQNAgent]]] = {
    "osmboa": (StackedOSMBOA, CachedOSMBOA),
    "dmsoa": (StackedDMSOA, CachedDMSOA),
}
