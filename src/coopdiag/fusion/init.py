"""Initialization without a prior pose: position and heading from the first seconds.

For robot ``r`` with beacon ranges ``d_k`` at times ``t_k`` in its first window and its
motion input dead-reckoned in its own starting frame (displacement ``delta_k``, heading
change ``psi_k``, nominal bias 0 and velocity scale 1), the pose at the window start
``(p0, theta0)`` minimizes

    sum_k ( || p0 + Rot(theta0) delta_k - b_k || - d_k )^2,

a 3-unknown batch problem: the heading is what makes the odometry displacement agree with
the range-derived displacement. It is solved by Gauss–Newton from 36 heading hypotheses
(every 10 degrees, positions started by linear trilateration), keeping the best under a
truncated (robust) cost: after 3 iterations, ranges beyond 3 robust standard deviations
(NLOS) get weight 0. The window grows
(x1.5) until the robot travelled ``init_min_travel`` m and saw 3 beacons, up to
``init_max_window`` s. The covariance is ``s^2 (J^T J)^{-1}`` (``s`` the larger of the
assumed range sigma and the residual RMS) plus the dead-reckoning noise over the window;
``M = -(J^T J)^{-1} J^T J_c`` is its sensitivity to the calibration error (the estimate
assumes scale 1, offset 0), which the filter turns into cross covariances.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from coopdiag.fusion.options import FusionOptions

__all__ = ["InitResult", "MotionInput", "dead_reckon", "initialize_robot"]

FloatArray = NDArray[np.float64]

_N_HYP = 36


@dataclass(frozen=True)
class MotionInput:
    """The motion input of one robot: body twists (ZOH) and an optional gyro."""

    t_vel: FloatArray
    vel: FloatArray
    t_gyro: FloatArray | None = None
    gyro: FloatArray | None = None


@dataclass(frozen=True)
class InitResult:
    """A robot's initial state at ``t_init``: ``x = (x, y, yaw, heading0)``, ``P`` (4, 4)
    for nominal calibration, ``M`` (4, 2C) sensitivity to the calibration error."""

    t_init: float
    t_start: float
    x: FloatArray
    P: FloatArray
    M: FloatArray
    heading_known: bool
    n_ranges: int


def dead_reckon(
    motion: MotionInput | None, t0: float, t: FloatArray, timeout: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Displacement (n, 2) in the frame at ``t0``, heading change (n,) and path length (n,
    summed over 0.5 s chords) at times ``t`` (ZOH inputs, held at most ``timeout`` s,
    midpoint integration)."""
    n = t.shape[0]
    if motion is None or motion.t_vel.size == 0 or n == 0:
        return np.zeros((n, 2)), np.zeros(n), np.zeros(n)
    t_end = float(t.max()) if n else t0
    grid = np.arange(t0, max(t_end, t0) + 0.02, 0.01)

    def hold(ts: FloatArray, vals: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
        i = np.searchsorted(ts, grid, side="right") - 1
        ok = (i >= 0) & (grid - ts[np.maximum(i, 0)] <= timeout)
        held: FloatArray = np.where(ok[:, None], vals[np.maximum(i, 0)], 0.0)
        return held, ok

    v, _ = hold(motion.t_vel, motion.vel)
    if motion.t_gyro is not None and motion.gyro is not None and motion.t_gyro.size:
        w, _ = hold(motion.t_gyro, motion.gyro[:, None])
        w = w[:, 0]
    else:
        w = v[:, 2]
    h = np.diff(grid)
    psi = np.concatenate([[0.0], np.cumsum(w[:-1] * h)])
    mid = psi[:-1] + 0.5 * w[:-1] * h
    dx = (np.cos(mid) * v[:-1, 0] - np.sin(mid) * v[:-1, 1]) * h
    dy = (np.sin(mid) * v[:-1, 0] + np.cos(mid) * v[:-1, 1]) * h
    px = np.concatenate([[0.0], np.cumsum(dx)])
    py = np.concatenate([[0.0], np.cumsum(dy)])
    # path length on 0.5 s chords: white velocity noise averages out instead of adding up
    k = np.arange(0, grid.size, 50)
    chord = np.hypot(np.diff(px[k]), np.diff(py[k]))
    path = np.interp(grid, grid[k], np.concatenate([[0.0], np.cumsum(chord)]))
    delta = np.stack([np.interp(t, grid, px), np.interp(t, grid, py)], axis=1)
    return delta, np.interp(t, grid, psi), np.interp(t, grid, path)


def _trilaterate(B: FloatArray, d: FloatArray) -> FloatArray:
    """Linear least-squares trilateration ``|p|^2 - 2 b.p = d^2 - |b|^2``."""
    A = np.column_stack([-2.0 * B, np.ones(B.shape[0])])
    y = d**2 - np.sum(B**2, axis=1)
    sol = np.linalg.lstsq(A, y, rcond=None)[0]
    return np.asarray(sol[:2], dtype=np.float64)


def _gn(
    B: FloatArray,
    d: FloatArray,
    delta: FloatArray,
    th0: FloatArray,
    p0: FloatArray,
    iters: int,
    sigma: float,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Batched, robust Gauss–Newton on (p0, theta0): th0 (H,), p0 (H, 2).

    Iteratively reweighted: ranges beyond 3 robust standard deviations (the larger of
    ``sigma`` and 1.4826 MAD of the hypothesis' residuals) get weight 0. Returns th, p, the
    robust cost (truncated squares) and the weights (H, m).
    """
    th = th0.copy()
    p = p0.copy()
    H, m = th.shape[0], d.shape[0]
    w = np.ones((H, m))

    def resid(th: FloatArray, p: FloatArray) -> tuple[FloatArray, ...]:
        c, s = np.cos(th)[:, None], np.sin(th)[:, None]
        rx = c * delta[None, :, 0] - s * delta[None, :, 1]
        ry = s * delta[None, :, 0] + c * delta[None, :, 1]
        ex = p[:, 0:1] + rx - B[None, :, 0]
        ey = p[:, 1:2] + ry - B[None, :, 1]
        dist = np.maximum(np.hypot(ex, ey), 1e-9)
        return dist - d[None, :], ex / dist, ey / dist, rx, ry

    for it in range(iters):
        res, ux, uy, rx, ry = resid(th, p)
        if it >= 3:
            med = np.median(res, axis=1, keepdims=True)
            mad = 1.4826 * np.median(np.abs(res - med), axis=1, keepdims=True)
            w = (np.abs(res) <= 3.0 * np.maximum(mad, sigma)).astype(np.float64)
        jt = ux * (-ry) + uy * rx
        J = np.stack([ux, uy, jt], axis=-1) * w[..., None]  # (H, m, 3)
        JtJ = np.einsum("hmi,hmj->hij", J, J) + 1e-9 * np.eye(3)
        g = np.einsum("hmi,hm->hi", J, res * w)
        step = np.linalg.solve(JtJ, -g[..., None])[..., 0]
        step = np.clip(step, -2.0, 2.0)
        p = p + step[:, :2]
        th = th + step[:, 2]
    res = resid(th, p)[0]
    med = np.median(res, axis=1, keepdims=True)
    mad = 1.4826 * np.median(np.abs(res - med), axis=1, keepdims=True)
    cap = 3.0 * np.maximum(mad, sigma)
    w = (np.abs(res) <= cap).astype(np.float64)
    cost = np.sum(np.minimum(res**2, cap**2), axis=1)
    return th, p, cost, w


def initialize_robot(
    t_ranges: FloatArray,
    beacon_xy: FloatArray,
    d: FloatArray,
    cal_index: FloatArray,
    n_cal: int,
    motion: MotionInput | None,
    t_first: float,
    opt: FusionOptions,
    qv: float,
    qw: float,
) -> InitResult | None:
    """Initial pose of one robot from its beacon ranges (times sorted) and motion input.

    Returns None when no window up to ``init_max_window`` holds 3 beacons and 5 ranges.
    """
    t0 = t_first
    W = opt.init_window
    while True:
        sel = (t_ranges >= t0) & (t_ranges <= t0 + W)
        n_b = np.unique(np.round(beacon_xy[sel], 6), axis=0).shape[0] if sel.any() else 0
        _, _, path = dead_reckon(motion, t0, np.array([t0 + W]), opt.input_timeout)
        enough = n_b >= 3 and sel.sum() >= 5
        moved = motion is not None and path[0] >= opt.init_min_travel
        if (enough and moved) or (enough and motion is None) or opt.init_max_window <= W:
            break
        W = min(W * 1.5, opt.init_max_window)
    if not enough:
        return None
    tk, Bk, dk, ck = t_ranges[sel], beacon_xy[sel], d[sel], cal_index[sel]
    t_init = float(tk.max())
    delta, _, path = dead_reckon(motion, t0, tk, opt.input_timeout)
    heading_known = motion is not None and path[-1] >= 0.3 * opt.init_min_travel
    p_start = _trilaterate(Bk, dk)
    th0 = np.linspace(-np.pi, np.pi, _N_HYP, endpoint=False)
    th, p, cost, w = _gn(Bk, dk, delta, th0, np.broadcast_to(p_start, (_N_HYP, 2)), 16, opt.sigma)
    best = int(np.argmin(cost))
    keep = w[best] > 0
    if keep.sum() < 5:
        keep[:] = True
    theta0 = float(th[best])
    p0 = p[best]
    c, s = np.cos(theta0), np.sin(theta0)
    rot = np.array([[c, -s], [s, c]])
    rel = delta @ rot.T
    ex = p0 + rel - Bk
    dist = np.maximum(np.hypot(ex[:, 0], ex[:, 1]), 1e-9)
    u = ex / dist[:, None]
    J = np.column_stack([u, u[:, 0] * (-rel[:, 1]) + u[:, 1] * rel[:, 0]])[keep]
    res = (dist - dk)[keep]
    m = int(keep.sum())
    s2 = max(opt.sigma**2, float(res @ res) / max(m - 3, 1))
    JtJ = J.T @ J
    if not heading_known:
        JtJ = JtJ + np.diag([0.0, 0.0, 1.0 / np.pi**2])
    cov0 = s2 * np.linalg.inv(JtJ)
    Jc = np.zeros((m, 2 * n_cal))
    ck_k = ck[keep].astype(np.int64)
    rows = np.arange(m)
    ok = ck_k >= 0
    Jc[rows[ok], 2 * ck_k[ok]] = dist[keep][ok]
    Jc[rows[ok], 2 * ck_k[ok] + 1] = 1.0
    M0 = -np.linalg.solve(JtJ, J.T @ Jc)
    # pose at t_init (and the heading clone) as functions of (p0, theta0)
    d_end, psi_end, _ = dead_reckon(motion, t0, np.array([t_init]), opt.input_timeout)
    r_end = rot @ d_end[0]
    Tm = np.array([[1.0, 0.0, -r_end[1]], [0.0, 1.0, r_end[0]], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    P = Tm @ cov0 @ Tm.T
    span = t_init - t0
    P[0, 0] += (qv**2) * span
    P[1, 1] += (qv**2) * span
    P[2, 2] += (qw**2) * span
    x = np.array(
        [
            p0[0] + r_end[0],
            p0[1] + r_end[1],
            float(np.angle(np.exp(1j * (theta0 + psi_end[0])))),
            float(np.angle(np.exp(1j * theta0))),
        ]
    )
    return InitResult(
        t_init=t_init,
        t_start=t0,
        x=x,
        P=0.5 * (P + P.T),
        M=Tm @ M0,
        heading_known=bool(heading_known),
        n_ranges=m,
    )
