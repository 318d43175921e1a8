"""Diagnosis of recorded robot logs: the team file and the pipeline over a TeamLog."""

from coopdiag.logs.team import TeamConfig

__all__ = ["TeamConfig"]
