"""Q networks (MLP, Nature-DQN CNN) and the agent-side observation preprocessing.

A :class:`QNetwork` maps an observation, optionally with a one-hot conditioning vector
(DMSOA's ``Q_m(o, a_c)``), to one value per action. Vectors get the one-hot
concatenated; images get it as constant planes, one per control action.

Images are preprocessed on the agent's side (:class:`ObsPipeline`), so a trained agent
plays the raw AC-NOMDP observation through the leaderboard protocol: the freshness
column is read and dropped, frames are converted to grayscale, area-resized to 84x84
and stacked (4); the freshness flag becomes one more constant plane.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from torch import nn


class QNetwork(nn.Module):
    """``Q(o[, c]) -> R^n_actions``: an MLP for vectors, the Nature-DQN CNN for frames.

    Args:
        obs_shape: ``(d,)`` for vectors or ``(C, 84, 84)`` uint8 frames.
        n_actions: Output size.
        n_cond: Size of the one-hot conditioning input (0: none).
        network: ``"mlp"`` or ``"cnn"``.
        hidden_sizes: MLP hidden layers.

    Example:
        >>> import torch
        >>> q = QNetwork((4,), n_actions=3, n_cond=2, hidden_sizes=(16,))
        >>> q(torch.zeros(5, 4), torch.eye(2)[[0, 1, 0, 1, 0]]).shape
        torch.Size([5, 3])
    """

    def __init__(
        self,
        obs_shape: tuple[int, ...],
        n_actions: int,
        n_cond: int = 0,
        network: str = "mlp",
        hidden_sizes: tuple[int, ...] = (128,),
    ) -> None:
        super().__init__()
        self.n_cond = n_cond
        self.is_image = network == "cnn"
        self.head: nn.Module
        if self.is_image:
            channels = obs_shape[0] + n_cond
            self.body = nn.Sequential(
                nn.Conv2d(channels, 32, 8, stride=4),
                nn.ReLU(),
                nn.Conv2d(32, 64, 4, stride=2),
                nn.ReLU(),
                nn.Conv2d(64, 64, 3, stride=1),
                nn.ReLU(),
                nn.Flatten(),
            )
            with torch.no_grad():
                flat = self.body(torch.zeros(1, channels, *obs_shape[1:])).shape[1]
            self.head = nn.Sequential(nn.Linear(flat, 512), nn.ReLU(), nn.Linear(512, n_actions))
        elif network == "mlp":
            layers: list[nn.Module] = []
            size = int(np.prod(obs_shape)) + n_cond
            for h in hidden_sizes:
                layers += [nn.Linear(size, h), nn.ReLU()]
                size = h
            self.body = nn.Sequential(*layers)
            self.head = nn.Linear(size, n_actions)
        else:
            raise ValueError(f"network must be 'mlp' or 'cnn'; got {network!r}")

    def forward(self, obs: torch.Tensor, cond: torch.Tensor | None = None) -> torch.Tensor:
        """Action values for a batch of observations (and conditioning one-hots)."""
        if self.is_image:
            x = obs.float() / 255.0
            if cond is not None:
                planes = cond[:, :, None, None].expand(-1, -1, x.shape[2], x.shape[3])
                x = torch.cat((x, planes), dim=1)
        else:
            x = obs if cond is None else torch.cat((obs, cond), dim=1)
        out: torch.Tensor = self.head(self.body(x))
        return out


class TwoHeadQNetwork(nn.Module):
    """DMSOA with one shared torso: ``Q_c(o)`` and ``Q_m(o, a_c)`` from the same features.

    The torso is :class:`QNetwork`'s body up to its last hidden layer (the Nature CNN
    and its 512 units, or the MLP); ``Q_c`` is a linear head on the features and
    ``Q_m`` a linear head on the features with the control one-hot appended (the
    separate-network DMSOA feeds the control in as input planes instead).

    Example:
        >>> import torch
        >>> q = TwoHeadQNetwork((4,), n_controls=2, n_repeats=3, hidden_sizes=(16,))
        >>> f = q(torch.zeros(5, 4))
        >>> q.q_c(f).shape, q.q_m(f, torch.eye(2)[[0, 1, 0, 1, 0]]).shape
        (torch.Size([5, 2]), torch.Size([5, 3]))
    """

    def __init__(
        self,
        obs_shape: tuple[int, ...],
        n_controls: int,
        n_repeats: int,
        network: str = "mlp",
        hidden_sizes: tuple[int, ...] = (128,),
    ) -> None:
        super().__init__()
        base = QNetwork(obs_shape, 1, 0, network, hidden_sizes)
        self.is_image = base.is_image
        if base.is_image:
            assert isinstance(base.head, nn.Sequential)
            hidden = base.head[0]
            assert isinstance(hidden, nn.Linear)
            self.body = nn.Sequential(base.body, hidden, nn.ReLU())
            size = hidden.out_features
        else:
            assert isinstance(base.head, nn.Linear)
            self.body = base.body
            size = base.head.in_features
        self.head_c = nn.Linear(size, n_controls)
        self.head_m = nn.Linear(size + n_controls, n_repeats)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """The torso's features of a batch of observations."""
        x = obs.float() / 255.0 if self.is_image else obs
        out: torch.Tensor = self.body(x)
        return out

    def q_c(self, features: torch.Tensor) -> torch.Tensor:
        """Control values."""
        out: torch.Tensor = self.head_c(features)
        return out

    def q_m(self, features: torch.Tensor, control_one_hot: torch.Tensor) -> torch.Tensor:
        """Repeat values given the control (one-hot)."""
        out: torch.Tensor = self.head_m(torch.cat((features, control_one_hot), dim=1))
        return out


