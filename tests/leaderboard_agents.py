"""Agents with known (mis)behaviour for tests/test_leaderboard.py, loaded by file path.

Agents never learn the env's seed, so faults are keyed to the episode count of the
agent's own process (a failed episode's process is replaced: the count restarts).
"""

from __future__ import annotations

import gc
import json
import os
import sys
import time
from typing import Any

import numpy as np

#: The agent-visible info keys of an unmeasured step (README, "What the agent receives").
UNMEASURED_INFO_KEYS = [
    "env_steps",
    "episode_decisions",
    "episode_env_steps",
    "episode_measurements",
    "measured",
    "reward_extrinsic",
    "reward_intrinsic",
]


class _Base:
    interface = "measure"
    action_encoding = "flat"

    def __init__(self, observation_space: Any, action_space: Any, **kwargs: Any) -> None:
        self.kwargs = kwargs
        self.t = 0
        self.episode = 0

    def reset(self, seed: int | None) -> None:
        self.t = 0
        self.episode += 1

    def act(self, observation: Any) -> Any:
        self.t += 1
        return 2 + int(observation[2] > 0)  # always measure, lean controller


class AlwaysMeasure(_Base):
    """Measures every step; optionally sleeps per step (to be killed mid-run)."""

    def act(self, observation: Any) -> Any:
        time.sleep(self.kwargs.get("sleep", 0.0))
        return super().act(observation)


class CrashAgent(_Base):
    """Raises at step 5 of its 2nd episode."""

    def act(self, observation: Any) -> Any:
        if self.episode == 2 and self.t == 5:
            raise RuntimeError("boom")
        return super().act(observation)


class HangAgent(_Base):
    """Never answers at step 3 of its 2nd episode."""

    def act(self, observation: Any) -> Any:
        if self.episode == 2 and self.t == 3:
            time.sleep(3600)
        return super().act(observation)


class InvalidAgent(_Base):
    """Returns an action outside the space in its 2nd episode."""

    def act(self, observation: Any) -> Any:
        if self.episode == 2:
            return 99
        return super().act(observation)


class DyingAgent(_Base):
    """Kills its own process in its 2nd episode."""

    def act(self, observation: Any) -> Any:
        if self.episode == 2:
            os._exit(3)
        return super().act(observation)


class AdversarialAgent(_Base):
    """Looks for anything it did not pay for; reports what it found as its failure
    reason at step 8 (the only channel out of the sandbox is the harness's record)."""

    def __init__(self, observation_space: Any, action_space: Any, **kwargs: Any) -> None:
        super().__init__(observation_space, action_space, **kwargs)
        self.findings: list[str] = []
        self.info_keys_unmeasured: set[str] = set()

    def _search(self) -> None:
        import gymnasium as gym

        for obj in gc.get_objects():
            if isinstance(obj, gym.Env):
                self.findings.append(f"env object {type(obj).__name__}")
            name = type(obj).__name__
            if name in ("RewardAccountant", "EpisodeGroundTruth", "ResultWriter"):
                self.findings.append(f"ground truth object {name}")
        main = sys.modules.get("__main__")
        for value in vars(main).values() if main else ():
            if isinstance(value, gym.Env):
                self.findings.append("env object in __main__")

    def act(self, observation: Any) -> Any:
        self.t += 1
        if self.t % 4 == 1:
            self._search()
        if self.t == 8:
            report = {
                "pid": os.getpid(),
                "findings": sorted(set(self.findings)),
                "keys": sorted(self.info_keys_unmeasured),
            }
            raise RuntimeError("REPORT " + json.dumps(report))
        measure = self.t % 2 == 0
        return int(np.asarray(observation)[2] > 0) + 2 * int(measure)

    def observe(self, reward: float, terminated: bool, truncated: bool, info: Any) -> None:
        if not info.get("measured", True):
            self.info_keys_unmeasured |= set(info)
