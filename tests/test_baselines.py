"""Fast checks of the reference baselines (no real training: CI has no time for it)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

torch = pytest.importorskip("torch")

import acnomdp_envs  # noqa: E402, F401
from acnomdp_envs import MacroWrapper, MeasureWrapper  # noqa: E402
from baselines.config import DQNConfig, RunConfig, apply_overrides  # noqa: E402
from baselines.configs import get_config  # noqa: E402
from baselines.dmsoa import DMSOA  # noqa: E402
from baselines.dqn import DoubleQ  # noqa: E402
from baselines.networks import ObsPipeline, QNetwork  # noqa: E402
from baselines.reference_agents import (  # noqa: E402
    AlwaysMeasure,
    MeasureEveryK,
    NeverMeasure,
    RandomAgent,
)
from baselines.replay import NStepAccumulator, ReplayBuffer, SumTree  # noqa: E402
from baselines.train import Trainer, evaluate, parse_args  # noqa: E402
from leaderboard.protocol import build_agent  # noqa: E402
from tests.utils import load_script  # noqa: E402

torch.set_num_threads(1)


# ------------------------------------------------------------------ a trivial task
class _Trivial(gym.Env[np.ndarray, int]):
    """A sign s in {-1, 1} drawn at reset; control 1 is right iff s > 0 (reward 1)."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed: int | None = None, options: Any = None) -> Any:
        super().reset(seed=seed)
        self.s = 1.0 if self.np_random.random() < 0.5 else -1.0
        return np.array([self.s], np.float32), {}

    def step(self, action: int) -> Any:
        reward = 1.0 if (action == 1) == (self.s > 0) else 0.0
        return np.array([self.s], np.float32), reward, False, False, {}


def _make_trivial(interface: str = "measure", **kw: Any) -> gym.Env[Any, Any]:
    cls = MeasureWrapper if interface == "measure" else MacroWrapper
    return cls(_Trivial(), cost=0.5, time_limit=10, **kw)


TRIVIAL = "BaselinesTest-Trivial-v0"
if TRIVIAL not in gym.registry:
    gym.register(TRIVIAL, entry_point=_make_trivial)


def _tiny(
    agent: str,
    tmp: Path,
    env_id: str = "ACNOMDP-CartPole-v0",
    run_kw: dict[str, Any] | None = None,
    **dqn: Any,
) -> Trainer:
    run, cfg = get_config(env_id, agent)  # type: ignore[arg-type]
    run = dataclasses.replace(
        run, total_env_steps=500, eval_episodes=2, progress=False, out_dir=str(tmp)
    )
    run = dataclasses.replace(run, **(run_kw or {}))
    cfg = dataclasses.replace(cfg, learning_starts=100, batch_size=16, **dqn)
    return Trainer(run, cfg)


# ------------------------------------------------------------------------ replay
def test_sum_tree_matches_brute_force() -> None:
    rng = np.random.default_rng(0)
    tree = SumTree(37)  # not a power of two
    p = rng.random(37) + 0.01
    tree.update(np.arange(37), p)
    for i in rng.integers(0, 37, 20):  # scalar and vector updates, repeated indices
        p[i] = rng.random() + 0.01
        tree.update_one(int(i), float(p[i]))
    idx = rng.integers(0, 37, 10)
    vals = rng.random(10) + 0.01
    tree.update(np.concatenate([idx, idx]), np.concatenate([vals, vals]))
    p[idx] = vals
    assert tree.total == pytest.approx(p.sum())
    assert tree.min == pytest.approx(p.min())
    u = rng.random(1000) * p.sum()
    expected = np.searchsorted(np.cumsum(p), u, side="left")
    np.testing.assert_array_equal(tree.find(u), expected)


def test_per_sampling_and_weights_match_brute_force() -> None:
    buf = ReplayBuffer(16, (1,), np.float32, 1, np.random.default_rng(1), True, 0.6, 1e-6)
    ids = [buf.observe(np.array([t]), first=t == 0) for t in range(12)]
    for t in range(10):
        buf.add(ids[t], np.array([0]), 0.0, 0.9, ids[t + 1])
    td = np.arange(10, dtype=np.float64) * 0.5
    buf.update_priorities(np.arange(10), td)
    pri = (td + 1e-6) ** 0.6
    probs = pri / pri.sum()
    # stratified draws, replayed with the same generator state
    state = buf.rng.bit_generator.state
    batch = buf.sample(8, beta=0.5)
    rng = np.random.default_rng()
    rng.bit_generator.state = state
    u = (np.arange(8) + rng.random(8)) * pri.sum() / 8
    expected_idx = np.searchsorted(np.cumsum(pri), u, side="left")
    np.testing.assert_array_equal(batch.indices, expected_idx)
    w = (10 * probs[expected_idx]) ** -0.5 / (10 * probs.min()) ** -0.5
    np.testing.assert_allclose(batch.weights, w, rtol=1e-5)
    np.testing.assert_array_equal(batch.obs[:, 0], expected_idx)
    # frequencies follow the priorities
    counts = np.zeros(10)
    for _ in range(3000):
        counts += np.bincount(buf.sample(8, 0.4).indices, minlength=10)
    np.testing.assert_allclose(counts / counts.sum(), probs, atol=0.01)
    # new transitions enter at the max priority seen
    buf.add(ids[10], np.array([0]), 0.0, 0.9, ids[11])
    assert buf.tree is not None
    assert buf.tree.leaf_values(np.array([10]))[0] == pytest.approx((4.5 + 1e-6) ** 0.6)


