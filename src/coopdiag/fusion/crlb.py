"""Posterior Cramér–Rao bound of the asynchronous team problem.

For the discrete-time model the filter uses (state ``x_{k+1} = f_k(x_k) + w_k``,
``w_k ~ N(0, Q_k)``; ranges ``z = h(x) + v``, ``v ~ N(0, R)``) the posterior information
obeys the recursion of Tichavský, Muravchik & Nehorai (1998), which for additive Gaussian
noise reads

    J_{k+1} = (Q_k + F_k J_k^{-1} F_k^T)^{-1} + H_{k+1}^T R^{-1} H_{k+1},

``F_k`` and ``H_k`` the Jacobians; the expectations over the state are replaced by their
values on the true trajectory (the usual evaluation of the bound along a known trajectory,
exact for a linear model). In covariance form this is the Kalman covariance recursion with
every Jacobian at the truth, every range fused (no gate, no robust loss), which is what
``_crlb_kernel.run_crlb`` runs on the filter's own events, so the bound and the filter share the
process and measurement model. The prior ``J_0^{-1}`` is: position variance
``position_prior**2`` (default 1e4 m², i.e. none), heading ``pi**2``, and the filter's bias
and calibration priors. Checks: a static robot reduces to :func:`coopdiag.crlb`; a 1-D random
walk with periodic ranges gives the scalar Riccati value (``tests/fusion/test_crlb.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coopdiag.errors import ArgumentError, MissingMeasurementError
from coopdiag.fusion import _crlb_kernel as kern
from coopdiag.fusion.estimator import truth_on_grid
from coopdiag.fusion.events import build_events, output_grid
from coopdiag.fusion.options import resolve_options
from coopdiag.fusion.records import TeamLog

__all__ = ["FusionCrlb", "fusion_crlb"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FusionCrlb:
    """The bound on a time grid.

    Parameters
    ----------
    time : (T,) float
    pose_cov : (T, R, 3, 3) float
        Bound on the covariance of ``x, y, yaw`` of each robot.
    position : (T, R) float
        Bound on the position RMSE, ``sqrt(P_xx + P_yy)`` (m).
    calibration_std : dict of str to float
        Bound on the standard deviation of each calibration state at the end of the log.
    """

    time: FloatArray
    pose_cov: FloatArray
    position: FloatArray
    calibration_std: dict[str, float]


def fusion_crlb(
    log: TeamLog,
    config: Any = None,
    *,
    dt_out: float = 0.1,
    scale: FloatArray | float = 1.0,
    offset: FloatArray | float = 0.0,
    velocity_scale: FloatArray | float = 1.0,
    yaw_rate_bias: FloatArray | float = 0.0,
    position_prior: float = 100.0,
) -> FusionCrlb:
    """Posterior CRLB of the log's asynchronous problem along its ground truth.

    Parameters
    ----------
    log : TeamLog
        With :class:`~coopdiag.fusion.records.TruthRecords` for every robot.
    config : FusionOptions or TeamConfig, optional
        The process noise, priors and calibration mode (as for :func:`fuse`); the bound is
        for the model these describe, so pass the true noise densities.
    dt_out : float
        Grid step (s), the same grid as :func:`fuse`.
    scale, offset : float or (C,) float
        True range calibration per device (the Jacobian depends on the scale).
    velocity_scale, yaw_rate_bias : float or (R,) float
        True odometry biases (constant; they enter the Jacobians only).
    position_prior : float
        Prior position standard deviation (m).

    Raises
    ------
    MissingMeasurementError
        A robot without truth.
    ArgumentError
        Bad ``dt_out`` or ``position_prior``.
    """
    if not (dt_out > 0 and np.isfinite(dt_out)) or not position_prior > 0:
        raise ArgumentError("fusion_crlb: dt_out and position_prior must be positive")
    missing = [n for n, s in zip(log.robots, log.streams, strict=True) if s.truth is None]
    if missing:
        raise MissingMeasurementError(
            f"fusion_crlb: the bound needs ground truth (TruthRecords); missing for "
            f"{', '.join(missing)}"
        )
    opt = resolve_options(config)
    grid = output_grid(log, dt_out)
    ev, _ = build_events(log, opt, grid)
    R, C = log.n_robots, len(ev.cal_names)
    n = 6 * R + 2 * C
    t_all = np.concatenate([s.truth.t for s in log.streams if s.truth is not None])
    tr_dt = 0.01
    tr_t = np.arange(min(t_all.min(), ev.t[0]), max(t_all.max(), ev.t[-1]) + 2 * tr_dt, tr_dt)
    tr = truth_on_grid(log, tr_t)
    assert tr is not None
    for r, s in enumerate(log.streams):  # unwrapped yaw, held outside the truth's span
        assert s.truth is not None
        tt, pp = s.truth.t, s.truth.pose
        for q in range(2):
            tr[:, r, q] = np.interp(tr_t, tt, pp[:, q])
        tr[:, r, 2] = np.interp(tr_t, tt, np.unwrap(pp[:, 2]))
    x_true = np.zeros(n)
    x_true[3 : 5 * R : 5] = np.broadcast_to(np.asarray(yaw_rate_bias, dtype=float), (R,))
    x_true[4 : 5 * R : 5] = np.broadcast_to(np.asarray(velocity_scale, dtype=float), (R,))
    if C:
        x_true[6 * R :: 2] = np.broadcast_to(np.asarray(scale, dtype=float), (C,))
        x_true[6 * R + 1 :: 2] = np.broadcast_to(np.asarray(offset, dtype=float), (C,))
    d = np.zeros(n)
    d[0 : 5 * R : 5] = position_prior**2
    d[1 : 5 * R : 5] = position_prior**2
    d[2 : 5 * R : 5] = np.pi**2
    d[3 : 5 * R : 5] = opt.yaw_rate_bias_prior**2
    d[4 : 5 * R : 5] = opt.velocity_scale_prior**2
    d[5 * R : 6 * R] = np.pi**2
    d[6 * R :: 2] = opt.scale_prior**2
    d[6 * R + 1 :: 2] = opt.offset_prior**2
    out_P = np.full((grid.size, R, 3, 3), np.nan)
    P = np.zeros((n, n))
    kern.run_crlb(
        ev.t,
        ev.kind,
        ev.a,
        ev.b,
        ev.inp,
        x_true,
        float(tr_t[0]),
        tr_dt,
        np.ascontiguousarray(tr),
        np.ascontiguousarray(log.beacons, dtype=np.float64),
        R,
        C,
        log.ranges.src,
        log.ranges.dst,
        ev.rg_var,
        ev.rg_cal,
        np.diag(d),
        ev.has_gyro,
        ev.qv,
        ev.qw,
        ev.prm,
        out_P,
        P,
    )
    pos = np.sqrt(np.maximum(out_P[..., 0, 0] + out_P[..., 1, 1], 0.0))
    cal = {}
    for c, name in enumerate(ev.cal_names):
        i = 6 * R + 2 * c
        cal[f"scale/{name}"] = float(np.sqrt(P[i, i]))
        cal[f"offset/{name}"] = float(np.sqrt(P[i + 1, i + 1]))
    return FusionCrlb(time=grid, pose_cov=out_P, position=pos, calibration_std=cal)
