"""Brute-force optima of tiny AC-NOMDPs, written independently of the solver.

Nothing here shares code with :mod:`acnomdp_envs.tabular`: the payments are the table
of :mod:`acnomdp_envs.rules.payment` applied to single sampled paths, and the agent's
information is the literal observation history (what it measured, the reward paid,
whether the episode ended). :func:`measure_optimum` is the expectimax over observation
histories (the best deterministic history-dependent policy: the max over policies
decomposes over histories); :func:`enumerate_measure_policies` lists the value of
*every* deterministic policy, for the smallest cases, to confirm that decomposition.
"""

from __future__ import annotations

import itertools
from collections import defaultdict
from typing import Any

import numpy as np

Outcome = tuple[float, int, float, bool]
Table = dict[int, dict[int, list[Outcome]]]
# A particle: (probability, true state, reward held for the next measured step).
Particle = tuple[float, int, float]


def random_mdp(rng: np.random.Generator, n_states: int, n_actions: int, style: str) -> Table:
    """A random table; ``style="state"``: some states are terminal (every transition
    into them ends the episode); ``"transition"``: each outcome ends it by a coin."""
    terminal = set(rng.choice(n_states, size=1).tolist()) if style == "state" else set()
    P: Table = {}
    for s in range(n_states):
        P[s] = {}
        for a in range(n_actions):
            k = int(rng.integers(1, 3))
            probs = rng.dirichlet(np.ones(k))
            outcomes = []
            for p in probs:
                s2 = int(rng.integers(n_states))
                r = float(rng.choice([-1.0, 0.0, 0.5, 2.0]))
                end = s2 in terminal if style == "state" else bool(rng.random() < 0.25)
                outcomes.append((float(p), s2, r, end))
            P[s][a] = outcomes
    return P


def _pay(
    cfg: dict[str, Any], r: float, held: float, measured: bool, done: bool
) -> tuple[float, float]:
    """The accounting table for one env step: ``(paid, held afterwards)``."""
    bonus = cfg["cost"] if cfg["cost_model"] == "bonus" else 0.0
    penalty = cfg["cost"] if cfg["cost_model"] == "penalty" else 0.0
    if measured:
        return r + held - penalty, 0.0
    if done:
        return bonus + r + held, 0.0
    if cfg["reward_mode"] == "withhold":
        return bonus, held
    if cfg["reward_mode"] == "defer":
        return bonus, held + r
    return bonus + r, held


def _step_groups(
    P: Table, cfg: dict[str, Any], particles: list[Particle], t: int, a: int, measured: bool
) -> tuple[float, dict[Any, list[Particle]]]:
    """Expected payment of one (control, measure) step and the particles per observation."""
    T, total = cfg["time_limit"], 0.0
    groups: dict[Any, list[Particle]] = defaultdict(list)
    for p, s, held in particles:
        for pr, s2, r, term in P[s][a]:
            done = term or t + 1 >= T
            paid, held2 = _pay(cfg, r, held, measured, done)
            total += p * pr * paid
            if not done:  # the agent sees the observation and the reward paid
                obs = ("measured", s2, round(paid, 9)) if measured else ("blind", round(paid, 9))
                groups[obs].append((p * pr, s2, held2))
    return total, groups


def measure_optimum(
    P: Table, initial: list[float], cfg: dict[str, Any], horizon: int | None
) -> float:
    """The optimum over deterministic observation-history policies, measure interface,
    at most ``horizon`` consecutive unmeasured steps (``None``: uncapped)."""
    A, g = len(P[0]), cfg["discount"]

    def value(particles: list[Particle], t: int, blind: int) -> float:
        if t >= cfg["time_limit"]:
            return 0.0
        best = -np.inf
        for a, m in itertools.product(range(A), (False, True)):
            if not m and horizon is not None and blind >= horizon:
                continue
            total, groups = _step_groups(P, cfg, particles, t, a, m)
            for parts in groups.values():
                total += g * value(parts, t + 1, 0 if m else blind + 1)
            best = max(best, total)
        return float(best)

    return sum(p * value([(1.0, s, 0.0)], 0, 0) for s, p in enumerate(initial) if p > 0)


