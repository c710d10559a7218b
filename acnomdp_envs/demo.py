"""A short demo rollout on ACNOMDP-CartPole-v0 that prints its accounting.

Run it with ``python -m acnomdp_envs.demo``. A hand-written controller pushes the cart
towards the side the pole leans to (from the last *measured* observation) and measures
every ``--every`` env steps; the table shows, per episode, what the agent was paid
against the env-side truth.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

import acnomdp_envs  # noqa: F401  (registers the ids)
from acnomdp_envs.config import REWARD_MODES


def lean_controller(obs: np.ndarray) -> int:
    """Push towards the side the pole falls to (angle plus angular velocity)."""
    return int(obs[2] + 0.5 * obs[3] > 0)


def run_demo(
    episodes: int = 3, every: int = 2, seed: int = 0, **env_kwargs: Any
) -> list[dict[str, Any]]:
    """Roll out ``episodes`` episodes; return one accounting row per episode.

    Example:
        >>> rows = run_demo(episodes=1, every=1)
        >>> rows[0]["measurements"] == rows[0]["env_steps"]
        True
    """
    env = gym.make("ACNOMDP-CartPole-v0", **env_kwargs)
    codec = env.get_wrapper_attr("_codec")
    rows = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        paid, t, done = 0.0, 0, False
        while not done:
            t += 1
            action = codec.encode(lean_controller(obs), measure=t % every == 0)
            obs, reward, terminated, truncated, _ = env.step(action)
            paid += float(reward)
            done = terminated or truncated
        truth = env.get_wrapper_attr("ground_truth")
        rows.append(
            {
                "episode": episode,
                "paid": paid,
                "costed_return": truth.costed_return,
                "extrinsic_return": truth.extrinsic_return,
                "withheld": truth.withheld,
                "env_steps": truth.env_steps,
                "measurements": truth.measurements,
                "ratio": truth.unmeasured_per_measured,
            }
        )
    env.close()
    return rows


def _int_at_least(minimum: int) -> Callable[[str], int]:
    """An argparse ``type``: an integer ``>= minimum`` (argparse names the flag on error)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected an integer >= {minimum}; got {text!r}"
            ) from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}; got {value}")
        return value

    parse.__name__ = f"integer >= {minimum}"
    return parse


def build_parser() -> argparse.ArgumentParser:
    """The demo's command line; every bad value is a usage error naming the flag.

    Example:
        >>> build_parser().parse_args(["--reward-mode", "defer"]).reward_mode
        'defer'
    """
    parser = argparse.ArgumentParser(
        prog="python -m acnomdp_envs.demo",
        description=(__doc__ or "").split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        allow_abbrev=False,
    )
    parser.add_argument("--episodes", type=_int_at_least(1), default=3, help="episodes to run")
    parser.add_argument(
        "--every", type=_int_at_least(1), default=2, help="measure every N env steps"
    )
    parser.add_argument(
        "--seed", type=_int_at_least(0), default=0, help="seed of the first episode"
    )
    parser.add_argument(
        "--reward-mode",
        choices=REWARD_MODES,
        default="withhold",
        help="what happens to the extrinsic reward of an unmeasured step",
    )
    return parser


def main(argv: list[str] | None = None) -> None:
    """Run the demo from the command line (``python -m acnomdp_envs.demo --help``)."""
    args = build_parser().parse_args(argv)
    rows = run_demo(args.episodes, args.every, args.seed, reward_mode=args.reward_mode)
    print(
        f"ACNOMDP-CartPole-v0 (cost 1.1, bonus, {args.reward_mode}), "
        f"measuring every {args.every} env steps"
    )
    header = (
        f"{'episode':>7} {'paid':>8} {'costed':>8} {'true ext':>8} {'withheld':>8}"
        f" {'steps':>6} {'measured':>8}  measured:unmeasured"
    )
    print(header)
    for r in rows:
        print(
            f"{r['episode']:>7} {r['paid']:>8.1f} {r['costed_return']:>8.1f}"
            f" {r['extrinsic_return']:>8.1f} {r['withheld']:>8.1f} {r['env_steps']:>6}"
            f" {r['measurements']:>8}  1:{r['ratio']:.2f}"
        )


if __name__ == "__main__":
    main()
