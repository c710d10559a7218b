"""The decision state machine of one AC-NOMDP agent: decide, step, pay, close, info.

A decision opens with an action (:meth:`Decision.decide`: the control, and the measure
bit or the repeat count ``k``), pays each env step it takes (:meth:`Decision.pay`: the
payment table, and the rule "the ``k``-th state or the episode's last is measured"),
and closes (:meth:`Decision.close`: the observation, fresh or the stale fill, the reward
paid and the info of :mod:`acnomdp_envs.info`). The multi-agent slots
(:class:`~acnomdp_envs.multiagent.agents.AgentSlot`) drive it step by step, since their
base env steps every agent at once.

The single-env wrappers run the same machine as one flat function per interface,
compiled at construction (:func:`measure_step`, :func:`macro_step`): the accountant's
:data:`~acnomdp_envs.accounting.PAY_SOURCE` inlined, the decoding a table built from the
codec's own ``decode``, the info a template copy. A Python call per kernel would cost
more than the kernel on CartPole's ~15 us step. ``tests/test_accounting_properties.py``
checks the wrappers against the accountant, and ``tests/test_multiagent.py`` the slots
against the wrappers.
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from acnomdp_envs.accounting import PAY_SOURCE, RewardAccountant
from acnomdp_envs.actions import MacroActionCodec, MeasureActionCodec
from acnomdp_envs.codegen import compile_function
from acnomdp_envs.config import ACNOMDPConfig, Interface
from acnomdp_envs.info import (
    BASE_INFO,
    ENV_STEPS,
    MEASURED_TEMPLATE,
    REPEAT,
    REWARD_INTRINSIC,
    STEP_REWARDS,
    UNMEASURED_TEMPLATE,
    reset_info,
)
from acnomdp_envs.observations import ObservationFormatter
from acnomdp_envs.seeding import STICKY_BLOCK

if TYPE_CHECKING:
    from collections.abc import Callable


def reset_needed() -> gym.error.ResetNeeded:
    """The error of a step before ``reset()`` or after the episode ended."""
    return gym.error.ResetNeeded(
        "step() called before reset() or after the episode ended; call reset()"
    )


#: "No control applied yet this episode" (the first step never sticks).
NO_CONTROL: Any = object()


class Decision:
    """One agent's AC-NOMDP layer: its accountant, formatter, codec and open decision.

    Args:
        config: The validated config, ``obs_flag`` resolved for ``interface``.
        interface: ``"measure"`` or ``"macro"``.
        observation_space: The base env's observation space.
        action_space: The base env's action space.

    Example:
        >>> cfg = ACNOMDPConfig(cost=0.5).with_interface_defaults("macro")
        >>> d = Decision(cfg, "macro", spaces.Box(0.0, 9.0, (1,)), spaces.Discrete(2))
        >>> obs, info = d.reset(np.random.default_rng(0), np.array([1.0], np.float32))
        >>> d.decide(1 + 2 * 1)  # control 1, k = 2
        1
        >>> d.pay(3.0), d.pay(4.0)  # the decision closes after its 2nd env step
        (False, True)
        >>> obs, reward, info = d.close(np.array([2.0], np.float32), {})
        >>> reward, info["step_rewards"], info["measured"]
        (4.5, (0.5, 4.0), True)
    """

    __slots__ = (
        "acc",
        "codec",
        "config",
        "control",
        "done",
        "extrinsic",
        "fmt",
        "intrinsic",
        "k",
        "last_base_info",
        "macro",
        "measure",
        "needs_reset",
        "paid",
        "prev_control",
        "rng",
        "step_rewards",
        "steps_since",
        "sticky_draws",
        "sticky_next",
        "sticky_rng",
        "taken",
    )

    def __init__(
        self,
        config: ACNOMDPConfig,
        interface: Interface,
        observation_space: spaces.Space[Any],
        action_space: spaces.Space[Any],
    ) -> None:
        self.config = config
        self.macro = interface == "macro"
        self.acc = RewardAccountant(
            config.cost, config.cost_model, config.reward_mode, one_step=not self.macro
        )
        self.fmt = ObservationFormatter(
            observation_space,
            config.stale,
            bool(config.obs_flag),
            config.obs_mode,
            config.noise_std,
        )
        self.codec: MeasureActionCodec | MacroActionCodec = (
            MacroActionCodec(action_space, config.action_encoding, config.max_repeat)
            if self.macro
            else MeasureActionCodec(action_space, config.action_encoding)
        )
        self.rng = np.random.default_rng()
        self.sticky_rng = np.random.default_rng()
        self.sticky_draws: list[float] = []
        self.sticky_next = 0
        self.prev_control: Any = NO_CONTROL
        self.control: Any = None
        self.measure = True
        self.k = 1
        self.taken = 0
        self.done = False  # whether the episode has ended
        self.step_rewards: list[float] = []
        self.paid = self.intrinsic = self.extrinsic = 0.0
        self.steps_since = 0
        self.needs_reset = True  # step() before reset() or after the episode's end
        #: The base env's info of the most recent env step (env-side only).
        self.last_base_info: Any = {}

    # ---------------------------------------------------------------- episode
    def reset(self, rng: np.random.Generator | None, obs: Any) -> tuple[Any, dict[str, Any]]:
        """Start an episode (``rng``: the fill stream of a seeded reset, else kept).

        Returns the measured, free reset observation and the reset's info (without
        ``base_info``, which the caller adds).
        """
        if rng is not None:
            self.rng = rng
        self.acc.reset()
        self.fmt.reset(self.rng)
        self.control = None
        self.prev_control = NO_CONTROL
        self.taken = 0
        self.done = False
        self.needs_reset = False
        self.steps_since = 0
        info = reset_info(None)
        del info[BASE_INFO]
        return self.fmt.fresh(obs), info

    def seed_sticky(self, rng: np.random.Generator) -> None:
        """Draw sticky actions from ``rng`` from now on (a seeded reset)."""
        self.sticky_rng = rng
        self.sticky_draws, self.sticky_next = [], 0

    # --------------------------------------------------------------- decision
    def decide(self, action: Any) -> Any:
        """Open a decision: decode and validate ``action``; return the base control."""
        control, second = self.codec.decode(action)
        if self.macro:
            self.k = int(second)
        else:
            self.measure = bool(second)
        self.control = control
        self.taken = 0
        self.step_rewards = []
        self.paid = self.intrinsic = self.extrinsic = 0.0
        return control

    def sticky_control(self, control: Any, p: float) -> Any:
        """The control to apply this env step under ``sticky_actions=p`` (p > 0 only).

        One uniform ``u`` from the sticky stream per env step; if ``u < p`` and a
        control was applied earlier this episode, that control is applied again.
        """
        i = self.sticky_next
        if i == len(self.sticky_draws):
            self.sticky_draws, i = self.sticky_rng.random(STICKY_BLOCK).tolist(), 0
        self.sticky_next = i + 1
        prev = self.prev_control
        if self.sticky_draws[i] < p and prev is not NO_CONTROL:
            self.acc.sticky_repeats += 1
            return prev
        self.prev_control = control
        return control

    @property
    def open_unmeasured(self) -> bool:
        """Whether the env step the decision is now in will end unmeasured (if not done)."""
        if self.control is None:
            return False
        return self.taken + 1 < self.k if self.macro else not self.measure

    def measures(self, done: bool) -> bool:
        """Whether the env step the decision is taking now is measured.

        The rule: a measure decision measures its one step if it chose to; a macro
        decision measures its ``k``-th step, or the step that ends the episode.
        """
        if self.macro:
            return done or self.taken + 1 >= self.k
        return self.measure

    def pay(
        self, r_ext: float, terminated: bool = False, truncated: bool = False, control: Any = None
    ) -> bool:
        """Account one env step of the open decision; return whether the decision closes."""
        done = terminated or truncated
        measured = self.measures(done)
        paid, intrinsic, extrinsic = self.acc.pay(r_ext, measured, done, control)
        if done:
            self.finish(terminated, truncated)
        self.taken += 1
        self.paid += paid
        self.intrinsic += intrinsic
        self.extrinsic += extrinsic
        if self.macro:
            self.step_rewards.append(paid)
            return measured
        return True

    def finish(self, terminated: bool, truncated: bool) -> None:
        """Record that the episode ended (the ground truth's two flags)."""
        acc = self.acc
        acc.terminated = terminated
        acc.truncated = truncated
        self.done = True
        self.needs_reset = True

    def close(self, obs: Any, base_info: Any) -> tuple[Any, float, dict[str, Any]]:
        """Close the decision: the observation, the reward paid and the info.

        ``obs`` and ``base_info`` are the base env's; they are used only if the
        decision's last step was measured (pass ``None`` otherwise).
        """
        acc = self.acc
        measured = self.macro or self.measure
        if measured:
            self.steps_since = 0
            out = self.fmt.fresh(obs)
        else:
            self.steps_since += 1
            out = self.fmt.stale(self.steps_since)
        if self.macro:
            acc.end_decision(self.taken)
        info = acc.step_info(measured, self.intrinsic, self.extrinsic, self.taken)
        if self.macro:
            info[STEP_REWARDS] = tuple(self.step_rewards)
            info[REPEAT] = self.k
        if measured:
            info[BASE_INFO] = base_info
        self.control = None
        return out, self.paid, info


# --------------------------------------------------------------------------------------
# The single-env wrappers' steps: the machine above as one flat compiled function.
# --------------------------------------------------------------------------------------

# Both steps open with the decoding: a table lookup for flat Discrete actions (the
# codec's own decode of each), the codec otherwise; then the reset check.
_DECODE = """\
if type(action) is int and 0 <= action < n_actions:
    control, {second} = table[action]
else:
    control, {second} = decode(action)
if decision.needs_reset:
    raise reset_needed()"""

# One env step: blind where the state will not be observed (an unmeasured step, steps
# 1..k-1 of a macro step: no screen fetch), then the wrapper's own time limit.
_ENV_STEP = """\
stepper = env_step if {observed} else blind_step  # [blind]
stepper = env_step  # [not blind]
obs, reward, terminated, truncated, base_info = stepper(applied)
if acc.env_steps + 1 >= limit:  # [limit]
    truncated = True  # [limit]"""

_MEASURE_STEP = """\
{decode}
applied = sticky_control(control, sticky_p)  # [sticky]
applied = control  # [not sticky]
{env_step}
done = terminated or truncated
r = float(reward)
{pay}decision.last_base_info = base_info
n = acc.env_steps
if measured:
    decision.steps_since = 0  # [since]
{fresh}
    owner._on_measured()  # [frames]
    info = measured_template.copy()  # base_info last, as in every measured info
    info["base_info"] = base_info
else:
    decision.steps_since = since = decision.steps_since + 1  # [since]
    since = 0  # [not since]
{stale}
    info = unmeasured_template.copy()
info["reward_extrinsic"] = extrinsic
info["episode_measurements"] = acc.measurements
info["episode_decisions"] = n
info["episode_env_steps"] = n
if done:
    decision.finish(bool(terminated), bool(truncated))
    return out, paid, bool(terminated), bool(truncated), info
return out, paid, False, False, info
"""

_MACRO_STEP = """\
{decode}
step_rewards = []
total_intrinsic = total_extrinsic = 0.0
terminated = truncated = False
applied = control
final = k - 1
for i in range(k):
    last = i == final
    applied = sticky_control(control, sticky_p)  # [sticky] every env step draws
    # Steps 1..k-1 are never observed: skip their screen where the base allows it.
{env_step}
    done = bool(terminated or truncated)
    if done and not last:  # [observe]
        obs = observe_now()  # [observe] the episode ended early: its end is measured
    # The k-th state, or the episode's last, is measured (Decision.measures).
    measured = done or last
    r = float(reward)
{pay}    step_rewards.append(paid)
    total_intrinsic += intrinsic
    total_extrinsic += extrinsic
    if done:
        break
taken = len(step_rewards)
acc.decision_env_steps.append(taken)  # RewardAccountant.end_decision, inlined
decision.last_base_info = base_info
decision.steps_since = 0  # [since]
{fresh0}
owner._on_measured()  # [frames]
terminated, truncated = bool(terminated), bool(truncated)
if terminated or truncated:
    decision.finish(terminated, truncated)
info = measured_template.copy()
info["reward_intrinsic"] = total_intrinsic
info["reward_extrinsic"] = total_extrinsic
info["env_steps"] = taken
info["episode_measurements"] = acc.measurements
info["episode_decisions"] = len(acc.decision_env_steps)
info["episode_env_steps"] = acc.env_steps
info["base_info"] = base_info
info["step_rewards"] = tuple(step_rewards)
info["repeat"] = k
return out, sum(step_rewards), terminated, truncated, info
"""


def _decode_table(codec: MeasureActionCodec | MacroActionCodec) -> tuple[Any, ...]:
    """The codec's own ``decode`` of every flat Discrete action (empty otherwise)."""
    if not codec.flat_discrete:
        return ()
    n = int(codec.space.n)  # type: ignore[attr-defined]
    return tuple(codec.decode(a) for a in range(n))


def _specialise(template: str, features: dict[str, bool]) -> str:
    """Keep the lines marked ``# [name]`` (``# [not name]``) only if ``name`` is on (off).

    Example:
        >>> print(_specialise("a = 1  # [x]\\nb = 2  # [not x]\\nc = 3\\n", {"x": False}), end="")
        b = 2
        c = 3
    """
    lines = []
    for line in template.splitlines():
        code, marker, tag = line.partition("  # [")
        if marker:
            name, _, comment = tag.partition("]")
            wanted = not features[name[4:]] if name.startswith("not ") else features[name]
            if not wanted:
                continue
            line = code + (f"  #{comment}" if comment.strip() else "")
        lines.append(line + "\n")
    return "".join(lines)


def _indented(source: str, indent: str) -> str:
    return "".join(indent + line + "\n" for line in source.splitlines())


def _compile_step(
    template: str, decision: Decision, owner: Any, indent: str, **namespace: Any
) -> Callable[[Any], tuple[Any, float, bool, bool, dict[str, Any]]]:
    cfg = decision.config
    table = _decode_table(decision.codec)
    pay = _indented(PAY_SOURCE, indent)
    inline = decision.fmt.inline_kernels(stale_needed=not decision.macro)
    fmt_names: dict[str, Any] = {}
    if inline is None:
        fresh_src, stale_src = "out = fresh(obs)\n", "out = stale(since)\n"
    else:
        fresh_src, stale_src, fmt_names = inline
    features = {
        "sticky": cfg.sticky_actions > 0,
        "limit": bool(cfg.time_limit),
        "frames": bool(namespace.pop("cache_frames")),
        "since": decision.fmt.obs_mode == "dict",
        "blind": namespace["blind_step"] is not namespace["env_step"],
        "observe": namespace.get("observe_now") is not None,
    }
    source = _specialise(template, features).format(
        pay=pay,
        decode=_DECODE.format(second="k" if decision.macro else "measured"),
        env_step=_indented(
            _specialise(
                _ENV_STEP.format(observed="last" if decision.macro else "measured"), features
            ),
            indent,
        ),
        fresh=_indented(fresh_src, "    "),
        stale=_indented(stale_src, "    "),
        fresh0=fresh_src,
    )
    return compile_function(
        "step",
        "action",
        source,
        {
            "__name__": __name__,
            # A weak reference: the wrapper holds this function, which must not hold it
            # back (a cycle would leave the base env to the cyclic GC; Box2D crashes there).
            "owner": weakref.proxy(owner),
            "reset_needed": reset_needed,
            "decision": decision,
            "acc": decision.acc,
            "table": table,
            "n_actions": len(table),
            "decode": decision.codec.decode,
            "sticky_p": cfg.sticky_actions,
            "sticky_control": decision.sticky_control,
            "limit": cfg.time_limit or 0,
            "fresh": decision.fmt.fresh,
            "stale": decision.fmt.stale,
            # The payment table's constants (PAY_SOURCE's free names).
            "measured_intrinsic": decision.acc.measured_intrinsic,
            "unmeasured_intrinsic": decision.acc.unmeasured_intrinsic,
            "mode": decision.acc.mode,
            # A measure decision's info: one env step, the intrinsic reward a constant.
            "measured_template": MEASURED_TEMPLATE
            if decision.macro
            else {
                **MEASURED_TEMPLATE,
                ENV_STEPS: 1,
                REWARD_INTRINSIC: decision.acc.measured_intrinsic,
                BASE_INFO: None,
            },
            "unmeasured_template": {
                **UNMEASURED_TEMPLATE,
                ENV_STEPS: 1,
                REWARD_INTRINSIC: decision.acc.unmeasured_intrinsic,
            },
            **fmt_names,
            **namespace,
        },
        doc="One decision of the AC-NOMDP (compiled by acnomdp_envs.decision).",
        qualname=f"{type(owner).__name__}.step",
    )


def measure_step(
    decision: Decision,
    owner: Any,
    env_step: Callable[[Any], Any],
    blind_step: Callable[[Any], Any],
    cache_frames: bool,
) -> Callable[[Any], tuple[Any, float, bool, bool, dict[str, Any]]]:
    """The measure interface's ``step`` for ``owner`` (a single-env wrapper), compiled.

    ``owner`` (held weakly) provides ``_on_measured`` (frame caching); ``blind_step``
    steps the base env without building its observation (unmeasured steps).
    """
    return _compile_step(
        _MEASURE_STEP,
        decision,
        owner,
        "",
        env_step=env_step,
        blind_step=blind_step,
        cache_frames=cache_frames,
    )


def macro_step(
    decision: Decision,
    owner: Any,
    env_step: Callable[[Any], Any],
    blind_step: Callable[[Any], Any],
    observe_now: Callable[[], Any] | None,
    cache_frames: bool,
) -> Callable[[Any], tuple[Any, float, bool, bool, dict[str, Any]]]:
    """The macro interface's ``step`` for ``owner``, compiled (see :func:`measure_step`).

    ``observe_now`` fetches the observation a blind step skipped (an episode that ends
    before the ``k``-th step); ``None`` where every step builds its observation.
    """
    return _compile_step(
        _MACRO_STEP,
        decision,
        owner,
        "    ",
        env_step=env_step,
        blind_step=blind_step,
        observe_now=observe_now,
        cache_frames=cache_frames,
    )
