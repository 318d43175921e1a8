"""A robot translating at 4.7 m/s while it spins at 60 rad/s (the paper's robot after its
torque fault, 100 Hz odometry): the filter stays consistent (no confident wrong position)."""

from __future__ import annotations

import numpy as np
import pytest

from coopdiag.fusion import FusionOptions, fuse, truth_on_grid
from coopdiag.fusion.records import (
    ImuRecords,
    OdometryRecords,
    RangeRecords,
    RobotStreams,
    TeamLog,
    TruthRecords,
)

BEACONS = np.array([[0.0, 0.0], [5.0, 8.0], [10.0, 0.0]])


def _spinning_log(spin: float, seed: int = 0) -> TeamLog:
    rng = np.random.default_rng(seed)
    t = np.arange(0, 30.0 + 1e-9, 0.01)  # 100 Hz odometry and gyro
    om = 2 * np.pi / 4  # 4.7 m/s, as the faulty paper robot flies off
    x, y = 5 + 3 * np.cos(om * t), 3.5 + 3 * np.sin(om * t)
    vx, vy = -3 * om * np.sin(om * t), 3 * om * np.cos(om * t)
    w = np.where(t < 10.0, 0.2, spin)  # spins from 10 s, still circling
    phi = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t))])
    c, s = np.cos(phi), np.sin(phi)
    twist = np.column_stack([c * vx + s * vy, -s * vx + c * vy, w])
    twist += 0.005 * rng.standard_normal(twist.shape)
    tr = np.arange(0, 30.0 + 1e-9, 0.1)  # 10 Hz, three beacons each
    k = np.round(tr / 0.01).astype(int)
    rt = np.repeat(tr, 3)
    dst = np.tile([0, 1, 2], tr.size)
    d = np.hypot(x[k].repeat(3) - BEACONS[dst, 0], y[k].repeat(3) - BEACONS[dst, 1])
    rng_m = d + 0.05 * rng.standard_normal(d.size)
    return TeamLog(
        robots=("a",), beacons=BEACONS,
        ranges=RangeRecords(rt, np.full(rt.size, 3), dst, rng_m, np.full(rt.size, 0.05**2)),
        streams=(RobotStreams(
            odometry=OdometryRecords(t, np.column_stack([x, y, phi]), twist),
            imu=ImuRecords(t, w + 0.005 * rng.standard_normal(t.size), np.zeros((t.size, 2))),
            truth=TruthRecords(t, np.column_stack([x, y, phi]))),),
        source="test")


@pytest.mark.parametrize("spin", [0.2, 60.0])
def test_fast_spin_keeps_the_position_consistent(spin: float) -> None:
    log = _spinning_log(spin)
    res = fuse(log, FusionOptions(sigma=0.05, calibration="none", smoother_lag=0.0))
    truth = truth_on_grid(log, res.time)
    sel = (res.time > 12.0) & (np.arange(res.time.size) % 10 == 5)  # between ranges
    e = np.linalg.norm(res.pose_causal[sel, 0, :2] - truth[sel, 0, :2], axis=-1)
    std = np.linalg.norm(res.pose_std[sel, 0, :2], axis=-1)
    nees = float(np.mean((e / std) ** 2))
    late = log.ranges.t > 12.0
    assert nees < 3.0  # 2 dof: 2 when consistent
    assert res.range_accepted[late].mean() > 0.97
