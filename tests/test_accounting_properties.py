"""Property tests of reward and measurement accounting, and of the no-leak guarantee.

A small scripted base env (rewards, ending and hidden observations all chosen by
Hypothesis) is wrapped in :class:`MeasureWrapper` and :class:`MacroWrapper` under every
``cost_model`` and ``reward_mode``, with and without ``sticky_actions``; random action
sequences are checked against the
payment table of :mod:`acnomdp_envs.rules.payment`, both on the env side
(``env.ground_truth``) and on the agent side (rewards and info returned by ``step``).
The no-leak tests run two copies of the base env that differ only in the observations
of the states the agent chose not to measure, and require everything the agent
receives to be identical.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from hypothesis import given, settings
from hypothesis import strategies as st

from acnomdp_envs import EpisodeGroundTruth, MacroWrapper, MeasureWrapper
from acnomdp_envs.seeding import STICKY_SALT as _STICKY_SALT
from acnomdp_envs.wrappers.base import ACNOMDPWrapper
from tests.utils import COST_MODELS, REWARD_MODES, STALE_FILLS, property_settings

WRAPPERS = {"measure": MeasureWrapper, "macro": MacroWrapper}

PROPERTY_SETTINGS = property_settings(60)

OBS_BOUND = 1000.0


def approx(value: float) -> Any:
    """Float sums are compared with a tolerance (summation order differs)."""
    return pytest.approx(value, rel=1e-9, abs=1e-9)


# ---------------------------------------------------------------------------
# The scripted base env
# ---------------------------------------------------------------------------
class ScriptedEnv(gym.Env[np.ndarray, int]):
    """A deterministic env with scripted rewards and a hidden state.

    Step ``t`` (0-based) pays ``rewards[t]``; the episode terminates (or, with
    ``truncate=True``, truncates) after ``len(rewards)`` steps. The observation of the
    state after step ``t`` is ``[t, h, sum of actions]`` with a hidden ``h`` driven by
    the actions; for the state indices in ``perturb`` (``t`` = env steps taken) a large
    offset is added, which changes that state's observation, info and frame only.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        rewards: list[float],
        truncate: bool = False,
        perturb: frozenset[int] = frozenset(),
        render_mode: str | None = "rgb_array",
    ) -> None:
        self.rewards = list(rewards)
        self.truncate = truncate
        self.perturb = frozenset(perturb)
        self.render_mode = render_mode
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (3,), np.float32)
        self.action_space = spaces.Discrete(2)
        self.controls: list[int] = []
        self.t = 0
        self.h = 1
        self.action_sum = 0
        self._obs = self._observe()

    def _observe(self) -> np.ndarray:
        obs = np.array([self.t, self.h, self.action_sum], np.float32)
        if self.t in self.perturb:
            obs += np.array([1.0, -1.0, 1.0], np.float32) * np.float32(100 + 7 * self.t)
        return obs

    def _info(self) -> dict[str, Any]:
        return {"t": self.t, "hidden": self._obs.copy()}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.t, self.h, self.action_sum = 0, 1, 0
        self.controls = []
        self._obs = self._observe()
        return self._obs.copy(), self._info()

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        assert self.t < len(self.rewards), "stepped past the end of the episode"
        a = int(action)
        assert self.action_space.contains(a), action
        self.controls.append(a)
        reward = self.rewards[self.t]
        self.t += 1
        self.h = (3 * self.h + a + 1) % 11
        self.action_sum += a
        self._obs = self._observe()
        done = self.t >= len(self.rewards)
        terminated = done and not self.truncate
        truncated = done and self.truncate
        return self._obs.copy(), float(reward), terminated, truncated, self._info()

    def render(self) -> np.ndarray:
        frame = np.empty((4, 4, 3), np.uint8)
        frame[...] = (np.abs(self._obs).astype(np.int64) % 256).astype(np.uint8)
        frame[0, 0, 0] = self.t % 256
        return frame


