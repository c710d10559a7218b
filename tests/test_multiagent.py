"""Multi-agent AC-NOMDPs on PettingZoo: API tests, per-agent accounting, no-leak, errors.

* PettingZoo's own ``api_test``, ``parallel_api_test``, ``seed_test`` and
  ``parallel_seed_test`` on every shipped env, both interfaces (short episodes).
* Hypothesis property tests on a scripted Parallel env (and its AEC conversion) with
  per-agent costs, cost models and reward modes: each agent's rewards, counts and
  ground truth follow the payment table for *its own* actions; ``defer`` pays the true
  return.
* The no-leak test per agent: two copies of the scripted env differing only in one
  agent's observations, infos and global state at the states it did not measure give
  identical outputs to every agent, and ``state()`` is withheld at those moments.
"""

from __future__ import annotations

import itertools
import os
import warnings
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import pytest

pettingzoo = pytest.importorskip("pettingzoo")

import gymnasium as gym  # noqa: E402
from gymnasium import spaces  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from pettingzoo.test import (  # noqa: E402
    api_test,
    parallel_api_test,
    parallel_seed_test,
    seed_test,
)
from pettingzoo.utils.conversions import parallel_to_aec  # noqa: E402

from acnomdp_envs.multiagent import (  # noqa: E402
    TASKS,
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
from acnomdp_envs.multiagent.tasks import make_base  # noqa: E402

INTERFACES = ("measure", "macro")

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
        self.render_mode = None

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


PROPERTY_SETTINGS = settings(
    max_examples=40,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)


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

    @property
    def length(self) -> int:
        return len(self.rewards[self.agents[0]])


@st.composite
def episodes(draw: st.DrawFn, interface: str) -> Episode:
    n_agents = draw(st.integers(1, 3))
    agents = tuple(f"agent_{i}" for i in range(n_agents))
    length = draw(st.integers(1, 12))
    reward = st.one_of(st.integers(-5, 5).map(float), st.floats(-5.0, 5.0, allow_nan=False))
    rewards, cost, cost_model, reward_mode, max_repeat, actions = {}, {}, {}, {}, {}, {}
    for a in agents:
        rewards[a] = tuple(draw(st.lists(reward, min_size=length, max_size=length)))
        cost_model[a] = draw(st.sampled_from(["bonus", "penalty"]))
        low = 0.0 if cost_model[a] == "penalty" else -2.0
        cost[a] = draw(st.sampled_from([0.0, 1.1]) | st.floats(low, 3.0, allow_nan=False))
        reward_mode[a] = draw(st.sampled_from(["withhold", "defer", "reveal"]))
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
    )


def schedule(ep: Episode, agent: str, interface: str) -> tuple[list[bool], list[int]]:
    """The agent's measured flag per env step and env steps per decision, from its actions."""
    measured: list[bool] = []
    ks: list[int] = []
    for _, second in ep.actions[agent]:
        if len(measured) >= ep.length:
            break
        if interface == "measure":
            take, last = 1, bool(second)
        else:
            take, last = min(second, ep.length - len(measured)), True
        measured += [False] * (take - 1) + [last]
        ks.append(take)
    return measured, ks


def expected_paid(ep: Episode, agent: str, measured: list[bool]) -> list[float]:
    """The payment table, applied step by step (written independently of the package)."""
    c, bonus, mode = ep.cost[agent], ep.cost_model[agent] == "bonus", ep.reward_mode[agent]
    deferred, paid = 0.0, []
    for t, (r, m) in enumerate(zip(ep.rewards[agent], measured, strict=True)):
        if m:
            paid.append(r + deferred - (0.0 if bonus else c))
            deferred = 0.0
        elif t == ep.length - 1:
            paid.append((c if bonus else 0.0) + r + deferred)
            deferred = 0.0
        else:
            paid.append((c if bonus else 0.0) + (r if mode == "reveal" else 0.0))
            if mode == "defer":
                deferred += r
    return paid


def build(ep: Episode, api: str, interface: str, perturb: Any = None, **kw: Any) -> Any:
    base = ScriptedParallelEnv(
        {a: list(r) for a, r in ep.rewards.items()}, ep.truncate, perturb=perturb
    )
    if api == "aec":
        base = parallel_to_aec(base)
    kwargs = {
        "cost_model": ep.cost_model,
        "reward_mode": ep.reward_mode,
        "max_repeat": ep.max_repeat,
        **kw,
    }
    env = wrap(base, ep.cost, interface, **kwargs)
    return env


def encode(interface: str, control: int, second: int) -> int:
    return control + 2 * (second if interface == "measure" else second - 1)


def run_parallel(env: Any, ep: Episode, interface: str) -> list[Any]:
    """Play the episode; return everything returned (and ``state()`` after each step)."""
    queues = {a: list(ep.actions[a]) for a in ep.agents}
    trace: list[Any] = [env.reset(seed=ep.seed), _state(env)]
    needs = set(ep.agents)
    while env.agents:
        actions = {a: encode(interface, *queues[a].pop(0)) for a in env.agents if a in needs}
        out = env.step(actions)
        trace += [out, _state(env)]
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


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, b)
    return bool(a == b) and type(a) is type(b)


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
        assert truth.step_measured == tuple(measured)
        assert truth.step_extrinsic == ep.rewards[agent]
        assert list(truth.step_paid) == [approx(p) for p in paid]
        assert truth.env_steps == ep.length and truth.decisions == len(ks)
        assert truth.measurements == sum(measured)
        assert truth.decision_env_steps == tuple(ks)
        assert truth.extrinsic_return == approx(sum(ep.rewards[agent]))
        assert truth.costed_return == approx(sum(paid))
        assert truth.deferred == 0.0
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
    trace = run_parallel(env, ep, interface)
    expected = _check_truth(env, ep, interface)
    steps = [t for t in trace[2::2]]
    for agent in ep.agents:
        got, counts = [], 0
        for _, rewards, _, _, infos in steps:
            if agent not in infos:
                continue
            info = infos[agent]
            if interface == "macro" and not info["needs_action"]:
                assert rewards[agent] == 0.0 and info["measured"] is False
                continue
            got.append(rewards[agent])
            counts += 1
            assert info["episode_decisions"] == counts
            assert info["reward_intrinsic"] + info["reward_extrinsic"] == approx(rewards[agent])
            assert ("base_info" in info) == info["measured"]
        assert got == [approx(p) for p in expected[agent]]
        last_infos = steps[-1][4][agent]
        assert last_infos["episode_env_steps"] == ep.length
        assert last_infos["episode_measurements"] == sum(schedule(ep, agent, interface)[0])
        done = steps[-1][2][agent] or steps[-1][3][agent]
        assert done and steps[-1][3][agent] == ep.truncate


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
        for _, obs, _, _, _, info, _, _ in turns[1:]:
            assert ("base_info" in info) == info["measured"]
            assert env.observation_space(agent).contains(obs)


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
    stale = data.draw(st.sampled_from(["last", "zeros", "random", "noisy"]))
    perturb = {agent: _unmeasured_states(ep, agent, interface)}
    run = run_parallel if api == "parallel" else run_aec
    clean = run(build(ep, api, interface, stale=stale), ep, interface)
    dirty = run(build(ep, api, interface, perturb=perturb, stale=stale), ep, interface)
    assert _same(clean, dirty)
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
