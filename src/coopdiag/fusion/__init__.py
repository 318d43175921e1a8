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
from coopdiag.fusion.result import CalibrationEstimate, FusionResult

__all__ = [
    "CalibrationEstimate",
    "CommandRecords",
    "FusionResult",
    "ImuRecords",
    "OdometryRecords",
    "RangeRecords",
    "RobotStreams",
    "TeamLog",
    "TruthRecords",
]