# ---------------------------------------------------------------------------
# Episodes drawn by Hypothesis, and what the payment table says about them
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Episode:
    """One drawn episode: base env script, wrapper options and the agent's actions."""

    rewards: tuple[float, ...]
    truncate: bool
    time_limit: int | None
    max_repeat: int
    cost: float
    actions: tuple[tuple[int, int], ...]  # (control, measure bit) or (control, k)
    warmup: int  # decisions of an abandoned episode before the checked one
    seed: int
    sticky: float = 0.0  # sticky_actions p


@dataclass(frozen=True)
class Schedule:
    """What the action sequence implies for one episode (derived independently)."""

    n_end: int  # env steps the episode lasts
    decisions: tuple[tuple[int, int], ...]  # the actions actually taken
    measured: tuple[bool, ...]  # per env step
    controls: tuple[int, ...]  # per env step
    ks: tuple[int, ...]  # env steps per decision
    terminated: bool
    truncated: bool

    @property
    def unmeasured_states(self) -> frozenset[int]:
        """State indices (env steps taken) that the agent did not measure."""
        return frozenset(i + 1 for i, m in enumerate(self.measured) if not m)


rewards_st = st.lists(
    st.one_of(
        st.integers(-5, 5).map(float),
        st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False),
    ),
    min_size=1,
    max_size=20,
)


@st.composite
def episodes(draw: st.DrawFn, interface: str, cost_model: str) -> Episode:
    rewards = draw(rewards_st)
    n = len(rewards)
    max_repeat = draw(st.integers(1, 4))
    if interface == "measure":
        second = st.integers(0, 1)
    else:
        second = st.integers(1, max_repeat)
    actions = draw(st.lists(st.tuples(st.integers(0, 1), second), min_size=n, max_size=n))
    low = 0.0 if cost_model == "penalty" else -2.0
    cost = draw(
        st.one_of(
            st.sampled_from([0.0, 1.0, 1.1, 2.5]),
            st.floats(low, 3.0, allow_nan=False, allow_infinity=False),
        )
    )
    if cost_model == "penalty":
        cost = abs(cost)
    return Episode(
        rewards=tuple(rewards),
        truncate=draw(st.booleans()),
        time_limit=draw(st.one_of(st.none(), st.integers(1, n + 2))),
        max_repeat=max_repeat,
        cost=cost,
        actions=tuple(actions),
        warmup=draw(st.integers(0, n)),
        seed=draw(st.integers(0, 2**32 - 1)),
        # Drawn last, so the draws above keep their meaning for a given choice sequence.
        sticky=draw(st.one_of(st.just(0.0), st.sampled_from([0.3, 0.9]), st.floats(0.0, 0.99))),
    )


def schedule(ep: Episode, interface: str) -> Schedule:
    """The env steps, measurements and decisions the actions imply."""
    n = len(ep.rewards)
    n_end = n if ep.time_limit is None else min(n, ep.time_limit)
    terminated = n_end == n and not ep.truncate
    truncated = (n_end == n and ep.truncate) or (
        ep.time_limit is not None and n_end >= ep.time_limit
    )
    decisions: list[tuple[int, int]] = []
    measured: list[bool] = []
    controls: list[int] = []
    ks: list[int] = []
    for control, second in ep.actions:
        steps = len(measured)
        if steps >= n_end:
            break
        decisions.append((control, second))
        if interface == "measure":
            take, last_measured = 1, bool(second)
        else:
            # k steps, cut at the episode end; the last one taken is always measured.
            take, last_measured = min(second, n_end - steps), True
        controls += [control] * take
        measured += [False] * (take - 1) + [last_measured]
        ks.append(take)
    assert len(measured) == n_end, "the drawn actions must reach the episode end"
    return Schedule(
        n_end=n_end,
        decisions=tuple(decisions),
        measured=tuple(measured),
        controls=tuple(controls),
        ks=tuple(ks),
        terminated=terminated,
        truncated=truncated,
    )


