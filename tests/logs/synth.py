"""A small synthetic recorded team (truth + noise), built directly as the contracts.

``synthetic_log`` returns a :class:`TeamLog`, its :class:`TeamConfig` and a
:class:`FusionResult` made from the true trajectory plus noise (what an estimator would
return), so the diagnosis and the writers are tested without a reader or an estimator.
Robots: ``alpha`` (kinematic-unicycle, nominal), ``beta`` (kinematic-omni, a velocity
deficit on vx from ``T0 + fault_at``), ``gamma`` (kinematic-omni, no command topic).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from coopdiag.fusion.records import (
    CommandRecords,
    ImuRecords,
    OdometryRecords,
    RangeRecords,
    RobotStreams,
    TeamLog,
    TruthRecords,
)
from coopdiag.fusion.result import FusionResult
from coopdiag.logs.team import TeamConfig

#: the log's clock starts here (an epoch time: results must not shift it)
T0 = 1_700_000_000.0


def team_config(**diagnosis: Any) -> TeamConfig:
    d = {"startup": 2.0, "nominal_duration": 8.0}
    d.update(diagnosis)
    return TeamConfig.model_validate({
        "robots": [
            {"name": "alpha", "model": "kinematic-unicycle", "id": 11,
             "topics": {"cmd": "/alpha/cmd_vel", "odom": "/alpha/odom", "imu": "/alpha/imu"}},
            {"name": "beta", "model": "kinematic-omni", "id": 12,
             "topics": {"cmd": "/beta/cmd_vel", "odom": "/beta/odom"}},
            {"name": "gamma", "model": "kinematic-omni", "id": 13,
             "topics": {"odom": "/gamma/odom"}},
        ],
        "beacons": [{"id": 1, "x": 0.0, "y": 0.0}, {"id": 2, "x": 10.0, "y": 0.0},
                    {"id": 3, "x": 0.0, "y": 10.0}],
        "diagnosis": d,
    })


def _commands(t: np.ndarray, i: int) -> np.ndarray:
    """Body twists (vx, vy, wz) of robot i at times t."""
    tw = np.zeros((t.size, 3))
    tw[:, 0] = 0.4 + 0.1 * np.sin(0.3 * t + i)
    if i == 1:
        tw[:, 1] = 0.15 * np.cos(0.4 * t)
    tw[:, 2] = 0.3 * np.sin(0.2 * t + 2 * i)
    return tw


def synthetic_log(
    duration: float = 30.0, dt: float = 0.05, fault_at: float | None = 18.0,
    deficit: float = -0.12, seed: int = 0, noise: float = 0.003,
    extra: tuple[tuple[int, float, float, float], ...] = (),
) -> tuple[TeamLog, TeamConfig, FusionResult]:
    """``extra``: more faults on beta, ``(actuator, start, end, size)`` (s after T0)."""
    rng = np.random.default_rng(seed)
    team = team_config()
    R = 3
    fine = 0.005
    tf = np.arange(0.0, duration + fine / 2, fine)
    t_cmd = np.arange(0.013, duration, 0.1)  # 10 Hz commands, off the grid
    X = np.zeros((tf.size, R, 3))
    X[0] = [[2.0, 2.0, 0.3], [5.0, 3.0, 1.0], [3.0, 6.0, -0.5]]
    achieved = np.zeros((tf.size, R, 3))
    for i in range(R):
        idx = np.clip(np.searchsorted(t_cmd, tf, side="right") - 1, 0, None)
        tw = _commands(t_cmd, i)[idx]
        tw[tf < t_cmd[0]] = 0.0
        if i == 1 and fault_at is not None:
            tw[tf >= fault_at, 0] += deficit
        if i == 1:
            for j, a, b, size in extra:
                tw[(tf >= a) & (tf < b), j] += size
        achieved[:, i] = tw
    for k in range(tf.size - 1):  # exact for a held twist over the small step
        yaw = X[k, :, 2]
        c, s = np.cos(yaw), np.sin(yaw)
        v = achieved[k]
        X[k + 1, :, 0] = X[k, :, 0] + fine * (c * v[:, 0] - s * v[:, 1])
        X[k + 1, :, 1] = X[k, :, 1] + fine * (s * v[:, 0] + c * v[:, 1])
        X[k + 1, :, 2] = X[k, :, 2] + fine * v[:, 2]
    step = round(dt / fine)
    grid_i = np.arange(0, tf.size, step)
    grid = tf[grid_i]
    pose = X[grid_i].copy()
    pose[..., 2] = np.angle(np.exp(1j * pose[..., 2]))  # wrapped, as an estimator reports
    sig = np.array([noise, noise, noise / 2])
    best = pose + rng.normal(size=pose.shape) * sig
    causal = pose + rng.normal(size=pose.shape) * sig * 1.5
    vel = achieved[grid_i] + rng.normal(size=pose.shape) * 0.01
    localized = np.ones((grid.size, R), dtype=bool)
    localized[grid < 0.5] = False
    for a in (best, causal):
        a[~localized] = np.nan
    fusion = FusionResult(
        robots=("alpha", "beta", "gamma"), time=T0 + grid, pose=best, pose_causal=causal,
        pose_std=np.broadcast_to(sig, pose.shape).copy(), velocity=vel, localized=localized,
        consistency={"nis_mean": 1.02},
    )
    streams = []
    t_imu = np.arange(0.0, duration, 0.02)
    for i in range(R):
        cmd = None
        if i < 2:
            cmd = CommandRecords(T0 + t_cmd, _commands(t_cmd, i), "twist")
        imu = None
        if i == 0:
            w = np.interp(t_imu, tf, achieved[:, i, 2]) + rng.normal(size=t_imu.size) * 0.005
            imu = ImuRecords(T0 + t_imu, w, np.zeros((t_imu.size, 2)))
        odo = OdometryRecords(T0 + grid, pose[:, i], vel[:, i])
        truth = TruthRecords(T0 + tf[::4], X[::4, i])
        streams.append(RobotStreams(odometry=odo, commands=cmd, imu=imu, truth=truth))
    empty_i = np.zeros(0, dtype=np.int64)
    ranges = RangeRecords(np.zeros(0), empty_i, empty_i.copy(), np.zeros(0), np.zeros(0))
    log = TeamLog(robots=("alpha", "beta", "gamma"),
                  beacons=np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]]), ranges=ranges,
                  streams=tuple(streams), dropped={"nan": 2}, source="synthetic")
    return log, team, fusion


def torque_log(
    model_kind: str = "omni3", duration: float = 14.0, dt: float = 0.02,
    fault: tuple[int, float, float] | None = None, seed: int = 0,
) -> tuple[TeamLog, TeamConfig, FusionResult]:
    """One torque-driven robot (JointState efforts) with odometry and a gyro.

    ``fault = (wheel, start, size)`` adds ``size`` N m to that wheel's torque from ``start``.
    """
    from coopdiag.logs.signals import model_for

    rng = np.random.default_rng(seed)
    model = model_for(model_kind)
    m = model.n_inputs
    team = TeamConfig.model_validate({
        "robots": [{"name": "rho", "model": model_kind, "id": 5,
                    "topics": {"cmd": "/rho/joint_commands", "odom": "/rho/odom",
                               "imu": "/rho/imu"}}],
        "diagnosis": {"startup": 2.0, "nominal_duration": 6.0},
    })
    fine = 0.005
    tf = np.arange(0.0, duration + fine / 2, fine)
    t_cmd = np.arange(0.0, duration, 0.05)
    cmd = 0.004 * np.sin(np.outer(t_cmd, 0.3 + 0.2 * np.arange(m)) + np.arange(m))
    idx = np.clip(np.searchsorted(t_cmd, tf, side="right") - 1, 0, None)
    u = cmd[idx]
    if fault is not None:
        j, start, size = fault
        u[tf >= start, j] += size
    X = np.zeros((tf.size, 6))
    X[0, :3] = [3.0, 4.0, 0.5]
    for k in range(tf.size - 1):  # RK4 with the torque held over the small step
        x = X[k]
        k1 = model.f(x, u[k])
        k2 = model.f(x + 0.5 * fine * k1, u[k])
        k3 = model.f(x + 0.5 * fine * k2, u[k])
        k4 = model.f(x + fine * k3, u[k])
        X[k + 1] = x + fine / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    gi = np.arange(0, tf.size, round(dt / fine))
    grid, Xg = tf[gi], X[gi]
    yaw = Xg[:, 2]
    c, s = np.cos(yaw), np.sin(yaw)
    body = np.stack([c * Xg[:, 3] + s * Xg[:, 4], -s * Xg[:, 3] + c * Xg[:, 4], Xg[:, 5]], 1)
    pose = np.stack([Xg[:, 0], Xg[:, 1], np.angle(np.exp(1j * yaw))], 1)
    noisy = pose + rng.normal(size=pose.shape) * [0.002, 0.002, 0.001]
    vel = body + rng.normal(size=body.shape) * 0.002
    fusion = FusionResult(
        robots=("rho",), time=T0 + grid, pose=noisy[:, None], pose_causal=noisy[:, None],
        pose_std=np.full((grid.size, 1, 3), 0.002), velocity=vel[:, None],
        localized=np.ones((grid.size, 1), dtype=bool),
    )
    imu = ImuRecords(T0 + grid, body[:, 2] + rng.normal(size=grid.size) * 0.002,
                     np.zeros((grid.size, 2)))
    streams = (RobotStreams(odometry=OdometryRecords(T0 + grid, pose, body),
                            commands=CommandRecords(T0 + t_cmd, cmd, "effort"), imu=imu,
                            truth=TruthRecords(T0 + grid, pose)),)
    e = np.zeros(0, dtype=np.int64)
    log = TeamLog(("rho",), np.zeros((0, 2)),
                  RangeRecords(np.zeros(0), e, e.copy(), np.zeros(0), np.zeros(0)), streams)
    return log, team, fusion
