"""Synthetic recorded team logs (TDMA ranging, biased odometry) for tests and benchmarks.

:func:`synthetic_team_log` draws a :class:`~coopdiag.fusion.records.TeamLog` the way a real
team records it, without the simulator: robots drive circles (the paper's geometry by
default: beacons (0, 0), (5, 8), (10, 0)), one range pair per TDMA slot, odometry on its
own clock with white noise, a velocity scale error and a drifting yaw-rate bias, an optional
gyro, twist commands, ground truth. The range model is ``measured = scale * true + offset +
noise`` per robot device (``measured`` by the robot's radio; a robot-robot range uses the
initiating robot's device, the ``src`` end), plus optional NLOS outliers (a positive
excess). Everything is drawn from one seed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from coopdiag.errors import ArgumentError
from coopdiag.fusion.records import (
    CommandRecords,
    ImuRecords,
    OdometryRecords,
    RangeRecords,
    RobotStreams,
    TeamLog,
    TruthRecords,
)

__all__ = ["PAPER_BEACONS", "SyntheticTruth", "synthetic_team_log"]

FloatArray = NDArray[np.float64]

#: The paper's beacons (m).
PAPER_BEACONS = np.array([[0.0, 0.0], [5.0, 8.0], [10.0, 0.0]])
_PAPER_CENTERS = np.array([[4.0, 2.5], [6.5, 3.5], [3.0, 4.5]])


@dataclass(frozen=True)
class SyntheticTruth:
    """The hidden parameters a synthetic log was drawn with (for checking an estimator).

    Parameters
    ----------
    scale, offset : (R,) float
        Range model of each robot's device, ``measured = scale * true + offset``.
    heading0 : (R,) float
        True initial headings (rad).
    velocity_scale : (R,) float
        ``true body velocity = velocity_scale * odometry velocity``.
    yaw_rate_bias : (T_odom, R) float
        Bias of the yaw-rate source (gyro if ``imu_rate`` else odometry ``wz``) at the
        odometry times: ``measured = true + bias``.
    outlier : (m,) bool
        Ranges that carry an NLOS excess.
    sigma : float
        Range noise standard deviation (m).
    """

    scale: FloatArray
    offset: FloatArray
    heading0: FloatArray
    velocity_scale: FloatArray
    yaw_rate_bias: FloatArray
    outlier: NDArray[np.bool_]
    sigma: float
    extra: dict[str, float] = field(default_factory=dict)


def _circle_truth(
    t: FloatArray, centers: FloatArray, radius: FloatArray, omega: FloatArray, phase: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Poses (T, R, 3) and body twists (T, R, 3) of robots on circles (CCW if omega > 0)."""
    ang = phase[None, :] + omega[None, :] * t[:, None]
    x = centers[None, :, 0] + radius[None, :] * np.cos(ang)
    y = centers[None, :, 1] + radius[None, :] * np.sin(ang)
    yaw = ang + np.sign(omega)[None, :] * np.pi / 2
    pose = np.stack([x, y, np.angle(np.exp(1j * yaw))], axis=-1)
    speed = np.abs(omega) * radius
    twist = np.zeros_like(pose)
    twist[..., 0] = speed[None, :]
    twist[..., 2] = omega[None, :]
    return pose, twist