def enumerate_measure_policies(
    P: Table, initial: list[float], cfg: dict[str, Any], horizon: int | None
) -> list[float]:
    """The value of every deterministic observation-history policy (tiny cases only)."""
    A, g = len(P[0]), cfg["discount"]

    def values(particles: list[Particle], t: int, blind: int) -> list[float]:
        if t >= cfg["time_limit"]:
            return [0.0]
        out: list[float] = []
        for a, m in itertools.product(range(A), (False, True)):
            if not m and horizon is not None and blind >= horizon:
                continue
            total, groups = _step_groups(P, cfg, particles, t, a, m)
            subs = [values(parts, t + 1, 0 if m else blind + 1) for parts in groups.values()]
            for combo in itertools.product(*subs):  # one sub-policy per observation
                out.append(total + g * sum(combo))
        return out

    per_state = [values([(1.0, s, 0.0)], 0, 0) for s, p in enumerate(initial) if p > 0]
    weights = [p for p in initial if p > 0]
    return [
        sum(w * v for w, v in zip(weights, c, strict=True)) for c in itertools.product(*per_state)
    ]


def macro_optimum(P: Table, initial: list[float], cfg: dict[str, Any]) -> float:
    """The macro interface's optimum by enumerating every k-step path (K = max_repeat)."""
    A, g, K, T = len(P[0]), cfg["discount"], cfg["max_repeat"], cfg["time_limit"]
    cache: dict[tuple[int, int], float] = {}

    def value(s: int, t: int) -> float:
        if t >= T:
            return 0.0
        if (s, t) in cache:
            return cache[(s, t)]
        best = -np.inf
        for a, k in itertools.product(range(A), range(1, K + 1)):
            best = max(best, run(s, t, a, k, 0, 1.0, 0.0))
        cache[(s, t)] = float(best)
        return float(best)

    def run(s: int, t: int, a: int, k: int, i: int, disc: float, held: float) -> float:
        """Expected payments of steps i.. of the macro step, from state s at time t."""
        total = 0.0
        for pr, s2, r, term in P[s][a]:
            done = term or t + 1 >= T
            last = i == k - 1
            paid, held2 = _pay(cfg, r, held, done or last, done)
            val = disc * paid
            if not done:
                if last:
                    val += disc * g * value(s2, t + 1)
                else:
                    val += run(s2, t + 1, a, k, i + 1, disc * g, held2)
            total += pr * val
        return total

    return sum(p * value(s, 0) for s, p in enumerate(initial) if p > 0)


# ------------------------------------------------------------------ with sensors
# A sensor here is a plain dict: ``price``, ``matrix`` (``None``: exact; else rows
# ``P(read | true state)``) and ``reveals`` (whether its reading counts as measured for
# the reward mode). Choice 0 reads nothing, choice c reads with ``sensors[c - 1]``.
SensorSpec = dict[str, Any]


def _pay_choice(
    cfg: dict[str, Any], sensors: list[SensorSpec], r: float, held: float, c: int, done: bool
) -> tuple[float, float]:
    """The payment table with sensors for one env step: ``(paid, held afterwards)``.

    Penalty: a reading by s pays ``-price_s``, none 0; bonus: ``P - price_s`` and ``P``
    (``P`` the dearest price). The extrinsic part is the sensor-free table, the step
    counting as measured iff the chosen sensor reveals the reward."""
    top = max(s["price"] for s in sensors)
    if cfg["cost_model"] == "bonus":
        intrinsic = top - sensors[c - 1]["price"] if c else top
    else:
        intrinsic = -sensors[c - 1]["price"] if c else 0.0
    if (c and sensors[c - 1]["reveals"]) or done:
        return intrinsic + r + held, 0.0
    if cfg["reward_mode"] == "withhold":
        return intrinsic, held
    if cfg["reward_mode"] == "defer":
        return intrinsic, held + r
    return intrinsic + r, held


def _readings(sensors: list[SensorSpec], c: int, s2: int) -> list[tuple[float, Any]]:
    """What choice ``c`` shows in state ``s2``: ``(probability, reading)`` pairs."""
    if c == 0:
        return [(1.0, None)]
    matrix = sensors[c - 1]["matrix"]
    if matrix is None:
        return [(1.0, s2)]
    return [(float(q), o) for o, q in enumerate(matrix[s2]) if q > 0]


def _exact(sensors: list[SensorSpec], c: int) -> bool:
    return c > 0 and sensors[c - 1]["matrix"] is None


