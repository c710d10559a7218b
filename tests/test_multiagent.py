"""Multi-agent AC-NOMDPs on PettingZoo: API tests, per-agent accounting, no-leak, errors.

* PettingZoo's own ``api_test``, ``parallel_api_test``, ``seed_test`` and
  ``parallel_seed_test`` on every shipped env, both interfaces (short episodes).
* Hypothesis property tests on a scripted Parallel env (and its AEC conversion) with
  per-agent costs, cost models, reward modes, stale fills, observation modes and flags,
  agents ending at different times: each agent's rewards, counts, ground truth and
  observations follow the payment table and the fill rule for *its own* actions;
  ``defer`` pays the true return.
* The no-leak test per agent: two copies of the scripted env differing only in one
  agent's observations, infos and global state at the states it did not measure give
  identical outputs to every agent, and ``state()`` is withheld at those moments.
"""

from __future__ import annotations

import dataclasses
import itertools
import os
import warnings
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import pytest

pettingzoo = pytest.importorskip("pettingzoo")

import gymnasium as gym  # noqa: E402
from gymnasium import spaces  # noqa: E402
from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from pettingzoo.test import (  # noqa: E402
    api_test,
    parallel_api_test,
    parallel_seed_test,
    seed_test,
)
from pettingzoo.utils.conversions import parallel_to_aec  # noqa: E402

from acnomdp_envs.config import ACNOMDPConfig  # noqa: E402
from acnomdp_envs.multiagent import (  # noqa: E402
    TASKS,
    AECMacroWrapper,
    AECMeasureWrapper,
    InvalidActionError,
    MissingActionError,
    ParallelMacroWrapper,
    ParallelMeasureWrapper,
    StateWithheldError,
    UnknownAgentError,
    make,
    pong_v0,
    wrap,
)
from acnomdp_envs.multiagent.agents import PER_AGENT_DEFAULTS  # noqa: E402
from acnomdp_envs.multiagent.core import FORWARDED_ATTRIBUTES  # noqa: E402
from acnomdp_envs.multiagent.tasks import make_base  # noqa: E402
from tests.utils import (  # noqa: E402
    COST_MODELS,
    INTERFACES,
    REWARD_MODES,
    STALE_FILLS,
    assert_same,
    property_settings,
)

#: Short episodes, so PettingZoo's tests run every shipped env in seconds.
SHORT: dict[str, dict[str, Any]] = {
    "pong_v0": {"max_cycles": 40},
    "cooperative_pong_v0": {"max_cycles": 40},
    "pistonball_v0": {"max_cycles": 6},
    "rps_v0": {"max_cycles": 15},
    "pursuit_v0": {"max_cycles": 20},
}
CYCLES = {"pistonball_v0": 6, "pursuit_v0": 20}


@pytest.fixture(autouse=True)
def _quiet() -> Any:
    """PettingZoo's tests warn about harmless things (dict observations, zeros)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        yield


# ---------------------------------------------------------------------------
# PettingZoo's own tests on every shipped env
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("interface", INTERFACES)
@pytest.mark.parametrize("task", sorted(TASKS))
def test_pettingzoo_api_tests(task: str, interface: str) -> None:
    """api_test, parallel_api_test, seed_test and parallel_seed_test pass."""
    kw = {"interface": interface, "cost": 0.01, **SHORT[task]}
    cycles = CYCLES.get(task, 40)
    api_test(make(task, "aec", **kw), num_cycles=cycles)
    parallel_api_test(make(task, "parallel", **kw), num_cycles=cycles)
    # a seeded stale fill draws from each agent's own RNG: it must be reproducible too
    seed_kw = {**kw, "stale": "random"} if task != "pong_v0" else kw
    seed_test(lambda: make(task, "aec", **seed_kw), num_cycles=min(cycles, 10))
    parallel_seed_test(lambda: make(task, "parallel", **seed_kw), num_cycles=min(cycles, 10))


@pytest.mark.parametrize("task", sorted(TASKS))
def test_ready_made_envs_and_registry(task: str) -> None:
    """module.env() / parallel_env() and pettingzoo.make build the wrapped env, defaults set."""
    import importlib

    module = importlib.import_module(f"acnomdp_envs.multiagent.{task}")
    spec = TASKS[task]
    par = module.parallel_env(**SHORT[task])
    aec = module.env(**SHORT[task])
    assert isinstance(par, ParallelMeasureWrapper) and isinstance(aec, AECMeasureWrapper)
    assert spec.cost is not None
    assert all(cfg.cost == spec.cost for cfg in par.configs.values())
    for key, value in spec.defaults.items():
        assert all(getattr(cfg, key) == value for cfg in par.configs.values())
    reg = pettingzoo.make("parallel", spec.pettingzoo_id, interface="macro", cost=0.5)
    assert isinstance(reg, ParallelMacroWrapper)
    assert isinstance(pettingzoo.make("aec", spec.pettingzoo_id), AECMeasureWrapper)
    for agent in par.possible_agents:
        assert par.observation_space(agent) is par.observation_space(agent)
        assert aec.action_space(agent) is aec.action_space(agent)


def test_pong_offline_and_native_parallel_base_matches_pettingzoo() -> None:
    """Pong loads ale-py's ROM; the native Parallel base equals pong_v3.parallel_env."""
    import ale_py
    from pettingzoo.atari.pong import pong

    env = pong_v0.parallel_env(cost=0.001, max_cycles=30)
    obs, _ = env.reset(seed=0)
    assert obs["first_0"].shape == (210, 161, 3) and obs["first_0"][:, -1].min() == 255
    roms = os.path.join(os.path.dirname(ale_py.__file__), "roms")
    ours = make_base(TASKS["pong_v0"], "parallel", max_cycles=30)
    theirs = pong.parallel_env(auto_rom_install_path=roms, max_cycles=30)
    a, _ = ours.reset(seed=3)
    b, _ = theirs.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(30):
        assert all(np.array_equal(a[k], b[k]) for k in b) and a.keys() == b.keys()
        act = {agent: int(rng.integers(6)) for agent in theirs.agents}
        a, ra, ta, tra, _ = ours.step(act)
        b, rb, tb, trb, _ = theirs.step(act)
        assert (ra, ta, tra) == (dict(rb), tb, trb)


