"""Speed of the batched trainer against the single-seed trainer, measured in one run.

    python scripts/batched_speed.py                         # 20 seeds x 10k env steps
    python scripts/batched_speed.py --env-steps 200000      # the paper's CartPole budget
    python scripts/batched_speed.py --micro-only            # the update step alone

Three measurements, in this order, all in this process with one torch thread:

1. **The update step** (``--micro-rounds`` alternating rounds): one double-DQN update
   of ``--seeds`` stacked MLPs (4+2-128-3: DMSOA's ``Q_m``, batch 64) as the trainer
   does it (:class:`~baselines.stacked.StackedDoubleQ`: ``baddbmm``, targets, Adam),
   one forward and backward of a plain MSE loss on the same stacked weights, the same
   forward and backward through ``torch.func.vmap(grad)`` over
   ``torch.func.stack_module_state``, and one :class:`~baselines.dqn.DoubleQ` update
   of a single network.
2. **Training** (``--rounds`` alternating rounds): DMSOA (``--agent``) on
   ACNOMDP-CartPole-v0, the single-seed :class:`~baselines.train.Trainer` on seed 0
   for ``--env-steps``, then :class:`~baselines.batched.BatchedTrainer` on seeds
   ``0..N-1`` for ``--env-steps`` each. No validation, evaluation or checkpoints (the
   training loop only). Learning starts at the paper's 5,000 env steps; epsilon decays
   over 30% of the budget (60k of 200k, as the published runs).
3. **Where the time goes**: the batched trainer's own clock (choosing actions, env
   steps, replay sampling and re-prioritising, the update, hooks).

Every row is appended to ``runs/benchmarks/batched_speed.jsonl``; a summary is
printed: aggregate env steps/s of each trainer and their ratio (medians over rounds).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import torch  # noqa: E402

from baselines.batched import BatchedTrainer  # noqa: E402
from baselines.config import DQNConfig, RunConfig, apply_overrides  # noqa: E402
from baselines.configs import get_config  # noqa: E402
from baselines.dqn import DoubleQ  # noqa: E402
from baselines.networks import QNetwork  # noqa: E402
from baselines.stacked import StackedDoubleQ  # noqa: E402
from baselines.train import Trainer  # noqa: E402

OUT = Path("runs") / "benchmarks" / "batched_speed.jsonl"


def _record(row: dict[str, Any]) -> None:
    OUT.parent.mkdir(parents=True, exist_ok=True)
    with OUT.open("a") as f:
        f.write(json.dumps(row) + "\n")
    print(json.dumps(row), flush=True)


def _timed(fn: Any, repeats: int) -> float:
    """Milliseconds per call of ``fn`` (after one warm-up call)."""
    fn()
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn()
    return 1e3 * (time.perf_counter() - t0) / repeats


def micro(seeds: int, rounds: int, repeats: int) -> dict[str, float]:
    """Median ms per update: stacked (baddbmm + Adam), vmap (fwd + bwd), one network."""
    torch.manual_seed(0)
    cfg = get_config("ACNOMDP-CartPole-v0", "dmsoa")[1]

    def make() -> QNetwork:
        return QNetwork((4,), 3, n_cond=2, hidden_sizes=cfg.hidden_sizes)

    members = [DoubleQ(make, cfg, "cpu") for _ in range(seeds)]
    stacked = StackedDoubleQ(members, cfg)
    b = 64
    obs, nxt = torch.randn(seeds, b, 4), torch.randn(seeds, b, 4)
    cond = torch.eye(2)[torch.randint(2, (seeds, b))]
    act = torch.randint(3, (seeds, b, 1))
    ret, disc, w = torch.randn(seeds, b), torch.full((seeds, b), 0.97), torch.ones(seeds, b)

    def stacked_step() -> None:
        stacked.td_update(obs, act, ret, disc, nxt, w, cond, cond)

    params, buffers = torch.func.stack_module_state([m.online for m in members])  # type: ignore[arg-type]
    base = make().to("meta")

    def one_loss(p: Any, bf: Any, o: Any, c: Any, a: Any, y: Any) -> Any:
        q = torch.func.functional_call(base, (p, bf), (o, c)).gather(-1, a).squeeze(-1)
        return (y - q).square().mean()

    grad_all = torch.func.vmap(torch.func.grad(one_loss))

    def vmap_step() -> None:
        grad_all(params, buffers, obs, cond, act, ret)

    online = stacked.online

    def stacked_fwd_bwd() -> None:  # the same loss as vmap_step, on the stacked weights
        online.zero_grad()
        q = online(obs, cond).gather(-1, act).squeeze(-1)
        (ret - q).square().mean(-1).sum().backward()

    single = members[0]

    def single_step() -> None:
        single.td_update(obs[0], act[0], ret[0], disc[0], nxt[0], w[0], cond[0], cond[0])

    times: dict[str, list[float]] = {
        "stacked": [],
        "stacked_fwd_bwd": [],
        "vmap_fwd_bwd": [],
        "single": [],
    }
    for _ in range(rounds):
        times["stacked"].append(_timed(stacked_step, repeats))
        times["stacked_fwd_bwd"].append(_timed(stacked_fwd_bwd, repeats))
        times["vmap_fwd_bwd"].append(_timed(vmap_step, repeats))
        times["single"].append(_timed(single_step, repeats))
    return {k: statistics.median(v) for k, v in times.items()}


def _configs(agent: str, env_steps: int) -> tuple[RunConfig, DQNConfig]:
    run, dqn = get_config("ACNOMDP-CartPole-v0", agent)  # type: ignore[arg-type]
    run = dataclasses.replace(
        run,
        total_env_steps=env_steps,
        eval_episodes=0,
        validation_interval=0,
        checkpoint_interval=10**12,
        log_interval=10**12,
        progress=False,
    )
    dqn = apply_overrides(dqn, {"eps_decay_steps": str(int(0.3 * env_steps))})
    return run, dqn


def single_run(agent: str, env_steps: int) -> dict[str, Any]:
    """One seed, the single trainer: env steps/s of its training loop."""
    run, dqn = _configs(agent, env_steps)
    with tempfile.TemporaryDirectory() as tmp:
        summary = Trainer(dataclasses.replace(run, seed=0, out_dir=tmp), dqn).train()
    seconds = float(summary["train_seconds"])
    return {"env_steps": summary["env_steps"], "seconds": seconds}


def batched_run(agent: str, env_steps: int, seeds: int) -> dict[str, Any]:
    """``seeds`` seeds, the batched trainer: aggregate env steps/s and its clock."""
    run, dqn = _configs(agent, env_steps)
    with tempfile.TemporaryDirectory() as tmp:
        trainer = BatchedTrainer(dataclasses.replace(run, out_dir=tmp), dqn, list(range(seeds)))
        summaries = trainer.train()
        timing = json.loads((Path(tmp) / "batched.jsonl").read_text().splitlines()[-1])
    train_seconds = max(float(s["train_seconds"]) for s in summaries)
    return {
        "env_steps": sum(int(s["env_steps"]) for s in summaries),
        "seconds": train_seconds,
        "ticks": timing["ticks"],
        "clock": timing["seconds"],
    }


def main(argv: list[str] | None = None) -> None:
    """Command line: see the module docstring."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent", default="dmsoa", choices=["dmsoa", "osmboa"])
    parser.add_argument("--seeds", type=int, default=20, help="seeds batched (default 20)")
    parser.add_argument("--env-steps", type=int, default=10_000, help="per seed (10k)")
    parser.add_argument("--rounds", type=int, default=1, help="training rounds (1)")
    parser.add_argument("--micro-rounds", type=int, default=5, help="update-step rounds (5)")
    parser.add_argument("--micro-only", action="store_true", help="only the update step")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    common = {"started": started, "seeds": args.seeds, "agent": args.agent, "load": os.getloadavg()}
    step_ms = micro(args.seeds, args.micro_rounds, repeats=50)
    _record({**common, "what": "update_ms", **step_ms})
    if args.micro_only:
        return
    rates: dict[str, list[float]] = {"single": [], "batched": []}
    for r in range(args.rounds):
        one = single_run(args.agent, args.env_steps)
        _record({**common, "what": "single", "round": r, **one})
        many = batched_run(args.agent, args.env_steps, args.seeds)
        _record({**common, "what": "batched", "round": r, **many})
        rates["single"].append(one["env_steps"] / one["seconds"])
        rates["batched"].append(many["env_steps"] / many["seconds"])
        clock = many["clock"]
        total = sum(clock.values())
        shares = ", ".join(f"{k} {100 * v / total:.0f}%" for k, v in clock.items())
        print(f"round {r}: batched loop {total:.1f} s: {shares}")
    single, batched = statistics.median(rates["single"]), statistics.median(rates["batched"])
    print(
        f"update step: stacked {step_ms['stacked']:.2f} ms for {args.seeds} seeds (fwd+bwd "
        f"{step_ms['stacked_fwd_bwd']:.2f} ms; vmap fwd+bwd {step_ms['vmap_fwd_bwd']:.2f} ms), "
        f"one network {step_ms['single']:.2f} ms\n"
        f"training: single {single:.0f} env steps/s, batched {batched:.0f} env steps/s "
        f"aggregate over {args.seeds} seeds: {batched / single:.2f}x "
        f"(20 x 200k env steps would take {20 * 200_000 / batched / 60:.0f} min)"
    )
    _record({**common, "what": "summary", "single": single, "batched": batched})


if __name__ == "__main__":
    main()