def synthetic_team_log(
    n_robots: int = 3,
    duration: float = 60.0,
    *,
    seed: int = 0,
    beacons: FloatArray | None = None,
    slot_rate: float = 30.0,
    robot_pairs: bool = True,
    odom_rate: float = 50.0,
    imu_rate: float | None = None,
    cmd_rate: float = 20.0,
    sigma: float = 0.1,
    scale: float | FloatArray = 1.05,
    offset: float | FloatArray = 0.05,
    odom_velocity_noise: float = 0.02,
    odom_yaw_rate_noise: float = 0.02,
    velocity_scale: float | FloatArray = 1.02,
    yaw_rate_bias: float = 0.01,
    bias_walk: float = 0.0005,
    outlier_rate: float = 0.0,
    outlier_excess: float = 2.0,
    commands_only: tuple[int, ...] = (),
    heading0: FloatArray | None = None,
    range_gaps: tuple[tuple[float, float], ...] = (),
    radius: float = 1.5,
    speed: float = 0.4,
) -> tuple[TeamLog, SyntheticTruth]:
    """Draw a recorded team log with TDMA ranging and biased odometry.

    Parameters
    ----------
    n_robots : int
        Robots; up to 3 use the paper-like circle centres, more get random centres inside
        the beacons' bounding box.
    duration : float
        Log length (s).
    seed : int
        Every random draw comes from ``numpy.random.default_rng(seed)``.
    beacons : (b, 2) float, optional
        Beacon positions; default the paper's three.
    slot_rate : float
        TDMA slots per second for the whole team; each slot measures one pair, pairs in a
        shuffled round-robin over all robot-beacon (and robot-robot) pairs.
    robot_pairs : bool
        Include robot-robot pairs in the schedule.
    odom_rate, imu_rate, cmd_rate : float
        Stream rates (Hz); ``imu_rate=None``: no gyro.
    sigma : float
        Range noise standard deviation (m).
    scale, offset : float or (R,) float
        Range model per robot device.
    odom_velocity_noise, odom_yaw_rate_noise : float
        White noise standard deviation on each odometry twist sample (m/s, rad/s); the gyro
        uses the yaw-rate value.
    velocity_scale : float or (R,) float
        True velocity = velocity_scale * odometry velocity.
    yaw_rate_bias, bias_walk : float
        Initial yaw-rate bias (rad/s, each robot drawn in ``±yaw_rate_bias``) and its random
        walk density (rad/s/√s).
    outlier_rate, outlier_excess : float
        Probability of an NLOS range and its mean positive excess (m, exponential).
    commands_only : tuple of int
        Robots that log no odometry (only their twist commands, which the robot tracks with
        the velocity scale error).
    heading0 : (R,) float, optional
        Initial headings; default from the circle phase. The circle phase is set so the
        robot starts with this heading.
    range_gaps : tuple of (t0, t1)
        Intervals without any range.
    radius, speed : float
        Circle radius (m) and speed (m/s).

    Returns
    -------
    TeamLog, SyntheticTruth
    """
    if n_robots < 1 or duration <= 0 or slot_rate <= 0 or odom_rate <= 0:
        raise ArgumentError(
            "synthetic_team_log: n_robots >= 1, duration > 0 and positive rates required"
        )
    rng = np.random.default_rng(seed)
    B = PAPER_BEACONS if beacons is None else np.asarray(beacons, dtype=np.float64)
    nb, R = B.shape[0], n_robots
    if R <= 3:
        centers = _PAPER_CENTERS[:R].copy()
    else:
        lo, hi = B.min(axis=0) + 2.0, B.max(axis=0) - 2.0
        centers = lo + rng.random((R, 2)) * (hi - lo)
        centers[:, 1] = np.minimum(centers[:, 1], 0.6 * B[:, 1].max())
    rad = np.full(R, radius)
    omega = (speed / radius) * np.where(np.arange(R) % 2 == 0, 1.0, -1.0)
    if heading0 is None:
        phase = rng.uniform(-np.pi, np.pi, R)
    else:
        h0 = np.asarray(heading0, dtype=np.float64)
        phase = h0 - np.sign(omega) * np.pi / 2
    sc = np.broadcast_to(np.asarray(scale, dtype=np.float64), (R,)).copy()
    of = np.broadcast_to(np.asarray(offset, dtype=np.float64), (R,)).copy()
    vs = np.broadcast_to(np.asarray(velocity_scale, dtype=np.float64), (R,)).copy()

    # --- odometry clock: truth and measured twist -------------------------------------
    dt_o = 1.0 / odom_rate
    t_o = np.arange(0.0, duration, dt_o) + rng.uniform(0, dt_o)
    pose_t, twist_t = _circle_truth(t_o, centers, rad, omega, phase)
    b0 = rng.uniform(-yaw_rate_bias, yaw_rate_bias, R)
    walk = np.cumsum(rng.normal(0.0, bias_walk * np.sqrt(dt_o), (t_o.size, R)), axis=0)
    bias = b0[None, :] + walk
    streams = []
    for r in range(R):
        tw = twist_t[:, r, :] / np.array([vs[r], vs[r], 1.0])
        tw = tw + rng.normal(0.0, 1.0, tw.shape) * np.array(
            [odom_velocity_noise, odom_velocity_noise, odom_yaw_rate_noise]
        )
        imu = None
        if imu_rate is not None:
            t_i = np.arange(0.0, duration, 1.0 / imu_rate) + rng.uniform(0, 1.0 / imu_rate)
            w_true = np.interp(t_i, t_o, twist_t[:, r, 2])
            gz = (
                w_true
                + np.interp(t_i, t_o, bias[:, r])
                + rng.normal(0.0, odom_yaw_rate_noise, t_i.size)
            )
            imu = ImuRecords(t=t_i, gyro_z=gz, accel=rng.normal(0.0, 0.05, (t_i.size, 2)))
        else:
            tw[:, 2] += bias[:, r]
        # dead-reckoned odometry pose in the odometry frame (starts at the origin)
        yaw = np.concatenate([[0.0], np.cumsum(tw[:-1, 2] * dt_o)])
        vx = tw[:, 0] * np.cos(yaw) - tw[:, 1] * np.sin(yaw)
        vy = tw[:, 0] * np.sin(yaw) + tw[:, 1] * np.cos(yaw)
        px = np.concatenate([[0.0], np.cumsum(vx[:-1] * dt_o)])
        py = np.concatenate([[0.0], np.cumsum(vy[:-1] * dt_o)])
        odom: OdometryRecords | None = OdometryRecords(
            t=t_o.copy(), pose=np.stack([px, py, np.angle(np.exp(1j * yaw))], 1), twist=tw
        )
        cmd = None
        t_c = np.arange(0.0, duration, 1.0 / cmd_rate)
        cv = twist_t[:, r, :] / np.array([vs[r], vs[r], 1.0])
        cmd_vals = np.stack([np.interp(t_c, t_o, cv[:, k]) for k in range(3)], 1)
        cmd = CommandRecords(t=t_c, values=cmd_vals, kind="twist")
        if r in commands_only:
            odom = None
        streams.append(
            RobotStreams(
                odometry=odom,
                commands=cmd,
                imu=imu,
                truth=TruthRecords(t=t_o.copy(), pose=pose_t[:, r, :].copy()),
            )
        )

    # --- TDMA ranging -------------------------------------------------------------------
    pairs = [(b, nb + r) for r in range(R) for b in range(nb)]
    if robot_pairs:
        pairs += [(nb + i, nb + j) for i in range(R) for j in range(i + 1, R)]
    P = np.array(pairs, dtype=np.int64)
    order = rng.permutation(len(pairs))
    t_s = np.arange(0.0, duration, 1.0 / slot_rate) + 0.5 / slot_rate
    keep = np.ones(t_s.size, dtype=bool)
    for a, b in range_gaps:
        keep &= ~((t_s >= a) & (t_s < b))
    slot_pair = P[order[np.arange(t_s.size) % len(pairs)]]
    t_s, slot_pair = t_s[keep], slot_pair[keep]
    # the robot end initiates (src); a robot-robot pair alternates its initiator
    flip = (slot_pair[:, 0] >= nb) & (rng.random(t_s.size) < 0.5)
    src = np.where(flip, slot_pair[:, 0], slot_pair[:, 1])
    dst = np.where(flip, slot_pair[:, 1], slot_pair[:, 0])
    # true positions at the slot times
    pos_s, _ = _circle_truth(t_s, centers, rad, omega, phase)
    nodes = np.concatenate([np.broadcast_to(B, (t_s.size, nb, 2)), pos_s[..., :2]], axis=1)
    k = np.arange(t_s.size)
    d_true = np.linalg.norm(nodes[k, src] - nodes[k, dst], axis=1)
    dev = src - nb
    outl = rng.random(t_s.size) < outlier_rate
    meas = sc[dev] * d_true + of[dev] + rng.normal(0.0, sigma, t_s.size)
    meas = meas + outl * rng.exponential(outlier_excess, t_s.size)
    ranges = RangeRecords(
        t=t_s,
        src=src.astype(np.int64),
        dst=dst.astype(np.int64),
        range=meas,
        variance=np.full(t_s.size, np.nan),
    )
    log = TeamLog(
        robots=tuple(f"r{i}" for i in range(R)),
        beacons=B.copy(),
        ranges=ranges,
        streams=tuple(streams),
        source=f"synthetic(seed={seed})",
    )
    truth = SyntheticTruth(
        scale=sc,
        offset=of,
        heading0=pose_t[0, :, 2].copy(),
        velocity_scale=vs,
        yaw_rate_bias=bias,
        outlier=outl,
        sigma=sigma,
    )
    return log, truth