def encode(interface: str, control: int, second: int) -> int:
    """The flat action of ``(control, measure)`` or ``(control, k)`` (Discrete(2))."""
    if interface == "measure":
        return control + 2 * int(second)
    return control + 2 * (second - 1)


def make_env(
    interface: str,
    ep: Episode,
    perturb: frozenset[int] = frozenset(),
    **kwargs: Any,
) -> ACNOMDPWrapper:
    base = ScriptedEnv(list(ep.rewards), truncate=ep.truncate, perturb=perturb)
    return WRAPPERS[interface](
        base,
        ep.cost,
        max_repeat=ep.max_repeat,
        time_limit=ep.time_limit,
        sticky_actions=ep.sticky,
        **kwargs,
    )


def sticky_controls(ep: Episode, sched: Schedule) -> tuple[tuple[int, ...], int]:
    """The controls the base env should get: the documented sticky rule, replayed.

    One uniform per env step from ``default_rng([seed, 0x571C])`` (the reset seed of the
    checked episode); where ``u < p`` after the first step the previous applied control
    repeats. Returns the applied controls and the number of repeats.
    """
    u = np.random.default_rng([ep.seed, _STICKY_SALT]).random(sched.n_end)
    applied: list[int] = []
    repeats = 0
    for t, control in enumerate(sched.controls):
        if t > 0 and u[t] < ep.sticky:
            applied.append(applied[-1])
            repeats += 1
        else:
            applied.append(control)
    return tuple(applied), repeats


@dataclass
class Transition:
    """What the agent received from one ``step`` (and the render right after it)."""

    obs: Any
    reward: float
    terminated: bool
    truncated: bool
    info: dict[str, Any]
    frame: Any
    truth: EpisodeGroundTruth  # env side, right after the step (not agent-visible)


def run_episode(
    env: ACNOMDPWrapper, interface: str, ep: Episode, sched: Schedule
) -> tuple[Any, dict[str, Any], Any, list[Transition]]:
    """Reset (after ``ep.warmup`` abandoned decisions) and play ``sched.decisions``."""
    env.reset(seed=ep.seed + 1)
    for control, second in ep.actions[: ep.warmup]:
        _, _, terminated, truncated, _ = env.step(encode(interface, control, second))
        if terminated or truncated:
            break
    obs, info = env.reset(seed=ep.seed)
    frame = env.render()
    out = []
    for control, second in sched.decisions:
        o, r, te, tr, i = env.step(encode(interface, control, second))
        out.append(Transition(o, r, te, tr, i, env.render(), env.ground_truth))
    return obs, info, frame, out


# ---------------------------------------------------------------------------
# Accounting
# ---------------------------------------------------------------------------
CONFIGS = [
    (interface, cost_model, reward_mode)
    for interface in WRAPPERS
    for cost_model in COST_MODELS
    for reward_mode in REWARD_MODES
]


