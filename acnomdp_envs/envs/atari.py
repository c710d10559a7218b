"""Batched Atari over ale-py's AtariVectorEnv, its 84x84 grayscale frame-stack protocol.

:class:`AtariBatchVectorEnv` runs one ``ale_py.vector_env.AtariVectorEnv`` *lane* per
sub-env (``num_envs=1`` each, one C++ worker thread each). A vector step sends the
actions of all active lanes first and then collects them, so the lanes emulate in
parallel, as one ``AtariVectorEnv(num_envs=N)`` does; but a lane can also *wait*
(ale-py 0.12's vector env needs an action for every sub-env on every step, and a no-op
would change the game), be reset on its own (the layer's time limit) and be observed
on demand. Lane ``i`` reset with seed ``s + i`` plays exactly like sub-env ``i`` of
``AtariVectorEnv(num_envs=N)`` reset with ``s`` (``tests/test_vector.py``).

The protocol (:data:`ATARI_VECTOR_PROTOCOL`, keyword arguments of ``AtariVectorEnv``;
``base_kwargs`` of ``gym.make_vec`` override them):

==============================  ==========  ==================================================
field                           default     meaning
==============================  ==========  ==================================================
``img_height``, ``img_width``   84, 84      frames resized (area interpolation) to this size
``grayscale``                   True        luminance frames (False: RGB, a trailing 3)
``stack_num``                   4           frames stacked: observation ``(4, 84, 84)`` uint8
``maxpool``                     True        max over the last two frames of each frameskip
``frameskip``                   4           emulator frames per env step (the v5 value)
``repeat_action_probability``   0.25        sticky actions (the v5 value)
``full_action_space``           False       minimal action set (the v5 value)
``max_num_frames_per_episode``  108000      truncation, in emulator frames (the v5 value)
``noop_max``                    30          up to 30 random no-ops after each reset
``use_fire_reset``              True        press FIRE after a reset where the game needs it
``episodic_life``               False       a life loss does not end the episode
``life_loss_info``              False       (no termination signal on a life loss)
``reward_clipping``             False       raw rewards, as the single env and the derived
                                            costs use (ale-py's default clips to [-1, 1])
==============================  ==========  ==================================================

The flag of the AC-NOMDP layer follows the core rule (one extra entry on axis 1): a
``(4, 84, 84)`` stack becomes ``(4, 85, 84)``, one extra row per stacked frame, 255
fresh and 0 stale. ale_py is imported only when an env is made.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from acnomdp_envs.actions import InvalidActionError
from acnomdp_envs.seeding import sub_env_seeds

BoolArray = npt.NDArray[np.bool_]

#: AtariVectorEnv's preprocessing as this package uses it (see the module docstring).
ATARI_VECTOR_PROTOCOL: dict[str, Any] = {
    "img_height": 84,
    "img_width": 84,
    "grayscale": True,
    "stack_num": 4,
    "maxpool": True,
    "noop_max": 30,
    "use_fire_reset": True,
    "episodic_life": False,
    "life_loss_info": False,
    "reward_clipping": False,
}

#: The fields of the single env's v5 protocol that AtariVectorEnv shares.
_SHARED_V5_FIELDS = (
    "frameskip",
    "repeat_action_probability",
    "full_action_space",
    "max_num_frames_per_episode",
)


def vector_protocol(v5_kwargs: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """AtariVectorEnv keyword arguments: the v5 fields it shares, the protocol, overrides.

    Example:
        >>> kw = vector_protocol({"game": "pong", "obs_type": "rgb", "frameskip": 4}, {})
        >>> kw["game"], kw["frameskip"], kw["stack_num"], "obs_type" in kw
        ('pong', 4, 4, False)
    """
    allowed = {"game", *_SHARED_V5_FIELDS, *ATARI_VECTOR_PROTOCOL}
    unknown = sorted(set(overrides) - allowed)
    if unknown:
        raise ValueError(
            f"base_kwargs {unknown} do not apply to the vector Atari protocol; allowed: "
            f"{sorted(allowed)}"
        )
    shared = {k: v for k, v in v5_kwargs.items() if k in ("game", *_SHARED_V5_FIELDS)}
    return {**shared, **ATARI_VECTOR_PROTOCOL, **overrides}


def import_atari_vector_env() -> Any:
    """ale-py's ``AtariVectorEnv`` class (imported on first use), or a clear install hint."""
    try:
        from ale_py.vector_env import AtariVectorEnv
    except ImportError as e:  # pragma: no cover - exercised without the extra only
        raise gym.error.DependencyNotInstalled(
            "the vector Atari envs need ale-py: pip install 'acnomdp-envs[atari]'"
        ) from e
    return AtariVectorEnv