# ---------------------------------------------------------------------------
# A scripted Parallel env with scripted rewards and a hidden state per agent
# ---------------------------------------------------------------------------
OBS_BOUND = 1000.0


class ScriptedParallelEnv(pettingzoo.ParallelEnv):  # type: ignore[misc]
    """Agent ``a`` gets ``rewards[a][t]`` at step ``t``; the episode ends after the script.

    The observation of agent ``a`` in state ``t`` is ``[t, h_a, sum of a's actions]``;
    in the states ``perturb[a]`` it gets a large offset, which changes that agent's
    observation, its info and the global state only.
    """

    metadata: ClassVar[dict[str, Any]] = {"name": "scripted_v0", "is_parallelizable": True}

    def __init__(
        self,
        rewards: dict[str, list[float]],
        truncate: bool = False,
        perturb: dict[str, frozenset[int]] | None = None,
        ends: dict[str, int] | None = None,
        render_mode: str | None = None,
    ) -> None:
        self.script = rewards
        self.ends = ends or {}
        self.possible_agents = list(rewards)
        self.length = len(next(iter(rewards.values())))
        self.truncate = truncate
        self.perturb = perturb or {}
        self._obs_spaces = {
            a: spaces.Box(-OBS_BOUND, OBS_BOUND, (3,), np.float32) for a in self.possible_agents
        }
        self._act_spaces = {a: spaces.Discrete(2) for a in self.possible_agents}
        self.render_mode = render_mode

    def observation_space(self, agent: str) -> spaces.Space[Any]:
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space[Any]:
        return self._act_spaces[agent]

    def _observe(self, agent: str) -> np.ndarray:
        obs = np.array([self.t, self.h[agent], self.sums[agent]], np.float32)
        if self.t in self.perturb.get(agent, ()):
            obs += np.float32(100 + 7 * self.t)
        return obs

    def _all(self) -> tuple[dict[str, Any], dict[str, Any]]:
        obs = {a: self._observe(a) for a in self.agents}
        return obs, {a: {"t": self.t, "hidden": obs[a].copy()} for a in self.agents}

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        self.agents = list(self.possible_agents)
        self.t = 0
        self.h = dict.fromkeys(self.agents, 1)
        self.sums = dict.fromkeys(self.agents, 0)
        return self._all()

    def step(self, actions: dict[str, Any]) -> Any:
        assert set(actions) == set(self.agents), actions
        assert self.t < self.length, "stepped past the end"
        rewards = {a: float(self.script[a][self.t]) for a in self.agents}
        for a, act in actions.items():
            assert act in (0, 1), act
            self.h[a] = (3 * self.h[a] + int(act) + 1) % 11
            self.sums[a] += int(act)
        self.t += 1
        done = self.t >= self.length
        obs, infos = self._all()
        terms = {a: (done and not self.truncate) or self.ends.get(a) == self.t for a in obs}
        truncs = dict.fromkeys(self.agents, done and self.truncate)
        self.agents = [] if done else [a for a in self.agents if not terms[a]]
        return obs, rewards, terms, truncs, infos

    def state(self) -> np.ndarray:
        return np.concatenate([self._observe(a) for a in self.possible_agents])

    def render(self) -> np.ndarray | None:
        """``rgb_array``: a "frame" that is the global state (so it shows what it reveals)."""
        return self.state() if self.render_mode == "rgb_array" else None


PROPERTY_SETTINGS = property_settings(40)


@dataclass(frozen=True)
class Episode:
    agents: tuple[str, ...]
    rewards: dict[str, tuple[float, ...]]
    truncate: bool
    cost: dict[str, float]
    cost_model: dict[str, str]
    reward_mode: dict[str, str]
    max_repeat: dict[str, int]
    actions: dict[str, tuple[tuple[int, int], ...]]  # (control, measure) or (control, k)
    seed: int
    ends: dict[str, int] = field(default_factory=dict)  # agent -> env step it terminates at
    stale: dict[str, str] = field(default_factory=dict)  # per-agent keywords; missing
    obs_mode: dict[str, str] = field(default_factory=dict)  # agents take the default
    obs_flag: dict[str, bool | None] = field(default_factory=dict)

    @property
    def length(self) -> int:
        return len(self.rewards[self.agents[0]])

    def steps(self, agent: str) -> int:
        """The env steps of the agent's episode (it may terminate before the others)."""
        return self.ends.get(agent, self.length)

    def flag(self, agent: str, interface: str) -> bool:
        """The agent's resolved freshness flag (default: on for measure with arrays)."""
        flag = self.obs_flag.get(agent)
        mode = self.obs_mode.get(agent, "array")
        return (interface == "measure" and mode == "array") if flag is None else flag


@st.composite
def episodes(draw: st.DrawFn, interface: str) -> Episode:
    n_agents = draw(st.integers(1, 3))
    agents = tuple(f"agent_{i}" for i in range(n_agents))
    length = draw(st.integers(1, 12))
    reward = st.one_of(st.integers(-5, 5).map(float), st.floats(-5.0, 5.0, allow_nan=False))
    rewards, cost, cost_model, reward_mode, max_repeat, actions = {}, {}, {}, {}, {}, {}
    ends, stale, obs_mode, obs_flag = {}, {}, {}, {}
    for a in agents:
        if length >= 2 and draw(st.booleans()):
            ends[a] = draw(st.integers(1, length - 1))
        stale[a] = draw(st.sampled_from(STALE_FILLS))
        obs_mode[a] = draw(st.sampled_from(["array", "dict"]))
        flags = [None, True, False] if obs_mode[a] == "array" else [None, False]
        obs_flag[a] = draw(st.sampled_from(flags))
        rewards[a] = tuple(draw(st.lists(reward, min_size=length, max_size=length)))
        cost_model[a] = draw(st.sampled_from(COST_MODELS))
        low = 0.0 if cost_model[a] == "penalty" else -2.0
        cost[a] = draw(st.sampled_from([0.0, 1.1]) | st.floats(low, 3.0, allow_nan=False))
        reward_mode[a] = draw(st.sampled_from(REWARD_MODES))
        max_repeat[a] = draw(st.integers(1, 4))
        second = st.integers(0, 1) if interface == "measure" else st.integers(1, max_repeat[a])
        actions[a] = tuple(
            draw(st.lists(st.tuples(st.integers(0, 1), second), min_size=length, max_size=length))
        )
    return Episode(
        agents,
        rewards,
        draw(st.booleans()),
        cost,
        cost_model,
        reward_mode,
        max_repeat,
        actions,
        draw(st.integers(0, 2**31 - 1)),
        ends,
        stale,
        obs_mode,
        obs_flag,
    )


