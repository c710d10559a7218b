"""Runnable examples of third-party agents for the leaderboard."""
