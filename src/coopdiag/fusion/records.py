"""The internal streams of a recorded team: what every log reader produces.

A reader (ROS bag, MCAP, tables, a simulated recording) turns its input into one
:class:`TeamLog`; the estimators and the diagnosis never see a message type. Times are
float seconds on the log's clock (message stamps, not shifted), sorted, finite.

Node indices follow :func:`coopdiag.localize`: ``0 .. n_beacons-1`` are the beacons,
``n_beacons .. n_beacons+n_robots-1`` the robots in the team file's order.

This module is a contract between layers: it holds data and checks its own shape, nothing
else (no I/O, no estimation).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from coopdiag.errors import DimensionError

__all__ = [
    "CommandRecords",
    "ImuRecords",
    "OdometryRecords",
    "RangeRecords",
    "RobotStreams",
    "TeamLog",
    "TruthRecords",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def _check_times(t: FloatArray, name: str) -> None:
    if t.ndim != 1:
        raise DimensionError(f"{name}.t: expected a 1-D array of times, received shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise DimensionError(f"{name}.t: expected finite times, received NaN or inf")
    if t.size > 1 and np.any(np.diff(t) < 0):
        raise DimensionError(f"{name}.t: expected times sorted ascending (readers sort them)")


def _check_rows(a: FloatArray, n: int, cols: int | None, name: str) -> None:
    if a.shape[0] != n or (cols is not None and (a.ndim != 2 or a.shape[1] != cols)):
        want = f"({n},)" if cols is None else f"({n}, {cols})"
        raise DimensionError(f"{name}: expected shape {want}, received {a.shape}")


@dataclass(frozen=True)
class RangeRecords:
    """Range measurements, one per row: ``(t, src, dst, range, variance)``.

    Parameters
    ----------
    t : (m,) float
        Measurement times (s), sorted.
    src, dst : (m,) int
        Node indices (beacons first, then robots) of the two ends; ``src != dst``.
    range : (m,) float
        Measured distance (m), raw (no calibration applied).
    variance : (m,) float
        Variance (m²) the device reported, NaN when it reported none (the team file's
        ``[ranging] sigma`` then applies).
    """

    t: FloatArray
    src: IntArray
    dst: IntArray
    range: FloatArray
    variance: FloatArray

    def __post_init__(self) -> None:
        _check_times(self.t, "ranges")
        m = self.t.shape[0]
        for name in ("src", "dst", "range", "variance"):
            _check_rows(getattr(self, name), m, None, f"ranges.{name}")
        if np.any(self.src == self.dst):
            raise DimensionError("ranges: a measurement from a node to itself")

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass(frozen=True)
class OdometryRecords:
    """Wheel / visual odometry of one robot (``nav_msgs/msg/Odometry``).

    Parameters
    ----------
    t : (n,) float
    pose : (n, 3) float
        ``x, y, yaw`` in the odometry frame (which need not be the beacons' frame).
    twist : (n, 3) float
        Body-frame ``vx, vy, wz`` (m/s, m/s, rad/s).
    """

    t: FloatArray
    pose: FloatArray
    twist: FloatArray

    def __post_init__(self) -> None:
        _check_times(self.t, "odometry")
        _check_rows(self.pose, self.t.shape[0], 3, "odometry.pose")
        _check_rows(self.twist, self.t.shape[0], 3, "odometry.twist")


@dataclass(frozen=True)
class CommandRecords:
    """Commands of one robot.

    Parameters
    ----------
    t : (n,) float
    values : (n, k) float
        ``kind="twist"``: body-frame ``vx, vy, wz`` (``geometry_msgs/msg/Twist`` or
        ``TwistStamped``); ``kind="effort"``: wheel torques (``sensor_msgs/msg/JointState``
        effort), k = the model's number of inputs.
    kind : {"twist", "effort"}
    """

    t: FloatArray
    values: FloatArray
    kind: Literal["twist", "effort"] = "twist"

    def __post_init__(self) -> None:
        _check_times(self.t, "commands")
        _check_rows(self.values, self.t.shape[0], None, "commands.values")
        if self.values.ndim != 2:
            raise DimensionError(
                f"commands.values: expected shape (n, k), received {self.values.shape}"
            )


@dataclass(frozen=True)
class ImuRecords:
    """IMU of one robot (``sensor_msgs/msg/Imu``).

    Parameters
    ----------
    t : (n,) float
    gyro_z : (n,) float
        Yaw rate (rad/s).
    accel : (n, 2) float
        Body-frame ``ax, ay`` (m/s²).
    """

    t: FloatArray
    gyro_z: FloatArray
    accel: FloatArray

    def __post_init__(self) -> None:
        _check_times(self.t, "imu")
        _check_rows(self.gyro_z, self.t.shape[0], None, "imu.gyro_z")
        _check_rows(self.accel, self.t.shape[0], 2, "imu.accel")


@dataclass(frozen=True)
class TruthRecords:
    """Ground truth of one robot, when the log has it (simulations, motion capture).

    Parameters
    ----------
    t : (n,) float
    pose : (n, 3) float
        ``x, y, yaw`` in the beacons' frame.
    """

    t: FloatArray
    pose: FloatArray

    def __post_init__(self) -> None:
        _check_times(self.t, "truth")
        _check_rows(self.pose, self.t.shape[0], 3, "truth.pose")


@dataclass(frozen=True)
class RobotStreams:
    """Everything one robot logged; a stream it did not log is ``None``."""

    odometry: OdometryRecords | None = None
    commands: CommandRecords | None = None
    imu: ImuRecords | None = None
    truth: TruthRecords | None = None


@dataclass(frozen=True)
class TeamLog:
    """A recorded team, as the estimators see it.

    Parameters
    ----------
    robots : tuple of str
        Robot names, in the team file's order.
    beacons : (b, 2) float
        Beacon positions (m), in the team file's order.
    ranges : RangeRecords
        Every range, robot-beacon and robot-robot, node indices as documented above.
    streams : tuple of RobotStreams
        One per robot.
    dropped : dict of str to int
        Messages counted and not fused, by reason (``"nan"``, ``"absurd"``,
        ``"duplicate"``, ``"unknown_node"``, ``"late"`` ...).
    source : str
        What the log was read from (path, format), for the report.
    notes : tuple of str
        What the reader reported about the log (drops by stream, gaps, clock jumps, robots
        never heard); also emitted as :class:`~coopdiag.errors.LogWarning`.
    """

    robots: tuple[str, ...]
    beacons: FloatArray
    ranges: RangeRecords
    streams: tuple[RobotStreams, ...]
    dropped: dict[str, int] = field(default_factory=dict)
    source: str = ""
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if len(self.streams) != len(self.robots):
            raise DimensionError(
                f"TeamLog: {len(self.robots)} robots but {len(self.streams)} stream sets"
            )
        if self.beacons.ndim != 2 or self.beacons.shape[1] != 2:
            raise DimensionError(f"TeamLog.beacons: expected (b, 2), received {self.beacons.shape}")
        k = self.beacons.shape[0] + len(self.robots)
        r = self.ranges
        if len(r) and (min(r.src.min(), r.dst.min()) < 0 or max(r.src.max(), r.dst.max()) >= k):
            raise DimensionError(f"TeamLog.ranges: node indices must lie in [0, {k})")

    @property
    def n_beacons(self) -> int:
        """Number of beacons."""
        return int(self.beacons.shape[0])

    @property
    def n_robots(self) -> int:
        """Number of robots."""
        return len(self.robots)
