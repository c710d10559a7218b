"""Train OSMBOA or DMSOA: ``python -m baselines.train --agent dmsoa --env ACNOMDP-CartPole-v0``.

Every field of :class:`~baselines.config.RunConfig` and
:class:`~baselines.config.DQNConfig` is a flag (``--lr 3e-4``, ``--total-env-steps
300000``, ``--discount-mode per_decision``); the defaults come from
``baselines/configs/<env>_<agent>.py`` (the paper's settings).

Output (``--out-dir``, default ``runs/<env>/<agent>/seed<N>``):

* ``episodes.jsonl``: one line per training episode -- costed return, true extrinsic
  return, length (env steps), measurements, decisions, cumulative env steps and
  decisions, success (the task's rule, `baselines.outcomes`: landed, balanced, swung up,
  won; or the ``success`` passed to :class:`Trainer`), epsilon,
  mean loss;
* ``train.jsonl``: every ``log_interval`` env steps -- updates, mean loss, epsilon,
  env steps/s;
* ``checkpoint.pt``: written at the first episode end after every
  ``checkpoint_interval`` env steps; ``--resume`` continues from it exactly (the run
  is bitwise the same as an uninterrupted one on CPU: every episode's env seed derives
  from the run seed and the episode index);
* ``weights.pt``: the final online networks (a leaderboard agent loads it with
  ``load(path)``); ``eval.json``: greedy evaluation of those weights through the
  leaderboard protocol (no training epsilon), with the per-step measurement pattern;
  ``summary.json``: configs, counts, speed, final training and evaluation statistics;
* with ``--validation-interval N``: ``validation.jsonl`` (greedy validation of the
  current weights every ``N`` env steps and at the end, on episodes whose seeds are
  disjoint from training and evaluation), ``best.pt`` (the weights with the best
  validation costed return) and ``eval_best.json`` (their evaluation on the same
  episodes as ``eval.json``). Model selection never sees the evaluation episodes.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import random
import sys
import textwrap
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

import acnomdp_envs  # noqa: F401  (registers the ids)
from acnomdp_envs.accounting import EpisodeGroundTruth
from baselines.callbacks import (
    Callback,
    CheckpointEvery,
    EpisodeLog,
    ProgressBar,
    StopAt,
    TrainLog,
    ValidateEvery,
)
from baselines.config import (
    DQNConfig,
    RunConfig,
    add_config_flags,
    apply_overrides,
    collect_overrides,
    from_dict,
    to_dict,
)
from baselines.configs import get_config
from baselines.dmsoa import DMSOA
from baselines.dqn import DQNAgent
from baselines.osmboa import OSMBOA
from baselines.outcomes import SuccessRule, success_rule
from baselines.replay import NStepAccumulator, ReplayBuffer

AGENTS: dict[str, type[DQNAgent]] = {"osmboa": OSMBOA, "dmsoa": DMSOA}
INTERFACES = {"osmboa": "measure", "dmsoa": "macro"}


def episode_seed(seed: int, episode: int) -> int:
    """The env reset seed of training episode ``episode`` (independent of history)."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])


def eval_seed(seed: int, episode: int) -> int:
    """The env reset seed of evaluation episode ``episode`` (disjoint from training)."""
    return int(np.random.SeedSequence([seed, episode, 0xE7A1]).generate_state(1)[0])


def validation_seed(seed: int, episode: int) -> int:
    """The env reset seed of validation episode ``episode`` (disjoint from both above)."""
    return int(np.random.SeedSequence([seed, episode, 0x7A11D]).generate_state(1)[0])


def linear(start: float, end: float, duration: int, t: int) -> float:
    """Linear schedule from ``start`` to ``end`` over ``duration`` steps, then ``end``."""
    if duration <= 0 or t >= duration:
        return end
    return start + (end - start) * t / duration


def make_env(run: RunConfig) -> gym.Env[Any, Any]:
    """The training (or evaluation) env of ``run``."""
    kwargs = {"interface": INTERFACES[run.agent], **run.env_kwargs}
    return gym.make(run.env_id, **kwargs)


def make_agent(
    run: RunConfig, dqn: DQNConfig, env: gym.Env[Any, Any], cls: type[DQNAgent] | None = None
) -> DQNAgent:
    """The learner for ``run`` on ``env``'s spaces (``cls``: a subclass of the run's agent)."""
    kwargs: dict[str, Any] = {"config": dqn, "device": run.device, "seed": run.seed}
    if run.agent == "dmsoa":
        config = env.get_wrapper_attr("config")
        kwargs["max_repeat"] = int(config.max_repeat)
        if config.sensors is not None:
            kwargs["sensors"] = len(config.sensors)
    else:
        kwargs["flag_column"] = bool(env.get_wrapper_attr("config").obs_flag)
    return (cls or AGENTS[run.agent])(env.observation_space, env.action_space, **kwargs)


