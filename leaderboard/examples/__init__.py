"""Example third-party agents, installed with the package.

``leaderboard.examples.lean_agent:LeanAgent`` (a CartPole agent by hand that measures
every N steps) and the plain-function policies of ``leaderboard.examples.policies`` for
``leaderboard.adapters:CallableAgent``, importable from a wheel install, from any
directory::

    acnomdp-leaderboard run --agent leaderboard.examples.lean_agent:LeanAgent \\
        --entry lean-every-2 --track cartpole-paper --agent-kwargs '{"every": 2}'
"""