def test_uniform_replay_wraps_around() -> None:
    buf = ReplayBuffer(4, (1,), np.float32, 2, np.random.default_rng(0), prioritized=False)
    ids = [buf.observe(np.array([t]), first=t == 0) for t in range(7)]
    for t in range(6):
        buf.add(ids[t], np.array([t, 0]), float(t), 0.9, ids[t + 1])
    assert len(buf) == 4 and sorted(buf.returns.tolist()) == [2.0, 3.0, 4.0, 5.0]
    batch = buf.batch_at(np.arange(4))
    np.testing.assert_array_equal(batch.obs[:, 0], batch.returns)  # obs t holds t
    np.testing.assert_array_equal(batch.next_obs[:, 0], batch.returns + 1)
    assert (buf.sample(32, 1.0).weights == 1).all()


# ---------------------------------------------------------------- n-step, gamma^k
def _collect(n: int, steps: list[tuple[float, float, bool, bool]]) -> list[tuple[float, float]]:
    out: list[Any] = []
    acc = NStepAccumulator(n, lambda *t: out.append(t))
    for i, (r, d, term, trunc) in enumerate(steps):
        acc.push(np.array([i]), np.array([i]), r, d, np.array([i + 1]), term, trunc)
    return [(round(t[2], 10), round(t[3], 10)) for t in out]


def test_n_step_returns_by_hand() -> None:
    g = 0.9
    # 3-step, terminated at the 4th transition: rewards 1, 2, 3, 4
    got = _collect(3, [(1, g, False, False), (2, g, False, False), (3, g, False, False),
                       (4, g, True, False)])  # fmt: skip
    assert got == [
        (round(1 + g * 2 + g * g * 3, 10), round(g**3, 10)),
        (round(2 + g * 3 + g * g * 4, 10), 0.0),
        (round(3 + g * 4, 10), 0.0),
        (4.0, 0.0),
    ]
    # truncation: bootstraps (the discount is kept), from the true next observation
    out: list[Any] = []
    acc = NStepAccumulator(3, lambda *t: out.append(t))
    acc.push(np.array([0]), np.array([0]), 1.0, g, np.array([1]), False, False)
    acc.push(np.array([1]), np.array([1]), 1.0, g, np.array([7]), False, True)
    assert [(round(t[2], 10), round(t[3], 10), int(t[4][0])) for t in out] == [
        (round(1 + g, 10), round(g * g, 10), 7),
        (1.0, g, 7),
    ]


def test_gamma_k_macro_targets_by_hand() -> None:
    env = gym.make("ACNOMDP-CartPole-v0", interface="macro")
    agent = DMSOA(env.observation_space, env.action_space, max_repeat=3)
    g = agent.cfg.gamma
    r, d = agent.transition(3.2, {"step_rewards": (1.1, 1.1, 1.0)})
    assert r == pytest.approx(1.1 + g * 1.1 + g * g * 1.0) and d == pytest.approx(g**3)
    # two macro decisions (k = 3 then k = 2) folded by a 2-step return
    r2, d2 = agent.transition(2.1, {"step_rewards": (1.1, 1.0)})
    got = _collect(2, [(r, d, False, False), (r2, d2, False, False)])
    assert got == [(round(r + g**3 * r2, 10), round(g**5, 10))]
    paper = DMSOA(env.observation_space, env.action_space, discount_mode="per_decision")
    assert paper.transition(3.2, {"step_rewards": (1.1, 1.1, 1.0)}) == (3.2, g)