def default_out_dir(run: RunConfig) -> Path:
    """``runs/<env>/<agent>/seed<N>``."""
    return Path("runs") / run.env_id / run.agent / f"seed{run.seed}"


def available_memory() -> int:
    """Bytes of memory available to a new allocation (``MemAvailable``, else physical)."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))


#: The share of the available memory a replay may take (the rest: networks, env, OS).
REPLAY_MEMORY_SHARE = 0.8


def check_replay_fits(
    dqn: DQNConfig,
    obs_shape: tuple[int, ...],
    obs_dtype: Any,
    frame_stack: int,
    flag_plane: bool,
    available: int | None = None,
) -> int:
    """The replay's bytes; ``ValueError`` naming the figure and the flag if it won't fit."""
    frame_shape = obs_shape[1:] if frame_stack > 1 or flag_plane else obs_shape
    frame_bytes = int(np.prod(frame_shape)) * np.dtype(obs_dtype).itemsize
    need = ReplayBuffer.bytes_for(dqn.buffer_size, frame_bytes)
    have = available_memory() if available is None else available
    if need > REPLAY_MEMORY_SHARE * have:
        per = ReplayBuffer.bytes_for(1_000_000, frame_bytes) / 1_000_000
        fits = int(REPLAY_MEMORY_SHARE * have / per)
        raise ValueError(
            f"the replay of --buffer-size {dqn.buffer_size} needs {need / 2**30:.2f} GiB "
            f"({frame_bytes} bytes per stored frame) but {have / 2**30:.2f} GiB is available "
            f"({REPLAY_MEMORY_SHARE:.0%} may go to the replay); lower --buffer-size "
            f"(about {fits} fits)"
        )
    return need


def seed_everything(seed: int) -> None:
    """Seed Python's, numpy's global and torch's RNGs (agents and replay own theirs)."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def _atomic_save(obj: Any, path: Path) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def _compact_agent_state(state: dict[str, Any]) -> dict[str, Any]:
    """``state`` with the optimisers' float32 moments as bfloat16 (half the bytes).

    ``torch.optim.Optimizer.load_state_dict`` casts them back to the parameters' dtype.
    """

    def small(value: Any) -> Any:
        if isinstance(value, torch.Tensor) and value.dtype == torch.float32 and value.dim():
            return value.to(torch.bfloat16)
        return value

    values = {}
    for name, v in state["values"].items():
        opt = v["optimizer"]
        moments = {
            i: {k: small(t) for k, t in per_param.items()} for i, per_param in opt["state"].items()
        }
        values[name] = {**v, "optimizer": {**opt, "state": moments}}
    return {**state, "values": values}


def _atomic_json(obj: Any, path: Path) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(obj, indent=1))
    os.replace(tmp, path)


def _truncate_lines(path: Path, n: int) -> None:
    """Keep the first ``n`` lines of ``path`` (episodes logged after the checkpoint go)."""
    if not path.exists():
        return
    with path.open() as f:
        lines = [line for _, line in zip(range(n), f, strict=False)]
    path.write_text("".join(lines))


def evaluate(
    run: RunConfig,
    weights: Path,
    episodes: int,
    record: bool = True,
    seeds: Callable[[int, int], int] = eval_seed,
    success: SuccessRule | None = None,
) -> dict[str, Any]:
    """Greedy episodes of saved ``weights`` through the leaderboard protocol.

    A fresh agent is built from the env's spaces and ``load``-ed, exactly as the
    leaderboard would; the ground truth is read from the env side for scoring.
    ``seeds(run.seed, i)`` is the reset seed of episode ``i`` (:func:`eval_seed`;
    validation uses :func:`validation_seed`). ``success`` decides each episode's success
    from its ground truth (default: the task's rule, :func:`~baselines.outcomes.success_rule`).
    """
    success = success_rule(run.env_id) if success is None else success
    env = make_env(run)
    cls = AGENTS[run.agent]
    agent = cls(env.observation_space, env.action_space)
    agent.load(weights)
    rows = []
    for i in range(episodes):
        obs, info = env.reset(seed=seeds(run.seed, i))
        agent.reset(seed=seeds(run.seed, i))
        done = False
        while not done:
            obs, reward, terminated, truncated, info = env.step(agent.act(obs))
            done = terminated or truncated
        gt = env.get_wrapper_attr("ground_truth")
        row = {
            "costed_return": gt.costed_return,
            "extrinsic_return": gt.extrinsic_return,
            "length": gt.env_steps,
            "measurements": gt.measurements,
            "decisions": gt.decisions,
            "terminated": gt.terminated,
            "success": success(gt),
        }
        if record:
            row["step_measured"] = [int(m) for m in gt.step_measured]
            row["decision_k"] = list(gt.decision_env_steps)
        rows.append(row)
    env.close()
    return {"episodes": rows, **episode_stats(rows)}