def schedule(ep: Episode, agent: str, interface: str) -> tuple[list[bool], list[int]]:
    """The agent's measured flag per env step and env steps per decision, from its actions."""
    measured: list[bool] = []
    ks: list[int] = []
    n = ep.steps(agent)
    for _, second in ep.actions[agent]:
        if len(measured) >= n:
            break
        if interface == "measure":
            take, last = 1, bool(second)
        else:
            take, last = min(second, n - len(measured)), True
        measured += [False] * (take - 1) + [last]
        ks.append(take)
    return measured, ks


def expected_paid(ep: Episode, agent: str, measured: list[bool]) -> list[float]:
    """The payment table, applied step by step (written independently of the package)."""
    c, bonus, mode = ep.cost[agent], ep.cost_model[agent] == "bonus", ep.reward_mode[agent]
    deferred, paid, n = 0.0, [], ep.steps(agent)
    for t, (r, m) in enumerate(zip(ep.rewards[agent][:n], measured, strict=True)):
        if m:
            paid.append(r + deferred - (0.0 if bonus else c))
            deferred = 0.0
        elif t == n - 1:  # the agent's own last step: everything is paid
            paid.append((c if bonus else 0.0) + r + deferred)
            deferred = 0.0
        else:
            paid.append((c if bonus else 0.0) + (r if mode == "reveal" else 0.0))
            if mode == "defer":
                deferred += r
    return paid


def controls(ep: Episode, agent: str, interface: str) -> list[int]:
    """The base control the agent applies at each of its env steps."""
    out: list[int] = []
    for (control, _), k in zip(ep.actions[agent], schedule(ep, agent, interface)[1], strict=False):
        out += [control] * k
    return out


def base_obs(ep: Episode, agent: str, interface: str, t: int) -> np.ndarray:
    """The scripted env's observation of ``agent`` in state ``t`` (no perturbation)."""
    h, total = 1, 0
    for c in controls(ep, agent, interface)[:t]:
        h, total = (3 * h + c + 1) % 11, total + c
    return np.array([t, h, total], np.float32)


def check_obs(ep: Episode, agent: str, interface: str, obs: Any, t: int) -> None:
    """``obs`` is what the agent must get in state ``t``: the base observation if it
    measured that state, else its stale fill of the last state it measured; with the
    freshness flag or the dict fields (``steps_since_measurement``) on top."""
    measured = schedule(ep, agent, interface)[0]
    seen = [0] + [i + 1 for i, m in enumerate(measured[:t]) if m]
    fresh, last = seen[-1] == t, seen[-1]
    mode, fill = ep.obs_mode.get(agent, "array"), ep.stale.get(agent, "last")
    if mode == "dict":
        assert set(obs) == {"observation", "measured", "steps_since_measurement"}
        assert obs["measured"] == int(fresh)
        assert obs["steps_since_measurement"].tolist() == [t - last]
        part = obs["observation"]
    elif ep.flag(agent, interface):
        assert obs.shape == (4,) and obs[-1] == float(fresh)
        part = obs[:-1]
    else:
        part = obs
    assert isinstance(part, np.ndarray) and part.dtype == np.float32 and part.shape == (3,)
    assert np.all(np.abs(part) <= OBS_BOUND)
    if fresh:
        np.testing.assert_array_equal(part, base_obs(ep, agent, interface, t))
    elif fill == "last":
        np.testing.assert_array_equal(part, base_obs(ep, agent, interface, last))
    elif fill == "zeros":
        np.testing.assert_array_equal(part, np.zeros(3, np.float32))
    elif fill == "noisy":  # noise_std 0.1 around the last measurement
        assert np.abs(part - base_obs(ep, agent, interface, last)).max() < 1.0


def build(ep: Episode, api: str, interface: str, perturb: Any = None, **kw: Any) -> Any:
    base = ScriptedParallelEnv(
        {a: list(r) for a, r in ep.rewards.items()}, ep.truncate, perturb=perturb, ends=ep.ends
    )
    if api == "aec":
        base = parallel_to_aec(base)
    kwargs = {
        "cost_model": ep.cost_model,
        "reward_mode": ep.reward_mode,
        "max_repeat": ep.max_repeat,
        "stale": ep.stale,
        "obs_mode": ep.obs_mode,
        "obs_flag": ep.obs_flag,
        **kw,
    }
    env = wrap(base, ep.cost, interface, **kwargs)
    return env


def encode(interface: str, control: int, second: int) -> int:
    return control + 2 * (second if interface == "measure" else second - 1)


def run_parallel(
    env: Any, ep: Episode, interface: str, times: list[int] | None = None
) -> list[Any]:
    """Play the episode; return everything returned (and ``state()`` after each step).

    ``times`` (if given) gets the base env's state index after each step.
    """
    queues = {a: list(ep.actions[a]) for a in ep.agents}
    trace: list[Any] = [env.reset(seed=ep.seed), _state(env)]
    needs = set(ep.agents)
    while env.agents:
        actions = {a: encode(interface, *queues[a].pop(0)) for a in env.agents if a in needs}
        out = env.step(actions)
        trace += [out, _state(env)]
        if times is not None:
            times.append(env.unwrapped.t)
        needs = {a for a, info in out[4].items() if info.get("needs_action", True)}
    return trace


def run_aec(env: Any, ep: Episode, interface: str) -> list[Any]:
    """Play the episode in turn; return what every agent could see at every turn."""
    queues = {a: list(ep.actions[a]) for a in ep.agents}
    env.reset(seed=ep.seed)
    trace: list[Any] = []
    for agent in env.agent_iter():
        obs, reward, term, trunc, info = env.last()
        views = {a: env.observe(a) for a in env.agents}
        trace.append((agent, obs, reward, term, trunc, info, views, dict(env.rewards)))
        trace.append(_state(env))
        env.step(None if term or trunc else encode(interface, *queues[agent].pop(0)))
    return trace


