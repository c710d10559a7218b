"""The solver's form of a sensor list: prices per choice, likelihoods, observation kernels.

With sensors (:mod:`acnomdp_envs.rules.sensors`) a step's choice is ``0`` (no reading)
or ``c`` in ``1..m`` (a reading by sensor ``c``). For the tabular solver the base env's
observation is its state, a ``Discrete(|S|)`` observation, so a sensor's noise is
``Exact`` or a ``Confusion`` matrix ``M[true, read]`` over the states. What a choice
does to the agent's belief:

* an **exact** reading collapses the belief to the state it read;
* no reading, or a **noisy** reading, keeps a belief: the prior propagated through the
  controls' table, times the confusion column of the reading (Bayes), split further
  by the reward the step paid when the agent sees it (``reward_mode="reveal"``, or a
  reading by a sensor that ``reveals_reward``).

:func:`sensor_tables` turns ``cfg.sensors`` into per-choice arrays and
:func:`observation_branches` into one *branch* per (choice, reading, reward class):
the unnormalised transition table of a non-exact step that shows that observation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

from acnomdp_envs.rules.sensors import Confusion, Exact, Sensor, SensorSuite
from acnomdp_envs.tabular.config import SolverConfig
from acnomdp_envs.tabular.mdp import TabularMDP


@dataclass(frozen=True)
class SensorTables:
    """Per choice ``0..m`` (``0``: no reading), what the solver needs of the sensors.

    Attributes:
        names: Per sensor (choice ``c`` is ``names[c - 1]``).
        prices: Per sensor.
        intrinsic: ``(m + 1,)``: the intrinsic reward of an env step by its choice (the
            payment rule's :attr:`~acnomdp_envs.rules.payment.PaymentRule.choice_intrinsic`).
        reveals: ``(m + 1,)``: whether the step counts as measured for the reward mode.
        exact: ``(m + 1,)``: whether the choice reads the state exactly (``False`` for 0).
        likelihood: Per choice, ``M[true, read]`` (``None`` for choice 0 and exact ones).

    Example:
        >>> from acnomdp_envs.rules.sensors import Confusion, Sensor
        >>> from acnomdp_envs.tabular.mdp import TabularMDP
        >>> mdp = TabularMDP.from_transitions([[[(1.0, 1, 0.0, False)]]] * 2, [1.0, 0.0])
        >>> blur = Sensor("blur", 0.01, Confusion(((0.8, 0.2), (0.3, 0.7))))
        >>> cfg = SolverConfig(0.05, "penalty", time_limit=3, sensors=(Sensor("eye", 0.05), blur))
        >>> st = sensor_tables(mdp, cfg)
        >>> st.intrinsic.tolist(), st.exact.tolist(), st.m
        ([0.0, -0.05, -0.01], [False, True, False], 2)
    """

    names: tuple[str, ...]
    prices: tuple[float, ...]
    intrinsic: np.ndarray
    reveals: np.ndarray
    exact: np.ndarray
    likelihood: tuple[np.ndarray | None, ...]

    @property
    def m(self) -> int:
        """The number of sensors."""
        return len(self.names)

    @property
    def exact_choices(self) -> list[int]:
        """The choices that read the state exactly."""
        return [int(c) for c in np.flatnonzero(self.exact)]

    @property
    def blind_choices(self) -> list[int]:
        """The choices that keep a belief: 0 and the noisy sensors."""
        return [int(c) for c in np.flatnonzero(~self.exact)]


def sensor_tables(mdp: TabularMDP, cfg: SolverConfig) -> SensorTables:
    """``cfg.sensors`` checked against the tables (one exact sensor priced ``cost`` when
    ``None``); ``ValueError`` naming the sensor for a noise the states cannot carry."""
    sensors = cfg.sensors if cfg.sensors is not None else (Sensor("measure", cfg.cost),)
    for sensor in sensors:
        if not isinstance(sensor.noise, (Exact, Confusion)):
            raise ValueError(
                f"sensor {sensor.name!r}: the tabular solver reads the state, a "
                f"Discrete({mdp.n_states}) observation: its noise must be Exact() or a "
                f"Confusion matrix over the states; got {sensor.noise!r}"
            )
    suite = SensorSuite(sensors, spaces.Discrete(mdp.n_states))
    rule = cfg.payment
    exact = [False]
    likelihood: list[np.ndarray | None] = [None]
    for sensor in suite.sensors:
        is_exact = isinstance(sensor.noise, Exact)  # (an identity Confusion stays noisy)
        exact.append(is_exact)
        likelihood.append(None if is_exact else sensor.noise.likelihood(mdp.n_states))
    tables = SensorTables(
        names=suite.names,
        prices=suite.prices,
        intrinsic=np.array(rule.choice_intrinsic, np.float64),
        reveals=np.array(rule.choice_reveals, np.bool_),
        exact=np.array(exact, np.bool_),
        likelihood=tuple(likelihood),
    )
    _check_supported(cfg, tables)
    return tables


def _check_supported(cfg: SolverConfig, st: SensorTables) -> None:
    """Refuse, naming the sensor, what the exact solver does not model."""
    mode = cfg.unmeasured_rule
    if mode.reveals and mode.holds:
        raise ValueError(
            f"reward_mode={cfg.reward_mode!r} both pays and holds part of an unmeasured "
            f"step's reward; the exact solver supports modes that do one or the other"
        )
    if not mode.holds:
        return
    for c in range(1, st.m + 1):
        name = st.names[c - 1]
        if st.exact[c] and not st.reveals[c]:
            raise ValueError(
                f"sensor {name!r}: with reward_mode={cfg.reward_mode!r} the exact solver "
                f"needs an exact sensor to reveal the reward (reveals_reward=True): an "
                f"exact reading that keeps the held reward would start a new belief with "
                f"a held amount, which the tree does not carry"
            )
        if not st.exact[c] and st.reveals[c]:
            raise ValueError(
                f"sensor {name!r}: with reward_mode={cfg.reward_mode!r} the exact solver "
                f"needs a noisy sensor to keep the reward held (reveals_reward=False): the "
                f"amount a noisy reading pays (r_ext + held) would tell the agent about "
                f"the path, which the belief would have to track jointly with the held sum"
            )


@dataclass(frozen=True)
class Branch:
    """One observation of a non-exact step: choice ``choice`` read ``reading`` (``-1``:
    no reading) and, when the agent sees it, the step paid ``reward`` (``nan``: unseen).

    ``table[a, s, s']`` is the probability of the non-ending ``s -> s'`` under ``a``
    *and* this observation; ``rpos`` / ``rneg`` the same times the positive / negative
    part of the reward (used with a reward mode that holds it).
    """

    choice: int
    reading: int
    reward: float
    table: np.ndarray
    rpos: np.ndarray
    rneg: np.ndarray


def observation_branches(mdp: TabularMDP, cfg: SolverConfig, st: SensorTables) -> list[Branch]:
    """Every branch of every non-exact choice, grouped by choice (0 first).

    Example:
        >>> from acnomdp_envs.rules.sensors import Confusion, Sensor
        >>> from acnomdp_envs.tabular.mdp import TabularMDP
        >>> mdp = TabularMDP.from_transitions([[[(1.0, 1, 0.0, False)]]] * 2, [1.0, 0.0])
        >>> blur = Sensor("blur", 0.01, Confusion(((0.8, 0.2), (0.3, 0.7))))
        >>> cfg = SolverConfig(0.0, time_limit=3, sensors=(Sensor("eye", 0.05), blur))
        >>> [(b.choice, b.reading) for b in observation_branches(mdp, cfg, sensor_tables(mdp, cfg))]
        [(0, -1), (2, 0), (2, 1)]
    """
    mode = cfg.unmeasured_rule
    tab = mdp.reward_tables()
    alive = mdp.alive
    values, by_reward = mdp.alive_by_reward()
    share = mode.held_share
    out: list[Branch] = []
    for c in st.blind_choices:
        seen = mode.reveals or bool(st.reveals[c])
        if seen and len(values):
            kernels = [(float(v), by_reward[i]) for i, v in enumerate(values)]
        else:
            kernels = [(float("nan"), alive)]
        matrix = st.likelihood[c]
        readings = [-1] if matrix is None else [int(o) for o in np.flatnonzero(matrix.any(axis=0))]
        for o in readings:
            col = np.ones(mdp.n_states) if matrix is None else matrix[:, o]
            for value, kernel in kernels:
                out.append(
                    Branch(
                        choice=c,
                        reading=o,
                        reward=value,
                        table=kernel * col,
                        rpos=share * tab["rpos_alive"] * col,
                        rneg=share * tab["rneg_alive"] * col,
                    )
                )
    return out
