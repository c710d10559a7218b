"""The settings are declared once, by ACNOMDPConfig's fields: everything else agrees.

The typed keywords (ACNOMDPSettings), the defaults, every constructor's signature, the
registry's kwargs, the multi-agent per-agent defaults and the docs' parameter table are
all checked against the dataclass, so none of them can drift from it.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
import typing
from pathlib import Path

import gymnasium as gym
import pytest

import acnomdp_envs
from acnomdp_envs import ACNOMDPConfig, MacroWrapper, MeasureWrapper
from acnomdp_envs.config import SETTING_DEFAULTS, ACNOMDPSettings
from acnomdp_envs.vector import ACNOMDPVectorWrapper

ROOT = Path(__file__).resolve().parents[1]
FIELDS = [f for f in dataclasses.fields(ACNOMDPConfig) if f.name != "cost"]


def test_typed_settings_are_the_dataclass_fields() -> None:
    """Same names, same order, same types (compared as written)."""
    hints = ACNOMDPSettings.__annotations__
    assert list(hints) == [f.name for f in FIELDS]
    for f in FIELDS:
        written = hints[f.name]
        written = written.__forward_arg__ if isinstance(written, typing.ForwardRef) else written
        assert written == f.type, f.name
    assert ACNOMDPSettings.__total__ is False  # every setting is optional


def test_defaults_are_the_dataclass_defaults() -> None:
    assert {f.name: f.default for f in FIELDS} == SETTING_DEFAULTS
    assert ACNOMDPConfig(cost=1.0).as_kwargs() == {"cost": 1.0, **SETTING_DEFAULTS}


@pytest.mark.parametrize("cls", [MeasureWrapper, MacroWrapper, ACNOMDPVectorWrapper])
def test_signatures_show_every_setting(cls: type) -> None:
    params = inspect.signature(cls).parameters
    assert params["cost"].default is inspect.Parameter.empty
    for name, default in SETTING_DEFAULTS.items():
        assert params[name].kind is inspect.Parameter.KEYWORD_ONLY, name
        assert params[name].default == default, name


def test_registry_kwargs_are_the_settings() -> None:
    """Every registered id lists every setting (its task's default where it has one)."""
    for task in acnomdp_envs.TASKS.values():
        kwargs = gym.spec(task.env_id).kwargs
        assert list(kwargs) == ["task", "interface", "cost", *SETTING_DEFAULTS], task.name
        assert kwargs["time_limit"] == task.time_limit


def test_per_agent_defaults_are_the_settings() -> None:
    pytest.importorskip("pettingzoo")
    from acnomdp_envs.multiagent.agents import PER_AGENT_DEFAULTS

    assert {k: v for k, v in SETTING_DEFAULTS.items() if k != "time_limit"} == PER_AGENT_DEFAULTS


def test_docs_parameter_table_lists_every_setting_with_its_default() -> None:
    """docs/semantics.md's table: one row per setting, the dataclass's default first."""
    text = (ROOT / "docs" / "semantics.md").read_text()
    rows = dict(re.findall(r"^\| `(\w+)` \| ([^|]+) \|", text, flags=re.MULTILINE))
    for name, default in SETTING_DEFAULTS.items():
        assert name in rows, f"docs/semantics.md has no row for {name}"
        shown = rows[name].strip()
        if name == "time_limit":
            assert shown == "per id"
            continue
        literal = '"' + default + '"' if isinstance(default, str) else repr(default)
        assert shown.startswith(f"`{literal}`"), (name, shown)