def _state(env: Any) -> Any:
    try:
        return env.state()
    except StateWithheldError:
        return "withheld"


def approx(x: float) -> Any:
    return pytest.approx(x, rel=1e-9, abs=1e-9)


# ---------------------------------------------------------------------------
# Accounting per agent
# ---------------------------------------------------------------------------
def _check_truth(env: Any, ep: Episode, interface: str) -> dict[str, list[float]]:
    """Env-side truth per agent against the schedule; return the expected per-decision pay."""
    per_decision: dict[str, list[float]] = {}
    for agent in ep.agents:
        measured, ks = schedule(ep, agent, interface)
        paid = expected_paid(ep, agent, measured)
        truth = env.ground_truth[agent]
        n = ep.steps(agent)
        assert truth.step_measured == tuple(measured)
        assert truth.step_extrinsic == ep.rewards[agent][:n]
        assert list(truth.step_paid) == [approx(p) for p in paid]
        assert truth.env_steps == n and truth.decisions == len(ks)
        assert truth.measurements == sum(measured)
        assert truth.decision_env_steps == tuple(ks)
        assert truth.extrinsic_return == approx(sum(ep.rewards[agent][:n]))
        assert truth.costed_return == approx(sum(paid))
        assert truth.deferred == 0.0
        # the end of the agent's own episode: an early end is a termination
        truncated = ep.truncate and n == ep.length
        assert (truth.terminated, truth.truncated) == (not truncated, truncated)
        if ep.reward_mode[agent] == "defer":  # nothing lost: the true return is paid
            assert truth.withheld == 0.0
            assert truth.extrinsic_paid == approx(truth.extrinsic_return)
        bounds = np.cumsum([0, *ks])
        per_decision[agent] = [sum(paid[i:j]) for i, j in itertools.pairwise(bounds)]
    return per_decision


@pytest.mark.parametrize("interface", INTERFACES)
@PROPERTY_SETTINGS
@given(data=st.data())
def test_parallel_accounting_per_agent(interface: str, data: st.DataObject) -> None:
    """Each agent's rewards, infos and truth follow the payment table for its own actions."""
    ep = data.draw(episodes(interface))
    env = build(ep, "parallel", interface)
    times: list[int] = []
    trace = run_parallel(env, ep, interface, times)
    expected = _check_truth(env, ep, interface)
    steps = trace[2::2]
    for agent in ep.agents:
        check_obs(ep, agent, interface, trace[0][0][agent], 0)  # the reset: measured, free
        got, counts, end = [], 0, None
        for (observations, rewards, terms, truncs, infos), t in zip(steps, times, strict=True):
            if agent not in infos:
                continue
            info = infos[agent]
            check_obs(ep, agent, interface, observations[agent], t)
            done = terms[agent] or truncs[agent]
            if done:
                end = (t, truncs[agent], info)
                if interface == "macro":
                    assert info["needs_action"] is False  # it leaves: nothing to decide
            elif interface == "macro" and not info["needs_action"]:
                assert rewards[agent] == 0.0 and info["measured"] is False
                continue
            got.append(rewards[agent])
            counts += 1
            assert info["episode_decisions"] == counts
            assert info["reward_intrinsic"] + info["reward_extrinsic"] == approx(rewards[agent])
            assert ("base_info" in info) == info["measured"]
        assert got == [approx(p) for p in expected[agent]]
        assert end is not None, "the agent's episode never ended"
        t, truncated, info = end
        assert t == ep.steps(agent) and truncated == (ep.truncate and t == ep.length)
        assert info["episode_env_steps"] == ep.steps(agent)
        assert info["episode_measurements"] == sum(schedule(ep, agent, interface)[0])


@pytest.mark.parametrize("interface", INTERFACES)
@PROPERTY_SETTINGS
@given(data=st.data())
def test_aec_accounting_per_agent(interface: str, data: st.DataObject) -> None:
    """In turn (the AEC conversion), each agent's last() reward is its decision's pay."""
    ep = data.draw(episodes(interface))
    env = build(ep, "aec", interface)
    trace = run_aec(env, ep, interface)
    expected = _check_truth(env, ep, interface)
    for agent in ep.agents:
        turns = [t for t in trace[0::2] if t[0] == agent]
        rewards = [t[2] for t in turns]
        assert rewards[0] == 0.0  # the first turn: nothing decided yet
        assert rewards[1:] == [approx(p) for p in expected[agent]]
        assert turns[-1][3] or turns[-1][4]  # the last turn is the dead one
        # turn i sees the state after the agent's first i decisions
        at = np.cumsum([0, *schedule(ep, agent, interface)[1]])
        assert len(turns) == len(at)
        for (_, obs, _, _, _, _, views, _), t in zip(turns, at, strict=True):
            assert env.observation_space(agent).contains(obs)
            check_obs(ep, agent, interface, obs, int(t))
            assert_same(views[agent], obs, same_types=True)
        for i, (_, _, _, _, _, info, _, _) in enumerate(turns[1:], 1):
            assert ("base_info" in info) == info["measured"]
            if interface == "macro":  # the dead turn has nothing to decide
                assert info["needs_action"] is (i < len(turns) - 1)


# ---------------------------------------------------------------------------
# No leak, per agent
# ---------------------------------------------------------------------------
def _unmeasured_states(ep: Episode, agent: str, interface: str) -> frozenset[int]:
    measured, _ = schedule(ep, agent, interface)
    return frozenset(t + 1 for t, m in enumerate(measured) if not m)


@pytest.mark.parametrize("api", ["parallel", "aec"])
@pytest.mark.parametrize("interface", INTERFACES)
@PROPERTY_SETTINGS
@given(data=st.data())
def test_no_leak_per_agent(api: str, interface: str, data: st.DataObject) -> None:
    """Changing what one agent did not measure changes nothing any agent receives."""
    ep = data.draw(episodes(interface))
    agent = data.draw(st.sampled_from(ep.agents))
    stale = data.draw(st.sampled_from(STALE_FILLS))
    perturb = {agent: _unmeasured_states(ep, agent, interface)}
    run = run_parallel if api == "parallel" else run_aec
    clean = run(build(ep, api, interface, stale=stale), ep, interface)
    dirty = run(build(ep, api, interface, perturb=perturb, stale=stale), ep, interface)
    assert_same(clean, dirty, same_types=True)
    if perturb[agent] and interface == "measure":
        # every state is returned, so the perturbed ones were there to be seen: state()
        # kept them (a Parallel macro step may run past them inside one call)
        assert any(isinstance(s, str) for s in clean[1::2])
    exposed = run(
        build(ep, api, interface, perturb=perturb, stale=stale, expose_state=True), ep, interface
    )
    assert all(not isinstance(s, str) for s in exposed[1::2])