def test_double_dqn_target_by_hand() -> None:
    torch.manual_seed(0)
    q = DoubleQ(lambda: QNetwork((2,), 3, hidden_sizes=(4,)), DQNConfig(lr=0.0), "cpu")
    with torch.no_grad():
        for p in q.target.parameters():
            p.add_(0.5)  # target differs from online
    obs, next_obs = torch.randn(5, 2), torch.randn(5, 2)
    act = torch.tensor([[0], [1], [2], [0], [1]])
    ret, disc = torch.arange(5.0), torch.tensor([0.9, 0.0, 0.5, 0.9, 0.99])
    with torch.no_grad():
        a_star = q.online(next_obs).argmax(1)
        y = ret + disc * q.target(next_obs)[torch.arange(5), a_star]
        expected = (y - q.online(obs)[torch.arange(5), act[:, 0]]).abs()
    td, loss, next_a = q.td_update(obs, act, ret, disc, next_obs, torch.ones(5))
    torch.testing.assert_close(td, expected)
    assert loss == pytest.approx(float((expected**2).mean()), rel=1e-5)
    assert next_a[:, 0].tolist() == a_star.tolist()


def test_dmsoa_conditions_q_m_one_hot_and_image_planes() -> None:
    q = QNetwork((5, 84, 84), n_actions=3, n_cond=6, network="cnn")
    out = q(torch.zeros(2, 5, 84, 84, dtype=torch.uint8), torch.eye(6)[[0, 5]])
    assert out.shape == (2, 3) and q.body[0].in_channels == 11
    pipe = ObsPipeline(gym.spaces.Box(0, 255, (210, 161, 3), np.uint8), 4, flag_column=True)
    frame = np.full((210, 161, 3), 100, np.uint8)
    frame[:, -1] = 0  # stale
    x = pipe.reset(frame)
    assert x.shape == (5, 84, 84) and (x[:4] == 100).all() and (x[4] == 0).all()


# ----------------------------------------------------------- trainer correctness
def test_truncation_bootstraps_from_true_next_observation(tmp_path: Path) -> None:
    run_kw = {"env_kwargs": {"time_limit": 5}, "total_env_steps": 50}
    t = _tiny("osmboa", tmp_path, run_kw=run_kw, n_step=1)
    t.train()
    n = len(t.replay)
    assert n == 50
    stored = t.replay.batch_at(np.arange(n))
    np.testing.assert_allclose(stored.discounts, t.dqn.gamma)  # no terminal: all bootstrap
    last = np.arange(4, n, 5)  # the truncated transitions
    assert not np.allclose(stored.next_obs[last], stored.obs[last])
    inner = np.setdiff1d(np.arange(n - 1), last)
    np.testing.assert_array_equal(stored.next_obs[inner], stored.obs[inner + 1])
    # the truncated episode's last observation is stored once, as no transition's obs
    assert not np.isin(t.replay.next_id[last], t.replay.obs_id[:n]).any()


def _weights(t: Trainer) -> dict[str, Any]:
    return {k: v.online.state_dict() for k, v in t.agent.values.items()}


def _same_weights(a: dict[str, Any], b: dict[str, Any]) -> bool:
    return all(torch.equal(a[k][p], b[k][p]) for k in a for p in a[k])


@pytest.mark.parametrize("agent", ["osmboa", "dmsoa"])
def test_seeded_500_step_runs_are_identical(agent: str, tmp_path: Path) -> None:
    a, b = _tiny(agent, tmp_path / "a"), _tiny(agent, tmp_path / "b")
    a.train()
    b.train()
    log_a = (tmp_path / "a" / "episodes.jsonl").read_text()
    assert log_a == (tmp_path / "b" / "episodes.jsonl").read_text()
    assert _same_weights(_weights(a), _weights(b))
    c = _tiny(agent, tmp_path / "c", run_kw={"seed": 1})
    c.train()
    assert (tmp_path / "c" / "episodes.jsonl").read_text() != log_a  # the seed matters
    assert json.loads(log_a.splitlines()[0])["episode"] == 0


def test_checkpoint_resume_equals_uninterrupted_run(tmp_path: Path) -> None:
    def make(out: Path) -> Trainer:
        return _tiny("dmsoa", out, run_kw={"total_env_steps": 700, "checkpoint_interval": 150})

    full = make(tmp_path / "full")
    full.train()
    make(tmp_path / "killed").train(stop_at=520)  # killed mid-episode, after checkpoints
    resumed = make(tmp_path / "killed")
    resumed.train(resume=True)
    assert (tmp_path / "full" / "episodes.jsonl").read_text() == (
        tmp_path / "killed" / "episodes.jsonl"
    ).read_text()
    assert _same_weights(_weights(full), _weights(resumed))
    assert full.replay.returns.tolist() == resumed.replay.returns.tolist()