def _stats_only(evaluation: dict[str, Any]) -> dict[str, Any]:
    """An :func:`evaluate` result without its per-episode rows."""
    return {k: v for k, v in evaluation.items() if k != "episodes"}


def episode_stats(rows: list[dict[str, Any]]) -> dict[str, float]:
    """Means over episodes; the ratio pools steps (unmeasured : measured = 1 : x)."""
    if not rows:
        return {}
    length = float(sum(r["length"] for r in rows))
    meas = float(sum(r["measurements"] for r in rows))
    outcomes = [r["success"] for r in rows if r.get("success") is not None]
    return {
        "n_episodes": len(rows),
        "mean_costed_return": float(np.mean([r["costed_return"] for r in rows])),
        "std_costed_return": float(np.std([r["costed_return"] for r in rows])),
        "mean_extrinsic_return": float(np.mean([r["extrinsic_return"] for r in rows])),
        "mean_length": float(np.mean([r["length"] for r in rows])),
        "mean_decisions": float(np.mean([r["decisions"] for r in rows])),
        "unmeasured_per_measured": (length - meas) / meas if meas else float("inf"),
        **(
            {"successes": int(sum(outcomes)), "success_rate": float(np.mean(outcomes))}
            if outcomes
            else {}
        ),
    }


class Trainer:
    """The training loop, its state and its checkpoints (see the module docstring).

    ``Trainer(run, dqn).train()`` trains and returns the summary (``tests/test_baselines.py``
    runs short trainings; the example only builds one).

    Example:
        >>> import dataclasses, tempfile
        >>> from baselines.configs import get_config
        >>> run, dqn = get_config("ACNOMDP-CartPole-v0", "osmboa")
        >>> run = dataclasses.replace(run, validation_interval=10_000, out_dir=tempfile.mkdtemp())
        >>> trainer = Trainer(run, dqn)
        >>> [type(hook).__name__ for hook in trainer.callbacks()]
        ['EpisodeLog', 'TrainLog', 'ProgressBar', 'ValidateEvery', 'CheckpointEvery']
        >>> trainer.env_steps, len(trainer.replay), trainer.success.args
        (0, 0, ('survive_time_limit',))
    """

    def __init__(
        self,
        run: RunConfig,
        dqn: DQNConfig,
        success: SuccessRule | None = None,
        agent_cls: type[DQNAgent] | None = None,
    ) -> None:
        self.run, self.dqn = run, dqn
        #: ground truth -> success, for the logs and evaluations (default: the task's
        #: leaderboard rule, :func:`~baselines.outcomes.success_rule`).
        self.success = success_rule(run.env_id) if success is None else success
        self.out = Path(run.out_dir) if run.out_dir else default_out_dir(run)
        self.out.mkdir(parents=True, exist_ok=True)
        torch.set_num_threads(run.torch_threads)
        seed_everything(run.seed)
        self.env = make_env(run)
        self.agent = make_agent(run, dqn, self.env, agent_cls)
        pipeline = self.agent.pipeline
        stack = pipeline.stack if pipeline.is_image else 1
        check_replay_fits(dqn, pipeline.shape, pipeline.dtype, stack, pipeline.flag_column)
        self.replay = ReplayBuffer(
            dqn.buffer_size,
            pipeline.shape,
            pipeline.dtype,
            self.agent.action_dims,
            np.random.default_rng([run.seed, 0x5EED]),
            dqn.prioritized,
            dqn.per_alpha,
            dqn.per_eps,
            frame_stack=stack,
            flag_plane=pipeline.flag_column,
        )
        self.nstep = NStepAccumulator(dqn.n_step, self.replay.add)
        self.env_steps = self.decisions = self.transitions = self.episodes = 0
        self.next_checkpoint = run.checkpoint_interval
        self.learning_resumes_at = dqn.learning_starts  # later after a replay-less resume
        self.epsilon = dqn.eps_start  # the exploration rate of the latest decision
        self.t_start = time.perf_counter()
        self.train_seconds = 0.0
        if run.validation_interval < 0 or run.validation_episodes < 1:
            raise ValueError(
                "validation_interval must be >= 0 (0: off) and validation_episodes >= 1; "
                f"got {run.validation_interval} and {run.validation_episodes}"
            )
        self.next_validation = run.validation_interval
        self.best_validation: float | None = None
        self.best_env_steps = -1

    # ---------------------------------------------------------- checkpoints
    @property
    def checkpoint_path(self) -> Path:
        """``<out>/checkpoint.pt``."""
        return self.out / "checkpoint.pt"

    @property
    def best_path(self) -> Path:
        """``<out>/best.pt``: the best-validated weights."""
        return self.out / "best.pt"

    def save_checkpoint(self, path: Path | None = None, replay: bool = True) -> None:
        """Write everything to resume at this episode boundary (atomically).

        ``replay=False`` writes a compact checkpoint (networks, optimisers, counters,
        RNG states, best weights; no replay): a resume from it refills the replay for
        ``learning_starts`` env steps before learning again, so it is *not* bitwise
        the uninterrupted run (its Adam moments are also stored as bfloat16, read back
        as float32). The replay's arrays are saved as zero-copy tensors.
        """
        agent_state = self.agent.state_dict()
        _atomic_save(
            {
                "run": to_dict(self.run),
                "dqn": to_dict(self.dqn),
                "agent": agent_state if replay else _compact_agent_state(agent_state),
                "replay": self.replay.state_dict() if replay else None,
                "replay_rng": self.replay.rng.bit_generator.state,
                "counters": {
                    "env_steps": self.env_steps,
                    "decisions": self.decisions,
                    "transitions": self.transitions,
                    "episodes": self.episodes,
                    "next_checkpoint": self.next_checkpoint,
                    "train_seconds": self.train_seconds,
                    "next_validation": self.next_validation,
                    "best_validation": self.best_validation,
                    "best_env_steps": self.best_env_steps,
                    "learning_resumes_at": self.learning_resumes_at,
                },
                "best_weights": self.best_path.read_bytes() if self.best_path.exists() else None,
                "python_rng": random.getstate(),
                "numpy_rng": np.random.get_state(),
                "torch_rng": torch.get_rng_state(),
            },
            path or self.checkpoint_path,
        )

    def load_checkpoint(self, path: Path | None = None) -> bool:
        """Resume from ``path`` (default ``checkpoint.pt``) if it exists.

        Log lines written after the checkpoint are dropped; logs missing from the
        output folder are first copied from the checkpoint's folder (a compact
        checkpoint published with its logs resumes into a fresh folder).
        """
        source = Path(path) if path is not None else self.checkpoint_path
        if not source.exists():
            if path is not None:
                raise ValueError(f"--resume: no checkpoint at {source}")
            return False
        state = torch.load(source, weights_only=False)
        if from_dict(DQNConfig, state["dqn"]) != self.dqn:
            raise ValueError(f"{source} was written with other DQN settings")
        self.agent.load_state_dict(state["agent"])
        if state["replay"] is not None:
            self.replay.load_state_dict(state["replay"])
        for key, value in state["counters"].items():
            setattr(self, key, value)
        if state["replay"] is None:  # compact: refill before learning again
            self.replay.rng.bit_generator.state = state["replay_rng"]
            self.learning_resumes_at = self.env_steps + self.dqn.learning_starts
        random.setstate(state["python_rng"])
        np.random.set_state(state["numpy_rng"])
        torch.set_rng_state(state["torch_rng"])
        if state["best_weights"] is None:
            self.best_path.unlink(missing_ok=True)
        else:
            self.best_path.write_bytes(state["best_weights"])
        if source.parent.resolve() != self.out.resolve():
            for name in ("episodes.jsonl", "train.jsonl", "validation.jsonl"):
                if (source.parent / name).exists() and not (self.out / name).exists():
                    (self.out / name).write_bytes((source.parent / name).read_bytes())
        _truncate_lines(self.out / "episodes.jsonl", self.episodes)
        for name in ("train.jsonl", "validation.jsonl"):
            path = self.out / name
            if path.exists():
                keep = [
                    line
                    for line in path.read_text().splitlines(keepends=True)
                    if json.loads(line)["env_steps"] <= self.env_steps
                ]
                path.write_text("".join(keep))
        return True

    # ----------------------------------------------------------------- loop
    def callbacks(self, stop_at: int | None = None) -> list[Callback]:
        """The run's hooks, in calling order: logs, progress bar, validation, checkpoints
        (and a simulated kill at ``stop_at`` env steps, for tests)."""
        run = self.run
        hooks: list[Callback] = [] if stop_at is None else [StopAt(stop_at)]
        hooks += [EpisodeLog(), TrainLog(run.log_interval)]
        if run.progress:
            hooks.append(ProgressBar())
        if run.validation_interval:
            hooks.append(ValidateEvery(run.validation_interval))
        hooks.append(CheckpointEvery(run.checkpoint_interval))
        return hooks

    def train(
        self,
        resume: bool | str | Path = False,
        stop_at: int | None = None,
        callbacks: list[Callback] | None = None,
    ) -> dict[str, Any]:
        """Run to ``total_env_steps``; ``stop_at`` simulates a kill (for tests).

        ``resume=True`` continues from ``checkpoint.pt`` if there is one; a path
        continues from that checkpoint file (full or compact). ``callbacks`` run after
        the run's own (:meth:`callbacks`).
        """
        path = None if isinstance(resume, bool) else Path(resume)
        if not (resume and self.load_checkpoint(path)):
            for name in ("episodes.jsonl", "train.jsonl", "validation.jsonl", "best.pt"):
                (self.out / name).unlink(missing_ok=True)
        hooks = self.callbacks(stop_at) + list(callbacks or [])
        self.t_start = time.perf_counter() - self.train_seconds
        for hook in hooks:
            hook.on_start(self)
        stopped = False
        while self.env_steps < self.run.total_env_steps and not stopped:
            stopped = self._episode(hooks)
        for hook in hooks:
            hook.on_end(self)
        if stopped:
            return {"stopped_at": self.env_steps}
        self.train_seconds = self.elapsed()
        return self.finish()

    def _episode(self, hooks: list[Callback]) -> bool:
        """Play one training episode, learning as it goes; ``True``: a hook stopped it."""
        self.begin_episode()
        while not self.done and self.env_steps < self.run.total_env_steps:
            if not all(hook.keep_going(self) for hook in hooks):
                return True
            self.step()
            step_losses = self._learn()
            self.losses += step_losses
            for hook in hooks:
                hook.on_step(self, step_losses)
        self.close_episode(hooks)
        return False

    # The pieces of an episode, in order (``baselines.batched`` drives many trainers
    # through them, one decision of each at a time).
    def begin_episode(self) -> None:
        """Reset the env for the next training episode (its seed: the episode index)."""
        obs, _ = self.env.reset(seed=episode_seed(self.run.seed, self.episodes))
        self.x = self.agent.pipeline.reset(obs)
        self.x_id = self.replay.observe(self.x, first=True)
        self.losses: list[float] = []
        self.done = False

    def step(self) -> None:
        """One decision: explore, step the env, store the transition, count."""
        dqn, agent = self.dqn, self.agent
        self.epsilon = linear(dqn.eps_start, dqn.eps_final, dqn.eps_decay_steps, self.env_steps)
        action, stored = agent.explore(self.x, self.epsilon)
        obs, reward, terminated, truncated, info = self.env.step(action)
        next_x = agent.pipeline(obs)
        next_id = self.replay.observe(next_x)
        r, d = agent.transition(float(reward), info)
        self.nstep.push(self.x_id, stored, r, d, next_id, terminated, truncated)
        self.env_steps += int(info["env_steps"])
        self.decisions += 1
        self.transitions += 1
        self.x, self.x_id = next_x, next_id
        self.done = bool(terminated or truncated)

    def close_episode(self, hooks: list[Callback]) -> None:
        """Log a finished episode (and run the hooks); one the budget cut is dropped."""
        if not self.done:  # the budget ran out mid-episode: not logged
            self.nstep.clear()
            return
        row = self._episode_row(self.env.get_wrapper_attr("ground_truth"), self.losses)
        self.episodes += 1
        self.train_seconds = self.elapsed()
        for hook in hooks:
            hook.on_episode(self, row)

    def learning_due(self) -> bool:
        """Whether the decision just taken triggers updates."""
        dqn = self.dqn
        return (
            self.env_steps >= self.learning_resumes_at
            and self.transitions % dqn.train_freq == 0
            and len(self.replay) >= dqn.batch_size
        )

    def beta(self) -> float:
        """The PER importance exponent now."""
        return linear(self.dqn.per_beta0, 1.0, self.dqn.per_beta_steps, self.env_steps)

    def _learn(self) -> list[float]:
        """The updates due after this decision (``gradient_steps`` of them), their losses."""
        dqn, replay = self.dqn, self.replay
        if not self.learning_due():
            return []
        beta = self.beta()
        losses = []
        for _ in range(dqn.gradient_steps):
            batch = replay.sample(dqn.batch_size, beta)
            td, loss = self.agent.learn(batch)
            replay.update_priorities(batch.indices, td)
            losses.append(loss)
        return losses

    def _episode_row(self, gt: EpisodeGroundTruth, losses: list[float]) -> dict[str, Any]:
        """The ``episodes.jsonl`` line of the episode that just ended."""
        return {
            "episode": self.episodes,
            "env_steps": self.env_steps,
            "decisions_total": self.decisions,
            "costed_return": round(gt.costed_return, 4),
            "extrinsic_return": round(gt.extrinsic_return, 4),
            "length": gt.env_steps,
            "measurements": gt.measurements,
            "decisions": gt.decisions,
            "success": self.success(gt),
            "epsilon": round(self.epsilon, 4),
            "loss": round(float(np.mean(losses)), 6) if losses else None,
        }

    def elapsed(self) -> float:
        """Seconds of training so far (across resumes)."""
        return time.perf_counter() - self.t_start

    def validate(self) -> None:
        """Greedy validation of the current weights; keep them as ``best.pt`` if best.

        Runs on its own env and episode seeds and draws from no training RNG, so a
        run with validation trains exactly as one without.
        """
        candidate = self.out / "candidate.pt"
        self.agent.save(candidate)
        result = evaluate(
            self.run,
            candidate,
            self.run.validation_episodes,
            record=False,
            seeds=validation_seed,
            success=self.success,
        )
        score = result["mean_costed_return"]
        best = self.best_validation is None or score > self.best_validation
        if best:
            os.replace(candidate, self.best_path)
            self.best_validation, self.best_env_steps = score, self.env_steps
        else:
            candidate.unlink()
        row = {
            "env_steps": self.env_steps,
            "decisions": self.decisions,
            **_stats_only(result),
            "best": best,
        }
        with (self.out / "validation.jsonl").open("a") as f:
            f.write(json.dumps(row) + "\n")

    def finish(self) -> dict[str, Any]:
        """Save weights, evaluate greedily (final and best-validated), write ``summary.json``."""
        interval = self.run.validation_interval
        if interval and self.next_validation - interval != self.env_steps:
            self.validate()  # the final weights compete too (unless just validated)
        self.save_checkpoint()
        weights = self.out / "weights.pt"
        self.agent.save(weights)
        rows = [json.loads(line) for line in (self.out / "episodes.jsonl").open()]
        evaluation = evaluate(self.run, weights, self.run.eval_episodes, success=self.success)
        _atomic_json(evaluation, self.out / "eval.json")
        extra: dict[str, Any] = {}
        if self.run.validation_interval:
            best_eval = evaluate(
                self.run, self.best_path, self.run.eval_episodes, success=self.success
            )
            _atomic_json(best_eval, self.out / "eval_best.json")
            extra = {
                "best_env_steps": self.best_env_steps,
                "best_validation_costed_return": self.best_validation,
                "eval_best": _stats_only(best_eval),
            }
        tail = [r for r in rows if r["env_steps"] > 0.9 * self.env_steps]
        summary = {
            "run": to_dict(self.run),
            "dqn": to_dict(self.dqn),
            "env_steps": self.env_steps,
            "decisions": self.decisions,
            "episodes": self.episodes,
            "updates": self.agent.values[next(iter(self.agent.values))].updates,
            "train_seconds": round(self.train_seconds, 1),
            "env_steps_per_second": round(self.env_steps / max(self.train_seconds, 1e-9), 1),
            "train_last_10pct": episode_stats(tail),
            "eval": _stats_only(evaluation),
            **extra,
        }
        _atomic_json(summary, self.out / "summary.json")
        return summary


