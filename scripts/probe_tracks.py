"""Probe noise settings for tracks where measuring pays, and their reference scores.

For each task and noise setting (``sticky_actions`` p, LunarLander's wind) the script
plays, on the measure interface:

* ``mpc-every-k`` (k = 1, 2, 3, 5, 10) and ``mpc-never``: a lean model-predictive
  controller that acts on its *belief*: the measured state when the observation is
  fresh, otherwise its own model's one-step prediction from the previous belief and the
  control it chose (it does not know which controls stuck). It measures on decisions
  ``k-1, 2k-1, ...``. Controllers: CartPole pushes toward ``theta + 0.5 theta_dot``
  (own CartPole-v1 equations); Acrobot applies torque ``-sign(theta1_dot)`` (the model
  is a noise-free ``AcrobotEnv`` stepped from the belief); LunarLander is Gymnasium's
  ``heuristic`` (the model: dead reckoning, gravity and per-engine velocity changes
  fitted by least squares on seeded rollouts, see :func:`fit_lander_model`).
* ``clairvoyant``: the same controller on the true state every step, never measuring,
  so it is paid as an agent that never measures (the upper reference).
* The no-training agents of ``baselines.reference_agents`` (random control):
  ``random``, ``always``, ``never``, ``every-2/3/5`` (the best one: the lower reference).
* With ``--trained`` (LunarLander; needs torch): the published runs of
  ``lunarlander-wind-defer`` (:data:`TRAINED_TRACK`) as stand-ins for agents trained on a
  candidate setting (:func:`trained_agent_names`): a run's control on the belief with
  fixed schedules, on the true state (clairvoyants), and the runs' own play. The
  successor table (:func:`successor_table`) scores each candidate on its own scale.

Each (task, setting, agent) plays ``--episodes`` episodes reset with seeds 20000 + i
(disjoint from the leaderboard's and the baselines' seeds); per episode it records the
costed return, the true extrinsic return, success (the leaderboard's rule), env steps
and measurements, from the env-side ground truth. Results are appended to
``runs/probe_tracks/results.jsonl`` one (task, setting, agent) at a time, so a killed
run resumes. ``--report`` prints the tables (means with percentile-bootstrap 95% CIs);
``--write-docs`` writes the proposed tracks (:data:`PROPOSED`) with their references to
``docs/track_probes.json``.

Usage::

    nice -n 19 python scripts/probe_tracks.py                # all probes (~10 min, 2 cores)
    nice -n 15 python scripts/probe_tracks.py --tasks LunarLander --trained --episodes 200 \
        --settings LunarLander/defer-wind10-c0.5           # a successor candidate
    python scripts/probe_tracks.py --report --write-docs docs/track_probes.json
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import gymnasium as gym
import numpy as np

import acnomdp_envs
from acnomdp_envs import build_acnomdp
from acnomdp_envs.defaults import TASKS

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # baselines/ and leaderboard/ from a checkout

from baselines.reference_agents import (  # noqa: E402
    AlwaysMeasure,
    MeasureEveryK,
    NeverMeasure,
    RandomAgent,
)
from leaderboard.tracks import is_success  # noqa: E402

SEED0 = 20_000
SCHEDULES = (1, 2, 3, 5, 10, 0)  # measure every k-th step; 0: never
BOOTSTRAP_REPS = 2000
LIGHT_WIND = {"enable_wind": True, "wind_power": 5.0, "turbulence_power": 0.5}
WIND = {"enable_wind": True, "wind_power": 10.0, "turbulence_power": 1.0}
STRONG_WIND = {"enable_wind": True, "wind_power": 15.0, "turbulence_power": 1.5}
#: The costs probed for a successor of ``lunarlander-wind-defer`` (c = 0.1 there).
SUCCESSOR_COSTS = (0.3, 0.5)


# ---------------------------------------------------------------------------
# Settings
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Setting:
    """One task under one noise setting: the env id and its kwargs."""

    task: str  # "CartPole", "Acrobot", "LunarLander"
    label: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)

    @property
    def env_id(self) -> str:
        return TASKS[self.task].env_id

    @property
    def key(self) -> str:
        return f"{self.task}/{self.label}"


SUCCESS = {
    "CartPole": "survive_time_limit",
    "Acrobot": "reach_goal",
    "LunarLander": "landed",
    "Pong": "positive_return",
}

SETTINGS: tuple[Setting, ...] = (
    *(
        Setting("CartPole", f"sticky{p:g}", {"sticky_actions": p})
        for p in (0.0, 0.05, 0.1, 0.15, 0.2, 0.25)
    ),
    # A higher cost c widens the part of the score range that measuring decides.
    *(
        Setting("CartPole", f"sticky{p:g}-c{c:g}", {"cost": c, "sticky_actions": p})
        for p in (0.1, 0.15)
        for c in (1.5, 2.0)
    ),
    *(
        Setting("Acrobot", f"sticky{p:g}", {"sticky_actions": p})
        for p in (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6)
    ),
    *(
        Setting("Acrobot", f"sticky{p:g}-c{c:g}", {"cost": c, "sticky_actions": p})
        for p in (0.2, 0.3)
        for c in (-0.6,)
    ),
    Setting("LunarLander", "defer", {"reward_mode": "defer"}),
    Setting("LunarLander", "defer-wind5", {"reward_mode": "defer", "base_kwargs": LIGHT_WIND}),
    Setting("LunarLander", "defer-wind10", {"reward_mode": "defer", "base_kwargs": WIND}),
    Setting("LunarLander", "defer-wind15", {"reward_mode": "defer", "base_kwargs": STRONG_WIND}),
    Setting(
        "LunarLander",
        "defer-wind10-sticky0.1",
        {"reward_mode": "defer", "base_kwargs": WIND, "sticky_actions": 0.1},
    ),
    # Successors of lunarlander-wind-defer (issue #25): a dearer measurement at wind 10,
    # and the stronger wind at a dearer measurement (defer-wind15 is its c = 0.1).
    *(
        Setting(
            "LunarLander",
            f"defer-wind10-c{c:g}",
            {"cost": c, "reward_mode": "defer", "base_kwargs": WIND},
        )
        for c in SUCCESSOR_COSTS
    ),
    Setting(
        "LunarLander",
        "defer-wind15-c0.3",
        {"cost": 0.3, "reward_mode": "defer", "base_kwargs": STRONG_WIND},
    ),
    # Pong: the paper's setting and the one with the extrinsic reward deferred (no MPC:
    # the tracking controller has no model, only the clairvoyant and the references).
    Setting("Pong", "paper", {}),
    Setting("Pong", "defer", {"reward_mode": "defer"}),
)

#: The proposed tracks: name, the setting whose probes back it, a description.
PROPOSED: tuple[tuple[str, str, str], ...] = (
    (
        "cartpole-sticky",
        "CartPole/sticky0.1-c2",
        "CartPole with sticky controls p = 0.1 (the state between measurements cannot be "
        "simulated exactly) and intrinsic reward c = 2.0 per unmeasured step (bonus, "
        "extrinsic withheld, 200 env steps): a measurement costs as much as a step earns.",
    ),
    (
        "lunarlander-wind-defer",
        "LunarLander/defer-wind10",
        "The paper's LunarLander (c = 0.1 bonus, 400 env steps) with the extrinsic reward "
        "of unmeasured steps deferred, and LunarLander's own wind (power 10) and "
        "turbulence (power 1), whose phases are drawn at every reset.",
    ),
)

#: Tracks chosen from these probes whose references come from ``scripts/track_anchors.py``
#: (trained clairvoyants on fresh seeds), not from ``--write-references``: the setting
#: each was chosen from (its env is the track's, ``tests/test_scripts.py``).
SUCCESSOR_SETTINGS: dict[str, str] = {
    "lunarlander-wind-defer-v2": "LunarLander/defer-wind10-c0.5",
}

#: The setting whose probes give each track file's ``references`` (``--write-references``).
REFERENCE_SETTINGS: dict[str, str] = {
    **{track: key for track, key, _ in PROPOSED},
    "pong-defer": "Pong/defer",
}


# ---------------------------------------------------------------------------
# Controllers and their models
# ---------------------------------------------------------------------------
class CartPoleController:
    """Push toward ``theta + 0.5 theta_dot``; CartPole-v1's own equations as the model."""

    n_controls = 2

    @staticmethod
    def state_of(obs: np.ndarray) -> tuple[float, ...]:
        return tuple(float(v) for v in obs[:4])

    @staticmethod
    def control(state: tuple[float, ...]) -> int:
        return int(state[2] + 0.5 * state[3] > 0)

    @staticmethod
    def predict(state: tuple[float, ...], control: int) -> tuple[float, ...]:
        """One euler step of CartPole-v1 (gravity 9.8, masses 1.0/0.1, length 0.5)."""
        x, x_dot, theta, theta_dot = state
        force = 10.0 if control == 1 else -10.0
        cos, sin = math.cos(theta), math.sin(theta)
        temp = (force + 0.05 * theta_dot**2 * sin) / 1.1
        theta_acc = (9.8 * sin - cos * temp) / (0.5 * (4.0 / 3.0 - 0.1 * cos**2 / 1.1))
        x_acc = temp - 0.05 * theta_acc * cos / 1.1
        tau = 0.02
        return (
            x + tau * x_dot,
            x_dot + tau * x_acc,
            theta + tau * theta_dot,
            theta_dot + tau * theta_acc,
        )


