"""The acnomdp-envs benchmark harness: agent protocol, tracks, scoring, leaderboard."""
