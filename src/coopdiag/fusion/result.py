"""What the asynchronous estimator returns: poses on a time grid, calibration, consistency.

A contract between the estimator (``coopdiag.fusion``) and its users (the log pipeline,
the live agents, the report); it holds data and checks shapes, nothing else.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from coopdiag.errors import DimensionError

__all__ = ["CalibrationEstimate", "FusionResult"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class CalibrationEstimate:
    """One self-calibrated quantity with its uncertainty.

    Parameters
    ----------
    name : str
        ``"scale/<device>"``, ``"offset/<device>"`` (range model
        ``measured = scale * true + offset``), ``"heading0/<robot>"`` (rad),
        ``"odom_bias/<robot>/<channel>"`` ...
    value, std : float
        The estimate at the end of the log and its standard deviation.
    """

    name: str
    value: float
    std: float


@dataclass(frozen=True)
class FusionResult:
    """Fused poses of a team on a time grid.

    Parameters
    ----------
    robots : tuple of str
    time : (T,) float
        Output times (s) on the log's clock.
    pose : (T, R, 3) float
        Best estimate ``x, y, yaw`` in the beacons' frame (smoothed where a smoother runs).
    pose_causal : (T, R, 3) float
        The estimate available at each instant (filter only).
    pose_std : (T, R, 3) float
        Marginal standard deviations of ``pose``.
    velocity : (T, R, 3) float
        Body-frame ``vx, vy, wz`` the estimator used (odometry corrected for its bias).
    localized : (T, R) bool
        False until a robot's pose is determined (initialization), NaN poses there.
    calibration : tuple of CalibrationEstimate
    range_nis : (m,) float
        Normalized innovation squared of each range of the log (NaN: not fused).
    range_accepted : (m,) bool
        The range passed the gate and was fused.
    consistency : dict of str to float
        Summary statistics (e.g. mean NIS, share of NIS inside the 95 % band, NEES where
        truth exists).
    warnings : tuple of str
        What the estimator could not do or trust, one sentence each.
    untrusted : tuple of str
        Robots whose estimate failed the per-robot consistency check (too few of their
        ranges accepted, or their NIS outside the χ² band; ``docs/logs.md``): their poses
        and calibration may be confidently wrong.
    """

    robots: tuple[str, ...]
    time: FloatArray
    pose: FloatArray
    pose_causal: FloatArray
    pose_std: FloatArray
    velocity: FloatArray
    localized: BoolArray
    calibration: tuple[CalibrationEstimate, ...] = ()
    range_nis: FloatArray = field(default_factory=lambda: np.zeros(0))
    range_accepted: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    consistency: dict[str, float] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    untrusted: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        T, R = self.time.shape[0], len(self.robots)
        for name in ("pose", "pose_causal", "pose_std", "velocity"):
            a = getattr(self, name)
            if a.shape != (T, R, 3):
                raise DimensionError(f"FusionResult.{name}: expected {(T, R, 3)}, got {a.shape}")
        if self.localized.shape != (T, R):
            raise DimensionError(
                f"FusionResult.localized: expected {(T, R)}, got {self.localized.shape}"
            )
        if self.range_nis.shape != self.range_accepted.shape:
            raise DimensionError("FusionResult: range_nis and range_accepted differ in shape")