def test_state_policy_parallel() -> None:
    """state() is withheld while an agent is unmeasured, available when all measured."""
    ep = Episode(
        ("agent_0", "agent_1"),
        {"agent_0": (1.0, 2.0, 3.0), "agent_1": (0.0, 0.0, 0.0)},
        False,
        {"agent_0": 0.5, "agent_1": 0.5},
        dict.fromkeys(("agent_0", "agent_1"), "bonus"),
        dict.fromkeys(("agent_0", "agent_1"), "withhold"),
        dict.fromkeys(("agent_0", "agent_1"), 3),
        {},
        0,
    )
    env = build(ep, "parallel", "measure")
    env.reset(seed=0)
    assert env.state().shape == (6,)
    env.step({"agent_0": 1, "agent_1": 1 + 2})  # agent_0 does not measure
    with pytest.raises(StateWithheldError, match="agent_0"):
        env.state()
    assert env.unmeasured_agents() == ["agent_0"]
    env.step({"agent_0": 2, "agent_1": 2})
    assert env.state().shape == (6,)


# ---------------------------------------------------------------------------
# Semantics on concrete cases, spaces and errors
# ---------------------------------------------------------------------------
def _two(length: int = 4) -> Episode:
    a = ("agent_0", "agent_1")
    return Episode(
        a,
        {"agent_0": (1.0,) * length, "agent_1": (2.0,) * length},
        False,
        dict.fromkeys(a, 0.5),
        dict.fromkeys(a, "bonus"),
        dict.fromkeys(a, "withhold"),
        dict.fromkeys(a, 3),
        {},
        0,
    )


def test_parallel_macro_mid_macro_action_dict() -> None:
    """Mid-macro agents keep their control; their entries may be omitted or are checked."""
    env = build(_two(), "parallel", "macro")
    env.reset(seed=0)
    _, rewards, _, _, infos = env.step({"agent_0": 1 + 2 * 2, "agent_1": 0})  # k=3 | k=1
    assert rewards == {"agent_0": 0.0, "agent_1": 2.0}
    assert infos["agent_0"]["needs_action"] is False and infos["agent_1"]["needs_action"]
    assert infos["agent_1"]["env_steps"] == 1
    _, rewards, *_ = env.step({"agent_1": 0 + 2})  # agent_1: k=2; agent_0 omitted
    assert rewards == {"agent_0": 0.5 + 0.5 + 1.0, "agent_1": 0.5 + 2.0}  # both end here
    with pytest.raises(InvalidActionError, match="agent_0"):
        env.step({"agent_0": 99, "agent_1": 0})
    _, _, terms, _, infos = env.step({"agent_0": 0, "agent_1": 0})
    assert all(terms.values()) and infos["agent_0"]["env_steps"] == 1
    assert env.unwrapped.sums == {"agent_0": 3, "agent_1": 0}  # 1, 1, 1, then 0


def test_per_agent_spaces_and_configs() -> None:
    """Per-agent dicts give per-agent spaces, each cached; unknown names are rejected."""
    base = ScriptedParallelEnv({"agent_0": [0.0], "agent_1": [0.0]})
    env = ParallelMacroWrapper(
        base, cost={"agent_0": 1.0, "agent_1": -1.0}, max_repeat={"agent_1": 5}, obs_flag=True
    )
    assert env.action_space("agent_0") == spaces.Discrete(6)
    assert env.action_space("agent_1") == spaces.Discrete(10)
    assert env.observation_space("agent_0").shape == (4,)
    assert env.observation_space("agent_1") is env.observation_space("agent_1")
    with pytest.raises(UnknownAgentError, match="bob"):
        env.observation_space("bob")
    with pytest.raises(UnknownAgentError, match=r"reward_mode names unknown agents \['bob'\]"):
        ParallelMeasureWrapper(base, cost=1.0, reward_mode={"bob": "defer"})
    with pytest.raises(ValueError, match=r"cost has no value for agents \['agent_1'\]"):
        ParallelMeasureWrapper(base, cost={"agent_0": 1.0})
    with pytest.raises(ValueError, match="agent 'agent_1': reward_mode must be one of"):
        ParallelMeasureWrapper(base, cost=1.0, reward_mode={"agent_1": "keep"})
    with pytest.raises(ValueError, match="agent 'agent_0': cost must be >= 0"):
        ParallelMeasureWrapper(base, cost={"agent_0": -1.0, "agent_1": 1.0}, cost_model="penalty")
    with pytest.raises(ValueError, match="expose_state"):
        ParallelMeasureWrapper(base, cost=1.0, expose_state="yes")  # type: ignore[arg-type]
    with pytest.raises(UnknownAgentError, match="bob"):
        make("rps_v0", "parallel", cost={"bob": 1.0})


def test_parallel_action_errors() -> None:
    """Missing, unknown and dead agents' actions and out-of-space actions raise clearly."""
    env = build(_two(2), "parallel", "measure")
    with pytest.raises(gym.error.ResetNeeded):
        env.step({"agent_0": 0, "agent_1": 0})
    env.reset(seed=0)
    with pytest.raises(MissingActionError, match=r"no action for agents \['agent_1'\]"):
        env.step({"agent_0": 0})
    with pytest.raises(UnknownAgentError, match=r"unknown agents \['bob'\]"):
        env.step({"agent_0": 0, "agent_1": 0, "bob": 0})
    with pytest.raises(InvalidActionError, match="agent 'agent_1': action 4 is not in"):
        env.step({"agent_0": 0, "agent_1": 4})
    with pytest.raises(TypeError, match="dict"):
        env.step([0, 0])
    env.step({"agent_0": 0, "agent_1": 0})
    env.step({"agent_0": 0, "agent_1": 0})
    assert env.agents == []
    with pytest.raises(gym.error.ResetNeeded):
        env.step({})