DEFAULT_ENV, DEFAULT_AGENT = "ACNOMDP-CartPole-v0", "dmsoa"

#: What a run writes into its folder: a folder holding any of these is a run, which a
#: new run may replace only with ``--overwrite`` (``--resume`` continues it).
RUN_FILES = (
    "episodes.jsonl",
    "train.jsonl",
    "validation.jsonl",
    "checkpoint.pt",
    "best.pt",
    "weights.pt",
    "summary.json",
    "eval.json",
    "eval_best.json",
)

#: The allowed range of each numeric setting, ``(low, high)`` inclusive (``None``: no
#: bound); a value outside it given on the command line is a usage error naming the flag.
LIMITS: dict[str, tuple[float | None, float | None]] = {
    # RunConfig
    "seed": (0, None),
    "total_env_steps": (1, None),
    "eval_episodes": (0, None),
    "validation_interval": (0, None),  # 0: no validation
    "validation_episodes": (1, None),
    "checkpoint_interval": (1, None),
    "log_interval": (1, None),
    "torch_threads": (1, None),
    # DQNConfig
    "gamma": (0.0, 1.0),
    "lr": (0.0, None),  # > 0 (EXCLUSIVE)
    "buffer_size": (1, None),
    "batch_size": (1, None),
    "learning_starts": (0, None),
    "train_freq": (1, None),
    "gradient_steps": (1, None),
    "target_update_interval": (1, None),
    "tau": (0.0, 1.0),  # (0, 1] (EXCLUSIVE)
    "n_step": (1, None),
    "eps_start": (0.0, 1.0),
    "eps_final": (0.0, 1.0),
    "eps_decay_steps": (0, None),
    "per_alpha": (0.0, None),
    "per_beta0": (0.0, 1.0),
    "per_beta_steps": (0, None),
    "per_eps": (0.0, None),
    "max_grad_norm": (0.0, None),  # 0: no clipping
    "frame_stack": (1, None),
    "hidden_sizes": (1, None),  # each layer
}
#: The settings whose lower bound is excluded.
EXCLUSIVE = {"lr", "tau"}