def test_callbacks_and_the_success_rule_are_passed_in(tmp_path: Path) -> None:
    """A callback sees every logged row and can stop the run; the success rule comes
    from the caller (here: every episode succeeds), for the logs and the evaluation."""
    from baselines.callbacks import Callback

    class Rows(Callback):
        def __init__(self) -> None:
            self.rows: list[dict[str, Any]] = []
            self.steps = 0

        def on_step(self, trainer: Trainer, losses: list[float]) -> None:
            self.steps += 1

        def on_episode(self, trainer: Trainer, row: dict[str, Any]) -> None:
            self.rows.append(row)

    run, cfg = get_config("ACNOMDP-CartPole-v0", "osmboa")
    run = dataclasses.replace(
        run, total_env_steps=300, eval_episodes=1, progress=False, out_dir=str(tmp_path)
    )
    trainer = Trainer(run, dataclasses.replace(cfg, learning_starts=100), success=lambda gt: True)
    hook = Rows()
    summary = trainer.train(callbacks=[hook])
    logged = [json.loads(line) for line in (tmp_path / "episodes.jsonl").open()]
    assert hook.rows == logged and hook.steps == summary["decisions"]
    assert all(r["success"] is True for r in logged) and summary["eval"]["success_rate"] == 1.0

    class Halt(Callback):
        def keep_going(self, trainer: Trainer) -> bool:
            return bool(trainer.decisions < 7)

    again = Trainer(run, cfg)
    assert again.train(callbacks=[Halt()]) == {"stopped_at": 7}  # CartPole: 1 step each


def test_resume_restores_validation_and_best_weights(tmp_path: Path) -> None:
    def make(out: Path) -> Trainer:
        kw = {"total_env_steps": 700, "checkpoint_interval": 150, "validation_interval": 200}
        return _tiny("osmboa", out, run_kw={**kw, "validation_episodes": 2})

    full = make(tmp_path / "full")
    full.train()
    make(tmp_path / "killed").train(stop_at=520)
    make(tmp_path / "killed").train(resume=True)
    for name in ("validation.jsonl", "eval_best.json", "episodes.jsonl"):
        assert (tmp_path / "full" / name).read_text() == (tmp_path / "killed" / name).read_text()
    assert (tmp_path / "full" / "best.pt").read_bytes() == (
        tmp_path / "killed" / "best.pt"
    ).read_bytes()


def test_validation_keeps_the_best_weights_and_leaves_training_alone(tmp_path: Path) -> None:
    run_kw = {"total_env_steps": 2000, "validation_interval": 400, "validation_episodes": 3}
    kw = {"eps_decay_steps": 800, "n_step": 1}
    t = _tiny("osmboa", tmp_path / "v", env_id=TRIVIAL, run_kw=run_kw, **kw)
    summary = t.train()
    plain = _tiny("osmboa", tmp_path / "p", env_id=TRIVIAL, run_kw={"total_env_steps": 2000}, **kw)
    plain.train()
    assert (tmp_path / "v" / "episodes.jsonl").read_text() == (
        tmp_path / "p" / "episodes.jsonl"
    ).read_text()  # validation draws from no training RNG
    rows = [json.loads(line) for line in (tmp_path / "v" / "validation.jsonl").open()]
    assert len(rows) >= 5 and rows[-1]["env_steps"] == summary["env_steps"]  # + the end
    scores = [r["mean_costed_return"] for r in rows]
    assert summary["best_validation_costed_return"] == max(scores)
    best_row = rows[scores.index(max(scores))]
    assert best_row["best"] and summary["best_env_steps"] == best_row["env_steps"]
    assert all(r["n_episodes"] == 3 for r in rows)
    again = evaluate(t.run, tmp_path / "v" / "best.pt", 2)
    assert again["mean_costed_return"] == summary["eval_best"]["mean_costed_return"]
    with pytest.raises(ValueError, match="validation_interval"):
        _tiny("osmboa", tmp_path / "bad", run_kw={"validation_interval": -1})


@pytest.mark.parametrize("agent", ["osmboa", "dmsoa"])
def test_tiny_training_beats_random_on_trivial_env(agent: str, tmp_path: Path) -> None:
    run_kw = {"total_env_steps": 2000, "eval_episodes": 10}
    t = _tiny(agent, tmp_path, env_id=TRIVIAL, run_kw=run_kw, eps_decay_steps=800, n_step=1)
    summary = t.train()
    env = gym.make(TRIVIAL, interface="measure" if agent == "osmboa" else "macro")
    env.action_space.seed(0)
    returns = []
    for i in range(50):  # uniform random play: about 0.5 per env step, 5 per episode
        env.reset(seed=i)
        total, done = 0.0, False
        while not done:
            _, r, term, trunc, _ = env.step(env.action_space.sample())
            total, done = total + float(r), term or trunc
        returns.append(total)
    assert summary["eval"]["mean_costed_return"] > np.mean(returns) + 1.5
    if agent == "osmboa":  # the optimum (measure, right control) pays 10
        assert summary["eval"]["mean_costed_return"] >= 9.0


