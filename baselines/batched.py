"""Train N seeds of OSMBOA or DMSOA in one process, their networks updated together.

``python -m baselines.train --seeds 0-19 ...`` (or :class:`BatchedTrainer`) runs one
:class:`~baselines.train.Trainer` per seed -- its env, its replay, its counters, logs,
hooks, checkpoints and run folder (``<out>/seed<N>``, the files a single run writes) --
and drives them in lockstep, one decision of every unfinished seed per tick:

1. the greedy values of all seeds come from one forward of the stacked online
   networks (:mod:`baselines.stacked`); each seed's ``explore`` (the agent's own, on
   the seed's own RNG) reads its row;
2. each seed steps its env and stores the transition (:meth:`Trainer.step`);
3. the seeds whose update is due sample their replays in one vectorised step
   (:class:`~baselines.replay.ReplayGroup`) and take one stacked double-DQN step (the
   agent's own ``learn`` on ``(N, B, ...)`` batches); the others' networks and Adam
   state are left as they are;
4. each seed's hooks run; at an episode end that validates or checkpoints (and at
   the end), the seed's networks and Adam state are written back into its own agent
   (validation, ``best.pt`` and checkpoints then work as in a single run).

A seed stops at its own budget of env steps and is finished (validation, weights,
evaluation, summary) at once; the others go on. Checkpoints are the single run's
(``checkpoint.pt``: a single run can resume one), written per seed at its own episode
ends; ``resume=True`` continues every seed from its own.

What differs from N single runs: the numbers of the network updates. The batched
products and the stacked Adam round differently from ``nn.Linear`` and the fused Adam
(the first update's weights agree to ~1e-7, then the runs drift apart as any two
float orders do), so a seed's run is a statistically equivalent run, not the same
one (``tests/test_batched.py`` compares the two).

Example:
    >>> import dataclasses, tempfile
    >>> from baselines.configs import get_config
    >>> run, dqn = get_config("ACNOMDP-CartPole-v0", "dmsoa")
    >>> run = dataclasses.replace(run, out_dir=tempfile.mkdtemp(), progress=False)
    >>> batched = BatchedTrainer(run, dqn, seeds=[0, 1, 2])
    >>> [t.out.name for t in batched.trainers], batched.learner.values["q_c"].online.n
    (['seed0', 'seed1', 'seed2'], 3)
"""

from __future__ import annotations

import dataclasses
import json
import re
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from baselines.config import DQNConfig, RunConfig
from baselines.replay import ReplayGroup
from baselines.stacked import STACKED
from baselines.train import Trainer


def parse_seeds(text: str) -> list[int]:
    """``"0-19"``, ``"0,3,5"`` or ``"0-4,10"`` -> a sorted list of distinct seeds.

    Example:
        >>> parse_seeds("0-3,7")
        [0, 1, 2, 3, 7]
    """
    seeds: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        match = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if not match:
            raise ValueError(f"--seeds: {part!r} is not N or N-M (seeds are integers >= 0)")
        low = int(match.group(1))
        high = int(match.group(2)) if match.group(2) else low
        if high < low:
            raise ValueError(f"--seeds: {part!r} is an empty range")
        seeds.update(range(low, high + 1))
    return sorted(seeds)


