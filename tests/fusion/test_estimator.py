"""The asynchronous team filter on synthetic TDMA logs: consistency, self-calibration,
initialization without a prior pose, outliers, gaps, commands-only robots, bad input."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.stats import chi2

from coopdiag.errors import (
    ArgumentError,
    DegenerateGeometryError,
    MissingMeasurementError,
    NotLocalizableError,
)
from coopdiag.fusion import FusionOptions, fuse, synthetic_team_log, truth_on_grid
from coopdiag.fusion.records import RangeRecords

DT_ODOM = 1.0 / 50.0
#: the generator's true noise densities (per-sample std * sqrt(dt))
TRUE = FusionOptions(
    odom_velocity_noise=0.02 * np.sqrt(DT_ODOM),
    odom_yaw_rate_noise=0.02 * np.sqrt(DT_ODOM),
    yaw_rate_bias_walk=0.0005,
    velocity_scale_walk=1e-6,
    loss="none",
)


def _cal(res, name: str):  # type: ignore[no-untyped-def]
    return next(c for c in res.calibration if c.name == name)


def _pos_err(log, res):  # type: ignore[no-untyped-def]
    truth = truth_on_grid(log, res.time)
    return np.linalg.norm(res.pose[..., :2] - truth[..., :2], axis=-1)


def test_nis_and_nees_inside_chi2_bands_over_seeds() -> None:
    nis, nees = [], []
    for seed in range(3):
        log, _ = synthetic_team_log(3, 90.0, seed=seed)
        res = fuse(log, TRUE)
        nis.append(res.range_nis[res.range_accepted])
        truth = truth_on_grid(log, res.time)
        sel = np.flatnonzero(res.time > 15.0)[::50]  # every 5 s: nearly independent
        e = res.pose[sel] - truth[sel]
        e[..., 2] = np.angle(np.exp(1j * e[..., 2]))
        # NEES from the full 3x3 pose covariance is checked via the result's summary too
        std = res.pose_std[sel]
        nees.append(np.sum((e / std) ** 2, axis=-1).ravel())
        assert res.consistency["nees_mean"] < 4.5
    a = np.concatenate(nis)
    lo, hi = chi2.ppf([0.005, 0.995], a.size) / a.size
    assert lo < a.mean() < hi
    assert 0.93 < np.mean(a <= chi2.ppf(0.95, 1)) < 0.97
    b = np.concatenate(nees)  # diagonal-normalized error, 3 dof per sample
    lo, hi = chi2.ppf([0.005, 0.995], 3 * b.size) / b.size
    assert lo < b.mean() < hi * 1.15  # correlations between x, y, yaw neglected


@pytest.mark.parametrize(
    ("calibration", "scale", "offset"),
    [("per_device", 1.05, 0.1), ("per_device", 0.97, -0.05), ("per_beacon", 1.05, 0.1)],
)
def test_scale_and_offset_recovered(calibration: str, scale: float, offset: float) -> None:
    log, _ = synthetic_team_log(3, 120.0, seed=3, scale=scale, offset=offset)
    res = fuse(log, replace(TRUE, calibration=calibration))  # type: ignore[arg-type]
    scales = [c for c in res.calibration if c.name.startswith("scale/")]
    offsets = [c for c in res.calibration if c.name.startswith("offset/")]
    if calibration == "per_beacon":  # beacons carry the robots' common error
        names = {c.name for c in scales}
        assert {"scale/beacon0", "scale/beacon1", "scale/beacon2"} <= names
    for c in scales:
        assert abs(c.value - scale) < max(4 * c.std, 1e-3)
        if calibration == "per_device":  # each robot ranges at many distances
            assert abs(c.value - scale) < 0.005
    for c in offsets:
        assert abs(c.value - offset) < 4 * c.std + 1e-3
    assert not [w for w in res.warnings if "not separable" in w]
    assert np.sqrt(np.nanmean(_pos_err(log, res)[res.time > 20] ** 2)) < 0.06


def test_calibration_none_is_biased_and_nis_shows_it() -> None:
    log, _ = synthetic_team_log(3, 60.0, seed=4, scale=1.05, offset=0.1)
    good = fuse(log, TRUE)
    bad = fuse(log, replace(TRUE, calibration="none"))
    assert not [c for c in bad.calibration if c.name.startswith("scale/")]
    assert bad.consistency["nis_mean"] > 1.5 * good.consistency["nis_mean"]
    assert bad.consistency["position_rmse"] > 2 * good.consistency["position_rmse"]


def test_scale_offset_not_separable_warns() -> None:
    # one nearly static robot: each beacon sees one distance, its scale and offset mix
    log, _ = synthetic_team_log(1, 40.0, seed=5, speed=0.002, radius=0.01)
    res = fuse(log, replace(TRUE, calibration="per_beacon"))
    assert [w for w in res.warnings if "not separable" in w]
    assert [w for w in res.warnings if "did not move" in w]


@pytest.mark.parametrize("heading", [0.3, np.pi - 0.02, -np.pi + 0.02, -1.7])
def test_heading_initialized_from_unknown_start(heading: float) -> None:
    h0 = np.array([heading, heading + 2.0, heading - 2.5])
    log, truth = synthetic_team_log(3, 40.0, seed=6, heading0=h0)
    res = fuse(log)
    for r, name in enumerate(log.robots):
        c = _cal(res, f"heading0/{name}")
        err = np.angle(np.exp(1j * (c.value - truth.heading0[r])))
        assert abs(err) < 0.15
        assert abs(err) < 4 * c.std
        assert -np.pi <= c.value <= np.pi
    on = res.localized.all(axis=1)
    assert on[-1] and not on[0]  # NaN until initialized
    assert np.isnan(res.pose[0]).all()


def test_nlos_outliers_rejected() -> None:
    log, truth = synthetic_team_log(
        3, 90.0, seed=7, outlier_rate=0.1, outlier_excess=2.0, robot_pairs=False
    )
    res = fuse(log)  # default Huber loss and 0.999 gate
    big = truth.outlier & (log.ranges.t > 10.0)
    assert big.sum() > 50
    seen = big & np.isfinite(res.range_nis)
    assert np.mean(~res.range_accepted[seen]) > 0.75
    clean = ~truth.outlier & np.isfinite(res.range_nis)
    assert np.mean(res.range_accepted[clean]) > 0.97
    assert np.sqrt(np.nanmean(_pos_err(log, res)[res.time > 20] ** 2)) < 0.08
    tukey = fuse(log, FusionOptions(loss="tukey"))
    assert np.sqrt(np.nanmean(_pos_err(log, tukey)[tukey.time > 20] ** 2)) < 0.08


def test_gap_of_minutes_dead_reckons_and_recovers() -> None:
    log, _ = synthetic_team_log(3, 220.0, seed=8, range_gaps=((30.0, 180.0),))
    res = fuse(log, replace(TRUE, smoother_lag=0.0))  # the causal filter dead-reckons
    err = _pos_err(log, res)
    std = np.hypot(res.pose_std[..., 0], res.pose_std[..., 1])
    i_before, i_end = np.searchsorted(res.time, [29.0, 179.0])
    assert res.localized[i_before:i_end].all()
    assert (std[i_end] > 5 * std[i_before]).all()
    assert (err[i_before:i_end] < 4 * std[i_before:i_end] + 0.05).all()
    assert err[res.time > 200].max() < 0.15


def test_robot_with_commands_only() -> None:
    log, truth = synthetic_team_log(3, 90.0, seed=9, commands_only=(1,))
    assert log.streams[1].odometry is None
    res = fuse(log)
    err = _pos_err(log, res)[res.time > 20]
    assert np.sqrt(np.mean(err[:, 1] ** 2)) < 0.15
    c = _cal(res, "heading0/r1")
    assert abs(np.angle(np.exp(1j * (c.value - truth.heading0[1])))) < 0.15


def test_robot_with_no_motion_input_is_a_random_walk() -> None:
    log, _ = synthetic_team_log(2, 30.0, seed=10, commands_only=(0,))
    s0 = log.streams[0]
    log = replace(log, streams=(replace(s0, commands=None), log.streams[1]))
    res = fuse(log)
    assert [w for w in res.warnings if "random walk" in w]
    assert res.localized[-1].all()


def test_team_file_options() -> None:
    from coopdiag.logs.team import TeamConfig

    team = TeamConfig.model_validate(
        {
            "robots": [{"name": "a", "id": 1}],
            "ranging": {"sigma": 0.2, "calibration": "none"},
            "fusion": {"loss": "tukey", "gate_probability": 0.99},
        }
    )
    opt = FusionOptions.from_team(team)
    assert (opt.loss, opt.gate_probability, opt.sigma, opt.calibration) == (
        "tukey",
        0.99,
        0.2,
        "none",
    )


def _empty_ranges() -> RangeRecords:
    z = np.zeros(0)
    zi = np.zeros(0, dtype=np.int64)
    return RangeRecords(t=z, src=zi, dst=zi, range=z, variance=z)


def _keep_beacons(log, nb: int) -> RangeRecords:  # type: ignore[no-untyped-def]
    """The log's ranges without those of beacons ``nb..``, robot indices renumbered."""
    r, b0 = log.ranges, log.n_beacons
    keep = ((r.src < nb) | (r.src >= b0)) & ((r.dst < nb) | (r.dst >= b0))
    shift = b0 - nb
    src = np.where(r.src >= b0, r.src - shift, r.src)[keep]
    dst = np.where(r.dst >= b0, r.dst - shift, r.dst)[keep]
    return RangeRecords(
        t=r.t[keep], src=src, dst=dst, range=r.range[keep], variance=r.variance[keep]
    )