@pytest.mark.parametrize(("interface", "cost_model", "reward_mode"), CONFIGS)
@PROPERTY_SETTINGS
@given(data=st.data())
def test_episode_totals_and_counts_match_the_payment_table(
    interface: str, cost_model: str, reward_mode: str, data: st.DataObject
) -> None:
    """Episode totals paid (extrinsic, intrinsic, withheld) and all counts obey the table."""
    ep = data.draw(episodes(interface, cost_model))
    sched = schedule(ep, interface)
    env = make_env(interface, ep, cost_model=cost_model, reward_mode=reward_mode)
    _, reset_info, _, trans = run_episode(env, interface, ep, sched)

    # The reset is measured and free, and the counts start at zero.
    assert reset_info["measured"] is True
    assert reset_info["episode_measurements"] == 0
    assert reset_info["episode_decisions"] == 0
    assert reset_info["episode_env_steps"] == 0

    n_end = sched.n_end
    rewards = ep.rewards[:n_end]
    n_measured = sum(sched.measured)
    n_unmeasured = n_end - n_measured
    true_return = sum(rewards)
    # Unmeasured steps that did not end the episode: their reward is withheld/deferred.
    held = sum(r for i, r in enumerate(rewards) if not sched.measured[i] and i != n_end - 1)
    expected_withheld = held if reward_mode == "withhold" else 0.0
    expected_extrinsic = true_return - expected_withheld
    if cost_model == "bonus":
        expected_intrinsic = ep.cost * n_unmeasured
    else:
        expected_intrinsic = -ep.cost * n_measured

    # Step by step: the flags, the running counts and the running totals.
    paid = extrinsic = intrinsic = 0.0
    env_steps = measurements = 0
    for d, (t, k) in enumerate(zip(trans, sched.ks, strict=True)):
        last = d == len(trans) - 1
        assert (t.terminated, t.truncated) == (
            (sched.terminated, sched.truncated) if last else (False, False)
        )
        env_steps += k
        measurements += sum(sched.measured[env_steps - k : env_steps])
        paid += t.reward
        extrinsic += t.info["reward_extrinsic"]
        intrinsic += t.info["reward_intrinsic"]
        assert t.reward == approx(t.info["reward_extrinsic"] + t.info["reward_intrinsic"])
        assert t.info["env_steps"] == k
        assert t.info["measured"] is sched.measured[env_steps - 1]
        assert t.info["episode_env_steps"] == env_steps
        assert t.info["episode_measurements"] == measurements
        assert t.info["episode_decisions"] == d + 1
        if interface == "macro":
            assert t.info["repeat"] == sched.decisions[d][1]
            assert len(t.info["step_rewards"]) == k
            assert t.reward == approx(sum(t.info["step_rewards"]))
        gt = t.truth
        assert (gt.env_steps, gt.measurements, gt.decisions) == (env_steps, measurements, d + 1)
        assert gt.costed_return == approx(paid)
        assert gt.extrinsic_paid == approx(extrinsic)
        assert gt.intrinsic_paid == approx(intrinsic)
        if reward_mode != "defer" and not last:
            assert gt.deferred == 0.0

    gt = env.ground_truth
    # Env-side ground truth.
    assert gt.extrinsic_return == approx(true_return)
    assert gt.step_extrinsic == rewards
    assert gt.step_measured == sched.measured
    assert gt.decision_env_steps == sched.ks
    assert gt.env_steps == n_end == sum(sched.ks)
    assert gt.measurements == n_measured
    assert gt.decisions == len(sched.decisions)
    if interface == "measure":
        assert gt.decisions == gt.env_steps
        assert gt.measurements == sum(bool(m) for _, m in sched.decisions)
    else:
        assert gt.measurements == gt.decisions  # one measurement per decision
    assert (gt.terminated, gt.truncated) == (sched.terminated, sched.truncated)
    assert gt.withheld == approx(expected_withheld)
    assert gt.deferred == 0.0  # nothing is still held once the episode is over
    assert gt.extrinsic_paid == approx(expected_extrinsic)
    assert gt.intrinsic_paid == approx(expected_intrinsic)
    assert gt.costed_return == approx(expected_extrinsic + expected_intrinsic)
    if reward_mode in ("defer", "reveal"):
        assert gt.extrinsic_paid == approx(true_return)
        assert gt.withheld == 0.0
    # What the agent received.
    assert extrinsic == approx(expected_extrinsic)
    assert intrinsic == approx(expected_intrinsic)
    assert paid == approx(expected_extrinsic + expected_intrinsic)
    final = trans[-1].info
    assert final["episode_measurements"] == gt.measurements
    assert final["episode_decisions"] == gt.decisions
    assert final["episode_env_steps"] == gt.env_steps
    # The base env saw exactly the controls of the decisions, each repeated k times
    # (sticky actions: the documented rule), and the truth records what it was given.
    applied, repeats = sticky_controls(ep, sched)
    assert tuple(env.unwrapped.controls) == applied == gt.step_control
    assert gt.sticky_repeats == repeats
    if ep.sticky == 0.0:
        assert applied == sched.controls and repeats == 0

    # Once over, the episode refuses further steps and its truth stays frozen.
    with pytest.raises(gym.error.ResetNeeded):
        env.step(encode(interface, 0, 1))
    assert env.ground_truth == gt