class AcrobotController:
    """Torque ``-sign(theta1_dot)`` (pumps energy); a noise-free AcrobotEnv as the model."""

    n_controls = 3

    def __init__(self) -> None:
        self._model: Any = gym.make("Acrobot-v1").unwrapped

    @staticmethod
    def state_of(obs: np.ndarray) -> np.ndarray:
        c1, s1, c2, s2, d1, d2 = (float(v) for v in obs[:6])
        return np.array([math.atan2(s1, c1), math.atan2(s2, c2), d1, d2])

    @staticmethod
    def control(state: np.ndarray) -> int:
        return 0 if state[2] > 0 else 2

    def predict(self, state: np.ndarray, control: int) -> np.ndarray:
        self._model.state = np.array(state, dtype=np.float64)
        self._model.step(control)
        return np.array(self._model.state)


@dataclass
class LanderModel:
    """Dead reckoning in observation units plus fitted velocity changes per engine."""

    gravity: float  # change of obs[3] (vertical velocity) per step, engines off
    dv: dict[int, tuple[float, float, float]]  # action -> change of obs[2], obs[3], obs[5]

    def predict(self, s: np.ndarray, control: int) -> np.ndarray:
        n = s.copy()
        # LunarLander-v3's observation scales: x = pos/10, vx = 0.2 vel (W/SCALE/2 = 10,
        # FPS 50), y = pos/6.67, vy = 0.133 vel, omega = 0.4 angular velocity.
        n[0] += s[2] / 100.0
        n[1] += 0.0225 * s[3]
        n[4] += s[5] / 20.0
        dvx, dvy, dw = self.dv.get(control, (0.0, 0.0, 0.0))
        n[2] += dvx
        n[3] += self.gravity + dvy
        n[5] += dw
        return n