class BatchedTrainer:
    """Train ``seeds`` of ``run``'s agent at once (see the module docstring).

    Args:
        run: The run's settings; ``seed`` is ignored, ``out_dir`` (default
            ``runs/<env>/<agent>``) holds one ``seed<N>`` folder per seed.
        dqn: The learner's settings (MLP value functions only).
        seeds: The seeds, one run each.
    """

    def __init__(self, run: RunConfig, dqn: DQNConfig, seeds: list[int]) -> None:
        if not seeds or len(set(seeds)) != len(seeds):
            raise ValueError(f"seeds must be distinct and at least one; got {seeds}")
        if dqn.network != "mlp" or dqn.shared_torso:
            raise ValueError(
                "batched training stacks MLP value functions only (--network mlp, "
                "--shared-torso false)"
            )
        if run.device != "cpu":
            raise ValueError(f"batched training runs on the CPU (--device cpu); got {run.device!r}")
        if run.agent not in STACKED:
            raise ValueError(f"agent must be one of {sorted(STACKED)}; got {run.agent!r}")
        self.run, self.dqn, self.seeds = run, dqn, list(seeds)
        root = Path(run.out_dir) if run.out_dir else Path("runs") / run.env_id / run.agent
        self.root = root
        stacked_cls, cached_cls = STACKED[run.agent]
        torch.set_num_threads(run.torch_threads)
        self.trainers = [
            Trainer(
                dataclasses.replace(run, seed=s, out_dir=str(root / f"seed{s}"), progress=False),
                dqn,
                agent_cls=cached_cls,
            )
            for s in self.seeds
        ]
        self._stacked_cls = stacked_cls
        self.learner = stacked_cls([t.agent for t in self.trainers])
        self.replays = ReplayGroup([t.replay for t in self.trainers])
        self.profile: dict[str, float] = {}

    def _restack(self) -> None:
        """Rebuild the stacked networks and the replay group from the trainers' state."""
        self.learner = self._stacked_cls([t.agent for t in self.trainers])
        self.replays = ReplayGroup([t.replay for t in self.trainers])

    def train(self, resume: bool = False, stop_at: int | None = None) -> list[dict[str, Any]]:
        """Train every seed to ``total_env_steps``; returns their summaries.

        ``resume`` continues each seed from its ``checkpoint.pt`` (a seed without one
        starts afresh; a seed whose ``summary.json`` reached the budget is only read).
        ``stop_at`` simulates a kill at that many env steps of each seed (tests).
        """
        started, ticks = time.perf_counter(), 0
        summaries: dict[int, dict[str, Any]] = {}
        for t in self.trainers:
            summary_path = t.out / "summary.json"
            if resume and summary_path.exists():
                summary = json.loads(summary_path.read_text())
                if summary["env_steps"] >= t.run.total_env_steps:  # finished: kept as it is
                    summaries[t.run.seed] = summary
                    continue
            if not (resume and t.load_checkpoint()):
                for name in ("episodes.jsonl", "train.jsonl", "validation.jsonl", "best.pt"):
                    (t.out / name).unlink(missing_ok=True)
        self._restack()
        live = [t for t in self.trainers if t.run.seed not in summaries]
        hooks = {id(t): t.callbacks(stop_at) for t in live}
        for t in live:
            t.t_start = time.perf_counter() - t.train_seconds
            t.done = True  # no episode open: the first tick begins one
            for hook in hooks[id(t)]:
                hook.on_start(t)
        index = {id(t): i for i, t in enumerate(self.trainers)}
        clock = {"act": 0.0, "env": 0.0, "sample": 0.0, "learn": 0.0, "hooks": 0.0}
        active = [t for t in live if t.env_steps < t.run.total_env_steps]
        n = len(self.trainers)
        x_all = np.zeros((n, *self.trainers[0].agent.pipeline.shape), dtype=np.float32)
        stopped: set[int] = set()
        while active:
            ticks += 1
            t0 = time.perf_counter()
            for t in active:
                if t.done:
                    t.begin_episode()
            keep = [t for t in active if all(h.keep_going(t) for h in hooks[id(t)])]
            for t in active:
                if t not in keep:
                    stopped.add(id(t))
            active = keep
            if not active:
                break
            for t in active:
                x_all[index[id(t)]] = t.x
            values = self.learner.greedy_values(x_all)
            for t in active:
                i = index[id(t)]
                t.agent.cached = (  # type: ignore[attr-defined]
                    values[i] if not isinstance(values, tuple) else tuple(v[i] for v in values)
                )
            t1 = time.perf_counter()
            for t in active:
                t.step()
            t2 = time.perf_counter()
            losses = self._learn(active, index, clock)
            t3 = time.perf_counter()
            still = []
            for t in active:
                i = index[id(t)]
                step_losses = losses.get(i, [])
                t.losses += step_losses
                self.learner.export_updates(i)
                for hook in hooks[id(t)]:
                    hook.on_step(t, step_losses)
                over = t.env_steps >= t.run.total_env_steps
                if t.done or over:
                    if over or self._hooks_read_weights(t):
                        self.learner.export(i)
                    t.close_episode(hooks[id(t)])
                if over:
                    for hook in hooks[id(t)]:
                        hook.on_end(t)
                    t.train_seconds = t.elapsed()
                    summaries[t.run.seed] = t.finish()
                else:
                    still.append(t)
            active = still
            t4 = time.perf_counter()
            clock["act"] += t1 - t0
            clock["env"] += t2 - t1
            clock["learn"] += t3 - t2
            clock["hooks"] += t4 - t3
        for t in live:
            if id(t) in stopped:
                for hook in hooks[id(t)]:
                    hook.on_end(t)
        clock["learn"] -= clock["sample"]
        self.profile = clock
        self._write_profile(clock, wall=time.perf_counter() - started, ticks=ticks)
        return [summaries[s] for s in self.seeds if s in summaries]

    def _write_profile(self, clock: dict[str, float], wall: float, ticks: int) -> None:
        """Append this process's timings to ``<out>/batched.jsonl`` (one line per call)."""
        row = {
            "seeds": self.seeds,
            "env_steps": [t.env_steps for t in self.trainers],
            "wall_s": round(wall, 2),
            "ticks": ticks,
            "seconds": {k: round(v, 2) for k, v in clock.items()},
        }
        self.root.mkdir(parents=True, exist_ok=True)
        with (self.root / "batched.jsonl").open("a") as f:
            f.write(json.dumps(row) + "\n")

    @staticmethod
    def _hooks_read_weights(t: Trainer) -> bool:
        """Whether the hooks of the episode that just ended validate or checkpoint
        (the only hooks that read the agent's networks: see ``Trainer.callbacks``)."""
        validates = t.run.validation_interval > 0 and t.env_steps >= t.next_validation
        return validates or t.env_steps >= t.next_checkpoint

    def _learn(
        self, active: list[Trainer], index: dict[int, int], clock: dict[str, float]
    ) -> dict[int, list[float]]:
        """The updates due after this tick's decisions, for all seeds at once."""
        n = len(self.trainers)
        due = np.zeros(n, dtype=bool)
        beta = np.zeros(n)
        for t in active:
            if t.learning_due():
                i = index[id(t)]
                due[i] = True
                beta[i] = t.beta()
        losses: dict[int, list[float]] = {}
        if not due.any():
            return losses
        self.learner.set_active(due)
        for _ in range(self.dqn.gradient_steps):
            t0 = time.perf_counter()
            batch = self.replays.sample(due, self.dqn.batch_size, beta)
            clock["sample"] += time.perf_counter() - t0
            td, loss = self.learner.learn(batch)
            t0 = time.perf_counter()
            self.replays.update_priorities(due, batch.indices, td)
            clock["sample"] += time.perf_counter() - t0
            for row in np.flatnonzero(due):
                losses.setdefault(int(row), []).append(float(loss[row]))
        return losses
