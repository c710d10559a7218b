"""The typed, validated configuration shared by every AC-NOMDP wrapper.

All validation happens here, once, at construction: a wrapper never checks its
configuration on the hot path.

The fields of :class:`ACNOMDPConfig` are the one declaration of the settings, their
types and their defaults. Every constructor takes them as ``cost`` plus
``**settings: Unpack[ACNOMDPSettings]`` (typed keywords for type checkers),
:data:`SETTING_DEFAULTS` and :func:`settings_signature` are derived from the fields, and
the registry's kwargs from those; ``tests/test_settings.py`` checks that
:class:`ACNOMDPSettings` lists exactly the fields, with their types.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any, Literal, TypedDict, get_args

import numpy as np

from acnomdp_envs.rules.payment import COST_MODELS as COST_MODEL_RULES
from acnomdp_envs.rules.payment import REWARD_MODES as REWARD_MODE_RULES
from acnomdp_envs.rules.sensors import Sensor, check_sensors
from acnomdp_envs.rules.stale import STALE_FILLS as STALE_FILL_RULES

if sys.version_info >= (3, 11):
    from typing import Unpack as Unpack
else:  # pragma: no cover - typing_extensions comes with gymnasium
    from typing_extensions import Unpack as Unpack

#: A name in :data:`acnomdp_envs.rules.COST_MODELS` (``"bonus"``, ``"penalty"``).
CostModel = str
#: A name in :data:`acnomdp_envs.rules.REWARD_MODES` (``"withhold"``, ``"defer"``, ``"reveal"``).
RewardMode = str
#: A name in :data:`acnomdp_envs.rules.STALE_FILLS` (``"last"``, ``"zeros"``, ...).
StaleFill = str
ObsMode = Literal["array", "dict"]
ActionEncoding = Literal["flat", "tuple"]
Interface = Literal["measure", "macro"]

# The rules' registries are the allowed values: a new rule is found here by itself.
COST_MODELS: tuple[str, ...] = tuple(COST_MODEL_RULES)
REWARD_MODES: tuple[str, ...] = tuple(REWARD_MODE_RULES)
STALE_FILLS: tuple[str, ...] = tuple(STALE_FILL_RULES)
OBS_MODES: tuple[str, ...] = get_args(ObsMode)
ACTION_ENCODINGS: tuple[str, ...] = get_args(ActionEncoding)
INTERFACES: tuple[str, ...] = get_args(Interface)


def check_choice(name: str, value: object, allowed: tuple[str, ...]) -> None:
    """Raise ``ValueError`` naming ``name`` unless ``value`` is one of ``allowed``.

    Example:
        >>> check_choice("reward_mode", "defer", REWARD_MODES)
        >>> check_choice("reward_mode", "keep", REWARD_MODES)
        Traceback (most recent call last):
        ...
        ValueError: reward_mode must be one of 'withhold', 'defer', 'reveal'; got 'keep'
    """
    if not isinstance(value, str) or value not in allowed:
        options = ", ".join(repr(a) for a in allowed)
        raise ValueError(f"{name} must be one of {options}; got {value!r}")


def _check_real(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        try:
            value = float(value)  # type: ignore[arg-type]  # numpy scalars
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a finite real number; got {value!r}") from None
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be a finite real number; got {value!r}")
    return value


def check_probability(value: object, name: str = "sticky_actions") -> float:
    """``value`` as a float in ``[0, 1)``; else ``ValueError`` naming ``name``.

    Example:
        >>> check_probability(0.25)
        0.25
        >>> check_probability(1.0)
        Traceback (most recent call last):
        ...
        ValueError: sticky_actions must be a probability in [0, 1); got 1.0
    """
    message = f"{name} must be a probability in [0, 1); got {value!r}"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise ValueError(message)  # strings, None, containers: not a number
    p = float(value)
    if not 0.0 <= p < 1.0:  # also rejects nan
        raise ValueError(message)
    return p


@dataclass(frozen=True)
class ACNOMDPConfig:
    """Everything that defines the AC-NOMDP layer over a base environment.

    Args:
        cost: The measurement cost ``c``. With ``cost_model="bonus"`` (the paper) an
            unmeasured env step pays the intrinsic reward ``c`` (may be negative, e.g.
            Acrobot's -0.85); with ``"penalty"`` a measured step pays ``r_ext - c``
            (``c >= 0``).
        cost_model: ``"bonus"`` or ``"penalty"``.
        reward_mode: What happens to the extrinsic reward of an unmeasured step:
            ``"withhold"`` (never paid, the paper), ``"defer"`` (paid, summed, with the
            next measured step) or ``"reveal"`` (paid at once, privileged).
        stale: The observation returned while unmeasured: ``"last"`` measured
            observation, ``"zeros"``, ``"random"`` (seeded sample of the observation
            space) or ``"noisy"`` (last measured plus seeded Gaussian noise).
        noise_std: Standard deviation of the ``"noisy"`` fill (absolute units).
        obs_flag: Append a freshness flag to array observations. ``None`` picks the
            interface's default (on for measure, off for macro).
        obs_mode: ``"array"`` (the base observation, optionally flagged) or ``"dict"``
            (``{"observation", "measured", "steps_since_measurement"}``).
        action_encoding: ``"flat"`` (one Discrete or Box space, usable by off-the-shelf
            agents) or ``"tuple"`` (``Tuple(control_space, measure-or-k space)``).
        max_repeat: ``K``, the largest repeat count of the macro interface.
        time_limit: Truncate after this many *environment* steps (not decisions);
            ``None`` for no limit of the wrapper's own.
        sticky_actions: ``p`` in ``[0, 1)``, sticky controls (Machado et al. 2018, the
            ALE's protocol, applied to any env): on every env step, macro steps
            included, with probability ``p`` the previously *applied* control is applied
            again instead of the chosen one. The draws come from an env-side RNG seeded
            by ``reset(seed=...)`` (never from anything the agent receives, never from
            the base env's RNG or the stale-fill RNG). The first env step of an episode
            has no previous control and always applies the chosen one. ``0`` (default)
            draws nothing: the env is exactly the one without the option.
        sensors: The measurement channels (:mod:`acnomdp_envs.rules.sensors`): a list
            of one or more :class:`~acnomdp_envs.rules.sensors.Sensor`, each with its
            price, noise and features; the measure choice becomes ``0`` (none) or a
            sensor ``1..m``, and the sensors' prices replace ``cost``. ``None``
            (default) is one exact sensor of every feature priced ``cost``: exactly
            the env without the option. See ``docs/sensors.md``.

    Example:
        >>> cfg = ACNOMDPConfig(cost=1.1)
        >>> (cfg.cost_model, cfg.reward_mode, cfg.stale)
        ('bonus', 'withhold', 'last')
        >>> ACNOMDPConfig(cost=float("nan"))
        Traceback (most recent call last):
        ...
        ValueError: cost must be a finite real number; got nan
    """

    cost: float
    cost_model: CostModel = "bonus"
    reward_mode: RewardMode = "withhold"
    stale: StaleFill = "last"
    noise_std: float = 0.1
    obs_flag: bool | None = None
    obs_mode: ObsMode = "array"
    action_encoding: ActionEncoding = "flat"
    max_repeat: int = 3
    time_limit: int | None = None
    sticky_actions: float = 0.0
    sensors: Sequence[Sensor] | None = None  # stored as a tuple

    def __post_init__(self) -> None:
        object.__setattr__(self, "cost", _check_real("cost", self.cost))
        # The registries, read now: a rule registered after import is allowed too.
        check_choice("cost_model", self.cost_model, tuple(COST_MODEL_RULES))
        check_choice("reward_mode", self.reward_mode, tuple(REWARD_MODE_RULES))
        check_choice("stale", self.stale, tuple(STALE_FILL_RULES))
        check_choice("obs_mode", self.obs_mode, OBS_MODES)
        check_choice("action_encoding", self.action_encoding, ACTION_ENCODINGS)
        COST_MODEL_RULES[self.cost_model].check(self.cost)
        noise_std = _check_real("noise_std", self.noise_std)
        if noise_std < 0:
            raise ValueError(f"noise_std must be >= 0; got {noise_std!r}")
        object.__setattr__(self, "noise_std", noise_std)
        if self.obs_flag is not None and not isinstance(self.obs_flag, bool):
            raise ValueError(f"obs_flag must be True, False or None; got {self.obs_flag!r}")
        if self.obs_flag and self.obs_mode == "dict":
            raise ValueError(
                "obs_flag=True applies to obs_mode='array' only; obs_mode='dict' already "
                "carries the 'measured' entry"
            )
        if isinstance(self.max_repeat, bool) or not isinstance(self.max_repeat, int):
            raise ValueError(f"max_repeat must be an integer >= 1; got {self.max_repeat!r}")
        if self.max_repeat < 1:
            raise ValueError(f"max_repeat must be an integer >= 1; got {self.max_repeat!r}")
        if self.time_limit is not None and (
            isinstance(self.time_limit, bool)
            or not isinstance(self.time_limit, int)
            or self.time_limit < 1
        ):
            raise ValueError(
                f"time_limit must be None or an integer >= 1 (env steps); got {self.time_limit!r}"
            )
        object.__setattr__(self, "sticky_actions", check_probability(self.sticky_actions))
        if self.sensors is not None:
            sensors = check_sensors(self.sensors)
            for sensor in sensors:
                try:
                    COST_MODEL_RULES[self.cost_model].check(sensor.price, "price")
                except ValueError as e:
                    raise ValueError(f"sensor {sensor.name!r}: {e}") from None
            object.__setattr__(self, "sensors", sensors)

    def with_interface_defaults(self, interface: Interface) -> ACNOMDPConfig:
        """Return a copy with ``obs_flag`` resolved for ``interface``.

        Example:
            >>> ACNOMDPConfig(cost=1.0).with_interface_defaults("measure").obs_flag
            True
            >>> ACNOMDPConfig(cost=1.0).with_interface_defaults("macro").obs_flag
            False
        """
        check_choice("interface", interface, INTERFACES)
        if self.obs_flag is not None:
            return self
        flag = interface == "measure" and self.obs_mode == "array"
        return dataclasses.replace(self, obs_flag=flag)

    def as_kwargs(self) -> dict[str, Any]:
        """The configuration as plain keyword arguments (JSON-serialisable; the sensors
        in their dict form, :meth:`~acnomdp_envs.rules.sensors.Sensor.as_dict`).

        Example:
            >>> from acnomdp_envs.rules.sensors import Sensor
            >>> kwargs = ACNOMDPConfig(cost=1.0, sensors=[Sensor("a", 0.5)]).as_kwargs()
            >>> kwargs["sensors"][0]["noise"], ACNOMDPConfig(**kwargs).sensors[0].name
            ({'kind': 'exact'}, 'a')
        """
        kwargs = asdict(dataclasses.replace(self, sensors=None))
        if self.sensors is not None:
            kwargs["sensors"] = [sensor.as_dict() for sensor in self.sensors]
        return kwargs


class ACNOMDPSettings(TypedDict, total=False):
    """The keyword settings of every AC-NOMDP constructor: :class:`ACNOMDPConfig`'s fields
    but ``cost`` (the one positional setting), for ``**settings: Unpack[ACNOMDPSettings]``.

    Types only: the defaults are the dataclass's (:data:`SETTING_DEFAULTS`), and a test
    checks these keys and types against its fields.
    """

    cost_model: CostModel
    reward_mode: RewardMode
    stale: StaleFill
    noise_std: float
    obs_flag: bool | None
    obs_mode: ObsMode
    action_encoding: ActionEncoding
    max_repeat: int
    time_limit: int | None
    sticky_actions: float
    sensors: Sequence[Sensor] | None


#: Every setting but ``cost``, with its default, in the dataclass's order.
SETTING_DEFAULTS: dict[str, Any] = {
    f.name: f.default for f in dataclasses.fields(ACNOMDPConfig) if f.name != "cost"
}


def settings_signature(*leading: inspect.Parameter) -> inspect.Signature:
    """A constructor signature: ``leading`` parameters, ``cost``, then every setting.

    What :func:`inspect.signature` (and the API docs) show for a constructor that takes
    ``cost, **settings``: each setting as a keyword-only parameter with its default.

    Example:
        >>> str(settings_signature())[:60]
        "(cost: 'float', *, cost_model: 'CostModel' = 'bonus', reward"
    """
    params = list(leading)
    for f in dataclasses.fields(ACNOMDPConfig):
        kind = (
            inspect.Parameter.POSITIONAL_OR_KEYWORD
            if f.name == "cost"
            else inspect.Parameter.KEYWORD_ONLY
        )
        default = inspect.Parameter.empty if f.default is dataclasses.MISSING else f.default
        params.append(inspect.Parameter(f.name, kind, default=default, annotation=f.type))
    return inspect.Signature(params, return_annotation="None")


def with_settings_signature(init: Any, *leading: str) -> Any:
    """Give ``init`` (an ``__init__(self, *leading, cost, **settings)``) the full signature.

    ``leading`` names the parameters before ``cost`` (``"env"``; keyword-only ones, such
    as the vector wrapper's ``interface``, are kept from ``init``'s own signature).
    """
    own = inspect.signature(init).parameters
    first = [own[name] for name in ("self", *leading)]
    keyword_only = [p for name, p in own.items() if p.kind is inspect.Parameter.KEYWORD_ONLY]
    sig = settings_signature(*first)
    params = list(sig.parameters.values())
    cost_at = next(i for i, p in enumerate(params) if p.name == "cost")
    init.__signature__ = sig.replace(
        parameters=[*params[: cost_at + 1], *keyword_only, *params[cost_at + 1 :]]
    )
    return init