@pytest.mark.parametrize(("interface", "cost_model", "reward_mode"), CONFIGS)
@PROPERTY_SETTINGS
@given(data=st.data())
def test_every_env_step_pays_its_table_row(
    interface: str, cost_model: str, reward_mode: str, data: st.DataObject
) -> None:
    """Each env step pays exactly its row of the payment table (incl. deferred sums)."""
    ep = data.draw(episodes(interface, cost_model))
    sched = schedule(ep, interface)
    env = make_env(interface, ep, cost_model=cost_model, reward_mode=reward_mode)
    _, _, _, trans = run_episode(env, interface, ep, sched)

    # The table of acnomdp_envs.accounting, one env step at a time.
    c = ep.cost
    deferred = 0.0
    expected: list[tuple[float, float]] = []  # (intrinsic, extrinsic) per env step
    for i, (r, measured) in enumerate(zip(ep.rewards, sched.measured, strict=False)):
        done = i == sched.n_end - 1
        if cost_model == "bonus":
            intr = 0.0 if measured else c
        else:
            intr = -c if measured else 0.0
        if measured or done:
            ext, deferred = r + deferred, 0.0
        elif reward_mode == "withhold":
            ext = 0.0
        elif reward_mode == "defer":
            ext, deferred = 0.0, deferred + r
        else:
            ext = r
        expected.append((intr, ext))

    gt = env.ground_truth
    assert len(gt.step_paid) == sched.n_end
    for got, (intr, ext) in zip(gt.step_paid, expected, strict=True):
        assert got == approx(intr + ext)
    start = 0
    for t, k in zip(trans, sched.ks, strict=True):
        rows = expected[start : start + k]
        start += k
        assert t.info["reward_intrinsic"] == approx(sum(i for i, _ in rows))
        assert t.info["reward_extrinsic"] == approx(sum(e for _, e in rows))
        assert t.reward == approx(sum(i + e for i, e in rows))
        if interface == "macro":
            for got, (intr, ext) in zip(t.info["step_rewards"], rows, strict=True):
                assert got == approx(intr + ext)


# ---------------------------------------------------------------------------
# No leak
# ---------------------------------------------------------------------------
def assert_same(a: Any, b: Any, path: str = "") -> None:
    """Recursive exact equality of what an agent receives (dicts, tuples, arrays)."""
    if isinstance(a, dict):
        assert isinstance(b, dict), path
        assert a.keys() == b.keys(), path
        for key in a:
            assert_same(a[key], b[key], f"{path}[{key!r}]")
    elif isinstance(a, (tuple, list)):
        assert type(a) is type(b), path
        assert len(a) == len(b), path
        for j, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{path}[{j}]")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray), path
        assert a.dtype == b.dtype and a.shape == b.shape, path
        assert np.array_equal(a, b), path
    else:
        assert type(a) is type(b), path
        assert a == b, path


OBS_OPTIONS = {"flag": {"obs_flag": True}, "dict": {"obs_mode": "dict"}}
LEAK_CONFIGS = [
    (interface, stale, obs)
    for interface in WRAPPERS
    for stale in STALE_FILLS
    for obs in OBS_OPTIONS
]


def base_part(obs: Any) -> np.ndarray:
    """The base-observation part of a flagged or dict observation."""
    return obs["observation"] if isinstance(obs, dict) else obs[:-1]


def is_fresh(obs: Any) -> bool:
    """The freshness flag of a flagged or dict observation."""
    return bool(obs["measured"] == 1) if isinstance(obs, dict) else bool(obs[-1] == 1)


