"""Aggregate statistics with stratified bootstrap confidence intervals (vectorised numpy).

Follows Agarwal et al. (2021, "Deep RL at the Edge of the Statistical Precipice",
the rliable library): scores are an array ``(runs, tasks)`` per agent; a stratified
bootstrap resamples runs with replacement *within each task*; intervals are percentile
intervals. Everything is one batched numpy computation: no Python loop over
replicates.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

Aggregate = Callable[[np.ndarray], np.ndarray]


def mean_of(samples: np.ndarray) -> np.ndarray:
    """Mean over the last axis (the runs x tasks of one replicate)."""
    out: np.ndarray = samples.mean(axis=-1)
    return out


def iqm_of_sorted(samples: np.ndarray) -> np.ndarray:
    """Interquartile mean over the last axis of samples *sorted* along it."""
    n = samples.shape[-1]
    low = int(0.25 * n)
    out: np.ndarray = samples[..., low : n - low].mean(axis=-1)
    return out


def iqm_of(samples: np.ndarray) -> np.ndarray:
    """Interquartile mean over the last axis, as ``scipy.stats.trim_mean(x, 0.25)``.

    Example:
        >>> float(iqm_of(np.array([7.0, 0, 1, 2, 3, 4, 5, 6])))
        3.5
    """
    return iqm_of_sorted(np.sort(samples, axis=-1))


#: The default aggregates. The bootstrap hands every aggregate its replicates sorted
#: along the last axis (one in-place sort serves all of them), hence ``iqm_of_sorted``.
AGGREGATES: dict[str, Aggregate] = {"mean": mean_of, "iqm": iqm_of_sorted}


@dataclass(frozen=True)
class Interval:
    """A point estimate with its 95% (or other) confidence interval."""

    estimate: float
    low: float
    high: float

    def __str__(self) -> str:
        return f"{self.estimate:.2f} [{self.low:.2f}, {self.high:.2f}]"


def _resample_indices(rng: np.random.Generator, runs: int, tasks: int, reps: int) -> np.ndarray:
    """Flat indices into ``(runs, tasks)`` of a stratified bootstrap, ``(reps, runs*tasks)``.

    Runs are resampled with replacement within each task.
    """
    run_idx = rng.integers(0, runs, size=(reps, runs, tasks), dtype=np.int32)
    flat = run_idx * np.int32(tasks) + np.arange(tasks, dtype=np.int32)
    indices: np.ndarray = flat.reshape(reps, runs * tasks)
    return indices


def stratified_bootstrap(
    scores: np.ndarray,
    aggregates: dict[str, Aggregate] | None = None,
    reps: int = 50_000,
    confidence: float = 0.95,
    seed: int = 0,
    chunk: int = 10_000,
) -> dict[str, list[Interval]] | dict[str, Interval]:
    """Point estimates and percentile CIs of each aggregate of ``scores``.

    Args:
        scores: ``(runs, tasks)`` for one metric, or ``(runs, tasks, metrics)`` for
            several metrics of the same runs (then every value is a list, one interval
            per metric). All metrics and aggregates share one set of resampled indices:
            they are paired statistics of the same runs.
        aggregates: name -> function reducing the last axis (the runs x tasks of a
            replicate, given sorted along that axis); default mean and IQM.
        reps: Bootstrap replicates (processed in chunks of ``chunk`` to bound memory).
        confidence: Coverage of the percentile interval.
        seed: Seed of the resampling RNG.

    Example:
        >>> scores = np.array([[1.0, 10.0], [2.0, 20.0], [3.0, 30.0]])
        >>> ci = stratified_bootstrap(scores, reps=2000)["mean"]
        >>> ci.estimate, ci.low <= ci.estimate <= ci.high
        (11.0, True)
    """
    scores = np.asarray(scores, dtype=np.float64)
    single = scores.ndim == 2
    if single:
        scores = scores[:, :, None]
    if scores.ndim != 3 or scores.shape[0] < 1 or scores.shape[1] < 1:
        raise ValueError(f"scores must have shape (runs, tasks[, metrics]); got {scores.shape}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1); got {confidence!r}")
    if reps < 1:
        raise ValueError(f"reps must be >= 1; got {reps!r}")
    aggregates = aggregates or AGGREGATES
    runs, tasks, metrics = scores.shape
    # (metrics, runs*tasks), C-contiguous: every gather and reduction runs on the last axis.
    flat_scores = np.ascontiguousarray(scores.reshape(runs * tasks, metrics).T)
    rng = np.random.default_rng(seed)
    draws: dict[str, list[np.ndarray]] = {name: [] for name in aggregates}
    for start in range(0, reps, chunk):
        idx = _resample_indices(rng, runs, tasks, min(chunk, reps - start))
        samples = flat_scores[:, idx]  # (metrics, n, runs*tasks)
        samples.sort(axis=-1)
        for name, agg in aggregates.items():
            draws[name].append(agg(samples))  # (metrics, n)
    alpha = (1 - confidence) / 2
    out: dict[str, list[Interval]] = {}
    for name, agg in aggregates.items():
        values = np.concatenate(draws[name], axis=1)  # (metrics, reps)
        lows, highs = np.quantile(values, [alpha, 1 - alpha], axis=1)
        points = agg(np.sort(flat_scores, axis=-1))
        out[name] = [
            Interval(float(p), float(lo), float(hi))
            for p, lo, hi in zip(points, lows, highs, strict=True)
        ]
    if single:
        return {name: intervals[0] for name, intervals in out.items()}
    return out


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """P(X > Y) averaged over tasks (ties count 1/2): the Mann-Whitney U statistic.

    Args:
        x: Scores of agent X, shape ``(runs_x, tasks)``.
        y: Scores of agent Y, shape ``(runs_y, tasks)``.

    Example:
        >>> probability_of_improvement(np.array([[2.0], [3.0]]), np.array([[1.0], [2.0]]))
        0.875
    """
    x = np.asarray(x, np.float64).reshape(len(x), -1)
    y = np.asarray(y, np.float64).reshape(len(y), -1)
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"x and y need the same tasks; got {x.shape} and {y.shape}")
    greater = (x[:, None, :] > y[None, :, :]).mean(axis=(0, 1))
    ties = (x[:, None, :] == y[None, :, :]).mean(axis=(0, 1))
    return float((greater + 0.5 * ties).mean())


def probability_of_improvement_ci(
    x: np.ndarray, y: np.ndarray, reps: int = 2_000, confidence: float = 0.95, seed: int = 0
) -> Interval:
    """P(X > Y) with a stratified bootstrap CI (X and Y resampled independently)."""
    x = np.asarray(x, np.float64).reshape(len(x), -1)
    y = np.asarray(y, np.float64).reshape(len(y), -1)
    rng = np.random.default_rng(seed)
    xs = x.ravel()[_resample_indices(rng, *x.shape, reps)].reshape(reps, *x.shape)
    ys = y.ravel()[_resample_indices(rng, *y.shape, reps)].reshape(reps, *y.shape)
    greater = (xs[:, :, None, :] > ys[:, None, :, :]).mean(axis=(1, 2))
    ties = (xs[:, :, None, :] == ys[:, None, :, :]).mean(axis=(1, 2))
    values = (greater + 0.5 * ties).mean(axis=-1)
    alpha = (1 - confidence) / 2
    low, high = np.quantile(values, [alpha, 1 - alpha])
    return Interval(probability_of_improvement(x, y), float(low), float(high))


def performance_profile(scores: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """Fraction of all runs x tasks with a score above each threshold.

    Example:
        >>> performance_profile(np.array([[1.0], [2.0], [3.0]]), np.array([0.0, 1.5, 3.0]))
        array([1.        , 0.66666667, 0.        ])
    """
    flat = np.asarray(scores, np.float64).ravel()
    out: np.ndarray = (flat[None, :] > np.asarray(thresholds, np.float64)[:, None]).mean(axis=1)
    return out
