"""Asynchronous fusion of recorded or live robot streams (odometry, commands, ranges)."""

from coopdiag.fusion.crlb import FusionCrlb, fusion_crlb
from coopdiag.fusion.estimator import check_log, fuse, truth_on_grid
from coopdiag.fusion.options import FusionOptions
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
from coopdiag.fusion.synthetic import PAPER_BEACONS, SyntheticTruth, synthetic_team_log

__all__ = [
    "PAPER_BEACONS",
    "CalibrationEstimate",
    "CommandRecords",
    "FusionCrlb",
    "FusionOptions",
    "FusionResult",
    "ImuRecords",
    "OdometryRecords",
    "RangeRecords",
    "RobotStreams",
    "SyntheticTruth",
    "TeamLog",
    "TruthRecords",
    "check_log",
    "fuse",
    "fusion_crlb",
    "synthetic_team_log",
    "truth_on_grid",
]