def test_parallel_dead_agent_action_is_rejected() -> None:
    """An action for an agent that already finished names it."""
    base = ScriptedParallelEnv({"agent_0": [0.0] * 3, "agent_1": [0.0] * 3}, ends={"agent_1": 1})
    env = ParallelMeasureWrapper(base, cost=0.1)
    env.reset(seed=0)
    _, _, terms, _, _ = env.step({"agent_0": 0, "agent_1": 0})
    assert terms == {"agent_0": False, "agent_1": True} and env.agents == ["agent_0"]
    with pytest.raises(UnknownAgentError, match=r"\['agent_1'\] that are no longer live"):
        env.step({"agent_0": 0, "agent_1": 0})
    env.step({"agent_0": 0})
    assert env.ground_truth["agent_1"].env_steps == 1


def test_aec_errors_and_observe() -> None:
    """AEC: bad actions name the agent; done agents take None; observe is the held view."""
    env = AECMeasureWrapper(
        pettingzoo.make("aec", "classic/rps_v2", max_cycles=1), cost=0.1, obs_mode="dict"
    )
    with pytest.raises(gym.error.ResetNeeded):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(InvalidActionError, match="agent 'player_0'"):
        env.step(6)
    with pytest.raises(UnknownAgentError):
        env.observe("bob")
    env.step(0)  # player_0, unmeasured
    env.step(1 + 3)  # player_1: paper, measured
    obs, reward, term, trunc, info = env.last()
    assert trunc and int(obs["measured"]) == 0 and reward == approx(0.1 - 1.0)
    with pytest.raises(ValueError, match="only valid action is None"):
        env.step(0)
    env.step(None)
    env.step(None)
    assert env.agents == []


def test_aec_macro_runs_agent_turns_itself() -> None:
    """The AEC macro wrapper takes an agent's turns until its k-th, then measures."""
    env = build(_two(6), "aec", "macro")
    env.reset(seed=0)
    env.step(1 + 2 * 2)  # agent_0: control 1, k = 3
    seen = []
    for _ in range(3):
        seen.append(env.agent_selection)
        env.step(0)  # agent_1: k = 1
    assert seen == ["agent_1"] * 3 and env.agent_selection == "agent_0"
    _, reward, *_, info = env.last()
    assert info["step_rewards"] == (0.5, 0.5, 1.0) and reward == approx(2.0)
    assert env.unwrapped.sums["agent_0"] == 3


def test_wrappers_need_possible_agents() -> None:
    class NoAgents(pettingzoo.ParallelEnv):  # type: ignore[misc]
        metadata: ClassVar[dict[str, Any]] = {}

    with pytest.raises(ValueError, match="possible_agents"):
        ParallelMeasureWrapper(NoAgents(), cost=1.0)
    with pytest.raises(TypeError, match="AECEnv or ParallelEnv"):
        wrap(object(), cost=1.0)


def test_render_shows_only_fully_measured_states() -> None:
    """rgb_array render: the frame of the last state every agent measured."""
    env = make("pong_v0", "parallel", cost=0.0, render_mode="rgb_array", max_cycles=200)
    env.reset(seed=0)
    first = env.render()
    for _ in range(60):  # second_0 never measures: the frame stays the reset one
        env.step({"first_0": 2 + 6, "second_0": 3})
    assert np.array_equal(env.render(), first)
    env.step({"first_0": 6, "second_0": 6})
    assert not np.array_equal(env.render(), first)
    assert np.array_equal(env.render(), env.env.render())


# ---------------------------------------------------------------------------
# Review regressions: truth flags, early rewards, copies, leaks, errors
# ---------------------------------------------------------------------------
class ScriptedAECEnv(pettingzoo.AECEnv):  # type: ignore[misc]
    """Agents ``a`` and ``b`` move in turn; after move ``i`` each live agent gets
    ``script[i][agent]`` (so ``b`` can be paid before its first turn); every agent
    terminates after the last move. ``intruder_at``: after that move an agent ``c``
    that is not in ``possible_agents`` joins."""

    metadata: ClassVar[dict[str, Any]] = {"name": "scripted_aec_v0", "is_parallelizable": False}

    def __init__(self, script: list[dict[str, float]], intruder_at: int | None = None) -> None:
        super().__init__()
        self.script = script
        self.intruder_at = intruder_at
        self.possible_agents = ["a", "b"]
        self.render_mode = None
        self._obs_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (2,), np.float32)

    def observation_space(self, agent: str) -> spaces.Space[Any]:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Space[Any]:
        return spaces.Discrete(2)

    def observe(self, agent: str) -> np.ndarray:
        return np.array([self.moves, self.totals[agent]], np.float32)

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> None:
        self.agents = list(self.possible_agents)
        self.moves = 0
        self.totals = dict.fromkeys(self.agents, 0)
        self.rewards = dict.fromkeys(self.agents, 0.0)
        self._cumulative_rewards = dict.fromkeys(self.agents, 0.0)
        self.terminations = dict.fromkeys(self.agents, False)
        self.truncations = dict.fromkeys(self.agents, False)
        self.infos = {a: {} for a in self.agents}
        self.agent_selection = "a"

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        if self.terminations[agent] or self.truncations[agent]:
            self._was_dead_step(action)
            return
        self._cumulative_rewards[agent] = 0.0
        self.totals[agent] += int(action)
        self.moves += 1
        row = self.script[self.moves - 1]
        self.rewards = {a: float(row.get(a, 0.0)) for a in self.agents}
        if self.moves >= len(self.script):
            self.terminations = dict.fromkeys(self.agents, True)
        if self.moves == self.intruder_at:
            self.agents.append("c")
            self.totals["c"] = 0
            self.rewards["c"] = self._cumulative_rewards["c"] = 0.0
            self.terminations["c"] = self.truncations["c"] = False
            self.infos["c"] = {}
        live = self.agents
        self.agent_selection = live[(live.index(agent) + 1) % len(live)]
        self._accumulate_rewards()
        self._deads_step_first()