def sensor_measure_optimum(
    P: Table,
    initial: list[float],
    cfg: dict[str, Any],
    sensors: list[SensorSpec],
    horizon: int | None,
) -> float:
    """Expectimax over observation histories (reading, reward paid), measure interface
    with sensors, at most ``horizon`` consecutive non-exact steps (``None``: uncapped);
    a noisy reading that leaves one possible state counts as exact (:func:`_certain`)."""
    A, g, T = len(P[0]), cfg["discount"], cfg["time_limit"]

    def value(particles: list[Particle], t: int, blind: int) -> float:
        if t >= T:
            return 0.0
        best = -np.inf
        for a, c in itertools.product(range(A), range(len(sensors) + 1)):
            exact = _exact(sensors, c)
            if not exact and horizon is not None and blind >= horizon:
                continue
            total = 0.0
            groups: dict[Any, list[Particle]] = defaultdict(list)
            for p, s, held in particles:
                for pr, s2, r, term in P[s][a]:
                    done = term or t + 1 >= T
                    paid, held2 = _pay_choice(cfg, sensors, r, held, c, done)
                    total += p * pr * paid
                    if done:
                        continue
                    for q, o in _readings(sensors, c, s2):
                        groups[(o, round(paid, 9))].append((p * pr * q, s2, held2))
            for parts in groups.values():
                known = exact or (c > 0 and _certain(cfg, parts))
                total += g * value(parts, t + 1, 0 if known else blind + 1)
            best = max(best, total)
        return float(best)

    return sum(p * value([(1.0, s, 0.0)], 0, 0) for s, p in enumerate(initial) if p > 0)


def _certain(cfg: dict[str, Any], parts: list[Particle]) -> bool:
    """A noisy reading that left one possible state counts as exact for the cap (not
    with ``defer``: the held amount still differs between paths)."""
    return cfg["reward_mode"] != "defer" and len({s for _, s, _ in parts}) == 1


def sensor_macro_optimum(
    P: Table,
    initial: list[float],
    cfg: dict[str, Any],
    sensors: list[SensorSpec],
    horizon: int | None,
) -> float:
    """Expectimax over observation histories, macro interface with sensors: decisions
    ``(a, k, c)``, steps ``1..k-1`` read nothing, the k-th (or the ending one) is read by
    ``c``; at most ``horizon`` consecutive decisions read by a noisy sensor."""
    A, g, K, T = len(P[0]), cfg["discount"], cfg["max_repeat"], cfg["time_limit"]

    def steps(
        particles: list[Particle], t: int, a: int, k: int, c: int, i: int
    ) -> tuple[float, list[list[Particle]]]:
        """Payments (discounted to the decision) of steps ``i..`` and the particles per
        observation sequence at the decision's end."""
        total, last = 0.0, i == k - 1
        groups: dict[Any, list[Particle]] = defaultdict(list)
        for p, s, held in particles:
            for pr, s2, r, term in P[s][a]:
                done = term or t + i + 1 >= T
                paid, held2 = _pay_choice(cfg, sensors, r, held, c if last or done else 0, done)
                total += g**i * p * pr * paid
                if done:
                    continue
                for q, o in _readings(sensors, c, s2) if last else [(1.0, None)]:
                    groups[(o, round(paid, 9))].append((p * pr * q, s2, held2))
        if last:
            return total, list(groups.values())
        ends: list[list[Particle]] = []
        for parts in groups.values():
            sub, sub_ends = steps(parts, t, a, k, c, i + 1)
            total += sub
            ends.extend(sub_ends)
        return total, ends

    def value(particles: list[Particle], t: int, noisy: int) -> float:
        if t >= T:
            return 0.0
        best = -np.inf
        for a, k, c in itertools.product(range(A), range(1, K + 1), range(1, len(sensors) + 1)):
            exact = _exact(sensors, c)
            if not exact and horizon is not None and noisy >= horizon:
                continue
            total, ends = steps(particles, t, a, k, c, 0)
            for parts in ends:
                total += g**k * value(parts, t + k, 0 if exact else noisy + 1)
            best = max(best, total)
        return float(best)

    return sum(p * value([(1.0, s, 0.0)], 0, 0) for s, p in enumerate(initial) if p > 0)