def fit_lander_model(episodes: int = 10) -> LanderModel:
    """Least-squares velocity changes per action from seeded heuristic rollouts.

    Rollouts use seeds 30000 + i (disjoint from the probe seeds), no wind; only steps in
    flight (no leg contact) are used. The changes of ``vx``, ``vy`` and ``omega`` are
    fitted as a constant per action, with the main engine's thrust rotated by the angle.
    """
    from gymnasium.envs.box2d.lunar_lander import heuristic

    env: Any = gym.make("LunarLander-v3").unwrapped
    fake = SimpleNamespace(unwrapped=SimpleNamespace(continuous=False))
    rows: dict[int, list[np.ndarray]] = {0: [], 1: [], 2: [], 3: []}
    rng = np.random.default_rng(0)
    for i in range(episodes):
        s, _ = env.reset(seed=30_000 + i)
        for _ in range(400):
            a = int(heuristic(fake, s)) if rng.random() < 0.7 else int(rng.integers(4))
            n, _, terminated, truncated, _ = env.step(a)
            if s[6] == 0 and s[7] == 0 and n[6] == 0 and n[7] == 0:
                rows[a].append(np.array([n[2] - s[2], n[3] - s[3], n[5] - s[5]]))
            s = n
            if terminated or truncated:
                break
    gravity = float(np.mean([r[1] for r in rows[0]]))
    dv = {}
    for a in (1, 2, 3):
        mean = np.mean(rows[a], axis=0)
        dv[a] = (float(mean[0]), float(mean[1]) - gravity, float(mean[2]))
    return LanderModel(gravity, dv)


class LunarLanderController:
    """Gymnasium's LunarLander ``heuristic``; :class:`LanderModel` as the model."""

    n_controls = 4
    _model: LanderModel | None = None

    def __init__(self) -> None:
        from gymnasium.envs.box2d.lunar_lander import heuristic

        self._heuristic = heuristic
        self._fake = SimpleNamespace(unwrapped=SimpleNamespace(continuous=False))
        if LunarLanderController._model is None:
            LunarLanderController._model = fit_lander_model()
        self.model = LunarLanderController._model

    @staticmethod
    def state_of(obs: np.ndarray) -> np.ndarray:
        return np.array(obs[:8], dtype=np.float64)

    def control(self, state: np.ndarray) -> int:
        return int(self._heuristic(self._fake, state))

    def predict(self, state: np.ndarray, control: int) -> np.ndarray:
        return self.model.predict(state, control)


class PongController:
    """Move the right paddle's centre toward the ball's height, read from the RGB frame.

    No model (no MPC schedules): it only plays the clairvoyant, on the true frame every
    env step. The field is rows 34-193; the agent's paddle is the green of columns
    140-143, the ball the white anywhere on the field. A paddle partly above or below
    the field shows fewer than its 16 rows: its centre is moved by the hidden half.
    ``RIGHT`` (2) moves the paddle up, ``LEFT`` (3) down; between points, ``NOOP``.
    """

    n_controls = 6
    PADDLE_RGB = np.array([92, 186, 92], dtype=np.uint8)
    BALL_RGB = np.array([236, 236, 236], dtype=np.uint8)

    @classmethod
    def state_of(cls, frame: np.ndarray) -> tuple[float, float]:
        """``(ball row, paddle centre row)`` on the field; NaN where not on screen."""
        field = frame[34:194]
        paddle = np.flatnonzero((field[:, 140:144] == cls.PADDLE_RGB).all(-1).any(1))
        ball = np.flatnonzero((field == cls.BALL_RGB).all(-1).any(1))
        centre = math.nan
        if len(paddle):
            hidden = (16 - len(paddle)) / 2 if len(paddle) < 16 else 0.0
            centre = float(paddle.mean()) + (-hidden if paddle[0] == 0 else hidden)
        return (float(ball.mean()) if len(ball) else math.nan, centre)

    @staticmethod
    def control(state: tuple[float, float]) -> int:
        ball, paddle = state
        if math.isnan(ball) or math.isnan(paddle):
            return 0
        return 3 if ball > paddle + 2 else 2 if ball < paddle - 2 else 0


CONTROLLERS: dict[str, Callable[[], Any]] = {
    "CartPole": CartPoleController,
    "Acrobot": AcrobotController,
    "LunarLander": LunarLanderController,
    "Pong": PongController,
}


class Peek(gym.Wrapper[Any, Any, Any, Any]):
    """Keeps the base env's latest observation for the clairvoyant (env side only)."""

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self.true_obs, info = self.env.reset(**kwargs)
        return self.true_obs, info

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        out = self.env.step(action)
        self.true_obs = out[0]
        return out


