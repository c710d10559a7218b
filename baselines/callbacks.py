"""The training loop's hooks: logs, progress, validation and checkpoints as callbacks.

:meth:`baselines.train.Trainer.train` only collects experience and learns; what
happens around that -- writing ``episodes.jsonl`` and ``train.jsonl``, the progress
bar, greedy validation, checkpoints, a simulated kill -- is a :class:`Callback` (as in
Stable-Baselines3's ``BaseCallback``). The trainer calls, in the order of its list:

* :meth:`~Callback.on_start` once, after a resume, before the first decision;
* :meth:`~Callback.keep_going` before every decision (``False`` stops the run there,
  as a kill would: no final save, no evaluation);
* :meth:`~Callback.on_step` after every decision and the updates it triggered;
* :meth:`~Callback.on_episode` after every finished episode, with its log row;
* :meth:`~Callback.on_end` once, when the loop ends (budget spent or stopped).

The hooks read the trainer's counters (``env_steps``, ``decisions``, ``episodes``,
``epsilon``...) and draw from no training RNG, so the list changes what is written,
never what is learned.

Example:
    >>> class CountEpisodes(Callback):
    ...     def __init__(self) -> None:
    ...         self.n = 0
    ...     def on_episode(self, trainer: Any, row: dict[str, Any]) -> None:
    ...         self.n += 1
    >>> counter = CountEpisodes()
    >>> counter.on_episode(None, {"episode": 0})
    >>> counter.n, counter.keep_going(None)
    (1, True)
"""

from __future__ import annotations

import json
from collections import deque
from typing import IO, TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from baselines.train import Trainer

__all__ = [
    "Callback",
    "CheckpointEvery",
    "EpisodeLog",
    "ProgressBar",
    "StopAt",
    "TrainLog",
    "ValidateEvery",
]


class Callback:
    """A hook into :meth:`~baselines.train.Trainer.train`; every method does nothing."""

    def on_start(self, trainer: Trainer) -> None:
        """Before the first decision (after a resume has restored the counters)."""

    def keep_going(self, trainer: Trainer) -> bool:
        """Asked before every decision; ``False`` stops the run at once."""
        return True

    def on_step(self, trainer: Trainer, losses: list[float]) -> None:
        """After a decision; ``losses``: the TD losses of the updates it triggered."""

    def on_episode(self, trainer: Trainer, row: dict[str, Any]) -> None:
        """After a finished episode (``row``: its ``episodes.jsonl`` line)."""

    def on_end(self, trainer: Trainer) -> None:
        """When the loop ends: the budget is spent or a callback stopped it."""


class StopAt(Callback):
    """Stop before the first decision at or past ``env_steps`` (simulates a kill).

    Example:
        >>> from types import SimpleNamespace
        >>> StopAt(500).keep_going(SimpleNamespace(env_steps=499))
        True
    """

    def __init__(self, env_steps: int) -> None:
        self.env_steps = env_steps

    def keep_going(self, trainer: Trainer) -> bool:
        return bool(trainer.env_steps < self.env_steps)


class _JsonLines(Callback):
    """A line-per-record log in the trainer's output folder, open while training."""

    name = ""

    def __init__(self) -> None:
        self.file: IO[str] | None = None

    def on_start(self, trainer: Trainer) -> None:
        self.file = (trainer.out / self.name).open("a")

    def write(self, line: str) -> None:
        assert self.file is not None
        self.file.write(line + "\n")
        self.file.flush()

    def on_end(self, trainer: Trainer) -> None:
        if self.file is not None:
            self.file.close()
            self.file = None


class EpisodeLog(_JsonLines):
    """``episodes.jsonl``: one line per finished training episode."""

    name = "episodes.jsonl"

    def on_episode(self, trainer: Trainer, row: dict[str, Any]) -> None:
        self.write(json.dumps(row, separators=(",", ":")))


