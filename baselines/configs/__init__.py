"""The paper's settings, one module per env and agent (``<env>_<agent>.py``).

Each module defines ``RUN`` (:class:`~baselines.config.RunConfig`) and ``DQN``
(:class:`~baselines.config.DQNConfig`). Budgets are the paper's numbers counted in
env steps (the paper counted decisions, which gave DMSOA up to K times more
interaction).

Example:
    >>> from baselines.configs import get_config
    >>> run, dqn = get_config("ACNOMDP-CartPole-v0", "dmsoa")
    >>> run.total_env_steps, dqn.n_step, dqn.lr
    (500000, 3, 0.001)
"""

from __future__ import annotations

import dataclasses
import importlib

from baselines.config import AgentName, DQNConfig, RunConfig

#: env id -> the module prefix in this package.
ENV_MODULES = {
    "ACNOMDP-CartPole-v0": "cartpole",
    "ACNOMDP-Acrobot-v0": "acrobot",
    "ACNOMDP-LunarLander-v0": "lunarlander",
    "ACNOMDP-Pong-v0": "pong",
}


def variants(prefix: str, agent: AgentName) -> list[str]:
    """The named variants beside the paper's ``<prefix>_<agent>.py`` (``..._<variant>.py``).

    Example:
        >>> variants("pong", "dmsoa")
        ['lean']
    """
    from importlib import resources

    head = f"{prefix}_{agent}_"
    names = (p.name for p in resources.files(__name__).iterdir())
    return sorted(n[len(head) : -3] for n in names if n.startswith(head) and n.endswith(".py"))


def get_config(env_id: str, agent: AgentName, variant: str = "") -> tuple[RunConfig, DQNConfig]:
    """The default configs of ``agent`` on ``env_id`` (``variant``: e.g. ``"lean"``).

    Ids without a file of their own get the CartPole settings (vector observations)
    or the Pong settings (ALE games), with ``env_id`` filled in.
    """
    if agent not in ("osmboa", "dmsoa"):
        raise ValueError(f"agent must be 'osmboa' or 'dmsoa'; got {agent!r}")
    prefix = ENV_MODULES.get(env_id)
    if prefix is None:
        import gymnasium as gym

        import acnomdp_envs  # noqa: F401

        env = gym.make(env_id)  # raises for an unknown id
        prefix = "pong" if len(env.observation_space.shape or ()) == 3 else "cartpole"
        env.close()
    name = f"{prefix}_{agent}"
    if variant:
        known = variants(prefix, agent)
        if variant not in known:
            raise ValueError(f"config variant {variant!r} of {name} is not one of {known}")
        name += f"_{variant}"
    module = importlib.import_module(f"baselines.configs.{name}")
    run: RunConfig = dataclasses.replace(module.RUN, env_id=env_id, agent=agent)
    return run, module.DQN