def make_env(setting: Setting, clairvoyant: bool = False) -> Any:
    """The registered id; for the clairvoyant the same AC-NOMDP over a peeking base."""
    if not clairvoyant:
        return gym.make(setting.env_id, **setting.env_kwargs)
    kwargs = dict(setting.env_kwargs)
    return build_acnomdp(
        setting.task, "measure", kwargs.pop("cost", None), wrap_base=Peek, **kwargs
    )


# ---------------------------------------------------------------------------
# Playing
# ---------------------------------------------------------------------------
def play_mpc(env: Any, ctrl: Any, k: int, seed: int) -> None:
    """One episode of the model-predictive controller measuring every k-th step."""
    obs, _ = env.reset(seed=seed)
    belief = ctrl.state_of(obs)
    n = ctrl.n_controls
    t, done = 0, False
    while not done:
        control = ctrl.control(belief)
        measure = k > 0 and (t + 1) % k == 0
        obs, _, terminated, truncated, _ = env.step(control + n * int(measure))
        belief = ctrl.state_of(obs) if obs[-1] == 1 else ctrl.predict(belief, control)
        done, t = terminated or truncated, t + 1


def play_clairvoyant(env: Any, ctrl: Any, seed: int) -> None:
    """The controller on the true state every step, never measuring."""
    env.reset(seed=seed)
    peek = env.env
    done = False
    while not done:
        control = ctrl.control(ctrl.state_of(np.asarray(peek.true_obs)))
        _, _, terminated, truncated, _ = env.step(control)
        done = terminated or truncated


REFERENCE_AGENTS: dict[str, tuple[type, dict[str, Any]]] = {
    "random": (RandomAgent, {}),
    "always": (AlwaysMeasure, {}),
    "never": (NeverMeasure, {}),
    "every-2": (MeasureEveryK, {"k": 2}),
    "every-3": (MeasureEveryK, {"k": 3}),
    "every-5": (MeasureEveryK, {"k": 5}),
}


def play_reference(env: Any, agent: Any, seed: int) -> None:
    obs, _ = env.reset(seed=seed)
    agent.reset(seed)
    done = False
    while not done:
        obs, _, terminated, truncated, _ = env.step(agent.act(obs))
        done = terminated or truncated


# ---------------------------------------------------------------------------
# Trained players (--trained): published runs' controls on a candidate setting
# ---------------------------------------------------------------------------
#: Per task, the track whose published trained runs play the task's settings
#: (``--trained``): the stand-in for an agent trained on a candidate setting.
TRAINED_TRACK = {"LunarLander": "lunarlander-wind-defer"}
#: The run whose control plays the measuring schedules and the clairvoyants: the best
#: clairvoyant candidate of ``lunarlander-wind-defer`` (docs/TRACKS.md).
TRAINED_CONTROL = "dmsoa-seed1"
#: The runs played as themselves (their own interface and measuring): the method.
TRAINED_OWN = ("dmsoa-seed0", "dmsoa-seed1", "dmsoa-seed2")
#: The fixed schedules of the trained control (and of the heuristic, in the successor
#: table): every 10th step lands no episode at wind 10 (the LunarLander table).
SUCCESSOR_SCHEDULES = (1, 2, 3, 5)


def trained_agent_names(task: str) -> list[str]:
    """The trained players of ``task`` (none where no track's runs play it).

    ``<run>-every-k`` / ``<run>-never``: the run's control on the belief (the lean
    controller's model between measurements), measuring every k-th decision;
    ``clairvoyant-<run>`` (a decision every env step) and ``clairvoyant-macro-<run>``
    (its own repeat counts): on the true state, never measuring; ``own-<run>``: the run
    itself on its own interface, measuring as it learned to.

    Example:
        >>> trained_agent_names("LunarLander")[:2]
        ['dmsoa-seed1-every-1', 'dmsoa-seed1-every-2']
        >>> trained_agent_names("CartPole")
        []
    """
    if task not in TRAINED_TRACK:
        return []
    run = TRAINED_CONTROL
    schedules = [f"{run}-every-{k}" for k in SUCCESSOR_SCHEDULES] + [f"{run}-never"]
    return [
        *schedules,
        f"clairvoyant-{run}",
        f"clairvoyant-macro-{run}",
        *(f"own-{r}" for r in TRAINED_OWN),
    ]


def _clairvoyant_reference() -> Any:
    """``scripts/clairvoyant_reference.py`` (loads the published runs; imports torch)."""
    sys.path.insert(0, str(ROOT / "scripts"))
    import clairvoyant_reference

    return clairvoyant_reference


def load_trained(task: str, run: str) -> tuple[dict[str, Any], Any]:
    """The reference entry of published run ``run`` of :data:`TRAINED_TRACK` and its
    agent, loaded with its weights (one torch thread: the machine is shared)."""
    import torch

    from leaderboard.tracks import load_track

    torch.set_num_threads(1)
    cr = _clairvoyant_reference()
    track = load_track(TRAINED_TRACK[task])
    entries = {e["entry"]: e for e in cr.trained_runs(track.name)}
    if run not in entries:
        raise ValueError(f"run must be one of {sorted(entries)} of {track.name}; got {run!r}")
    entry = entries[run]
    return entry, cr.load_agent(entry, dict(track.env_kwargs), track.env_id)


