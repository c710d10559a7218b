"""Batched CartPole: Gymnasium's CartPoleVectorEnv dynamics, pausable, seeded per sub-env.

:class:`CartPoleBatchVectorEnv` subclasses Gymnasium's ``CartPoleVectorEnv`` (constants,
spaces, metadata, rendering) and re-implements its ``reset``/``step`` so that

* sub-env ``i`` of a batch reset with seed ``s`` follows exactly a single ``CartPole-v1``
  reset with seed ``s + i`` (what ``SyncVectorEnv`` does): one generator per sub-env,
  reset states drawn in blocks (:class:`~acnomdp_envs.streams.StreamPool`), not
  CartPoleVectorEnv's single shared generator;
* sub-envs can wait (:meth:`step_active`): a macro step where sub-envs pick different
  ``k`` runs ``max(k)`` batched steps and freezes the sub-envs that are done;
* the state is integrated in place with the same floating-point operations, in the same
  order, as CartPoleVectorEnv and CartPole-v1 (``tests/test_vector.py`` checks the
  trajectories bit for bit), and actions are validated once, by the caller.

No Python loop runs per sub-env on the step path.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium.envs.classic_control import utils
from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv
from gymnasium.utils import seeding

from acnomdp_envs.actions import InvalidActionError
from acnomdp_envs.seeding import sub_env_seeds
from acnomdp_envs.streams import StreamPool

BoolArray = npt.NDArray[np.bool_]

#: The single env's reset bounds (``CartPole-v1`` draws ``U(-0.05, 0.05)^4``).
_RESET_LOW, _RESET_HIGH = -0.05, 0.05


def _reset_draws(rng: np.random.Generator, b: int) -> npt.NDArray[np.float64]:
    """``b`` reset draws: ``u`` (4 uniforms, for any bounds) and the default state."""
    u = rng.random((b, 4))  # uniform(low, high, 4) is low + (high - low) * random(4)
    return np.concatenate([u, _RESET_LOW + (_RESET_HIGH - _RESET_LOW) * u], axis=1)


class CartPoleBatchVectorEnv(CartPoleVectorEnv):
    """CartPole over a batch, in NEXT_STEP autoreset mode; a :class:`PausableVectorEnv`.

    Args:
        num_envs: Number of sub-envs.
        max_episode_steps: Truncate a sub-env after this many of its steps (``None``:
            never; the AC-NOMDP layer applies its own time limit).
        render_mode: ``None`` or ``"rgb_array"``.
        sutton_barto_reward: CartPoleVectorEnv's alternative reward.

    Example:
        >>> envs = CartPoleBatchVectorEnv(num_envs=3, max_episode_steps=200)
        >>> obs, info = envs.reset(seed=0)
        >>> obs.shape, obs.dtype
        ((3, 4), dtype('float32'))
        >>> import gymnasium as gym
        >>> bool((gym.make("CartPole-v1").reset(seed=2)[0] == obs[2]).all())  # seed + i
        True
        >>> obs, reward, terminated, truncated, info = envs.step(np.array([0, 1, 1]))
        >>> reward.tolist(), terminated.tolist()
        ([1.0, 1.0, 1.0], [False, False, False])
    """

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = 500,
        render_mode: str | None = None,
        sutton_barto_reward: bool = False,
    ) -> None:
        super().__init__(
            num_envs=num_envs,
            max_episode_steps=max_episode_steps or 0,
            render_mode=render_mode,
            sutton_barto_reward=sutton_barto_reward,
        )
        self.max_episode_steps: int | None = max_episode_steps  # type: ignore[assignment]
        # control 0 pushes left, 1 right: CartPoleVectorEnv's sign(a - 0.5) * force_mag.
        self._force = np.array([-self.force_mag, self.force_mag])
        # Each draw: 4 uniforms u in [0, 1) and the default reset state -0.05 + 0.1 * u.
        self._resets = StreamPool(_reset_draws, block=256)
        self._resets.reset([seeding.np_random()[0] for _ in range(num_envs)])
        self._euler = self.kinematics_integrator == "euler"
        self._deriv = np.zeros((4, num_envs))
        self._thresholds = np.array([[self.x_threshold], [self.theta_threshold_radians]])
        self._ones = np.ones(num_envs, np.float32)
        self.steps: npt.NDArray[np.int64] = np.zeros(num_envs, np.int64)  # type: ignore[assignment]
        self._no_rows = bytes(num_envs)  # mask.tobytes() of an all-False mask: a cheap any()

    # ------------------------------------------------------------------ reset
    def _draw_states(self, rows: BoolArray, low: float, high: float) -> Any:
        """Reset states for the sub-envs ``rows``, ``(4, rows.sum())``: CartPole-v1's draws."""
        u = self._resets.take_distinct(rows.nonzero()[0], rows)[:, :4]
        return (low + (high - low) * u).T

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]:
        """Reset every sub-env; sub-env ``i`` is seeded ``seed + i`` (a list: one each).

        ``options`` reset bounds (``low``/``high``) apply to this reset only, as for
        the single env (autoresets draw from the default ``U(-0.05, 0.05)``).
        """
        seeds = sub_env_seeds(seed, self.num_envs)
        super(CartPoleVectorEnv, self).reset(seed=seed if isinstance(seed, int) else None)
        for i, s in enumerate(seeds):
            if s is not None:
                self._resets.replace(i, seeding.np_random(s)[0])
        low, high = utils.maybe_parse_reset_bounds(options, _RESET_LOW, _RESET_HIGH)
        self.low, self.high = _RESET_LOW, _RESET_HIGH
        state: npt.NDArray[np.float64] = np.ascontiguousarray(
            self._draw_states(np.ones(self.num_envs, np.bool_), low, high), np.float64
        )
        self.state = state  # type: ignore[assignment]
        self.steps = np.zeros(self.num_envs, np.int64)  # type: ignore[assignment]
        self.prev_done = np.zeros(self.num_envs, np.bool_)
        return state.T.astype(np.float32), {}

    # ------------------------------------------------------------------- step
    def step(  # type: ignore[override]
        self, action: Any
    ) -> tuple[
        npt.NDArray[np.float32], npt.NDArray[np.float32], BoolArray, BoolArray, dict[str, Any]
    ]:
        """Step every sub-env (validated actions), as CartPoleVectorEnv does."""
        actions = np.asarray(action)
        if not self.action_space.contains(actions):
            raise InvalidActionError(
                f"action {action!r} is not in the action space {self.action_space}"
            )
        reward, terminated, truncated, info = self.step_active(actions, None)
        state: Any = self.state
        return state.T.astype(np.float32), reward, terminated, truncated, info

    def step_active(
        self, actions: Any, active: BoolArray | None
    ) -> tuple[npt.NDArray[np.float32], BoolArray, BoolArray, dict[str, Any]]:
        """Step the ``active`` sub-envs (all for ``None``) with valid ``actions`` in {0, 1}."""
        state: Any = self.state
        if state is None:
            raise RuntimeError("reset() must be called before step()")
        x, x_dot, theta, theta_dot = state  # row views of the (4, num_envs) state
        force = self._force.take(actions)
        costheta = np.cos(theta)
        sintheta = np.sin(theta)
        # CartPoleVectorEnv's equations, operation for operation; the accelerations are
        # written into `deriv`, whose other rows hold the velocities: one euler update
        # `state += tau * deriv` is then x + tau * x_dot, ..., for all four rows at once.
        deriv = self._deriv
        total_mass, polemass_length = self.total_mass, self.polemass_length
        temp = (force + polemass_length * np.square(theta_dot) * sintheta) / total_mass
        np.divide(
            self.gravity * sintheta - costheta * temp,
            self.length * (4.0 / 3.0 - self.masspole * np.square(costheta) / total_mass),
            out=deriv[3],
        )
        np.subtract(temp, polemass_length * deriv[3] * costheta / total_mass, out=deriv[1])
        if self._euler:
            deriv[0::2] = state[1::2]  # the velocities before the update
            np.multiply(deriv, self.tau, out=deriv)
            if active is None:
                state += deriv
            else:
                np.add(state, deriv, out=state, where=active)
        else:  # semi-implicit euler: the positions use the updated velocities
            tau, add = self.tau, np.add
            every: Any = True if active is None else active
            add(x_dot, tau * deriv[1], out=x_dot, where=every)
            add(x, tau * x_dot, out=x, where=every)
            add(theta_dot, tau * deriv[3], out=theta_dot, where=every)
            add(theta, tau * theta_dot, out=theta, where=every)
        prev_done = self.prev_done
        resetting = prev_done if active is None else prev_done & active
        any_reset = resetting.tobytes() != self._no_rows
        if any_reset:  # NEXT_STEP autoreset of the sub-envs that ended last step
            idx = resetting.nonzero()[0]
            state[:, idx] = self._resets.take_distinct(idx, resetting)[:, 4:].T
        # |x| > t is x < -t or x > t (the state is never NaN). A reset state lies well
        # inside the thresholds, so the sub-envs just reset are not terminated.
        beyond = np.abs(state[0::2]) > self._thresholds
        terminated = beyond[0] | beyond[1]
        limit = self.max_episode_steps
        if limit:
            steps = self.steps
            steps += 1 if active is None else active
            if any_reset:
                steps[resetting] = 0
            truncated = steps >= limit
        else:
            truncated = np.zeros(self.num_envs, np.bool_)
        if self._sutton_barto_reward:
            reward = -np.array(terminated, dtype=np.float32)
        elif any_reset:
            reward = (~resetting).astype(np.float32)
        else:
            reward = self._ones.copy()
        if active is None:
            self.prev_done = terminated | truncated
        else:
            terminated &= active
            truncated &= active
            reward[~active] = 0.0
            self.prev_done = np.where(active, terminated | truncated, prev_done)
        return reward, terminated, truncated, {}

    def observe(self, rows: BoolArray, out: npt.NDArray[Any]) -> None:
        """Write the float32 observations of ``rows`` into ``out[rows]``."""
        state: Any = self.state
        np.copyto(out, state.T, where=rows[:, None], casting="same_kind")

    def end_episodes(self, rows: BoolArray) -> None:
        """The sub-envs ``rows`` are reset at their next active step."""
        self.prev_done = self.prev_done | rows
