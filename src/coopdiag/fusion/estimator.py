"""Asynchronous team filter: odometry/commands propagation, every range fused on arrival.

:func:`fuse` is an extended Kalman filter over the team state (per robot ``x, y, yaw``, a
yaw-rate bias and a velocity scale, both random walks, the clone of its initial heading;
per ranging device a range scale and offset, ``measured = scale * true + offset``). Each
robot is propagated with its body twist (odometry, else twist commands, else a random walk)
and its gyro when it has one; each range, robot-beacon or robot-robot, is fused the moment
it arrives after a χ² gate, with a Huber or Tukey loss (one IRLS step: the measurement
variance is divided by the weight). The loop is compiled (``_kernel.py``); this module only
prepares arrays and packs the :class:`~coopdiag.fusion.result.FusionResult`. Design and
measurements: ``docs/logs.md`` (section Fusion).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.stats import chi2

from coopdiag.errors import (
    ArgumentError,
    DegenerateGeometryError,
    MissingMeasurementError,
    NotLocalizableError,
)
from coopdiag.fusion import _kernel as kern
from coopdiag.fusion.events import EventStream, build_events, output_grid, with_inits
from coopdiag.fusion.init import InitResult, initialize_robot
from coopdiag.fusion.options import FusionOptions, resolve_options
from coopdiag.fusion.records import TeamLog
from coopdiag.fusion.result import CalibrationEstimate, FusionResult

__all__ = ["check_log", "fuse", "truth_on_grid"]

FloatArray = NDArray[np.float64]

_LOSS = {"none": kern.LOSS_NONE, "huber": kern.LOSS_HUBER, "tukey": kern.LOSS_TUKEY}
#: A device's scale and offset are reported as not separable when the fused distances
#: spread less than this (m, standard deviation) or their posterior correlation exceeds
#: ``_RHO_MAX``.
_SPREAD_MIN = 0.5
_RHO_MAX = 0.99


def check_log(log: TeamLog) -> None:
    """Raise if the log cannot give absolute poses: fewer than 3 beacons, no ranges, or
    collinear beacons."""
    if log.n_beacons < 3:
        raise NotLocalizableError(
            f"log.beacons: absolute poses need at least 3 beacons with known positions "
            f"([[beacons]] in the team file), received {log.n_beacons}"
        )
    if len(log.ranges) == 0:
        raise MissingMeasurementError(
            "log.ranges: no range measurement; record the ranging topics ([robots.topics] "
            "ranges) or check the [ranging] adapter"
        )
    B = log.beacons - log.beacons.mean(axis=0)
    sv = np.linalg.svd(B, compute_uv=False)
    if sv[-1] <= 1e-6 * max(sv[0], 1e-12):
        raise DegenerateGeometryError(
            "log.beacons: all beacons are collinear; positions would be ambiguous (mirror), "
            "add a beacon off their line"
        )


def _inits(
    log: TeamLog, ev: EventStream, opt: FusionOptions
) -> tuple[list[InitResult | None], list[str]]:
    nb = log.n_beacons
    rg = log.ranges
    n_cal = len(ev.cal_names)
    out: list[InitResult | None] = []
    warnings: list[str] = []
    for r in range(log.n_robots):
        node = nb + r
        m1 = (rg.src == node) & (rg.dst < nb)
        m2 = (rg.dst == node) & (rg.src < nb)
        sel = m1 | m2
        other = np.where(m1, rg.dst, rg.src)[sel]
        motion = ev.motion[r]
        starts = [float(rg.t[sel][0])] if sel.any() else []
        if motion is not None:
            starts.append(float(motion.t_vel[0]))
        if not starts:
            out.append(None)
            warnings.append(f"robot {log.robots[r]}: no beacon range; never localized")
            continue
        res = initialize_robot(
            rg.t[sel],
            log.beacons[other],
            rg.range[sel],
            ev.rg_cal[sel],
            n_cal,
            motion,
            min(starts),
            opt,
            float(ev.qv[r]),
            float(ev.qw[r]),
        )
        if res is None:
            warnings.append(
                f"robot {log.robots[r]}: fewer than 3 beacons / 5 ranges in its first "
                f"{opt.init_max_window} s; never localized"
            )
        elif not res.heading_known:
            warnings.append(
                f"robot {log.robots[r]}: did not move during initialization; heading "
                "initialized as unknown"
            )
        out.append(res)
    return out, warnings


def truth_on_grid(log: TeamLog, grid: FloatArray) -> FloatArray | None:
    """Truth poses (T, R, 3) interpolated on the grid (NaN outside), None without truth."""
    if all(s.truth is None for s in log.streams):
        return None
    out = np.full((grid.size, log.n_robots, 3), np.nan)
    for r, s in enumerate(log.streams):
        if s.truth is None or s.truth.t.size < 2:
            continue
        tt, pp = s.truth.t, s.truth.pose
        inside = (grid >= tt[0]) & (grid <= tt[-1])
        for q in range(2):
            out[inside, r, q] = np.interp(grid[inside], tt, pp[:, q])
        yaw = np.interp(grid[inside], tt, np.unwrap(pp[:, 2]))
        out[inside, r, 2] = np.angle(np.exp(1j * yaw))
    return out


def fuse(log: TeamLog, config: Any = None, *, dt_out: float | None = None) -> FusionResult:
    """Fuse a recorded team log: poses on a uniform grid, calibration, consistency.

    Parameters
    ----------
    log : TeamLog
    config : FusionOptions or TeamConfig, optional
        Options; a team file (``coopdiag.logs.TeamConfig``) is read with
        :meth:`FusionOptions.from_team`. Default: :class:`FusionOptions` defaults.
    dt_out : float, optional
        Output grid step (s), on the log's clock from its first message; default the team
        file's ``[fusion] dt_out`` when ``config`` is one, else 0.1 s.

    Returns
    -------
    FusionResult
        ``pose`` is the fixed-lag smoothed estimate (lag ``smoother_lag`` rounded to grid
        steps; the last ``smoother_lag`` s of the log have less lag) or, with
        ``smoother_lag = 0``, the causal one; ``pose_std`` belongs to ``pose``.
        ``consistency`` keys: ``nis_mean``, ``nis_share_95``, ``accepted_share`` and, with
        truth, ``nees_mean``, ``nees_share_95``, ``position_rmse``, ``yaw_rmse`` of
        ``pose`` (and the same with suffix ``_causal`` for ``pose_causal`` when smoothing).

    Raises
    ------
    MissingMeasurementError
        The log has no ranges or no message at all.
    NotLocalizableError
        Fewer than 3 beacons.
    DegenerateGeometryError
        Collinear beacons.
    DimensionError
        ``dt_out`` not positive, non-finite inputs.
    ArgumentError
        ``dt_out`` not positive.
    """

    if dt_out is None:
        dt_out = float(getattr(getattr(config, "fusion", None), "dt_out", 0.1))
    if not (dt_out > 0 and np.isfinite(dt_out)):
        raise ArgumentError(f"dt_out: expected a positive step (s), received {dt_out}")
    check_log(log)
    opt = resolve_options(config)
    grid = output_grid(log, dt_out)
    ev, warnings = build_events(log, opt, grid)
    inits, w_init = _inits(log, ev, opt)
    warnings += w_init
    R, C = log.n_robots, len(ev.cal_names)
    init_x = np.zeros((R, 4))
    init_P = np.zeros((R, 4, 4))
    init_M = np.zeros((R, 4, 2 * C))
    init_win = np.zeros(R)
    t_i, r_i = [], []
    for r, res in enumerate(inits):
        if res is None:
            continue
        init_x[r], init_P[r], init_M[r] = res.x, res.P, res.M
        init_win[r] = res.t_init - res.t_start
        t_i.append(res.t_init)
        r_i.append(r)
    ev = with_inits(ev, np.array(t_i, dtype=np.float64), np.array(r_i, dtype=np.int64))
    m = len(log.ranges)
    T = grid.size
    n = 6 * R + 2 * C
    out_x = np.full((T, R, 5), np.nan)
    out_P = np.full((T, R, 3, 3), np.nan)
    out_vel = np.full((T, R, 3), np.nan)
    out_on = np.zeros((T, R), dtype=np.bool_)
    nis = np.full(m, np.nan)
    acc = np.zeros(m, dtype=np.bool_)
    dstat = np.zeros((max(C, 1), 3))
    x = np.zeros(n)
    P = np.zeros((n, n))
    n_lag = round(opt.smoother_lag / dt_out)
    out_xs = np.full((T, R, 3), np.nan)
    out_Ps = np.full((T, R, 3, 3), np.nan)
    priors = np.array(
        [
            opt.yaw_rate_bias_prior**2,
            opt.velocity_scale_prior**2,
            opt.scale_prior**2,
            opt.offset_prior**2,
        ]
    )
    kern.run_filter(
        ev.t,
        ev.kind,
        ev.a,
        ev.b,
        ev.inp,
        np.ascontiguousarray(log.beacons, dtype=np.float64),
        R,
        C,
        log.ranges.src,
        log.ranges.dst,
        log.ranges.range,
        ev.rg_var,
        ev.rg_cal,
        init_x,
        init_P,
        np.ascontiguousarray(init_M),
        init_win,
        ev.has_gyro,
        ev.qv,
        ev.qw,
        ev.prm,
        priors,
        float(chi2.ppf(opt.gate_probability, 1)),
        _LOSS[opt.loss],
        opt.huber_threshold if opt.loss == "huber" else opt.tukey_threshold,
        T,
        out_x,
        out_P,
        out_vel,
        out_on,
        nis,
        acc,
        dstat,
        x,
        P,
        n_lag,
        out_xs,
        out_Ps,
    )
    causal = out_x[..., :3].copy()
    if n_lag:
        pose, pose_cov = out_xs, out_Ps
    else:
        pose, pose_cov = causal.copy(), out_P
    std = np.sqrt(np.maximum(np.diagonal(pose_cov, axis1=2, axis2=3), 0.0))
    cal: list[CalibrationEstimate] = []
    for c, name in enumerate(ev.cal_names):
        if dstat[c, 0] == 0:
            continue
        i = 6 * R + 2 * c
        ss, so = float(np.sqrt(P[i, i])), float(np.sqrt(P[i + 1, i + 1]))
        cal.append(CalibrationEstimate(f"scale/{name}", float(x[i]), ss))
        cal.append(CalibrationEstimate(f"offset/{name}", float(x[i + 1]), so))
        mean_d = dstat[c, 1] / dstat[c, 0]
        spread = float(np.sqrt(max(dstat[c, 2] / dstat[c, 0] - mean_d**2, 0.0)))
        rho = P[i, i + 1] / max(ss * so, 1e-300)
        if spread < _SPREAD_MIN or abs(rho) > _RHO_MAX:
            warnings.append(
                f"ranging device {name}: scale and offset not separable (fused distances "
                f"spread {spread:.2f} m, correlation {rho:+.3f}); range at several distances "
                "or set [ranging] calibration"
            )
    for r, res in enumerate(inits):
        if res is None:
            continue
        rn = log.robots[r]
        ih = 5 * R + r
        cal.append(
            CalibrationEstimate(
                f"heading0/{rn}", float(np.angle(np.exp(1j * x[ih]))), float(np.sqrt(P[ih, ih]))
            )
        )
        b = 5 * r
        src = "gyro" if ev.has_gyro[r] else "yaw_rate"
        cal.append(
            CalibrationEstimate(
                f"odom_bias/{rn}/{src}", float(x[b + 3]), float(np.sqrt(P[b + 3, b + 3]))
            )
        )
        cal.append(
            CalibrationEstimate(
                f"odom_bias/{rn}/velocity_scale", float(x[b + 4]), float(np.sqrt(P[b + 4, b + 4]))
            )
        )
    w_trust, untrusted, trust_stats = _robot_consistency(log, nis, acc, opt.gate_probability)
    warnings += w_trust
    consistency = _consistency(log, grid, pose, pose_cov, nis, acc)
    consistency.update(trust_stats)
    if n_lag:
        c_causal = _consistency(log, grid, causal, out_P, nis, acc)
        for key in ("nees_mean", "nees_share_95", "position_rmse", "yaw_rmse"):
            if key in c_causal:
                consistency[key + "_causal"] = c_causal[key]
    return FusionResult(
        robots=tuple(log.robots),
        time=grid,
        pose=pose,
        pose_causal=causal,
        pose_std=std,
        velocity=out_vel,
        localized=out_on,
        calibration=tuple(cal),
        range_nis=nis,
        range_accepted=acc,
        consistency=consistency,
        warnings=tuple(warnings),
        untrusted=tuple(untrusted),
    )


#: A robot whose fused share of its own ranges falls below this is reported as diverged.
_ACCEPT_MIN = 0.5
#: Consistency check of one robot's estimate (docs/logs.md, "Per-robot consistency"): on a
#: consistent estimate a share ``gate_probability`` (99.9 %) of its beacon ranges passes
#: the gate and ~95 % of their NIS lie inside the χ²(1) 95 % band; NLOS and outliers lower
#: both by their share. Below these shares (an allowance of 20 % for NLOS / outliers, far
#: outside the binomial spread of a consistent robot: 1 % at 500 ranges) the estimate is
#: declared untrusted.
_TRUST_ACCEPT_MIN = 0.8
_TRUST_BAND_MIN = 0.8
#: Fewest tested ranges for the check (fewer: no verdict).
_TRUST_MIN_RANGES = 20


def _robot_consistency(
    log: TeamLog, nis: FloatArray, acc: NDArray[np.bool_], gate_probability: float,
) -> tuple[list[str], list[str], dict[str, float]]:
    """Per-robot consistency of the fused estimate from its range innovations.

    For each robot: its ranges to and from beacons that were tested (finite NIS, i.e. after
    its initialization) -- robot-robot ranges are left out so a wrong neighbour does not
    condemn a good robot (robots without beacon ranges use all of theirs). The robot is
    *untrusted* when fewer than ``_TRUST_ACCEPT_MIN`` of them passed the gate (expected:
    ``gate_probability``) or fewer than ``_TRUST_BAND_MIN`` of their NIS (rejected ones
    included) lie inside the χ²(1) 95 % band (expected ~95 %).

    Returns
    -------
    warnings : list of str
    untrusted : list of str
        Robot names.
    stats : dict
        ``accepted_share/<robot>`` and ``nis_share_95/<robot>`` (consistency keys).
    """
    out: list[str] = []
    untrusted: list[str] = []
    stats: dict[str, float] = {}
    nb = log.n_beacons
    seen = np.isfinite(nis)
    band = float(chi2.ppf(0.95, 1))
    src, dst = log.ranges.src, log.ranges.dst
    for r, name in enumerate(log.robots):  # once per robot, after the run
        mine_all = seen & ((src == nb + r) | (dst == nb + r))
        mine = mine_all & ((src < nb) | (dst < nb))
        if int(mine.sum()) < _TRUST_MIN_RANGES:
            mine = mine_all
        n = int(mine.sum())
        if n < _TRUST_MIN_RANGES:
            continue
        share = float(acc[mine].mean())
        in_band = float(np.mean(nis[mine] <= band))
        stats[f"accepted_share/{name}"] = share
        stats[f"nis_share_95/{name}"] = in_band
        if share < _ACCEPT_MIN:
            out.append(
                f"robot {name}: only {100 * share:.0f} % of its {n} ranges passed "
                "the gate; its estimate may have diverged (bad initialization, NLOS) or "
                "[ranging] sigma is too small"
            )
        if share < _TRUST_ACCEPT_MIN or in_band < _TRUST_BAND_MIN:
            untrusted.append(name)
            out.append(
                f"robot {name}: estimate inconsistent with its ranges, untrusted: "
                f"{100 * share:.0f} % of its {n} ranges passed the gate (expected "
                f"{100 * gate_probability:.1f} % less the NLOS share), {100 * in_band:.0f} % "
                "of their NIS inside the 95 % band (expected ~95 %); its position and "
                "calibration may be confidently wrong (a wrong initialization or range "
                "offset); check [ranging] sigma, the beacons' positions and NLOS"
            )
    return out, untrusted, stats


def _consistency(
    log: TeamLog,
    grid: FloatArray,
    pose: FloatArray,
    cov: FloatArray,
    nis: FloatArray,
    acc: NDArray[np.bool_],
) -> dict[str, float]:
    out: dict[str, float] = {"accepted_share": float(acc.mean()) if acc.size else 0.0}
    a = nis[acc]
    if a.size:
        out["nis_mean"] = float(a.mean())
        out["nis_share_95"] = float(np.mean(a <= chi2.ppf(0.95, 1)))
    truth = truth_on_grid(log, grid)
    if truth is not None:
        e = pose - truth
        e[..., 2] = np.angle(np.exp(1j * e[..., 2]))
        ok = np.all(np.isfinite(e), axis=-1) & np.all(np.isfinite(cov), axis=(-1, -2))
        if ok.any():
            ee, cc = e[ok], cov[ok]
            nees = np.einsum("ki,ki->k", ee, np.linalg.solve(cc, ee[..., None])[..., 0])
            out["nees_mean"] = float(nees.mean())
            out["nees_share_95"] = float(np.mean(nees <= chi2.ppf(0.95, 3)))
            out["position_rmse"] = float(np.sqrt(np.mean(np.sum(ee[:, :2] ** 2, axis=1))))
            out["yaw_rmse"] = float(np.sqrt(np.mean(ee[:, 2] ** 2)))
    return out