@pytest.mark.parametrize(("interface", "stale", "obs"), LEAK_CONFIGS)
@settings(PROPERTY_SETTINGS, max_examples=40)
@given(data=st.data())
def test_unmeasured_states_do_not_leak(
    interface: str, stale: str, obs: str, data: st.DataObject
) -> None:
    """Changing only unmeasured states' observations changes nothing the agent receives."""
    cost_model = data.draw(st.sampled_from(COST_MODELS))
    reward_mode = data.draw(st.sampled_from(REWARD_MODES))
    ep = data.draw(episodes(interface, cost_model))
    sched = schedule(ep, interface)
    kwargs = {
        "cost_model": cost_model,
        "reward_mode": reward_mode,
        "stale": stale,
        "noise_std": 0.5,
        **OBS_OPTIONS[obs],
    }
    env_a = make_env(interface, ep, **kwargs)
    env_b = make_env(interface, ep, perturb=sched.unmeasured_states, **kwargs)
    run_a = run_episode(env_a, interface, ep, sched)
    run_b = run_episode(env_b, interface, ep, sched)

    # The copies really differ at the unmeasured states (the env side sees it) ...
    if sched.unmeasured_states:
        assert env_a.ground_truth.step_measured == env_b.ground_truth.step_measured
        t = min(sched.unmeasured_states)
        a, b = ScriptedEnv(list(ep.rewards)), ScriptedEnv(list(ep.rewards), perturb={t})
        a.reset()
        b.reset()
        for control in sched.controls[:t]:
            oa, *_ = a.step(control)
            ob, *_ = b.step(control)
        assert not np.array_equal(oa, ob)
        assert not np.array_equal(a.render(), b.render())

    # ... but the agent receives exactly the same, render() included.
    obs_a, info_a, frame_a, trans_a = run_a
    obs_b, info_b, frame_b, trans_b = run_b
    assert_same(obs_a, obs_b, "reset obs")
    assert_same(info_a, info_b, "reset info")
    assert_same(frame_a, frame_b, "reset frame")
    assert len(trans_a) == len(trans_b) == len(sched.decisions)
    for d, (ta, tb) in enumerate(zip(trans_a, trans_b, strict=True)):
        assert_same(ta.obs, tb.obs, f"step {d} obs")
        assert_same(ta.reward, tb.reward, f"step {d} reward")
        assert_same(ta.terminated, tb.terminated, f"step {d} terminated")
        assert_same(ta.truncated, tb.truncated, f"step {d} truncated")
        assert_same(ta.info, tb.info, f"step {d} info")
        assert_same(ta.frame, tb.frame, f"step {d} frame")

    # What the stale observations look like (copy A; copy B is identical).
    space = env_a.observation_space
    assert space.contains(obs_a)
    assert is_fresh(obs_a)
    last_fresh, last_frame, since = obs_a, frame_a, 0
    env_steps = 0
    for t, k in zip(trans_a, sched.ks, strict=True):
        env_steps += k
        measured = sched.measured[env_steps - 1]
        assert space.contains(t.obs)
        assert is_fresh(t.obs) is measured
        if measured:
            assert t.info["base_info"]["t"] == env_steps
            assert np.array_equal(base_part(t.obs), t.info["base_info"]["hidden"])
            last_fresh, last_frame, since = t.obs, t.frame, 0
            continue
        since += 1
        assert interface == "measure"
        assert "base_info" not in t.info
        # render() shows the frame of the last measured state.
        assert_same(t.frame, last_frame, "stale frame")
        if isinstance(t.obs, dict):
            assert t.obs["measured"] == 0
            assert np.array_equal(t.obs["steps_since_measurement"], [since])
        else:
            assert t.obs[-1] == 0
        if stale == "last":
            assert np.array_equal(base_part(t.obs), base_part(last_fresh))
        elif stale == "zeros":
            assert np.array_equal(base_part(t.obs), np.zeros(3, np.float32))
