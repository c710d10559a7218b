"""The batched trainer (``baselines/batched.py``): N seeds' networks stacked, one step.

What is checked: the stacked networks and Adam against their single counterparts,
the replay group against the buffers sampled one by one and the ``--seeds`` command
line; in the integration lane (short trainings end to end): a seed's run alone and in
a group of three (bitwise, through a kill and a resume), one seed batched against the
single trainer (bitwise until the first update, then within float rounding), and the
returns of batched and sequential runs compared statistically.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from baselines.batched import BatchedTrainer, parse_seeds  # noqa: E402
from baselines.config import DQNConfig, RunConfig, apply_overrides  # noqa: E402
from baselines.configs import get_config  # noqa: E402
from baselines.dqn import DoubleQ  # noqa: E402
from baselines.networks import QNetwork  # noqa: E402
from baselines.replay import ReplayBuffer, ReplayGroup  # noqa: E402
from baselines.stacked import StackedAdam, StackedDoubleQ, StackedMLP  # noqa: E402
from baselines.train import RUN_FILES, Trainer, main  # noqa: E402

torch.set_num_threads(1)


def _tiny(tmp: Path, agent: str = "dmsoa", steps: int = 1500) -> tuple[RunConfig, DQNConfig]:
    run, dqn = get_config("ACNOMDP-CartPole-v0", agent)  # type: ignore[arg-type]
    run = dataclasses.replace(
        run,
        total_env_steps=steps,
        out_dir=str(tmp),
        progress=False,
        eval_episodes=1,
        validation_interval=600,
        validation_episodes=1,
        checkpoint_interval=500,
        log_interval=500,
    )
    return run, apply_overrides(dqn, {"learning_starts": "400", "eps_decay_steps": "1000"})


def _lines(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def _weights(path: Path) -> dict[str, dict[str, Any]]:
    online: dict[str, dict[str, Any]] = torch.load(path, weights_only=True)["online"]
    return online


def test_parse_seeds() -> None:
    assert parse_seeds("0-2,7,1") == [0, 1, 2, 7]
    for bad in ("", "a", "3-1", "-1"):
        with pytest.raises(ValueError, match="--seeds"):
            parse_seeds(bad)


def test_stacked_networks_and_adam_match_their_members() -> None:
    torch.manual_seed(0)
    nets = [QNetwork((4,), 3, n_cond=2, hidden_sizes=(16, 8)) for _ in range(3)]
    stacked = StackedMLP(nets)
    x, c = torch.randn(3, 7, 4), torch.eye(2)[torch.randint(2, (3, 7))]
    out = stacked(x, c)
    for i, net in enumerate(nets):
        torch.testing.assert_close(out[i], net(x[i], c[i]), rtol=1e-5, atol=1e-6)
    # Adam: three steps with seed 1 sitting out the second; torch's Adam on each member
    opts = [torch.optim.Adam(n.parameters(), lr=1e-2) for n in nets]
    adam = StackedAdam([stacked.flat], lr=1e-2)
    masks = [[True, True, True], [True, False, True], [True, True, True]]
    for mask in masks:
        adam.zero_grad()
        stacked(x, c).square().mean((1, 2)).sum().backward()
        adam.step(torch.tensor(mask))
        for i, (net, opt) in enumerate(zip(nets, opts, strict=True)):
            if mask[i]:
                opt.zero_grad()
                net(x[i], c[i]).square().mean().backward()
                opt.step()
    for i, net in enumerate(nets):
        mine = stacked.member_state(i)
        theirs = [p.detach() for p in net.parameters()]
        for a, b in zip(mine, theirs, strict=True):
            torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
    assert adam.steps.tolist() == [3.0, 2.0, 3.0]


def test_stacked_double_q_exports_and_imports_a_members_state() -> None:
    torch.manual_seed(1)
    cfg = DQNConfig(hidden_sizes=(8,), target_update_interval=2)
    members = [DoubleQ(lambda: QNetwork((3,), 2, hidden_sizes=(8,)), cfg, "cpu") for _ in range(2)]
    q = StackedDoubleQ(members, cfg)
    obs, act = torch.randn(2, 5, 3), torch.randint(2, (2, 5, 1))
    ret, disc, w = torch.randn(2, 5), torch.full((2, 5), 0.9), torch.ones(2, 5)
    for _ in range(3):
        q.td_update(obs, act, ret, disc, obs, w)
    assert q.seed_updates.tolist() == [3, 3]
    q.export(1, members[1])
    again = StackedDoubleQ(members, cfg)  # rebuilt from the members, as after a resume
    nets: list[Any] = [q.online, again.online, q.target, again.target]
    flat = [net.flat for net in nets]
    assert torch.equal(flat[0][1], flat[1][1]) and torch.equal(flat[2][1], flat[3][1])
    opts: list[Any] = [q.optimizer, again.optimizer]
    assert torch.equal(opts[0].exp_avg_sq[0][1], opts[1].exp_avg_sq[0][1])
    assert float(opts[1].steps[1]) == 3.0
    assert members[1].updates == 3
    # the target was synced at update 2: it holds neither the initial nor the last weights
    assert not torch.equal(flat[2][1], flat[0][1])


def _filled(seed: int, n: int = 40) -> ReplayBuffer:
    buf = ReplayBuffer(32, (2,), np.float32, 2, np.random.default_rng(seed))
    ids = [buf.observe(np.full(2, t, np.float32), first=t == 0) for t in range(n + 1)]
    for t in range(n):
        buf.add(ids[t], np.array([t % 2, t % 3]), float(t), 0.99, ids[t + 1])
    return buf


def test_replay_group_samples_and_prioritises_as_each_buffer_alone() -> None:
    group = ReplayGroup([_filled(s) for s in (0, 1, 2)])
    alone = [_filled(s) for s in (0, 1, 2)]
    rng = np.random.default_rng(9)
    for round_ in range(5):
        rows = np.array([True, round_ % 2 == 0, True])  # seed 1 sits out odd rounds
        beta = np.array([0.4, 0.5, 0.6])
        batch = group.sample(rows, 8, beta)
        td = rng.random((3, 8))
        group.update_priorities(rows, batch.indices, td)
        for i in np.flatnonzero(rows):
            mine = alone[i].sample(8, float(beta[i]))
            assert np.array_equal(mine.indices, batch.indices[i])
            assert np.array_equal(mine.weights, batch.weights[i])
            assert np.array_equal(mine.obs, batch.obs[i])
            assert np.array_equal(mine.actions, batch.actions[i])
            alone[i].update_priorities(mine.indices, td[i])
        assert not batch.weights[~rows].any()  # rows that sit out get no weight
    for k, buf in enumerate(alone):
        assert buf.tree is not None
        assert np.array_equal(group.sums[k], buf.tree.sums)
        assert group.buffers[k].max_priority == buf.max_priority


@pytest.mark.integration  # short training runs end to end (~15 s)
def test_a_seed_trains_the_same_alone_and_in_a_killed_and_resumed_group(tmp_path: Path) -> None:
    run, dqn = _tiny(tmp_path / "alone")
    BatchedTrainer(run, dqn, [3]).train()
    group_run = dataclasses.replace(run, out_dir=str(tmp_path / "group"))
    assert BatchedTrainer(group_run, dqn, [1, 3, 5]).train(stop_at=1000) == []
    summaries = BatchedTrainer(group_run, dqn, [1, 3, 5]).train(resume=True)
    assert [s["run"]["seed"] for s in summaries] == [1, 3, 5]
    alone, grouped = tmp_path / "alone" / "seed3", tmp_path / "group" / "seed3"
    for name in ("episodes.jsonl", "validation.jsonl", "eval.json", "eval_best.json"):
        assert (alone / name).read_text() == (grouped / name).read_text(), name
    for name in ("weights.pt", "best.pt"):
        a, b = _weights(alone / name), _weights(grouped / name)
        assert all(torch.equal(a[k][p], b[k][p]) for k in a for p in a[k]), name
    # each seed wrote the files a single run writes, and its own episodes
    for seed in (1, 3, 5):
        out = tmp_path / "group" / f"seed{seed}"
        assert {p.name for p in out.iterdir()} >= set(RUN_FILES)
        assert _lines(out / "episodes.jsonl")[-1]["env_steps"] <= 1500
    assert _lines(tmp_path / "group" / "seed1" / "episodes.jsonl") != _lines(
        grouped / "episodes.jsonl"
    )
    assert len(_lines(tmp_path / "group" / "batched.jsonl")) == 2  # the kill and the resume
    episodes = (grouped / "episodes.jsonl").read_text()
    again = BatchedTrainer(group_run, dqn, [1, 3, 5]).train(resume=True)  # all finished
    assert [s["eval"] for s in again] == [s["eval"] for s in summaries]
    assert (grouped / "episodes.jsonl").read_text() == episodes


@pytest.mark.integration  # short training runs end to end (~10 s each)
@pytest.mark.parametrize("agent", ["dmsoa", "osmboa"])
def test_one_seed_batched_is_the_single_run_until_the_first_update(
    tmp_path: Path, agent: str
) -> None:
    run, dqn = _tiny(tmp_path / "batched", agent, steps=900)
    BatchedTrainer(run, dqn, [2]).train()
    single = dataclasses.replace(run, seed=2, out_dir=str(tmp_path / "single"))
    Trainer(single, dqn).train()
    mine = _lines(tmp_path / "batched" / "seed2" / "episodes.jsonl")
    theirs = _lines(tmp_path / "single" / "episodes.jsonl")
    before = [row for row in theirs if row["loss"] is None]
    assert before and mine[: len(before)] == before  # same env, exploration, replay
    first = len(before)  # the first episode with updates: its loss agrees to rounding
    assert {k: v for k, v in mine[first].items() if k != "loss"} == {
        k: v for k, v in theirs[first].items() if k != "loss"
    }
    assert mine[first]["loss"] == pytest.approx(theirs[first]["loss"], rel=1e-4)


def test_the_seeds_flag_trains_one_folder_per_seed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [
        "--seeds",
        "0-1",
        "--total-env-steps",
        "300",
        "--learning-starts",
        "150",
        "--eval-episodes",
        "1",
        "--progress",
        "false",
        "--out-dir",
        str(tmp_path),
    ]
    main(argv)
    printed = json.loads(capsys.readouterr().out)
    assert sorted(printed) == ["seed0", "seed1"]
    for seed in (0, 1):
        summary = json.loads((tmp_path / f"seed{seed}" / "summary.json").read_text())
        assert summary["run"]["seed"] == seed and summary["env_steps"] >= 300
    with pytest.raises(SystemExit):
        main(argv)  # the folders hold runs: refused without --resume / --overwrite
    assert "holds a run" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([*argv[:2], "--network", "cnn"])
    assert "MLP" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([*argv[:2], "--device", "cuda"])
    assert "--device cpu" in capsys.readouterr().err


@pytest.mark.integration
def test_batched_and_sequential_runs_are_statistically_alike(tmp_path: Path) -> None:
    """8 seeds each way, 4,000 env steps: the mean costed return of each run's training
    episodes in the last quarter, batched vs sequential (Mann-Whitney U, two-sided)."""
    from scipy.stats import mannwhitneyu  # type: ignore[import-untyped]

    seeds = list(range(8))
    run, dqn = _tiny(tmp_path / "batched", "dmsoa", steps=4000)
    run = dataclasses.replace(run, validation_interval=0, eval_episodes=0)
    dqn = apply_overrides(dqn, {"learning_starts": "1000", "eps_decay_steps": "2500"})
    BatchedTrainer(run, dqn, seeds).train()
    for s in seeds:
        Trainer(dataclasses.replace(run, seed=s, out_dir=str(tmp_path / f"single{s}")), dqn).train()

    def late_return(path: Path) -> float:
        rows = [r for r in _lines(path) if r["env_steps"] > 3000]
        return float(np.mean([r["costed_return"] for r in rows]))

    batched = [late_return(tmp_path / "batched" / f"seed{s}" / "episodes.jsonl") for s in seeds]
    single = [late_return(tmp_path / f"single{s}" / "episodes.jsonl") for s in seeds]
    assert batched != single  # different float rounding: different runs
    assert mannwhitneyu(batched, single).pvalue > 0.01, (batched, single)


@pytest.mark.integration  # starts a local Ray instance (~30-60 s)
def test_reproduce_batched_groups_on_ray_equal_the_local_pool(tmp_path: Path) -> None:
    """``scripts/reproduce_baselines.py --batched``: one group per task and agent, the
    published layout (episodes gzipped, no checkpoint), the same runs on Ray and locally."""
    pytest.importorskip("ray")
    import os
    import subprocess
    import sys

    script = Path(__file__).resolve().parents[1] / "scripts" / "reproduce_baselines.py"
    common = ["--envs", "CartPole", "--agents", "dmsoa", "--seeds", "0", "1", "--batched"]
    common += ["--total-env-steps", "300"]
    for name, extra in (("ray", ["--executor", "ray"]), ("local", ["--workers", "1"])):
        subprocess.run(
            [sys.executable, str(script), *common, *extra, "--results-dir", str(tmp_path / name)],
            check=True,
            capture_output=True,
            timeout=300,
            env={**os.environ, "RAY_ADDRESS": ""},
        )

    def summary(root: Path, seed: int) -> dict[str, Any]:
        out = root / "CartPole" / "dmsoa" / f"seed{seed}"
        assert (out / "episodes.jsonl.gz").exists() and not (out / "checkpoint.pt").exists()
        data: dict[str, Any] = json.loads((out / "summary.json").read_text())
        for key in ("train_seconds", "env_steps_per_second", "run"):
            data.pop(key, None)
        return data

    for seed in (0, 1):
        assert summary(tmp_path / "ray", seed) == summary(tmp_path / "local", seed)
    assert summary(tmp_path / "ray", 0) != summary(tmp_path / "ray", 1)
    assert json.loads((tmp_path / "local" / "summary.json").read_text())[0]["seeds"] == 2
