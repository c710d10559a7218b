"""Reference agents that need no training, for the leaderboard.

All play the measure interface (``interface = "measure"``) with any action encoding
the env offers: flat ``Discrete(2n)`` (``a = control + n * measure``), flat ``Box``
(trailing measure dimension) or ``Tuple(control, Discrete(2))``. The control is drawn
uniformly at random from the seeded agent RNG (or fixed with ``control=...``); only
the measurement rule differs.

With several sensors (the env's ``sensors=``, ``m`` of them) a measuring step reads
sensor ``sensor`` (1 by default); :class:`RandomAgent` reads one drawn uniformly. A
flat ``Discrete(n * (m + 1))`` space needs ``sensors=m`` to split control and choice;
a ``Tuple`` space tells ``m`` itself. With ``m = 1`` every agent draws and acts exactly
as before sensors existed.

* :class:`RandomAgent`: control and measure bit both random.
* :class:`AlwaysMeasure`: measures every step (the plain MDP agent).
* :class:`NeverMeasure`: never measures after the (free) reset observation.
* :class:`MeasureEveryK`: measures every ``k``-th step.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces


class _MeasureRuleAgent:
    """Base: random (or fixed) control, a measurement rule in :meth:`_measure`."""

    interface = "measure"
    action_encoding = "flat"

    def __init__(
        self,
        observation_space: spaces.Space[Any],
        action_space: spaces.Space[Any],
        control: Any = None,
        sensors: int = 1,
        sensor: int = 1,
        **kwargs: Any,
    ) -> None:
        if kwargs:
            raise ValueError(f"{type(self).__name__} got unknown arguments {sorted(kwargs)}")
        self.observation_space = observation_space
        self.action_space = action_space
        self.control = control
        self.rng = np.random.default_rng()
        self.t = 0
        if isinstance(sensors, bool) or not isinstance(sensors, int) or sensors < 1:
            raise ValueError(
                f"sensors must be the number of the env's sensors (>= 1); got {sensors!r}"
            )
        if isinstance(action_space, spaces.Tuple):
            self.action_encoding = "tuple"
            self._control_space = action_space.spaces[0]
            sensors = int(action_space.spaces[1].n) - 1  # type: ignore[attr-defined]
        elif isinstance(action_space, spaces.Discrete):
            if action_space.n % (sensors + 1):
                raise ValueError(
                    f"a flat measure action space with sensors={sensors} is "
                    f"Discrete(n * {sensors + 1}); got {action_space}"
                )
            self._control_space = spaces.Discrete(int(action_space.n) // (sensors + 1))
        elif isinstance(action_space, spaces.Box) and action_space.shape is not None:
            low, high = action_space.low[:-1], action_space.high[:-1]
            self._control_space = spaces.Box(low, high, dtype=action_space.dtype)
        else:
            raise ValueError(f"unsupported measure action space {action_space}")
        if isinstance(sensor, bool) or not isinstance(sensor, int) or not 1 <= sensor <= sensors:
            raise ValueError(f"sensor must be one of 1..{sensors}; got {sensor!r}")
        self.sensors = sensors
        self.sensor = sensor

    def reset(self, seed: int | None = None) -> None:
        """Start an episode; ``seed`` reseeds the control RNG."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
            self._control_space.seed(int(self.rng.integers(2**31)))
        self.t = 0

    def _measure(self) -> bool:
        raise NotImplementedError

    def _choice(self) -> int:
        """The measure choice: 0 (no reading) or the sensor read."""
        return self.sensor if self._measure() else 0

    def _encode(self, control: Any, choice: int) -> Any:
        space = self.action_space
        if isinstance(space, spaces.Tuple):
            return (control, choice)
        if isinstance(space, spaces.Discrete):
            return int(control) + int(self._control_space.n) * choice  # type: ignore[attr-defined]
        flat = np.append(np.asarray(control, dtype=space.dtype), choice / self.sensors)
        return flat.astype(space.dtype)

    def act(self, observation: Any) -> Any:
        """A control (random unless fixed) with this agent's measure choice."""
        measure = self._choice()
        self.t += 1
        if self.control is not None:
            control = self.control
        elif isinstance(self._control_space, spaces.Discrete):
            control = int(self.rng.integers(self._control_space.n))
        else:
            control = self._control_space.sample()
        return self._encode(control, measure)


class RandomAgent(_MeasureRuleAgent):
    """Random control and a random measure bit (probability ``p_measure``).

    Example:
        >>> import gymnasium as gym
        >>> import acnomdp_envs
        >>> env = gym.make("ACNOMDP-CartPole-v0")
        >>> agent = RandomAgent(env.observation_space, env.action_space)
        >>> agent.reset(seed=0)
        >>> all(env.action_space.contains(agent.act(None)) for _ in range(10))
        True
    """

    def __init__(self, *args: Any, p_measure: float = 0.5, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.p_measure = p_measure

    def _measure(self) -> bool:
        return bool(self.rng.random() < self.p_measure)

    def _choice(self) -> int:
        """No reading, or (probability ``p_measure``) a sensor drawn uniformly."""
        if not self._measure():
            return 0
        return 1 if self.sensors == 1 else 1 + int(self.rng.integers(self.sensors))


class AlwaysMeasure(_MeasureRuleAgent):
    """Measures every step: the plain MDP agent (with a random control).

    Example:
        >>> from gymnasium import spaces
        >>> agent = AlwaysMeasure(spaces.Box(-1, 1, (5,)), spaces.Discrete(4), control=1)
        >>> agent.reset(seed=0)
        >>> [agent.act(None) for _ in range(3)]  # control 1 + 2 * measure
        [3, 3, 3]
        >>> two = AlwaysMeasure(spaces.Box(-1, 1, (6,)), spaces.Discrete(6), 1, sensors=2, sensor=2)
        >>> two.act(None)  # control 1 + 2 * sensor 2
        5
    """

    def _measure(self) -> bool:
        return True


class NeverMeasure(_MeasureRuleAgent):
    """Never measures after the free reset observation.

    Example:
        >>> from gymnasium import spaces
        >>> agent = NeverMeasure(spaces.Box(-1, 1, (5,)), spaces.Discrete(4), control=0)
        >>> agent.reset(seed=0)
        >>> [agent.act(None) for _ in range(3)]
        [0, 0, 0]
    """

    def _measure(self) -> bool:
        return False


class MeasureEveryK(_MeasureRuleAgent):
    """Measures every ``k``-th step (steps ``k-1, 2k-1, ...`` of the episode).

    Example:
        >>> from gymnasium import spaces
        >>> agent = MeasureEveryK(spaces.Box(-1, 1, (5,)), spaces.Discrete(4), k=3, control=0)
        >>> agent.reset(seed=0)
        >>> [agent.act(None) // 2 for _ in range(6)]  # the measure bits
        [0, 0, 1, 0, 0, 1]
    """

    def __init__(self, *args: Any, k: int = 2, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if int(k) < 1:
            raise ValueError(f"k must be >= 1; got {k}")
        self.k = int(k)

    def _measure(self) -> bool:
        return (self.t + 1) % self.k == 0