def _play_aec(env: Any, second: int) -> tuple[dict[str, float], dict[str, list[float]]]:
    """Play every turn with control 1 and ``second`` (measure bit or k); return the sum
    of ``rewards`` each agent was paid and its ``last()`` reward at each of its turns."""
    env.reset(seed=0)
    paid = dict.fromkeys(env.possible_agents, 0.0)
    turns: dict[str, list[float]] = {a: [] for a in env.possible_agents}
    for agent in env.agent_iter():
        _, reward, term, trunc, _ = env.last()
        turns[agent].append(reward)
        env.step(None if term or trunc else 1 + 2 * second)
        for a, r in env.rewards.items():
            paid[a] += r
    return paid, turns


@pytest.mark.parametrize(
    ("cls", "second"),
    [(AECMeasureWrapper, 0), (AECMeasureWrapper, 1), (AECMacroWrapper, 0), (AECMacroWrapper, 1)],
)
def test_aec_reward_before_first_turn_is_in_a_consistent_truth(cls: Any, second: int) -> None:
    """A reward received before an agent's first decision is paid unchanged and logged:
    the per-step log sums to the costed and the true return."""
    script = [{"b": 5.0}, {"a": 1.0, "b": 2.0}, {"a": 3.0}, {"b": 4.0}]
    env = cls(ScriptedAECEnv(script), cost=0.5, reward_mode="withhold")
    paid, turns = _play_aec(env, second)
    assert turns["b"][0] == 5.0  # paid unchanged, whatever the agent decides later
    for agent, true in (("a", 4.0), ("b", 11.0)):
        truth = env.ground_truth[agent]
        assert truth.extrinsic_return == approx(true) == approx(sum(truth.step_extrinsic))
        assert truth.costed_return == approx(paid[agent]) == approx(sum(truth.step_paid))
        assert len(truth.step_paid) == truth.env_steps == 2 and truth.terminated
    assert env.ground_truth["b"].step_extrinsic == (5.0 + 2.0, 4.0)


@pytest.mark.parametrize("cls", [AECMeasureWrapper, AECMacroWrapper])
def test_aec_agent_ending_before_its_first_turn(cls: Any) -> None:
    """An agent paid, then terminated, before it ever decides: truth flags and log."""
    env = cls(ScriptedAECEnv([{"b": 5.0}]), cost=0.5)
    paid, turns = _play_aec(env, 1)
    truth = env.ground_truth["b"]
    assert turns["b"] == [5.0] and paid["b"] == 5.0
    assert truth.env_steps == 0 and truth.decisions == 0
    assert truth.costed_return == truth.extrinsic_return == sum(truth.step_paid) == 5.0
    assert truth.terminated and not truth.truncated
    assert env.ground_truth["a"].terminated


@pytest.mark.parametrize("truncate", [False, True])
@pytest.mark.parametrize("api", ["parallel", "aec"])
@pytest.mark.parametrize("interface", INTERFACES)
def test_truth_records_termination_and_truncation(api: str, interface: str, truncate: bool) -> None:
    """The ground truth says how each agent's episode ended, as the single-agent one does."""
    base = ScriptedParallelEnv(
        {"agent_0": [1.0] * 3, "agent_1": [1.0] * 3}, truncate=truncate, ends={"agent_1": 1}
    )
    env = wrap(parallel_to_aec(base) if api == "aec" else base, 0.1, interface)
    truth = env.ground_truth["agent_0"]
    assert not (truth.terminated or truth.truncated)
    env.reset(seed=0)
    if api == "parallel":
        while env.agents:
            env.step(dict.fromkeys(env.agents, 2))  # control 0, measure / k = 2
    else:
        for _ in env.agent_iter():
            _, _, term, trunc, _ = env.last()
            env.step(None if term or trunc else 2)
    truth = env.ground_truth
    assert (truth["agent_0"].terminated, truth["agent_0"].truncated) == (not truncate, truncate)
    assert (truth["agent_1"].terminated, truth["agent_1"].truncated) == (True, False)
    env.reset(seed=0)
    assert not (env.ground_truth["agent_0"].terminated or env.ground_truth["agent_1"].truncated)


def test_aec_failed_step_keeps_state_withheld() -> None:
    """An agent that left unmeasured withholds state() until the state moves on; a
    step that raises (bad action) changes nothing."""
    rewards = {"agent_0": [1.0, 2.0, 3.0], "agent_1": [10.0, 20.0, 30.0]}
    base = ScriptedParallelEnv(rewards, ends={"agent_1": 1})
    env = AECMeasureWrapper(parallel_to_aec(base), cost=0.5)
    env.reset(seed=0)
    env.step(0 + 2)  # agent_0 measures
    env.step(0)  # agent_1 does not; it terminates in the state it did not measure
    assert env.agent_selection == "agent_1" and env.terminations["agent_1"]
    env.step(None)  # agent_1 leaves
    assert env.unmeasured_agents() == ["agent_1"]
    with pytest.raises(InvalidActionError, match="agent_0"):
        env.step(99)
    with pytest.raises(StateWithheldError, match="agent_1"):
        env.state()
    assert env.unmeasured_agents() == ["agent_1"]
    env.step(0 + 2)  # agent_0 acts: the state moves on, agent_1 no longer holds it back
    assert env.state().shape == (6,)


def test_aec_observe_returns_private_copies() -> None:
    """observe() and last() give copies: changing them changes nothing the env holds."""
    rewards = {"agent_0": [1.0, 2.0], "agent_1": [1.0, 2.0]}
    env = AECMeasureWrapper(parallel_to_aec(ScriptedParallelEnv(rewards)), 0.5, obs_mode="dict")
    env.reset(seed=0)
    obs = env.observe("agent_0")
    obs["observation"][0] = 777.0
    obs["steps_since_measurement"][0] = 9
    obs, *_ = env.last()
    obs["measured"] = 5
    again = env.observe("agent_0")
    assert again["observation"].tolist() == [0.0, 1.0, 0.0]
    assert int(again["measured"]) == 1 and again["steps_since_measurement"].tolist() == [0]


