"""Readers of recorded team logs (ROS bags, tables) and the writer of simulated ones.

``read_log(path, team)`` is the entry point; ``docs/logs.md`` documents the formats.
"""

from coopdiag.io.logs.read import default_team_file, read_log

__all__ = ["default_team_file", "read_log"]
