"""The posterior CRLB of the asynchronous problem against independent truths."""

from __future__ import annotations

import numpy as np
import pytest

import coopdiag as cd
from coopdiag.errors import MissingMeasurementError
from coopdiag.fusion import (
    FusionOptions,
    OdometryRecords,
    RangeRecords,
    RobotStreams,
    TeamLog,
    TruthRecords,
    fusion_crlb,
    synthetic_team_log,
)

TINY = 1e-9


def _quiet(sigma: float, velocity_noise: float = TINY) -> FusionOptions:
    """No calibration, (almost) no process noise except the velocity density given."""
    return FusionOptions(
        sigma=sigma,
        calibration="none",
        odom_velocity_noise=velocity_noise,
        odom_yaw_rate_noise=TINY,
        yaw_rate_bias_walk=TINY,
        velocity_scale_walk=TINY,
    )


def _static_log(beacons: np.ndarray, pos: np.ndarray, t_r: np.ndarray, dst: np.ndarray) -> TeamLog:
    """One robot standing at ``pos`` (zero odometry at 50 Hz), ranges to beacons ``dst``."""
    t = np.arange(0.0, float(t_r.max()) + 0.5, 0.02)
    z = np.zeros((t.size, 3))
    pose = np.tile([pos[0], pos[1], 0.3], (t.size, 1))
    nb = beacons.shape[0]
    d = np.linalg.norm(beacons[dst] - pos, axis=1)
    ranges = RangeRecords(
        t=t_r,
        src=np.full(t_r.size, nb, dtype=np.int64),
        dst=dst.astype(np.int64),
        range=d,
        variance=np.full(t_r.size, np.nan),
    )
    streams = (RobotStreams(odometry=OdometryRecords(t, z, z), truth=TruthRecords(t, pose)),)
    return TeamLog(robots=("a",), beacons=beacons, ranges=ranges, streams=streams)


@pytest.mark.parametrize("pos", [[4.0, 1.0], [2.0, 5.0], [7.5, 2.5]])
def test_static_robot_reduces_to_batch_crlb(pos: list[float]) -> None:
    """No motion and no process noise: the bound is the batch CRLB of all the ranges."""
    B = np.array([[0.0, 0.0], [5.0, 8.0], [10.0, 0.0]])
    p = np.array(pos)
    n_rep = 40
    t_r = 0.05 + 0.1 * np.arange(3 * n_rep)
    dst = np.tile([0, 1, 2], n_rep)
    log = _static_log(B, p, t_r, dst)
    sigma = 0.1
    opt = _quiet(sigma)
    res = fusion_crlb(log, opt, position_prior=1e4)
    pairs = np.column_stack([dst, np.full(dst.size, 3)])
    want = cd.crlb(B, p[None, :], pairs, sigma)[0]
    assert res.position[-1, 0] == pytest.approx(want, rel=1e-6)


def test_one_dimensional_random_walk_matches_riccati() -> None:
    """x random walk q (m²/s), a range along x every dt: P+ = P- - q dt, with
    P- = (q dt + sqrt((q dt)^2 + 4 q dt R)) / 2 (scalar Riccati, hand derivation)."""
    B = np.array([[1000.0, 0.0], [0.0, 1000.0], [-1000.0, 1.0]])
    dt, q_dens, sigma = 0.1, 0.2, 0.05
    t_r = 0.05 + dt * np.arange(600)
    log = _static_log(B, np.zeros(2), t_r, np.zeros(t_r.size, dtype=np.int64))
    opt = _quiet(sigma, q_dens)
    res = fusion_crlb(log, opt, dt_out=dt)
    q = q_dens**2 * dt
    p_minus = (q + np.sqrt(q * q + 4 * q * sigma**2)) / 2
    # grid times t0 + k dt fall dt/2 after a range: P+ plus half a step of noise
    want = p_minus - q + q / 2
    assert res.pose_cov[-5, 0, 0, 0] == pytest.approx(want, rel=1e-6)


def test_bound_on_synthetic_log_below_or_near_filter() -> None:
    log, tr = synthetic_team_log(3, 60.0, seed=2)
    res = fusion_crlb(log, scale=tr.scale, offset=tr.offset, velocity_scale=tr.velocity_scale)
    late = res.position[res.time > 20]
    assert np.all(np.isfinite(late)) and np.all(late > 0.005) and np.all(late < 0.1)
    assert res.calibration_std["scale/r0"] < 0.01


def test_bound_needs_truth() -> None:
    log, _ = synthetic_team_log(1, 5.0, seed=0)
    s = log.streams[0]
    no_truth = TeamLog(
        robots=log.robots,
        beacons=log.beacons,
        ranges=log.ranges,
        streams=(RobotStreams(odometry=s.odometry),),
    )
    with pytest.raises(MissingMeasurementError, match="truth"):
        fusion_crlb(no_truth)