def test_base_attributes_are_not_forwarded() -> None:
    """PettingZoo's wrappers forward every attribute to the base env; ours only a few
    static ones, so nothing the agents did not measure leaks through them."""
    aec = AECMeasureWrapper(pettingzoo.make("aec", "classic/rps_v2"), cost=0.1, obs_mode="dict")
    aec.reset(seed=0)
    aec.step(0)
    aec.step(1)  # neither measures
    assert aec.unmeasured_agents() == ["player_0", "player_1"]
    with pytest.raises(AttributeError, match=r"'observations'.*env\.unwrapped\.observations"):
        aec.observations  # noqa: B018
    assert not hasattr(aec, "observations") and hasattr(aec.unwrapped, "observations")
    base = ScriptedParallelEnv({"agent_0": [0.0] * 2, "agent_1": [0.0] * 2})
    base.state_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (6,), np.float32)
    par = ParallelMeasureWrapper(base, cost=0.1)
    par.reset(seed=0)
    par.step({"agent_0": 1, "agent_1": 1})
    for name in ("t", "h", "sums", "script", "perturb", "_observe"):
        assert not hasattr(par, name), name
    assert par.unwrapped.t == 1  # env-side code still reaches the base env
    assert par.state_space is base.state_space  # forwarded: a space, no state
    assert (par.num_agents, par.max_num_agents, par.render_mode) == (2, 2, None)
    assert par.metadata["name"] == "scripted_v0" and par.possible_agents == ["agent_0", "agent_1"]
    assert {"metadata", "possible_agents", "render_mode", "unwrapped"} <= FORWARDED_ATTRIBUTES


def test_aec_render_freezes_while_an_agent_is_unmeasured() -> None:
    """AEC rgb_array render: the frame of the last state every agent measured."""
    rewards = {"agent_0": [0.0] * 4, "agent_1": [0.0] * 4}
    base = ScriptedParallelEnv(rewards, render_mode="rgb_array")
    env = AECMeasureWrapper(parallel_to_aec(base), cost=0.1)
    env.reset(seed=0)
    first = env.render()
    env.step(1)  # agent_0: control 1, does not measure
    env.step(1 + 2)  # agent_1 measures: the base steps
    assert base.t == 1 and np.array_equal(env.render(), first)
    assert not np.array_equal(base.render(), first)
    frame = env.render()
    frame[:] = -1  # a copy
    assert np.array_equal(env.render(), first)
    env.step(1 + 2)  # agent_0 measures the next state
    env.step(1 + 2)
    assert base.t == 2 and np.array_equal(env.render(), base.render())


def test_per_agent_stale_and_obs_flag_dicts() -> None:
    """stale and obs_flag per agent: each agent's own fill and flag."""
    base = ScriptedParallelEnv({"agent_0": [0.0] * 3, "agent_1": [0.0] * 3})
    env = ParallelMeasureWrapper(
        base, cost=0.1, stale={"agent_0": "zeros"}, obs_flag={"agent_1": False}
    )
    obs, _ = env.reset(seed=0)
    assert obs["agent_0"].tolist() == [0.0, 1.0, 0.0, 1.0] and obs["agent_1"].tolist() == [0, 1, 0]
    obs, *_ = env.step({"agent_0": 1, "agent_1": 1})  # control 1, neither measures
    assert obs["agent_0"].tolist() == [0.0, 0.0, 0.0, 0.0]  # zeros, flag off
    assert obs["agent_1"].tolist() == [0.0, 1.0, 0.0]  # the last measurement, no flag
    obs, *_ = env.step({"agent_0": 1 + 2, "agent_1": 1 + 2})  # both measure
    assert obs["agent_0"].tolist() == [2.0, 6.0, 2.0, 1.0]  # h: 1 -> 5 -> 17 % 11
    assert obs["agent_1"].tolist() == [2.0, 6.0, 2.0]


def test_parallel_macro_done_agents_need_no_action() -> None:
    """An agent whose episode ends leaves with needs_action False."""
    base = ScriptedParallelEnv({"agent_0": [0.0] * 4, "agent_1": [0.0] * 4}, ends={"agent_1": 1})
    env = ParallelMacroWrapper(base, cost=0.1)
    env.reset(seed=0)
    _, _, terms, _, infos = env.step({"agent_0": 0 + 2 * 2, "agent_1": 0 + 2 * 2})  # k = 3
    assert terms["agent_1"] and infos["agent_1"]["needs_action"] is False
    assert infos["agent_1"]["env_steps"] == 1 and infos["agent_0"]["needs_action"] is False
    assert env.agents == ["agent_0"]


def test_keywords_derive_from_the_config_and_time_limit_points_to_max_cycles() -> None:
    """The per-agent keywords are ACNOMDPConfig's fields but cost and time_limit;
    time_limit raises a ValueError that names max_cycles."""
    fields = {f.name: f.default for f in dataclasses.fields(ACNOMDPConfig)}
    del fields["cost"], fields["time_limit"]
    assert fields == PER_AGENT_DEFAULTS
    base = ScriptedParallelEnv({"agent_0": [0.0], "agent_1": [0.0]})
    env = ParallelMeasureWrapper(base, cost=1.0, **PER_AGENT_DEFAULTS)
    assert {k: getattr(env.configs["agent_0"], k) for k in fields} == {**fields, "obs_flag": True}
    for build_one in (
        lambda: make("rps_v0", "parallel", cost=0.1, time_limit=5),
        lambda: make("rps_v0", "aec", cost=0.1, time_limit=5),
        lambda: ParallelMeasureWrapper(base, cost=1.0, time_limit=5),
        lambda: AECMacroWrapper(parallel_to_aec(base), cost=1.0, time_limit=5),
    ):
        with pytest.raises(ValueError, match="max_cycles"):
            build_one()
    with pytest.raises(TypeError, match=r"unexpected keyword arguments \['colour'\]"):
        ParallelMeasureWrapper(base, cost=1.0, colour="red")


def test_base_env_adding_an_unknown_agent_is_an_error() -> None:
    """An agent not in possible_agents joining mid-episode: UnknownAgentError, both APIs."""
    env = AECMeasureWrapper(ScriptedAECEnv([{}] * 4, intruder_at=1), cost=0.1)
    env.reset(seed=0)
    with pytest.raises(UnknownAgentError, match="'c', which is not in possible_agents"):
        env.step(0)

    class Intruding(ScriptedParallelEnv):
        def step(self, actions: dict[str, Any]) -> Any:
            out = super().step(actions)
            self.agents.append("intruder")
            return out

    par = ParallelMeasureWrapper(Intruding({"agent_0": [0.0] * 3}), cost=0.1)
    par.reset(seed=0)
    with pytest.raises(UnknownAgentError, match="'intruder', which is not in possible_agents"):
        par.step({"agent_0": 0})