def _area_matrix(src: int, dst: int) -> np.ndarray:
    """``(dst, src)`` weights that average source pixels into ``dst`` bins (area resize)."""
    m = np.zeros((dst, src), dtype=np.float32)
    scale = src / dst
    for i in range(dst):
        lo, hi = i * scale, (i + 1) * scale
        for j in range(int(np.floor(lo)), min(src, int(np.ceil(hi)))):
            m[i, j] = min(hi, j + 1) - max(lo, j)
        m[i] /= m[i].sum()
    return m


class ObsPipeline:
    """Turns AC-NOMDP observations into network inputs (stateful for frame stacks).

    Vectors pass through as float32. Images ``(H, W[+1], C)`` uint8 become
    ``(stack [+1], 84, 84)`` uint8: grayscale, area resize, the last ``stack`` frames,
    and, when ``flag_column`` is set (the measure interface's default), the freshness
    flag as a constant plane (255 fresh, 0 stale).

    Example:
        >>> import numpy as np
        >>> from gymnasium import spaces
        >>> space = spaces.Box(0, 255, (210, 161, 3), np.uint8)
        >>> pipe = ObsPipeline(space, frame_stack=4, flag_column=True)
        >>> pipe.shape, pipe.reset(np.zeros((210, 161, 3), np.uint8)).shape
        ((5, 84, 84), (5, 84, 84))
    """

    def __init__(
        self,
        observation_space: spaces.Space[Any],
        frame_stack: int = 4,
        flag_column: bool = False,
        size: int = 84,
    ) -> None:
        shape = observation_space.shape
        if shape is None:
            raise ValueError(f"observation space {observation_space} has no shape")
        self.is_image = len(shape) == 3
        self.flag_column = flag_column and self.is_image
        if self.is_image:
            height, width = shape[0], shape[1] - (1 if self.flag_column else 0)
            self._rows = _area_matrix(height, size)
            self._cols = _area_matrix(width, size).T.copy()
            self._gray = np.array([0.299, 0.587, 0.114], dtype=np.float32)[: shape[2]]
            if shape[2] == 1:
                self._gray = np.ones(1, dtype=np.float32)
            self.stack = frame_stack
            self.frames: deque[np.ndarray] = deque(maxlen=frame_stack)
            self.shape: tuple[int, ...] = (frame_stack + int(self.flag_column), size, size)
            self.dtype: Any = np.uint8
        else:
            self.shape = (int(np.prod(shape)),)
            self.dtype = np.float32

    def _frame(self, obs: np.ndarray) -> tuple[np.ndarray, bool]:
        fresh = True
        if self.flag_column:
            fresh = bool(obs[0, -1, 0] > 0)
            obs = obs[:, :-1]
        gray = obs.astype(np.float32) @ self._gray
        small = self._rows @ gray @ self._cols
        return np.clip(small + 0.5, 0, 255).astype(np.uint8), fresh

    def _stacked(self, fresh: bool) -> np.ndarray:
        planes = list(self.frames)
        if self.flag_column:
            planes.append(np.full_like(planes[0], 255 if fresh else 0))
        return np.stack(planes)

    def reset(self, obs: Any) -> np.ndarray:
        """The input for the first observation of an episode."""
        if not self.is_image:
            return np.asarray(obs, dtype=np.float32).reshape(self.shape)
        frame, fresh = self._frame(np.asarray(obs))
        self.frames.clear()
        for _ in range(self.stack):
            self.frames.append(frame)
        return self._stacked(fresh)

    def __call__(self, obs: Any) -> np.ndarray:
        """The input for the next observation of the episode."""
        if not self.is_image:
            return np.asarray(obs, dtype=np.float32).reshape(self.shape)
        frame, fresh = self._frame(np.asarray(obs))
        self.frames.append(frame)
        return self._stacked(fresh)