def test_bad_input_raises() -> None:
    log, _ = synthetic_team_log(2, 5.0, seed=0)
    with pytest.raises(MissingMeasurementError, match="no range"):
        fuse(replace(log, ranges=_empty_ranges()))
    with pytest.raises(NotLocalizableError, match="received 0"):
        fuse(replace(log, beacons=np.zeros((0, 2)), ranges=_keep_beacons(log, 0)))
    with pytest.raises(NotLocalizableError, match="3 beacons"):
        fuse(replace(log, beacons=log.beacons[:2], ranges=_keep_beacons(log, 2)))
    line = np.array([[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]])
    with pytest.raises(DegenerateGeometryError, match="collinear"):
        fuse(replace(log, beacons=line))
    with pytest.raises(ArgumentError, match="dt_out"):
        fuse(log, dt_out=0.0)
    with pytest.raises(ArgumentError, match="gate_probability"):
        FusionOptions(gate_probability=1.0)
    with pytest.raises(ArgumentError, match="sigma"):
        FusionOptions(sigma=-1.0)


def test_gyro_bias_and_velocity_scale_estimated() -> None:
    log, truth = synthetic_team_log(2, 120.0, seed=11, imu_rate=100.0, yaw_rate_bias=0.02)
    res = fuse(log, TRUE)
    for r, name in enumerate(log.robots):
        b = _cal(res, f"odom_bias/{name}/gyro")
        assert abs(b.value - truth.yaw_rate_bias[-1, r]) < 4 * b.std + 1e-4
        assert b.std < 0.01
        s = _cal(res, f"odom_bias/{name}/velocity_scale")
        assert abs(s.value - truth.velocity_scale[r]) < 4 * s.std
        assert s.std < 0.02


