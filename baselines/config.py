"""Typed configurations of the reference baselines, and their command-line overrides.

A run is described by two dataclasses: :class:`DQNConfig` (the learner: network, replay,
schedules) and :class:`RunConfig` (the task, budget, logging). ``baselines/configs/``
holds one file per env and agent with the paper's settings; every field is a
command-line flag of ``python -m baselines.train`` (``lr`` -> ``--lr``,
``hidden_sizes`` -> ``--hidden-sizes 128,128``).

**Units.** Budgets and the epsilon and PER-beta schedules count *environment steps*
(so OSMBOA and DMSOA get the same interaction); ``train_freq`` counts transitions
(decisions: one gradient step per stored transition, as the paper does) and
``target_update_interval`` counts gradient steps.

Example:
    >>> from baselines.config import DQNConfig, apply_overrides
    >>> cfg = apply_overrides(DQNConfig(), {"lr": "3e-4", "hidden_sizes": "64,64"})
    >>> cfg.lr, cfg.hidden_sizes
    (0.0003, (64, 64))
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import types
import typing
from dataclasses import dataclass, field
from typing import Any, Literal, TypeVar

AgentName = Literal["osmboa", "dmsoa"]
Network = Literal["mlp", "cnn"]
DiscountMode = Literal["semi_mdp", "per_decision"]
Loss = Literal["mse", "huber"]


@dataclass(frozen=True)
class DQNConfig:
    """The shared double-DQN learner (both OSMBOA and DMSOA).

    Attributes:
        gamma: Discount per environment step.
        lr: Adam learning rate.
        buffer_size: Replay capacity (transitions).
        batch_size: Minibatch size.
        learning_starts: Env steps of pure exploration before the first update.
        train_freq: Gradient steps are taken every ``train_freq`` stored transitions.
        gradient_steps: Gradient steps each time.
        target_update_interval: Gradient steps between target syncs.
        tau: 1.0 is a hard copy; < 1 a Polyak (soft) update every interval.
        n_step: Transitions (decisions) summed into one return.
        eps_start: Initial exploration rate.
        eps_final: Final exploration rate.
        eps_decay_steps: Env steps over which epsilon decays linearly.
        prioritized: Prioritized replay (sum tree) instead of uniform.
        per_alpha: Priority exponent.
        per_beta0: Initial importance-sampling exponent.
        per_beta_steps: Env steps over which beta anneals to 1.
        per_eps: Added to ``|td|`` before exponentiation.
        network: ``"mlp"`` (vectors) or ``"cnn"`` (Nature DQN on 84x84x4 frames).
        hidden_sizes: MLP hidden layers.
        loss: ``"mse"`` (the paper) or ``"huber"``.
        max_grad_norm: Gradient clipping (0: none).
        discount_mode: ``"semi_mdp"``: a k-step macro action discounts its rewards
            with ``gamma**i`` and bootstraps with ``gamma**k``; ``"per_decision"``
            reproduces the paper's code (plain sum, ``gamma`` per decision).
        frame_stack: Frames stacked by the image preprocessing.
        shared_torso: DMSOA only: ``Q_c`` and ``Q_m`` share one torso (one CNN instead
            of two; the control one-hot joins its features) and one optimiser.
    """

    gamma: float = 0.99
    lr: float = 1e-3
    buffer_size: int = 10_000
    batch_size: int = 64
    learning_starts: int = 5_000
    train_freq: int = 1
    gradient_steps: int = 1
    target_update_interval: int = 100
    tau: float = 1.0
    n_step: int = 3
    eps_start: float = 1.0
    eps_final: float = 0.01
    eps_decay_steps: int = 369_500
    prioritized: bool = True
    per_alpha: float = 0.6
    per_beta0: float = 0.4
    per_beta_steps: int = 90_000
    per_eps: float = 1e-6
    network: Network = "mlp"
    hidden_sizes: tuple[int, ...] = (128,)
    loss: Loss = "mse"
    max_grad_norm: float = 0.0
    discount_mode: DiscountMode = "semi_mdp"
    frame_stack: int = 4
    shared_torso: bool = False


@dataclass(frozen=True)
class RunConfig:
    """One training run: task, agent, budget, evaluation and output.

    Attributes:
        env_id: A registered ``ACNOMDP-*`` id.
        agent: ``"osmboa"`` (measure interface) or ``"dmsoa"`` (macro interface).
        seed: Seeds Python, numpy, torch, the env and replay sampling.
        total_env_steps: Training budget in environment steps.
        env_kwargs: Extra keyword arguments of ``gym.make`` (JSON on the command line).
        eval_episodes: Greedy evaluation episodes of the final (and the best) policy.
        validation_interval: Env steps between greedy validation runs (0: none). The
            weights with the best mean costed return on the validation episodes
            (seeds disjoint from training and evaluation) are kept as ``best.pt``.
        validation_episodes: Greedy episodes per validation run.
        checkpoint_interval: Env steps between checkpoints (written at episode ends).
        log_interval: Env steps between rows of ``train.jsonl`` (loss, speed).
        out_dir: Output folder; default ``runs/<env>/<agent>/seed<N>``.
        torch_threads: ``torch.set_num_threads``.
        device: Torch device (``"cpu"``, ``"cuda"``).
        progress: Show the tqdm progress bar.
    """

    env_id: str = "ACNOMDP-CartPole-v0"
    agent: AgentName = "dmsoa"
    seed: int = 0
    total_env_steps: int = 500_000
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    eval_episodes: int = 20
    validation_interval: int = 0
    validation_episodes: int = 10
    checkpoint_interval: int = 25_000
    log_interval: int = 5_000
    out_dir: str = ""
    torch_threads: int = 1
    device: str = "cpu"
    progress: bool = True


C = TypeVar("C", DQNConfig, RunConfig)


def _parse(tp: Any, text: str) -> Any:
    """Parse ``text`` into the (possibly generic) field type ``tp``."""
    origin = typing.get_origin(tp)
    if origin is Literal:
        allowed = typing.get_args(tp)
        if text not in allowed:
            raise ValueError(f"{text!r} is not one of {allowed}")
        return text
    if origin is tuple:
        (item, *_) = typing.get_args(tp)
        return tuple(_parse(item, t) for t in text.split(",") if t.strip())
    if origin is dict:
        value = json.loads(text)
        if not isinstance(value, dict):
            raise ValueError(f"expected a JSON object, got {text!r}")
        return value
    if origin in (typing.Union, types.UnionType):
        return _parse(next(a for a in typing.get_args(tp) if a is not type(None)), text)
    if tp is bool:
        if text.lower() in ("1", "true", "yes", "on"):
            return True
        if text.lower() in ("0", "false", "no", "off"):
            return False
        raise ValueError(f"{text!r} is not a boolean")
    if tp is int:
        return int(float(text)) if "e" in text.lower() else int(text)
    return tp(text)


def _hints(cls: type[Any]) -> dict[str, Any]:
    return typing.get_type_hints(cls, globalns=globals())


def apply_overrides(cfg: C, overrides: dict[str, str]) -> C:
    """A copy of ``cfg`` with the fields in ``overrides`` parsed from strings."""
    hints = _hints(type(cfg))
    changes = {}
    for name, text in overrides.items():
        if name not in hints:
            raise ValueError(f"{type(cfg).__name__} has no field {name!r}")
        try:
            changes[name] = _parse(hints[name], text)
        except ValueError as exc:
            raise ValueError(f"--{name.replace('_', '-')}: {exc}") from None
    return dataclasses.replace(cfg, **changes)


def field_docs(cls: type[Any]) -> dict[str, str]:
    """The one-paragraph doc of each field, from the ``Attributes:`` section of ``cls``.

    Example:
        >>> field_docs(DQNConfig)["lr"]
        'Adam learning rate.'
    """
    docs: dict[str, str] = {}
    lines = (cls.__doc__ or "").splitlines()
    if "    Attributes:" not in lines:
        return docs
    name = None
    for line in lines[lines.index("    Attributes:") + 1 :]:
        match = re.match(r"^ {8}(\w+): (.*)$", line)
        if match:
            name = match.group(1)
            docs[name] = match.group(2)
        elif name and line.startswith(" " * 12):
            docs[name] += " " + line.strip()
        elif line.strip():
            break
    return {k: v.replace("``", "") for k, v in docs.items()}


def _metavar(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin is Literal:
        return "{" + ",".join(str(a) for a in typing.get_args(tp)) + "}"
    if origin is tuple:
        return "N,N,..."
    if origin is dict:
        return "JSON"
    if origin in (typing.Union, types.UnionType):
        return _metavar(next(a for a in typing.get_args(tp) if a is not type(None)))
    return {bool: "BOOL", int: "INT", float: "FLOAT"}.get(tp, "STR")


def format_value(value: Any) -> str:
    """A field value as it is written on the command line.

    Example:
        >>> format_value((128, 128)), format_value(True), format_value(""), format_value({})
        ('128,128', 'true', "''", '{}')
    """
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, tuple):
        return ",".join(str(v) for v in value)
    if isinstance(value, dict):
        return json.dumps(value)
    if value == "":
        return "''"
    return str(value)


def add_config_flags(
    parser: argparse.ArgumentParser,
    cls: type[Any],
    skip: set[str],
    defaults: Any = None,
    title: str | None = None,
) -> None:
    """Add one ``--field-name`` flag per field of ``cls`` (parsed later, as strings).

    The help of each flag is the field's doc and its default (from ``defaults``, an
    instance of ``cls``; else the class default).
    """
    group = parser.add_argument_group(title or cls.__name__)
    docs, hints = field_docs(cls), _hints(cls)
    base = defaults if defaults is not None else cls()
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        text = docs.get(f.name, "")
        help_text = f"{text} (default: {format_value(getattr(base, f.name))})".strip()
        group.add_argument(
            "--" + f.name.replace("_", "-"),
            dest=f.name,
            default=None,
            metavar=_metavar(hints[f.name]),
            help=help_text.replace("%", "%%"),
        )


def collect_overrides(args: argparse.Namespace, cls: type[Any]) -> dict[str, str]:
    """The flags of ``cls`` that were given on the command line."""
    out = {}
    for f in dataclasses.fields(cls):
        value = getattr(args, f.name, None)
        if value is not None:
            out[f.name] = value
    return out


def to_dict(cfg: DQNConfig | RunConfig) -> dict[str, Any]:
    """A JSON-able dict of ``cfg``."""
    return dataclasses.asdict(cfg)


def from_dict(cls: type[C], data: dict[str, Any]) -> C:
    """Rebuild a config saved by :func:`to_dict` (tuples restored)."""
    hints = _hints(cls)
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name in data:
            value = data[f.name]
            if typing.get_origin(hints[f.name]) is tuple:
                value = tuple(value)
            kwargs[f.name] = value
    return cls(**kwargs)