class TrainedController(LunarLanderController):
    """A published run's control (of its greedy action) on a state; between measurements
    the lean controller's :class:`LanderModel` predicts the state, as for the heuristic.

    Example:
        >>> ctrl = TrainedController(*load_trained("LunarLander", "dmsoa-seed1"))
        >>> ctrl.control(np.zeros(8)) in range(ctrl.n_controls)
        True
    """

    def __init__(self, entry: dict[str, Any], agent: Any) -> None:
        super().__init__()
        self.entry, self.agent = entry, agent

    def control(self, state: np.ndarray) -> int:
        x = np.asarray(state, dtype=np.float32)
        obs = x if self.entry["interface"] == "macro" else np.append(x, np.float32(1.0))
        self.agent.reset()  # each decision on its own state (vector inputs: no memory)
        return int(self.agent.act(obs)) % self.n_controls


def play_own(env: Any, agent: Any, seed: int) -> None:
    """The run itself on its own interface and observations, measuring as it chooses."""
    obs, _ = env.reset(seed=seed)
    agent.reset(seed)
    done = False
    while not done:
        obs, _, terminated, truncated, _ = env.step(int(agent.act(obs)))
        done = terminated or truncated


def trained_player(setting: Setting, name: str) -> tuple[Any, Callable[[int], None]]:
    """The env and the one-episode function of trained player ``name`` on ``setting``."""
    prefix = next(
        p for p in ("clairvoyant-macro-", "clairvoyant-", "own-", "") if name.startswith(p)
    )
    rest = name.removeprefix(prefix)
    if prefix:
        run = rest
    else:  # "<run>-every-k" or "<run>-never"
        run = rest.rsplit("-every-", 1)[0] if "-every-" in rest else rest.removesuffix("-never")
    entry, agent = load_trained(setting.task, run)
    if prefix == "own-":
        env = gym.make(setting.env_id, interface=entry["interface"], **setting.env_kwargs)
        return env, lambda seed: play_own(env, agent, seed)
    if prefix:
        env = make_env(setting, clairvoyant=True)
        n = int(env.unwrapped.action_space.n)
        own_k = prefix == "clairvoyant-macro-"
        cr = _clairvoyant_reference()
        return env, lambda seed: cr.play(env, agent, entry["interface"], n, seed, own_k)
    env = make_env(setting)
    ctrl = TrainedController(entry, agent)
    k = 0 if rest.endswith("-never") else int(rest.rsplit("-", 1)[1])
    return env, lambda seed: play_mpc(env, ctrl, k, seed)


def agent_names(task: str, trained: bool = False) -> list[str]:
    """The agents probed on ``task``: the MPC schedules where its controller has a model,
    and with ``trained`` the published runs' players (:func:`trained_agent_names`)."""
    mpc = [f"mpc-every-{k}" if k else "mpc-never" for k in SCHEDULES]
    return [
        *(mpc if hasattr(CONTROLLERS[task], "predict") else []),
        "clairvoyant",
        *REFERENCE_AGENTS,
        *(trained_agent_names(task) if trained else []),
    ]


def run_agent(setting: Setting, name: str, episodes: int) -> dict[str, Any]:
    """Play ``episodes`` episodes of agent ``name``; per-episode figures from the truth."""
    rule = SUCCESS[setting.task]
    agent = None
    play_trained = None
    if name in trained_agent_names(setting.task):
        env, play_trained = trained_player(setting, name)
    else:
        env = make_env(setting, clairvoyant=name == "clairvoyant")
        ctrl = CONTROLLERS[setting.task]()
    if name in REFERENCE_AGENTS:
        cls, kw = REFERENCE_AGENTS[name]
        agent = cls(env.observation_space, env.action_space, **kw)
    rows: dict[str, list[Any]] = {
        k: [] for k in ("costed", "extrinsic", "success", "env_steps", "measurements")
    }
    start = time.perf_counter()
    for i in range(episodes):
        seed = SEED0 + i
        if play_trained is not None:
            play_trained(seed)
        elif name == "clairvoyant":
            play_clairvoyant(env, ctrl, seed)
        elif agent is not None:
            play_reference(env, agent, seed)
        else:
            k = 0 if name == "mpc-never" else int(name.rsplit("-", 1)[1])
            play_mpc(env, ctrl, k, seed)
        truth = env.get_wrapper_attr("ground_truth")
        rows["costed"].append(truth.costed_return)
        rows["extrinsic"].append(truth.extrinsic_return)
        rows["success"].append(bool(is_success(rule, truth)))
        rows["env_steps"].append(truth.env_steps)
        rows["measurements"].append(truth.measurements)
    return {
        "setting": setting.key,
        "env_id": setting.env_id,
        "env_kwargs": setting.env_kwargs,
        "agent": name,
        "episodes": episodes,
        "seeds": [SEED0, SEED0 + episodes - 1],
        "wall_s": round(time.perf_counter() - start, 2),
        **rows,
    }


# ---------------------------------------------------------------------------
# Statistics and reports
# ---------------------------------------------------------------------------
def bootstrap_ci(values: list[float], reps: int = BOOTSTRAP_REPS, seed: int = 0) -> list[float]:
    """Percentile-bootstrap 95% interval of the mean (episodes resampled)."""
    x = np.asarray(values, dtype=np.float64)
    idx = np.random.default_rng(seed).integers(0, len(x), (reps, len(x)))
    means = x[idx].mean(axis=1)
    return [float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))]