class AtariBatchVectorEnv(VectorEnv):  # type: ignore[type-arg]
    """``num_envs`` AtariVectorEnv lanes as one NEXT_STEP vector env; a PausableVectorEnv.

    Args:
        game: The ROM name (``"pong"``).
        num_envs: Number of sub-envs (lanes).
        **protocol: AtariVectorEnv keyword arguments (default
            :data:`ATARI_VECTOR_PROTOCOL` plus ale-py's defaults).

    Example:
        >>> envs = AtariBatchVectorEnv("pong", num_envs=2, **ATARI_VECTOR_PROTOCOL)
        >>> obs, info = envs.reset(seed=0)
        >>> obs.shape, info["env_id"].tolist()
        ((2, 4, 84, 84), [0, 1])
        >>> obs, reward, terminated, truncated, info = envs.step(np.array([0, 1]))
        >>> reward.dtype, terminated.tolist()
        (dtype('int32'), [False, False])
    """

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}  # noqa: RUF012

    def __init__(self, game: str, num_envs: int = 1, **protocol: Any) -> None:
        atari_vector_env = import_atari_vector_env()
        protocol = {k: v for k, v in protocol.items() if k not in ("num_threads", "batch_size")}
        self.game = game
        self.num_envs = int(num_envs)
        self.protocol = dict(protocol)
        self.lanes = [
            atari_vector_env(game, 1, num_threads=1, **protocol) for _ in range(self.num_envs)
        ]
        lane = self.lanes[0]
        self.single_observation_space = lane.single_observation_space
        self.single_action_space = lane.single_action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = dict(type(self).metadata)
        n = self.num_envs
        self._obs: list[npt.NDArray[np.uint8]] = []  # each lane's latest (1, ...) frame stack
        self._lane_info: list[dict[str, Any]] = []
        self._pending = np.zeros(n, np.bool_)  # lanes to reset at their next active step
        self._info_keys = ("lives", "frame_number", "episode_frame_number")

    # ------------------------------------------------------------------ reset
    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[npt.NDArray[np.uint8], dict[str, Any]]:
        """Reset every lane; lane ``i`` is seeded ``seed + i`` (as AtariVectorEnv does)."""
        if options:
            raise ValueError(f"AtariBatchVectorEnv.reset takes no options; got {options!r}")
        super().reset(seed=seed if isinstance(seed, int) else None)
        self._obs, self._lane_info = [], []
        for lane, s in zip(self.lanes, sub_env_seeds(seed, self.num_envs), strict=True):
            obs, info = lane.reset(seed=s)
            self._obs.append(obs)
            self._lane_info.append(info)
        self._pending[:] = False
        return np.concatenate(self._obs), self._batch_info()

    def _batch_info(self) -> dict[str, Any]:
        info: dict[str, Any] = {"env_id": np.arange(self.num_envs, dtype=np.int32)}
        for key in self._info_keys:
            info[key] = np.array([li[key][0] for li in self._lane_info], np.int32)
        return info

    # ------------------------------------------------------------------- step
    def step(
        self, actions: Any
    ) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.int32], BoolArray, BoolArray, dict[str, Any]]:
        """Step every lane (validated actions), as AtariVectorEnv does."""
        arr = np.asarray(actions)
        if arr.dtype.kind not in "iu" or not self.action_space.contains(arr.astype(np.int64)):
            raise InvalidActionError(
                f"action {actions!r} is not in the action space {self.action_space}"
            )
        reward, terminated, truncated, info = self.step_active(arr, None)
        return np.concatenate(self._obs), reward, terminated, truncated, info

    def step_active(
        self, actions: Any, active: BoolArray | None
    ) -> tuple[npt.NDArray[np.int32], BoolArray, BoolArray, dict[str, Any]]:
        """Send the active lanes their actions, then collect them (they run in parallel)."""
        n = self.num_envs
        rows = range(n) if active is None else np.flatnonzero(active).tolist()
        acts = np.asarray(actions).tolist()
        reward = np.zeros(n, np.int32)
        terminated = np.zeros(n, np.bool_)
        truncated = np.zeros(n, np.bool_)
        lanes, pending = self.lanes, self._pending
        sent = []
        for i in rows:
            if pending[i]:
                continue
            lanes[i].ale.send([acts[i]], [1.0])
            sent.append(i)
        for i in rows:
            if pending[i]:  # a reset the lane does not know it needs (the layer's limit)
                self._obs[i], self._lane_info[i] = lanes[i].ale.reset([0], [-1])
                pending[i] = False
        obs, lane_info = self._obs, self._lane_info
        for i in sent:
            o, r, te, tr, li = lanes[i].ale.recv()
            obs[i], lane_info[i] = o, li
            reward[i], terminated[i], truncated[i] = r[0], te[0], tr[0]
        return reward, terminated, truncated, self._batch_info()

    def observe(self, rows: BoolArray, out: npt.NDArray[Any]) -> None:
        """Copy the latest frame stacks of ``rows`` into ``out[rows]``."""
        obs = self._obs
        for i in np.flatnonzero(rows).tolist():
            out[i] = obs[i][0]

    def end_episodes(self, rows: BoolArray) -> None:
        """The lanes ``rows`` are reset at their next active step."""
        self._pending |= rows

    def close_extras(self, **kwargs: Any) -> None:
        """Stop the lanes' worker threads."""
        self.lanes = []
