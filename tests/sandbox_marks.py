"""The skip mark for tests that run agents in the sandbox.

Without bubblewrap those tests skip; CI sets ``ACNOMDP_REQUIRE_SANDBOX=1`` so that a
sandbox that cannot start fails the run instead of skipping it.
"""

from __future__ import annotations

import os

import pytest

from leaderboard.sandbox import sandbox_problem

PROBLEM = sandbox_problem()
if PROBLEM is not None and os.environ.get("ACNOMDP_REQUIRE_SANDBOX") == "1":
    raise RuntimeError(f"ACNOMDP_REQUIRE_SANDBOX=1 but {PROBLEM}")

needs_sandbox = pytest.mark.skipif(PROBLEM is not None, reason=f"no agent sandbox: {PROBLEM}")