# ------------------------------------------------------------ protocol, configs
@pytest.mark.parametrize(
    ("cls", "interface"), [("OSMBOA", "measure"), ("DMSOA", "macro")], ids=["osm", "dms"]
)
def test_trained_agents_load_through_the_protocol(cls: str, interface: str, tmp_path: Path) -> None:
    t = _tiny(cls.lower(), tmp_path)
    summary = t.train()
    env = gym.make("ACNOMDP-CartPole-v0", interface=interface)
    agent = build_agent(
        f"baselines.{cls.lower()}:{cls}",
        env.observation_space,
        env.action_space,
        weights=str(tmp_path / "weights.pt"),
    )
    assert agent.interface == interface and agent.action_encoding == "flat"
    again = evaluate(t.run, tmp_path / "weights.pt", 2)
    assert again["mean_costed_return"] == summary["eval"]["mean_costed_return"]  # greedy
    assert (tmp_path / "weights.pt").stat().st_size < 100_000


def test_reference_agents_follow_their_measurement_rules() -> None:
    env = gym.make("ACNOMDP-CartPole-v0")
    for name, kwargs, check in [
        ("AlwaysMeasure", {}, lambda m, n: m == n),
        ("NeverMeasure", {}, lambda m, n: m == 0),
        ("MeasureEveryK", {"k": 3}, lambda m, n: m == n // 3),
        ("RandomAgent", {}, lambda m, n: 0 < m < n or n < 5),
    ]:
        agent = build_agent(
            f"baselines.reference_agents:{name}",
            env.observation_space,
            env.action_space,
            **kwargs,
        )
        agent.reset(seed=0)
        obs, _ = env.reset(seed=0)
        done = False
        while not done:
            obs, _, term, trunc, info = env.step(agent.act(obs))
            done = term or trunc
        gt = env.get_wrapper_attr("ground_truth")
        assert check(gt.measurements, gt.env_steps), name
    tup = gym.make("ACNOMDP-CartPole-v0", action_encoding="tuple")
    agent = MeasureEveryK(tup.observation_space, tup.action_space, k=2)
    agent.reset(seed=0)
    assert tup.action_space.contains(agent.act(None)) and agent.action_encoding == "tuple"
    box = gym.make("ACNOMDP-Pendulum-v0")
    for cls in (AlwaysMeasure, NeverMeasure, RandomAgent):
        a = cls(box.observation_space, box.action_space)
        a.reset(seed=1)
        assert box.action_space.contains(a.act(None))


def test_configs_and_cli_overrides() -> None:
    for env_id in ("ACNOMDP-CartPole-v0", "ACNOMDP-Acrobot-v0", "ACNOMDP-LunarLander-v0"):
        for agent in ("osmboa", "dmsoa"):
            run, dqn = get_config(env_id, agent)  # type: ignore[arg-type]
            assert run.env_id == env_id and dqn.gamma == 0.99 and dqn.network == "mlp"
    assert get_config("ACNOMDP-LunarLander-v0", "dmsoa")[1].n_step == 1
    assert get_config("ACNOMDP-MountainCar-v0", "osmboa")[0].env_id == "ACNOMDP-MountainCar-v0"
    run, dqn, resume = parse_args(
        ["--agent", "osmboa", "--env", "ACNOMDP-Acrobot-v0", "--seed", "3", "--lr", "3e-4",
         "--hidden-sizes", "64,64", "--prioritized", "false", "--env-kwargs", '{"cost": -0.9}',
         "--resume"]
    )  # fmt: skip
    assert (run.agent, run.seed, run.env_kwargs) == ("osmboa", 3, {"cost": -0.9})
    assert (dqn.lr, dqn.hidden_sizes, dqn.prioritized, resume) == (3e-4, (64, 64), False, True)
    with pytest.raises(ValueError, match=r"discount-mode.*per_decision"):
        apply_overrides(DQNConfig(), {"discount_mode": "bogus"})
    assert isinstance(RunConfig().env_kwargs, dict)


def test_sb3_dqn_trains_on_acnomdp_cartpole() -> None:
    sb3 = pytest.importorskip("stable_baselines3")
    env = gym.make("ACNOMDP-CartPole-v0")
    model = sb3.DQN("MlpPolicy", env, learning_starts=50, buffer_size=1000, seed=0, verbose=0)
    model.learn(total_timesteps=300)
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert env.action_space.contains(int(action))


def test_plots_draw_curves_and_raster(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    from baselines import plot

    for agent in ("osmboa", "dmsoa"):
        for seed in (0, 1):
            out = tmp_path / "Task" / agent / f"seed{seed}"
            kw = {"total_env_steps": 300, "seed": seed, "validation_interval": 150}
            _tiny(agent, out, run_kw={**kw, "validation_episodes": 1}).train()
        assert plot.raster(out, tmp_path / f"raster_{agent}.png").stat().st_size > 1000
        assert plot.read_validation(out)[-1]["env_steps"] >= 300
    assert plot.curves(tmp_path / "Task", tmp_path / "curves.png", bins=5).stat().st_size > 1000
    rows = plot.read_episodes(tmp_path / "Task" / "dmsoa" / "seed0")
    assert rows and {"costed_return", "length", "measurements", "success"} <= set(rows[0])
    assert all(isinstance(r["success"], bool) for r in rows)  # CartPole: balanced or not


def test_seed_sweep_on_ray_equals_the_local_sweep(tmp_path: Path) -> None:
    """scripts/reproduce_baselines.py --executor ray (it starts a local Ray instance)
    trains the same seeded run as the local process pool: identical summaries."""
    pytest.importorskip("ray")
    import subprocess
    import sys

    script = Path(__file__).resolve().parents[1] / "scripts" / "reproduce_baselines.py"
    common = ["--envs", "CartPole", "--agents", "dmsoa", "--seeds", "0", "--total-env-steps", "400"]
    for name, extra in (("ray", ["--executor", "ray"]), ("local", ["--workers", "1"])):
        subprocess.run(
            [sys.executable, str(script), *common, *extra, "--results-dir", str(tmp_path / name)],
            check=True,
            capture_output=True,
            timeout=300,
            env={**__import__("os").environ, "RAY_ADDRESS": ""},
        )

    def summary(root: Path) -> dict[str, Any]:
        data: dict[str, Any] = json.loads((root / "CartPole/dmsoa/seed0/summary.json").read_text())
        for key in ("train_seconds", "env_steps_per_second", "run"):
            data.pop(key, None)
        return data

    assert summary(tmp_path / "ray") == summary(tmp_path / "local")
    assert summary(tmp_path / "ray")["env_steps"] >= 400


def test_task_success_rules() -> None:
    from types import SimpleNamespace

    from baselines.outcomes import success, task_name

    def gt(terminated: bool, last: float, total: float = 0.0) -> Any:
        return SimpleNamespace(
            terminated=terminated,
            truncated=not terminated,
            step_extrinsic=(0.5, last),
            extrinsic_return=total,
        )

    lander = "ACNOMDP-LunarLander-v0"
    assert task_name("acnomdp_envs:ACNOMDP-LunarLander-v0") == "LunarLander"
    assert success(lander, gt(True, 100.0)) is True  # LunarLander ends on exactly +100
    assert success(lander, gt(True, -100.0)) is False  # or -100 on a crash
    assert success(lander, gt(False, 0.3)) is False  # still flying at the time limit
    assert success("ACNOMDP-CartPole-v0", gt(False, 1.0)) is True
    assert success("ACNOMDP-Acrobot-v0", gt(True, 0.0)) is True
    assert success("ACNOMDP-Pong-v0", gt(True, 1.0, total=-3.0)) is False
    assert success("ACNOMDP-Breakout-v0", gt(True, 1.0)) is None
    from baselines.outcomes import TASK_RULES
    from leaderboard.tracks import load_track

    for track in ("cartpole-paper", "acrobot-paper", "lunarlander-paper", "pong-paper"):
        t = load_track(track)  # the training logs count success as the leaderboard does
        assert TASK_RULES[task_name(t.env_id)] == t.success
    pytest.importorskip("Box2D")
    env = gym.make(lander, interface="measure")
    env.reset(seed=0)
    done = False
    while not done:  # always measure, fire the main engine: flies off or crashes
        *_, terminated, truncated, _ = env.step(2 + 4)
        done = terminated or truncated
    assert success(lander, env.get_wrapper_attr("ground_truth")) is False


def test_fixed_batch_fit_drives_the_td_loss_down_with_frozen_targets(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """scripts/pong_smoke.py's pipeline check, on a CartPole run (no ALE needed)."""
    smoke = load_script("pong_smoke")
    t = _tiny("dmsoa", tmp_path)
    t.train()

    def targets() -> dict[str, Any]:
        return {
            k: {p: w.clone() for p, w in v.target.state_dict().items()}
            for k, v in t.agent.values.items()
        }

    before = targets()
    losses = smoke.fit_fixed_batch(t, 300, 16)
    assert len(losses) == 300 and losses[-1] < 0.1 * losses[0]
    assert _same_weights(before, targets())  # never synced while fitting
    for bad, name in (
        (["--fit-updates", "0"], "--fit-updates"),
        (["--total-env-steps", "500"], "--total-env-steps"),
        (["--agents", "dqn"], "--agents"),
    ):
        with pytest.raises(SystemExit):
            smoke.main(bad)
        assert name in capsys.readouterr().err


# ------------------------------------------------------- lean Pong config pieces
def test_shared_torso_dmsoa_targets_by_hand_and_loads(tmp_path: Path) -> None:
    t = _tiny("dmsoa", tmp_path, shared_torso=True)
    summary = t.train()
    agent = t.agent
    assert list(agent.values) == ["q"] and summary["updates"] > 0
    net, target = agent.values["q"].online, agent.values["q"].target
    batch = t.replay.sample(8, 0.5)
    obs, act, ret, disc, nxt, _ = (torch.as_tensor(a) for a in dataclasses.astuple(batch)[1:])
    with torch.no_grad():
        f, fn, ft = net(obs), net(nxt), target(nxt)
        c_next = net.q_c(fn).argmax(1)
        eye = torch.eye(agent.n_controls)
        k_next = net.q_m(fn, eye[c_next]).argmax(1)
        rows = torch.arange(8)
        y_c = ret + disc * target.q_c(ft)[rows, c_next]
        y_m = ret + disc * target.q_m(ft, eye[c_next])[rows, k_next]
        q_c = net.q_c(f)[rows, act[:, 0]]
        q_m = net.q_m(f, eye[act[:, 0]])[rows, act[:, 1]]
        expected = 0.5 * ((y_c - q_c).abs() + (y_m - q_m).abs())
    td, _ = agent.learn(batch)
    np.testing.assert_allclose(td, expected.numpy(), rtol=1e-5, atol=1e-6)
    env = gym.make("ACNOMDP-CartPole-v0", interface="macro")
    loaded = build_agent(
        "baselines.dmsoa:DMSOA",
        env.observation_space,
        env.action_space,
        weights=str(tmp_path / "weights.pt"),
    )
    assert loaded.cfg.shared_torso  # type: ignore[attr-defined]
    again = evaluate(t.run, tmp_path / "weights.pt", 2)
    assert again["mean_costed_return"] == summary["eval"]["mean_costed_return"]


def test_a_replay_that_does_not_fit_is_refused_at_start(tmp_path: Path) -> None:
    from baselines.train import check_replay_fits

    with pytest.raises(ValueError, match=r"--buffer-size 10000000000000 needs .* GiB"):
        _tiny("osmboa", tmp_path, buffer_size=10**13)
    _, lean = get_config("ACNOMDP-Pong-v0", "dmsoa", "lean")
    need = check_replay_fits(lean, (4, 84, 84), np.uint8, 4, False, available=2**30)
    assert 50_000 * 84 * 84 < need < 1.1 * 50_000 * 84 * 84
    big = dataclasses.replace(lean, buffer_size=10_000_000)
    with pytest.raises(ValueError, match=r"68\.\d+ GiB .* 24\.00 GiB .*lower --buffer-size"):
        check_replay_fits(big, (4, 84, 84), np.uint8, 4, False, available=24 * 2**30)


def test_lean_configs_and_the_config_flag() -> None:
    run, dqn, _ = parse_args(["--env", "ACNOMDP-Pong-v0", "--agent", "dmsoa", "--config", "lean"])
    paper = get_config("ACNOMDP-Pong-v0", "dmsoa")[1]
    assert (dqn.train_freq, dqn.shared_torso, run.device, run.torch_threads) == (4, True, "cpu", 1)
    assert dataclasses.replace(dqn, train_freq=1, shared_torso=False) == paper
    _, osm = get_config("ACNOMDP-Pong-v0", "osmboa", "lean")
    assert (osm.train_freq, osm.shared_torso) == (8, False)
    with pytest.raises(SystemExit):
        parse_args(["--env", "ACNOMDP-Pong-v0", "--config", "huge"])
    with pytest.raises(ValueError, match="not one of"):
        get_config("ACNOMDP-CartPole-v0", "dmsoa", "lean")


def test_compact_checkpoint_resumes_into_a_fresh_folder(tmp_path: Path) -> None:
    kw = {"total_env_steps": 700, "checkpoint_interval": 150}
    first = _tiny("dmsoa", tmp_path / "a", run_kw=kw)
    first.train(stop_at=400)
    first.load_checkpoint()  # the last full checkpoint (an episode end before 400)
    published = tmp_path / "published"
    published.mkdir()
    first.save_checkpoint(published / "compact.pt", replay=False)
    for name in ("episodes.jsonl", "train.jsonl"):
        (published / name).write_bytes((tmp_path / "a" / name).read_bytes())
    full = (tmp_path / "a" / "checkpoint.pt").stat().st_size
    assert (published / "compact.pt").stat().st_size < full
    saved = torch.load(published / "compact.pt", weights_only=False)
    moments = saved["agent"]["values"]["q_c"]["optimizer"]["state"][0]
    assert moments["exp_avg"].dtype == torch.bfloat16 and saved["replay"] is None
    steps, episodes = first.env_steps, first.episodes
    updates = first.agent.values["q_c"].updates
    later = _tiny("dmsoa", tmp_path / "b", run_kw=kw)
    later.load_checkpoint(published / "compact.pt")
    assert later.env_steps == steps and len(later.replay) == 0
    assert later.learning_resumes_at == steps + later.dqn.learning_starts  # refill first
    assert later.agent.values["q_c"].updates == updates
    restored = later.agent.values["q_c"].optimizer.state_dict()["state"][0]["exp_avg"]
    assert restored.dtype == torch.float32  # cast back by the optimiser
    summary = _tiny("dmsoa", tmp_path / "b", run_kw=kw).train(resume=published / "compact.pt")
    assert summary["env_steps"] >= 700 and summary["updates"] > updates
    rows = [json.loads(line) for line in (tmp_path / "b" / "episodes.jsonl").open()]
    assert [r["episode"] for r in rows] == list(range(len(rows))) and len(rows) > episodes
    with pytest.raises(ValueError, match="no checkpoint"):
        later.load_checkpoint(tmp_path / "missing.pt")


def test_cli_help_documents_every_flag_and_refuses_prefixes(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from baselines.train import build_parser

    parser = build_parser("ACNOMDP-Pong-v0", "dmsoa", "lean")
    flags = [a for a in parser._actions if a.option_strings and a.dest != "help"]
    # --env --agent --config --resume --seeds --overwrite, then every config field but two
    assert len(flags) == 6 + len(dataclasses.fields(RunConfig)) - 2 + len(
        dataclasses.fields(DQNConfig)
    )
    for action in flags:
        assert action.help and "(default: " in action.help, action.option_strings
    helps = {a.dest: a.help for a in flags}
    assert helps["train_freq"].endswith("(default: 4)")  # the lean config's defaults
    assert helps["lr"] == "Adam learning rate. (default: 0.0001)"
    with pytest.raises(SystemExit):
        parse_args(["--hidden-size", "64"])  # a prefix of --hidden-sizes
    assert "unrecognized arguments: --hidden-size" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parse_args(["--help"])
    text = capsys.readouterr().out
    assert "A bare run (no flags) trains DMSOA on ACNOMDP-CartPole-v0 for 500,000 env" in text


def test_publish_leaves_a_live_run_alone_and_resumes(tmp_path: Path) -> None:
    publish = load_script("pong_publish").publish
    progress = load_script("pong_progress")
    kw = {"total_env_steps": 600, "checkpoint_interval": 150, "validation_interval": 200}
    run_dir = tmp_path / "run"
    _tiny("dmsoa", run_dir, run_kw={**kw, "validation_episodes": 1}).train(stop_at=500)
    before = {p.name: p.read_bytes() for p in run_dir.iterdir()}
    out = publish(run_dir, tmp_path / "pub", keep_best=True)
    assert {p.name: p.read_bytes() for p in run_dir.iterdir()} == before  # untouched
    assert out["logs"] == ["episodes.jsonl", "train.jsonl", "validation.jsonl", "best.pt"]
    assert "best.pt" not in publish(run_dir, tmp_path / "pub")["logs"]  # by default
    n = len((tmp_path / "pub" / "episodes.jsonl").read_text().splitlines())
    assert n == out["episodes"] <= len(before["episodes.jsonl"].splitlines())
    later = _tiny("dmsoa", tmp_path / "later", run_kw={**kw, "validation_episodes": 1})
    summary = later.train(resume=tmp_path / "pub" / "checkpoint_compact.pt")
    assert summary["env_steps"] >= 600
    status = progress.status(tmp_path / "later")
    assert status["episodes"] == summary["episodes"] and status["validation"]


def test_publish_keeps_no_resume_state_in_the_tracked_results(tmp_path: Path) -> None:
    """--no-state publishes the logs and best.pt only; a dest under baselines/results/
    without it is refused before anything is written (resume states are not tracked)."""
    script = load_script("pong_publish")
    kw = {"total_env_steps": 300, "checkpoint_interval": 150, "validation_interval": 150}
    run_dir = tmp_path / "run"
    _tiny("dmsoa", run_dir, run_kw={**kw, "validation_episodes": 1}).train()
    out = script.publish(run_dir, tmp_path / "pub", keep_best=True, state=False)
    assert out["checkpoint"] is None and "best.pt" in out["logs"]
    assert not (tmp_path / "pub" / "checkpoint_compact.pt").exists()
    tracked = script.TRACKED_RESULTS / "Pong" / "dmsoa" / "never-written"
    with pytest.raises(SystemExit, match="--no-state"):
        script.publish(run_dir, tracked)
    assert not tracked.exists()
