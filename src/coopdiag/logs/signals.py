"""Streams of a log put on the fusion time grid: models, commands, observer outputs.

One job: turn a robot's records (:mod:`coopdiag.fusion.records`) and the fused poses
(:class:`~coopdiag.fusion.result.FusionResult`) into the arrays its observer runs on, on the
fusion grid. Commands are held (zero-order hold, what the robot's controller does), the
other streams are interpolated linearly; what is missing or stale is marked invalid, never
filled silently.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from coopdiag.errors import DimensionError, MissingMeasurementError
from coopdiag.fusion.records import CommandRecords, RobotStreams
from coopdiag.fusion.result import FusionResult
from coopdiag.models.kinematic import KinematicRobot
from coopdiag.models.registry import robot_kind, robot_kind_names
from coopdiag.models.robot import RobotModel

__all__ = [
    "HeldCommands",
    "hold_commands",
    "interpolate",
    "model_for",
    "observer_outputs_for",
    "unwrap_finite",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def model_for(kind: str) -> RobotModel:
    """The robot model a team file's ``model`` names (:mod:`coopdiag.models.registry`).

    Parameters
    ----------
    kind : str
        A registered robot kind: ``"omni3"``, ``"unicycle"``, ``"kinematic-unicycle"``,
        ``"kinematic-omni"`` or one registered since.

    Returns
    -------
    RobotModel
        The kind built with its default coefficients (``Omni3()``: Table 1's parameters).

    Raises
    ------
    ArgumentError
        An unknown kind.
    """
    k = robot_kind(kind)
    return k.build(k.coefficient_sets[0] if k.coefficient_sets else "")


def interpolate(t: FloatArray, values: FloatArray, grid: FloatArray) -> FloatArray:
    """Linear interpolation of ``values`` (n, ...) at ``grid``; NaN outside ``[t0, t_end]``."""
    v = np.asarray(values, dtype=np.float64).reshape(t.shape[0], -1)
    out = np.full((grid.shape[0], v.shape[1]), np.nan)
    if t.size == 0:
        return out.reshape((grid.shape[0], *values.shape[1:]))
    inside = (grid >= t[0]) & (grid <= t[-1])
    for j in range(v.shape[1]):
        out[inside, j] = np.interp(grid[inside], t, v[:, j])
    return out.reshape((grid.shape[0], *values.shape[1:]))


def unwrap_finite(angle: FloatArray) -> FloatArray:
    """``np.unwrap`` over the finite samples of ``angle`` (T,), NaN kept in place."""
    a = np.asarray(angle, dtype=np.float64).copy()
    ok = np.isfinite(a)
    if np.any(ok):
        a[ok] = np.unwrap(a[ok])
    return a


@dataclass(frozen=True)
class HeldCommands:
    """A robot's commands on the grid.

    Attributes
    ----------
    values : ndarray, shape (T, m)
        The model's inputs, held from the latest command (NaN before the first).
    fresh : ndarray of bool, shape (T,)
        A command at most ``timeout`` old exists.
    gaps : int
        Number of stretches between consecutive commands longer than the timeout.
    longest_gap : float
        Longest time between consecutive commands (s).
    """

    values: FloatArray
    fresh: BoolArray
    gaps: int
    longest_gap: float


def hold_commands(
    cmd: CommandRecords, model: RobotModel, grid: FloatArray, timeout: float, robot: str
) -> HeldCommands:
    """Resample a robot's commands onto ``grid`` by zero-order hold, with a staleness check.

    Parameters
    ----------
    cmd : CommandRecords
        ``kind="twist"`` for the kinematic models, ``"effort"`` for the dynamic ones.
    model : RobotModel
        The robot's model.
    grid : ndarray, shape (T,)
        Fusion times (s).
    timeout : float
        A command older than this (s) is stale.
    robot : str
        Name, for messages.

    Returns
    -------
    HeldCommands

    Raises
    ------
    DimensionError
        The command kind does not fit the model (twists for a torque model or efforts for a
        kinematic one), or the command width is not the model's.
    """
    # a question about the model object (it converts twists: inputs_from_twist); the
    # registry guarantees its kinematic kinds are exactly the KinematicRobot classes
    kinematic = isinstance(model, KinematicRobot)
    kind = type(model).__name__
    if kinematic and cmd.kind != "twist":
        raise DimensionError(
            f"robot {robot}: a kinematic model ({kind}) takes velocity commands "
            f"(geometry_msgs/msg/Twist), the log's commands are {cmd.kind}s; point "
            f"topics.cmd at the cmd_vel topic or set model to one of "
            f"{list(robot_kind_names('dynamic'))}"
        )
    if not kinematic and cmd.kind != "effort":
        raise DimensionError(
            f"robot {robot}: model {kind} takes wheel torques (sensor_msgs/msg/JointState "
            f"effort), the log's commands are {cmd.kind}s; set model to one of "
            f"{list(robot_kind_names('kinematic'))} for a cmd_vel robot"
        )
    if kinematic:
        assert isinstance(model, KinematicRobot)
        if cmd.values.shape[1] != 3:
            raise DimensionError(
                f"robot {robot}: twist commands need 3 columns (vx, vy, wz), received "
                f"{cmd.values.shape[1]}"
            )
        u = model.inputs_from_twist(cmd.values)
    else:
        if cmd.values.shape[1] != model.n_inputs:
            raise DimensionError(
                f"robot {robot}: model {kind} has {model.n_inputs} wheel torques, the log's "
                f"efforts have {cmd.values.shape[1]} joints; list only the driven wheels"
            )
        u = np.asarray(cmd.values, dtype=np.float64)
    T, m = grid.shape[0], u.shape[1]
    idx = np.searchsorted(cmd.t, grid, side="right") - 1
    has = idx >= 0
    values = np.full((T, m), np.nan)
    values[has] = u[idx[has]]
    age = np.full(T, np.inf)
    age[has] = grid[has] - cmd.t[idx[has]]
    fresh = has & (age <= timeout) & np.all(np.isfinite(values), axis=1)
    d = np.diff(cmd.t) if cmd.t.size > 1 else np.zeros(0)
    return HeldCommands(values, fresh, int(np.sum(d > timeout)),
                        float(d.max()) if d.size else 0.0)


def observer_outputs_for(
    model: RobotModel, streams: RobotStreams, fusion: FusionResult, i: int
) -> tuple[FloatArray, list[str]]:
    """The measured outputs ``y`` (T, n) of robot ``i`` for ``C = model.C_full``.

    Kinematic models: ``[x, y, yaw, yaw_rate]``; dynamic models:
    ``[x, y, phi, x_dot, y_dot, phi_dot]``. The pose is the fused causal estimate (the
    observer runs forward in time), the heading unwrapped (continuous). The yaw rate is the
    gyro where the robot has an IMU, else the estimator's ``wz``, else the odometry's, else
    finite differences of the heading; the world velocity is the
    estimator's body velocity (odometry corrected for its bias) rotated by the heading,
    else the odometry twist rotated.

    Parameters
    ----------
    model : RobotModel
    streams : RobotStreams
    fusion : FusionResult
    i : int
        Robot index.

    Returns
    -------
    y : ndarray, shape (T, n)
        NaN where a stream is missing or the robot is not localized.
    notes : list of str
        Which source each rate came from.

    Raises
    ------
    MissingMeasurementError
        A torque model without any velocity source (no odometry).
    """
    grid = fusion.time
    pose = np.asarray(fusion.pose_causal[:, i, :], dtype=np.float64).copy()
    pose[~fusion.localized[:, i]] = np.nan
    yaw = unwrap_finite(pose[:, 2])
    notes: list[str] = []
    vel = np.asarray(fusion.velocity[:, i, :], dtype=np.float64)
    if streams.imu is not None and streams.imu.t.size > 1:
        rate = interpolate(streams.imu.t, streams.imu.gyro_z, grid)
        notes.append("yaw rate from the gyro")
    elif np.any(np.isfinite(vel[:, 2])):
        rate = vel[:, 2].copy()
        notes.append("yaw rate from the estimator's velocity")
    elif streams.odometry is not None and streams.odometry.t.size > 1:
        rate = interpolate(streams.odometry.t, streams.odometry.twist[:, 2], grid)
        notes.append("yaw rate from the odometry twist")
    else:
        rate = np.gradient(yaw, grid) if grid.size > 1 else np.zeros_like(yaw)
        notes.append("yaw rate from the fused heading (finite differences)")
    if isinstance(model, KinematicRobot):  # its state layout, [x, y, yaw, yaw_rate]
        return np.stack([pose[:, 0], pose[:, 1], yaw, rate], axis=1), notes
    body = vel[:, :2]
    if not np.any(np.isfinite(body)):
        odo = streams.odometry
        if odo is None or odo.t.size < 2:
            raise MissingMeasurementError(
                f"robot {fusion.robots[i]}: model {type(model).__name__} needs the velocity "
                "(the observer's outputs include x_dot, y_dot); the log has no odometry for "
                "it: add topics.odom or use a kinematic model"
            )
        body = interpolate(odo.t, odo.twist[:, :2], grid)
        notes.append("velocity from the odometry twist")
    c, s = np.cos(yaw), np.sin(yaw)
    vxw = c * body[:, 0] - s * body[:, 1]
    vyw = s * body[:, 0] + c * body[:, 1]
    return np.stack([pose[:, 0], pose[:, 1], yaw, vxw, vyw, rate], axis=1), notes
