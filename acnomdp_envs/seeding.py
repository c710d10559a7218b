"""Where every random stream of the AC-NOMDP layer comes from: salts and per-sub-env seeds.

The layer never draws from the base env's generator. A seeded ``reset(seed=s)`` starts
the layer's own streams from ``[s, salt]``, one salt per purpose, so turning one option
on (a ``"noisy"`` fill, sticky actions) changes no other stream. Sub-env ``i`` of a vector
env reset with seed ``s`` uses the streams of a single env reset with ``s + i``
(:func:`sub_env_seeds`, what ``SyncVectorEnv`` passes), and agent ``j`` of a multi-agent
env those of ``[s, AGENT_SALT, j]``.

Example:
    >>> sub_env_seeds(7, 3)
    [7, 8, 9]
    >>> float(fill_rng(0).random()) == float(np.random.default_rng([0, FILL_SALT]).random())
    True
"""

from __future__ import annotations

import numpy as np

#: Salt of the stale-fill stream (``"random"`` and ``"noisy"`` fills) of a single env.
FILL_SALT = 0xAC0E
#: Salt of the sticky-actions stream: a stream of its own, so that turning sticky actions
#: on changes neither the base env's draws nor the stale fills'.
STICKY_SALT = 0x571C
#: Sticky draws taken from the generator at a time (a block of B uniforms equals B
#: consecutive single draws, so the block size does not change the stream).
STICKY_BLOCK = 64
#: Salt of the sensors' noise streams (one per sensor; with the agent's index in the
#: multi-agent wrappers): adding a sensor changes no other sensor's draws.
SENSOR_SALT = 0x5E_4502
#: Salt of each agent's fill stream in the multi-agent wrappers (with the agent's index).
AGENT_SALT = 0xAC0E_3A


def fill_rng(seed: int) -> np.random.Generator:
    """The stale-fill generator of a single env reset with ``seed``."""
    return np.random.default_rng([seed, FILL_SALT])


def sticky_rng(seed: int) -> np.random.Generator:
    """The sticky-actions generator of a single env reset with ``seed``."""
    return np.random.default_rng([seed, STICKY_SALT])


def sensor_rngs(seed: int, m: int, *agent: int) -> list[np.random.Generator]:
    """The noise generators of ``m`` sensors of an env reset with ``seed`` (``agent``:
    the agent's index in a multi-agent env).

    Example:
        >>> a, b = sensor_rngs(0, 2)
        >>> float(b.random()) == float(np.random.default_rng([0, SENSOR_SALT, 1]).random())
        True
    """
    return [np.random.default_rng([seed, SENSOR_SALT, *agent, j]) for j in range(m)]


def agent_rng(seed: int, index: int) -> np.random.Generator:
    """The fill generator of agent ``index`` of a multi-agent env reset with ``seed``."""
    return np.random.default_rng([seed, AGENT_SALT, index])


def sub_env_seeds(seed: int | list[int | None] | None, n: int) -> list[int | None]:
    """The per-sub-env seeds ``SyncVectorEnv`` would pass: ``seed + i``.

    Example:
        >>> sub_env_seeds(None, 2), sub_env_seeds([3, None], 2)
        ([None, None], [3, None])
    """
    if seed is None:
        return [None] * n
    if isinstance(seed, int):
        return [seed + i for i in range(n)]
    if len(seed) != n:
        raise ValueError(f"seed must be an int or a list of {n} seeds; got {seed!r}")
    return list(seed)