def paired_difference(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    """Mean costed-return difference a - b over the same episode seeds, paired 95% CI."""
    n = min(a["episodes"], b["episodes"])
    diff = [x - y for x, y in zip(a["costed"][:n], b["costed"][:n], strict=True)]
    return {"mean": float(np.mean(diff)), "ci95": bootstrap_ci(diff)}


def summary(row: dict[str, Any]) -> dict[str, Any]:
    costed = row["costed"]
    return {
        "success": float(np.mean(row["success"])),
        "success_ci95": bootstrap_ci([float(s) for s in row["success"]]),
        "costed_mean": float(np.mean(costed)),
        "costed_ci95": bootstrap_ci(costed),
        "extrinsic_mean": float(np.mean(row["extrinsic"])),
        "env_steps_mean": float(np.mean(row["env_steps"])),
        "measured_fraction": float(np.sum(row["measurements"]) / max(1, np.sum(row["env_steps"]))),
    }


def load(path: Path) -> dict[tuple[str, str], dict[str, Any]]:
    if not path.exists():
        return {}
    out = {}
    for line in path.read_text().splitlines():
        row = json.loads(line)
        out[(row["setting"], row["agent"])] = row
    return out


def best_no_training(
    results: dict[tuple[str, str], dict[str, Any]], key: str
) -> dict[str, Any] | None:
    """The row of setting ``key``'s no-training agent with the best mean costed return."""
    rows = [results[(key, a)] for a in REFERENCE_AGENTS if (key, a) in results]
    return max(rows, key=lambda r: float(np.mean(r["costed"]))) if rows else None


def normalization(
    results: dict[tuple[str, str], dict[str, Any]], key: str
) -> tuple[float | None, float | None]:
    """(lower, upper): the best no-training agent's and the clairvoyant's mean costed return."""
    low, up = best_no_training(results, key), results.get((key, "clairvoyant"))
    return (
        float(np.mean(low["costed"])) if low else None,
        float(np.mean(up["costed"])) if up else None,
    )


def sweep_table(results: dict[tuple[str, str], dict[str, Any]], task: str) -> None:
    """One row per setting of ``task``: success and mean costed return per schedule."""
    names = [f"mpc-every-{k}" if k else "mpc-never" for k in SCHEDULES] + ["clairvoyant"]
    print(f"\n{task}: success / mean costed return (normalized), {SEED0}+i\n")
    print("| setting | " + " | ".join(names) + " | best no-training |")
    print("|---" * (len(names) + 2) + "|")
    for setting in SETTINGS:
        if setting.task != task or (setting.key, "clairvoyant") not in results:
            continue
        lower, upper = normalization(results, setting.key)
        cells = []
        for name in names:
            row = results.get((setting.key, name))
            if row is None:
                cells.append("-")
                continue
            m = float(np.mean(row["costed"]))
            norm = (m - lower) / (upper - lower) if lower is not None and upper else math.nan
            cells.append(f"{100 * np.mean(row['success']):.0f}% / {m:.1f} ({norm:.2f})")
        best = best_no_training(results, setting.key)
        assert best is not None, f"{setting.key}: no no-training agent probed"
        cells.append(f"{best['agent']} {float(np.mean(best['costed'])):.1f}")
        print(f"| {setting.label} | " + " | ".join(cells) + " |")


def _mean(row: dict[str, Any], values: str = "costed") -> float:
    return float(np.mean(row[values]))


def successor_row(results: dict[tuple[str, str], dict[str, Any]], key: str) -> dict[str, Any]:
    """Setting ``key`` scored as a track: lower = the best no-training agent, upper = the
    best clairvoyant (the lean one or a trained one), always = the best trained
    clairvoyant's true extrinsic return (its trajectories measured every env step), and
    on that scale the schedules, the never-measuring players and the published runs'
    own play. ``dmsoa_estimate``: where a DMSOA-like policy would land, the better of
    the runs' own mean and the trained control's best fixed schedule."""
    task = key.split("/")[0]
    low = best_no_training(results, key)
    clairs = [r for (k, a), r in results.items() if k == key and a.startswith("clairvoyant")]
    trained_clairs = [r for r in clairs if r["agent"] != "clairvoyant"]
    if low is None or not trained_clairs:
        raise ValueError(f"setting {key!r} needs the reference agents and --trained players")
    up = max(clairs, key=_mean)
    lower, upper = _mean(low), _mean(up)

    def norm(value: float) -> float:
        return (value - lower) / (upper - lower)

    def played(names: list[str]) -> dict[str, float]:
        return {a: norm(_mean(results[(key, a)])) for a in names if (key, a) in results}

    run = TRAINED_CONTROL
    mpc = played([f"mpc-every-{k}" for k in SUCCESSOR_SCHEDULES])
    trained = played([f"{run}-every-{k}" for k in SUCCESSOR_SCHEDULES])
    never = played(["never", "mpc-never", f"{run}-never"])
    own = played([f"own-{r}" for r in TRAINED_OWN])
    own_mean = float(np.mean(list(own.values()))) if own else math.nan
    always = max(trained_clairs, key=lambda r: _mean(r, "extrinsic"))
    return {
        "setting": key,
        "task": task,
        "lower": (low["agent"], lower),
        "upper": (up["agent"], upper),
        "always": (always["agent"], norm(_mean(always, "extrinsic"))),
        "mpc": mpc,
        "trained": trained,
        "never": never,
        "own": own,
        "own_mean": own_mean,
        "dmsoa_estimate": max([own_mean, *trained.values()]),
        "episodes": min(r["episodes"] for (k, _), r in results.items() if k == key),
    }


def successor_table(results: dict[tuple[str, str], dict[str, Any]]) -> None:
    """The candidate successors of ``lunarlander-wind-defer`` side by side (Markdown)."""
    keys = [
        s.key
        for s in SETTINGS
        if s.task in TRAINED_TRACK
        and any(k == s.key and a.startswith("clairvoyant-") for k, a in results)
    ]
    if not keys:
        return
    run = TRAINED_CONTROL
    print(f"\nSuccessor candidates: normalized on each setting's own scale, {SEED0}+i\n")
    print(
        f"| setting | episodes | lower | upper | always ({run}) | heuristic every 1/2/3/5 | "
        f"{run} control every 1/2/3/5 | never-measure: random / heuristic / {run} | "
        "own play of the runs (mean) | DMSOA-like estimate |"
    )
    print("|---" * 10 + "|")
    for key in keys:
        r = successor_row(results, key)

        def cells(d: dict[str, float]) -> str:
            return " / ".join(f"{v:.2f}" for v in d.values())

        print(
            f"| {key.split('/', 1)[1]} | {r['episodes']} | {r['lower'][1]:.1f} "
            f"({r['lower'][0]}) | {r['upper'][1]:.1f} ({r['upper'][0]}) | "
            f"{r['always'][1]:.2f} | {cells(r['mpc'])} | {cells(r['trained'])} | "
            f"{cells(r['never'])} | {cells(r['own'])} ({r['own_mean']:.2f}) | "
            f"**{r['dmsoa_estimate']:.2f}** |"
        )


def report(results: dict[tuple[str, str], dict[str, Any]]) -> None:
    """One Markdown table per setting: success, costed return with CI, per agent."""
    for setting in SETTINGS:
        names = agent_names(setting.task, trained=True)
        rows = [(a, results.get((setting.key, a))) for a in names]
        if not any(r for _, r in rows):
            continue
        print(f"\n{setting.key} ({setting.env_id}, {json.dumps(setting.env_kwargs)})\n")
        print(
            "| agent | success | costed return [95% CI] | normalized | extrinsic | env steps "
            "| measured |"
        )
        print("|---|---|---|---|---|---|---|")
        lower, upper = normalization(results, setting.key)
        for name, row in rows:
            if row is None:
                continue
            s = summary(row)
            lo, hi = s["costed_ci95"]
            norm = (
                f"{(s['costed_mean'] - lower) / (upper - lower):.2f}"
                if upper is not None and lower is not None and upper > lower
                else "n/a"
            )
            print(
                f"| {name} | {100 * s['success']:.0f}% | {s['costed_mean']:.1f} "
                f"[{lo:.1f}, {hi:.1f}] | {norm} | {s['extrinsic_mean']:.1f} | "
                f"{s['env_steps_mean']:.1f} | {100 * s['measured_fraction']:.0f}% |"
            )


def reference(row: dict[str, Any], how: str) -> dict[str, Any]:
    s = summary(row)
    return {
        "agent": row["agent"],
        "mean": round(s["costed_mean"], 3),
        "ci95": [round(v, 3) for v in s["costed_ci95"]],
        "success": round(s["success"], 3),
        "episodes": row["episodes"],
        "seeds": row["seeds"],
        "how": how,
    }


def track_references(
    results: dict[tuple[str, str], dict[str, Any]], key: str
) -> dict[str, dict[str, Any]]:
    """A track file's ``references`` from setting ``key``'s probes: the best no-training
    agent (lower) and the clairvoyant (upper), with 95% CIs and how they were measured."""
    best = best_no_training(results, key)
    if best is None or (key, "clairvoyant") not in results:
        raise ValueError(f"setting {key!r} needs the reference agents and the clairvoyant")
    clair = results[(key, "clairvoyant")]
    task = key.split("/")[0]
    first_line = (CONTROLLERS[task].__doc__ or "").strip().split("\n")[0].rstrip(".")
    controller = f"the lean controller ({first_line[:1].lower()}{first_line[1:]})"
    out = {}
    for name, row, how in (
        (
            "lower",
            best,
            f"best mean costed return of the no-training agents of baselines.reference_agents "
            f"(random control; random, always, never, every-2, every-3, every-5 measure "
            f"rules): {best['agent']}, measure interface",
        ),
        (
            "upper",
            clair,
            f"clairvoyant: {controller}, on the true state every env step, never "
            f"measuring (paid as an agent that never measures)",
        ),
    ):
        s = summary(row)
        seeds = f"probe seeds {row['seeds'][0]}-{row['seeds'][1]}"
        out[name] = {
            "score": round(s["costed_mean"], 2),
            "ci": [round(v, 2) for v in s["costed_ci95"]],
            "how": f"{how}; {row['episodes']} episodes, {seeds} (scripts/probe_tracks.py)",
        }
    return out


def write_references(results: dict[tuple[str, str], dict[str, Any]], track: str, key: str) -> Path:
    """Store :func:`track_references` of ``key`` in ``leaderboard/tracks/<track>.json``."""
    path = ROOT / "leaderboard" / "tracks" / f"{track}.json"
    if not path.exists():
        raise SystemExit(f"--write-references: no track file {path}")
    doc = json.loads(path.read_text())
    doc["references"] = track_references(results, key)
    path.write_text(json.dumps(doc, indent=2) + "\n")
    return path


def proposed_tracks(results: dict[tuple[str, str], dict[str, Any]]) -> dict[str, Any]:
    """The proposed tracks with their lower and upper references (costed return)."""
    tracks = []
    for name, key, description in PROPOSED:
        setting = next(s for s in SETTINGS if s.key == key)
        best = best_no_training(results, key)
        assert best is not None, f"{key}: no no-training agent probed"
        task = TASKS[setting.task]
        env_kwargs = {
            "cost": task.cost,
            "cost_model": "bonus",
            "reward_mode": "withhold",
            "time_limit": task.time_limit,
            "sticky_actions": 0.0,
            **setting.env_kwargs,
        }
        tracks.append(
            {
                "name": name,
                "env_id": setting.env_id,
                "env_kwargs": env_kwargs,
                "success": SUCCESS[setting.task],
                "description": description,
                "score": "mean costed return (what the agent was paid), env-side truth",
                "lower_reference": reference(
                    best,
                    "best mean costed return of the no-training agents of "
                    "baselines.reference_agents (random control; random, always, never, "
                    "every-2, every-3, every-5 measure rules), measure interface",
                ),
                "upper_reference": reference(
                    results[(key, "clairvoyant")],
                    "clairvoyant: the task's lean controller (scripts/probe_tracks.py) on "
                    "the true state every env step, never measuring, so paid as an agent "
                    "that never measures",
                ),
                "probe": {
                    a: {
                        **summary(results[(key, a)]),
                        "minus_mpc_every_1": paired_difference(
                            results[(key, a)], results[(key, "mpc-every-1")]
                        ),
                    }
                    for a in agent_names(setting.task)
                    if (key, a) in results and (a.startswith("mpc") or a == "clairvoyant")
                },
            }
        )
    return {
        "generated_by": "scripts/probe_tracks.py --write-docs",
        "acnomdp_envs_version": acnomdp_envs.__version__,
        "episode_seeds": f"{SEED0} + i, one episode each",
        "bootstrap": f"percentile, {BOOTSTRAP_REPS} resamples of episodes, 95%",
        "tracks": tracks,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "probe_tracks")
    parser.add_argument("--tasks", default="CartPole,Acrobot,LunarLander")
    parser.add_argument(
        "--settings", default=None, help="comma-separated setting keys (default: all)"
    )
    parser.add_argument(
        "--agents", default=None, help="comma-separated agents to play (default: all)"
    )
    parser.add_argument(
        "--trained",
        action="store_true",
        help="also play the published trained runs' players (TRAINED_TRACK; needs torch)",
    )
    parser.add_argument("--report", action="store_true", help="print the tables only")
    parser.add_argument("--write-docs", type=Path, default=None)
    parser.add_argument(
        "--write-references",
        metavar="TRACK=SETTING",
        action="append",
        default=[],
        help="store SETTING's best no-training agent and clairvoyant as TRACK's references "
        "(leaderboard/tracks/TRACK.json; outside the track hash); the pairs are "
        "REFERENCE_SETTINGS'",
    )
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1; got {args.episodes}")
    tasks = args.tasks.split(",")
    unknown = sorted(set(tasks) - set(CONTROLLERS))
    if unknown:
        parser.error(f"--tasks must be among {sorted(CONTROLLERS)}; got {unknown}")
    path = args.out / "results.jsonl"
    results = load(path)
    if not args.report and not args.write_docs:
        args.out.mkdir(parents=True, exist_ok=True)
        for setting in SETTINGS:
            if setting.task not in tasks or (
                args.settings and setting.key not in args.settings.split(",")
            ):
                continue
            for name in agent_names(setting.task, args.trained):
                if args.agents and name not in args.agents.split(","):
                    continue
                done = results.get((setting.key, name))
                if done is not None and done["episodes"] >= args.episodes:
                    continue
                row = run_agent(setting, name, args.episodes)
                with path.open("a") as fh:
                    fh.write(json.dumps(row) + "\n")
                results[(setting.key, name)] = row
                s = summary(row)
                print(
                    f"{setting.key:28s} {name:14s} success {100 * s['success']:5.1f}% "
                    f"costed {s['costed_mean']:8.2f} ({row['wall_s']:.1f}s)",
                    flush=True,
                )
    for task in tasks:
        sweep_table(results, task)
    report(results)
    successor_table(results)
    if args.write_docs:
        doc = proposed_tracks(results)
        args.write_docs.write_text(json.dumps(doc, indent=2) + "\n")
        print(f"\nwrote {args.write_docs}")
    for pair in args.write_references:
        track, _, key = pair.partition("=")
        if REFERENCE_SETTINGS.get(track) != key:
            pairs = sorted(f"{t}={k}" for t, k in REFERENCE_SETTINGS.items())
            parser.error(f"--write-references must be one of {pairs}; got {pair!r}")
        try:
            path = write_references(results, track, key)
        except ValueError as e:
            parser.error(f"--write-references {pair}: {e} (run the probes first)")
        print(f"wrote the references of {key} into {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
