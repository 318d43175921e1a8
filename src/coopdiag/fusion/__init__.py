"""Asynchronous fusion of recorded or live robot streams (odometry, commands, ranges)."""

from coopdiag.fusion.records import (
    CommandRecords,
    ImuRecords,
    OdometryRecords,
    RangeRecords,
    RobotStreams,
    TeamLog,
    TruthRecords,
)

__all__ = [
    "CommandRecords",
    "ImuRecords",
    "OdometryRecords",
    "RangeRecords",
    "RobotStreams",
    "TeamLog",
    "TruthRecords",
]