def test_device_reported_variance_is_used() -> None:
    log, _ = synthetic_team_log(2, 60.0, seed=12, sigma=0.3)
    r = log.ranges
    told = replace(log, ranges=replace(r, variance=np.full(len(r), 0.09)))
    right = fuse(told, TRUE)  # TRUE assumes sigma 0.1 where the device is silent
    wrong = fuse(log, TRUE)
    assert 0.85 < right.consistency["nis_mean"] < 1.15
    assert wrong.consistency["nis_mean"] > 3.0


def test_fixed_lag_smoother_beats_the_filter_and_stays_consistent() -> None:
    log, _ = synthetic_team_log(3, 90.0, seed=13)
    res = fuse(log, TRUE)  # smoother_lag 2 s by default
    c = res.consistency
    assert c["position_rmse"] < 0.85 * c["position_rmse_causal"]
    assert 2.0 < c["nees_mean"] < 4.0
    assert np.all(res.pose_std[-1] > 0)
    causal = fuse(log, replace(TRUE, smoother_lag=0.0))
    np.testing.assert_array_equal(causal.pose, causal.pose_causal)
    np.testing.assert_allclose(causal.pose_causal, res.pose_causal, atol=1e-12, equal_nan=True)
    assert np.nanmax(res.pose_std - causal.pose_std) < 1e-9  # smoothing never adds variance