def check_limits(values: dict[str, Any]) -> None:
    """Raise ``ValueError`` naming the flag of the first value outside :data:`LIMITS`.

    Example:
        >>> check_limits({"total_env_steps": 3000, "lr": 1e-4})
        >>> check_limits({"total_env_steps": -5})
        Traceback (most recent call last):
        ...
        ValueError: argument --total-env-steps: must be >= 1; got -5
    """
    for name, value in values.items():
        if name not in LIMITS:
            continue
        low, high = LIMITS[name]
        for item in value if isinstance(value, tuple | list) else (value,):
            if not isinstance(item, int | float) or isinstance(item, bool):
                continue
            below = low is not None and (item <= low if name in EXCLUSIVE else item < low)
            bad = below or (high is not None and item > high)
            if bad or item != item:  # NaN is never in range
                flag = "--" + name.replace("_", "-")
                opening = "(" if name in EXCLUSIVE else "["
                if low is not None and high is not None:
                    allowed = f"in {opening}{low:g}, {high:g}]"
                elif low is not None:
                    allowed = f"{'>' if name in EXCLUSIVE else '>='} {low:g}"
                else:
                    allowed = f"<= {high:g}"
                raise ValueError(f"argument {flag}: must be {allowed}; got {value!r}")


def build_parser(
    env: str = DEFAULT_ENV, agent: str = DEFAULT_AGENT, variant: str = ""
) -> argparse.ArgumentParser:
    """The command line, its defaults (and help) from the config of ``env``/``agent``."""
    run, dqn = get_config(env, agent, variant)  # type: ignore[arg-type]
    bare_run, _ = get_config(DEFAULT_ENV, "dmsoa")
    parser = argparse.ArgumentParser(
        prog="python -m baselines.train",
        description=__doc__.splitlines()[0].replace("``", "")
        + "\n\n"
        + textwrap.fill(
            "The defaults come from the paper's config of the "
            "chosen --env and --agent (baselines/configs/<env>_<agent>.py, or a --config "
            "variant); every field of it is a flag below. A bare run (no flags) trains "
            f"{DEFAULT_AGENT.upper()} on {DEFAULT_ENV} for {bare_run.total_env_steps:,} env "
            "steps (the paper's budget; the published CartPole runs used --total-env-steps "
            "200000) and writes runs/<env>/<agent>/seed<N>/. Flags shown with the defaults "
            f"of {env} {agent}{' ' + variant if variant else ''}: pass --env/--agent/--config "
            "with --help to see another config's.",
            width=88,
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
        allow_abbrev=False,
    )
    parser.add_argument(
        "--env", default=env, metavar="ID", help=f"an ACNOMDP-* id (default: {DEFAULT_ENV})"
    )
    parser.add_argument(
        "--agent",
        default=agent,
        choices=sorted(AGENTS),
        help=f"osmboa (measure interface) or dmsoa (macro interface) (default: {DEFAULT_AGENT})",
    )
    parser.add_argument(
        "--config",
        default=variant,
        metavar="VARIANT",
        help="a named variant of the paper's config, e.g. 'lean' for Pong on CPU "
        "(baselines/configs/<env>_<agent>_<variant>.py) (default: '', the paper's)",
    )
    parser.add_argument(
        "--resume",
        nargs="?",
        const=True,
        default=False,
        metavar="CHECKPOINT",
        help="continue from <out-dir>/checkpoint.pt, or from the checkpoint file given "
        "(a compact one refills the replay first) (default: off, a fresh run)",
    )
    parser.add_argument(
        "--seeds",
        default=None,
        metavar="LIST",
        help="train several seeds at once, their networks stacked and updated together "
        "(baselines/batched.py): e.g. 0-19 or 0,3,5; one run folder per seed, "
        "<out-dir>/seed<N> (default out-dir runs/<env>/<agent>); --seed is then unused "
        "(default: off, one run of --seed)",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="start afresh in an out-dir that holds a run, deleting its logs, checkpoint "
        "and weights (default: off: such an out-dir is refused unless --resume)",
    )
    add_config_flags(parser, RunConfig, skip={"env_id", "agent"}, defaults=run, title="run")
    add_config_flags(parser, DQNConfig, skip=set(), defaults=dqn, title="learner")
    return parser


def _parse(
    argv: list[str] | None,
) -> tuple[argparse.ArgumentParser, argparse.Namespace, RunConfig, DQNConfig]:
    pre = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    pre.add_argument("--env", default=DEFAULT_ENV)
    pre.add_argument("--agent", default=DEFAULT_AGENT)
    pre.add_argument("--config", default="")
    known, _ = pre.parse_known_args(argv)
    try:
        parser = build_parser(known.env, known.agent, known.config)
    except Exception:  # an unknown id, agent or variant: the full parser reports it
        parser = build_parser()
    args = parser.parse_args(argv)
    try:
        run, dqn = get_config(args.env, args.agent, args.config)
        run_flags, dqn_flags = (
            collect_overrides(args, RunConfig),
            collect_overrides(args, DQNConfig),
        )
        run = apply_overrides(run, run_flags)
        dqn = apply_overrides(dqn, dqn_flags)
        given = [*run_flags, *dqn_flags]
        check_limits({name: getattr(run if name in run_flags else dqn, name) for name in given})
    except Exception as exc:
        parser.error(str(exc))
    if args.resume and args.overwrite:
        parser.error("--resume and --overwrite exclude each other")
    if args.seeds is not None:
        from baselines.batched import parse_seeds

        try:
            args.seeds = parse_seeds(args.seeds)
        except ValueError as exc:
            parser.error(str(exc))
        if not isinstance(args.resume, bool):
            parser.error("--seeds resumes each seed from its checkpoint.pt: pass --resume alone")
        if run.device != "cpu":
            parser.error(f"--seeds trains on the CPU (--device cpu); got --device {run.device}")
        if dqn.network != "mlp" or dqn.shared_torso:
            parser.error("--seeds stacks MLP value functions only (--network mlp, one torso each)")
    return parser, args, run, dqn


def parse_args(argv: list[str] | None = None) -> tuple[RunConfig, DQNConfig, bool | str]:
    """Parse the command line into configs (env/agent defaults, then the flags)."""
    _, args, run, dqn = _parse(argv)
    return run, dqn, args.resume


def existing_run(out_dir: Path) -> list[str]:
    """The files of a run already in ``out_dir`` (:data:`RUN_FILES`), if any."""
    return [name for name in RUN_FILES if (out_dir / name).exists()]


def main(argv: list[str] | None = None) -> None:
    """CLI entry point. An out-dir that holds a run is refused unless ``--resume``
    continues it or ``--overwrite`` replaces it (its files are deleted first)."""
    parser, args, run, dqn = _parse(argv)
    if args.seeds is not None:
        root = Path(run.out_dir) if run.out_dir else default_out_dir(run).parent
        out_dirs = [root / f"seed{s}" for s in args.seeds]
    else:
        out_dirs = [Path(run.out_dir) if run.out_dir else default_out_dir(run)]
    for out_dir in out_dirs:
        found = existing_run(out_dir)
        if found and not args.resume and not args.overwrite:
            parser.error(
                f"{out_dir} holds a run ({', '.join(found)}): pass --resume to continue it, "
                "--overwrite to start afresh (deleting it), or another --out-dir"
            )
        if args.overwrite:
            for name in found:
                (out_dir / name).unlink()
    if args.seeds is not None:
        from baselines.batched import BatchedTrainer

        batched = BatchedTrainer(dataclasses.replace(run, out_dir=str(root)), dqn, args.seeds)
        summaries = batched.train(resume=bool(args.resume))
        json.dump({f"seed{s['run']['seed']}": s["eval"] for s in summaries}, sys.stdout, indent=1)
        print()
        return
    summary = Trainer(run, dqn).train(resume=args.resume)
    json.dump(
        {k: summary[k] for k in ("env_steps", "decisions", "episodes", "eval")},
        sys.stdout,
        indent=1,
    )
    print()


if __name__ == "__main__":
    main()
