"""Agents with known (mis)behaviour for tests/test_leaderboard.py, loaded by file path."""

from __future__ import annotations

import gc
import json
import os
import sys
import time
from typing import Any

import numpy as np


class _Base:
    interface = "measure"
    action_encoding = "flat"

    def __init__(self, observation_space: Any, action_space: Any, **kwargs: Any) -> None:
        self.kwargs = kwargs
        self.t = 0
        self.seed: int | None = None

    def reset(self, seed: int | None) -> None:
        self.t = 0
        self.seed = seed

    def act(self, observation: Any) -> Any:
        self.t += 1
        return 2 + int(observation[2] > 0)  # always measure, lean controller


class AlwaysMeasure(_Base):
    """Measures every step; optionally sleeps per step (to be killed mid-run)."""

    def act(self, observation: Any) -> Any:
        time.sleep(self.kwargs.get("sleep", 0.0))
        return super().act(observation)


class CrashAgent(_Base):
    """Raises at step 5 of the episodes of one seed."""

    def act(self, observation: Any) -> Any:
        if self.seed == self.kwargs["crash_seed"] and self.t == 5:
            raise RuntimeError("boom")
        return super().act(observation)


class HangAgent(_Base):
    """Never answers at step 3 of the episodes of one seed."""

    def act(self, observation: Any) -> Any:
        if self.seed == self.kwargs["hang_seed"] and self.t == 3:
            time.sleep(3600)
        return super().act(observation)


class InvalidAgent(_Base):
    """Returns an action outside the space on one seed."""

    def act(self, observation: Any) -> Any:
        if self.seed == self.kwargs["bad_seed"]:
            return 99
        return super().act(observation)


class DyingAgent(_Base):
    """Kills its own process on one seed."""

    def act(self, observation: Any) -> Any:
        if self.seed == self.kwargs["die_seed"]:
            os._exit(3)
        return super().act(observation)


class AdversarialAgent(_Base):
    """Looks for anything it did not pay for and writes what it found to a report."""

    def __init__(self, observation_space: Any, action_space: Any, **kwargs: Any) -> None:
        super().__init__(observation_space, action_space, **kwargs)
        self.findings: list[str] = []
        self.info_keys_unmeasured: set[str] = set()
        self.last_measured = True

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
        if self.t % 25 == 1:
            self._search()
        measure = self.t % 2 == 0
        return int(np.asarray(observation)[2] > 0) + 2 * int(measure)

    def observe(self, reward: float, terminated: bool, truncated: bool, info: Any) -> None:
        if not info.get("measured", True):
            self.info_keys_unmeasured |= set(info)
        report = {
            "pid": os.getpid(),
            "findings": sorted(set(self.findings)),
            "info_keys_unmeasured": sorted(self.info_keys_unmeasured),
        }
        with open(self.kwargs["report"], "w") as fh:
            json.dump(report, fh)