def test_beacon_beacon_ranges_are_ignored() -> None:
    log, _ = synthetic_team_log(2, 30.0, seed=14)
    r = log.ranges
    extra = np.arange(5.0, 25.0, 1.0)
    t = np.concatenate([r.t, extra])
    o = np.argsort(t, kind="stable")
    k = extra.size
    bb = RangeRecords(
        t=t[o],
        src=np.concatenate([r.src, np.zeros(k, dtype=np.int64)])[o],
        dst=np.concatenate([r.dst, np.ones(k, dtype=np.int64)])[o],
        range=np.concatenate([r.range, np.full(k, 9.4)])[o],
        variance=np.concatenate([r.variance, np.full(k, np.nan)])[o],
    )
    res = fuse(replace(log, ranges=bb), replace(TRUE, smoother_lag=0.0))
    ref = fuse(log, replace(TRUE, smoother_lag=0.0))
    is_bb = (bb.src < 3) & (bb.dst < 3)
    assert np.isnan(res.range_nis[is_bb]).all() and not res.range_accepted[is_bb].any()
    np.testing.assert_allclose(res.pose_causal, ref.pose_causal, atol=1e-9, equal_nan=True)


def test_rejecting_most_ranges_warns() -> None:
    log, _ = synthetic_team_log(2, 40.0, seed=15, sigma=0.5)
    res = fuse(log, FusionOptions(sigma=0.02))  # told 2 cm, measured 50 cm
    assert [w for w in res.warnings if "may have diverged" in w]
    ok = fuse(log, FusionOptions(sigma=0.5))
    assert not [w for w in ok.warnings if "may have diverged" in w]


def test_a_robot_whose_ranges_contradict_it_is_untrusted() -> None:
    # robot 1's device reads 0.5 m long from t = 15 s (an unmodelled jump, calibration
    # "none"): its estimate cannot fit its ranges; robot 0 and the nominal log stay trusted
    log, _ = synthetic_team_log(2, 40.0, seed=16, scale=1.0, offset=0.0)
    opts = replace(TRUE, smoother_lag=0.0, calibration="none")
    ok = fuse(log, opts)
    assert ok.untrusted == ()
    assert not [w for w in ok.warnings if "untrusted" in w]
    r = log.ranges
    nb = log.n_beacons
    bad = ((r.src == nb + 1) | (r.dst == nb + 1)) & (r.t >= r.t[0] + 15.0)
    res = fuse(replace(log, ranges=replace(r, range=np.where(bad, r.range + 0.5, r.range))),
               opts)
    assert res.untrusted == (log.robots[1],)
    assert [w for w in res.warnings if f"robot {log.robots[1]}" in w and "untrusted" in w]
    assert res.consistency[f"accepted_share/{log.robots[0]}"] > 0.9
    assert res.consistency[f"accepted_share/{log.robots[1]}"] < 0.8