class TrainLog(_JsonLines):
    """``train.jsonl``: every ``interval`` env steps, updates, mean loss, epsilon, speed.

    The mean loss is over the updates since the previous line (since the start of this
    process after a resume).
    """

    name = "train.jsonl"

    def __init__(self, interval: int) -> None:
        super().__init__()
        self.interval = interval
        self.next_log = interval
        self.losses: list[float] = []

    def on_start(self, trainer: Trainer) -> None:
        super().on_start(trainer)
        self.next_log = (trainer.env_steps // self.interval + 1) * self.interval
        self.losses = []

    def on_step(self, trainer: Trainer, losses: list[float]) -> None:
        self.losses += losses
        if trainer.env_steps < self.next_log:
            return
        self.next_log += self.interval
        entry = {
            "env_steps": trainer.env_steps,
            "decisions": trainer.decisions,
            "updates": next(iter(trainer.agent.values.values())).updates,
            "loss": float(np.mean(self.losses)) if self.losses else None,
            "epsilon": round(trainer.epsilon, 4),
            "env_steps_per_s": round(trainer.env_steps / max(trainer.elapsed(), 1e-9), 1),
        }
        self.write(json.dumps(entry))
        self.losses = []


class ProgressBar(Callback):
    """A tqdm bar over the env steps, with the last 20 episodes' means."""

    def __init__(self) -> None:
        self.bar: Any = None
        self.recent: deque[dict[str, Any]] = deque(maxlen=20)
        self.shown = 0

    def on_start(self, trainer: Trainer) -> None:
        from tqdm import tqdm

        run = trainer.run
        self.shown = trainer.env_steps
        self.bar = tqdm(
            total=run.total_env_steps,
            initial=trainer.env_steps,
            unit="step",
            desc=f"{run.agent} {run.env_id} s{run.seed}",
            mininterval=1.0,
            dynamic_ncols=True,
        )

    def on_episode(self, trainer: Trainer, row: dict[str, Any]) -> None:
        from baselines.train import episode_stats

        self.recent.append(row)
        self.bar.update(trainer.env_steps - self.shown)
        self.shown = trainer.env_steps
        stats = episode_stats(list(self.recent))
        self.bar.set_postfix(
            ep=trainer.episodes,
            R=f"{stats['mean_costed_return']:.1f}",
            len=f"{stats['mean_length']:.0f}",
            unmeas_per_meas=f"{stats['unmeasured_per_measured']:.2f}",
            eps=f"{trainer.epsilon:.2f}",
            refresh=False,
        )

    def on_end(self, trainer: Trainer) -> None:
        if self.bar is not None:
            # the steps of an episode the budget cut short are never logged: count them
            # here, so a finished run's bar reaches its total
            self.bar.update(trainer.env_steps - self.shown)
            self.shown = trainer.env_steps
            self.bar.close()
            self.bar = None


class ValidateEvery(Callback):
    """Greedy validation (:meth:`~baselines.train.Trainer.validate`) at the first
    episode end ``interval`` env steps after the last one; the schedule
    (``trainer.next_validation``) is checkpointed with the trainer."""

    def __init__(self, interval: int) -> None:
        self.interval = interval

    def on_episode(self, trainer: Trainer, row: dict[str, Any]) -> None:
        if trainer.env_steps >= trainer.next_validation:
            trainer.next_validation = trainer.env_steps + self.interval
            trainer.validate()


class CheckpointEvery(Callback):
    """``checkpoint.pt`` at the first episode end ``interval`` env steps after the last
    (``trainer.next_checkpoint``, checkpointed too)."""

    def __init__(self, interval: int) -> None:
        self.interval = interval

    def on_episode(self, trainer: Trainer, row: dict[str, Any]) -> None:
        if trainer.env_steps >= trainer.next_checkpoint:
            trainer.next_checkpoint = trainer.env_steps + self.interval
            trainer.save_checkpoint()
