"""Compiled (numba) event loop of the asynchronous team filter (see ``estimator.py``).

The state layout and the steps the loop calls (propagation, range Jacobian, scalar update,
robust weight) are in ``_ekf_steps.py``; they are re-exported here, the old import path.

Events (sorted by time, then kind): ``VEL`` (a body twist, odometry or command), ``GYRO``,
``INIT`` (a robot's initial pose from ``init.py``), ``RANGE``, ``OUT`` (a grid time). The
same propagation and update routines evaluate the posterior CRLB (``_crlb_kernel.py``),
with the Jacobians at the truth.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from coopdiag.fusion._ekf_steps import (
    K_GYRO,
    K_INIT,
    K_OUT,
    K_RANGE,
    K_VEL,
    LOSS_HUBER,
    LOSS_NONE,
    LOSS_TUKEY,
    _wrap,
    hold_input,
    propagate,
    propagate_ends,
    range_jacobian,
    robust_weight,
    scalar_update,
)

__all__ = [
    "K_GYRO",
    "K_INIT",
    "K_OUT",
    "K_RANGE",
    "K_VEL",
    "LOSS_HUBER",
    "LOSS_NONE",
    "LOSS_TUKEY",
    "hold_input",
    "propagate",
    "propagate_ends",
    "range_jacobian",
    "robust_weight",
    "run_filter",
    "scalar_update",
]


@njit(cache=True)
def run_filter(
    ev_t: np.ndarray,
    ev_kind: np.ndarray,
    ev_a: np.ndarray,
    ev_b: np.ndarray,
    inp: np.ndarray,
    beacons: np.ndarray,
    R: int,
    C: int,
    rg_src: np.ndarray,
    rg_dst: np.ndarray,
    rg_z: np.ndarray,
    rg_var: np.ndarray,
    rg_cal: np.ndarray,
    init_x: np.ndarray,
    init_P: np.ndarray,
    init_M: np.ndarray,
    init_win: np.ndarray,
    has_gyro: np.ndarray,
    qv: np.ndarray,
    qw: np.ndarray,
    prm: np.ndarray,
    priors: np.ndarray,
    gate: float,
    loss: int,
    loss_k: float,
    T: int,
    out_x: np.ndarray,
    out_P: np.ndarray,
    out_vel: np.ndarray,
    out_on: np.ndarray,
    nis: np.ndarray,
    acc: np.ndarray,
    dstat: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    n_lag: int,
    out_xs: np.ndarray,
    out_Ps: np.ndarray,
) -> None:
    """Run every event; fills the output arrays, ``nis``/``acc`` per range and ``x``/``P``.

    Fixed-lag smoother (``n_lag`` grid steps, 0 = none): at each grid time the pose of
    every active robot is cloned (mean, 3x3 covariance, cross covariance with the live
    state); every later range updates the clone through that cross covariance, every
    propagation transforms it; ``n_lag`` grid steps later (or at the end of the log) the
    clone is the smoothed pose ``out_xs``/``out_Ps``. Clone-clone covariances are never
    needed for a clone's own mean and marginal covariance, so a range costs
    O(n_clones * n) more, not O((n + n_clones)^2).

    ``priors = (var_bias, var_vscale, var_scale, var_offset)``; ``init_x[r] = (x, y, yaw,
    heading0)`` at the robot's INIT event, ``init_P[r]`` their 4x4 covariance for nominal
    calibration, ``init_M[r]`` (4, 2C) their sensitivity to the calibration error,
    ``init_win[r]`` the initialization window length (s). ``dstat[c] = (count, sum d,
    sum d^2)`` of the fused distances per device.
    """
    nb = beacons.shape[0]
    n = 6 * R + 2 * C
    t_last = np.zeros(R)
    held = np.zeros((R, 4))
    t_vel = np.full(R, -1e300)
    t_gyro = np.full(R, -1e300)
    active = np.zeros(R, dtype=np.bool_)
    idx = np.zeros(6, dtype=np.int64)
    hv = np.zeros(6)
    pht = np.zeros(n)
    n_slot = max(n_lag, 1)
    NC = n_slot * R * 3 if n_lag > 0 else 0
    Pc = np.zeros((NC, n))
    c_on = np.zeros(NC, dtype=np.bool_)
    cx = np.zeros(NC)
    cP = np.zeros((n_slot, R, 3, 3))
    c_grid = np.full(n_slot, -1, dtype=np.int64)
    gc = np.zeros(3)
    x[:] = 0.0
    P[:, :] = 0.0
    for r in range(R):
        x[5 * r + 4] = 1.0
    for c in range(C):
        x[6 * R + 2 * c] = 1.0
        P[6 * R + 2 * c, 6 * R + 2 * c] = priors[2]
        P[6 * R + 2 * c + 1, 6 * R + 2 * c + 1] = priors[3]
    cal0 = 6 * R
    for e in range(ev_t.shape[0]):
        t = ev_t[e]
        kind = ev_kind[e]
        if kind in (K_VEL, K_GYRO):
            r = ev_a[e]
            if active[r]:
                propagate(
                    x, P, r, t, t_last, held, t_vel, t_gyro, has_gyro, qv, qw, prm, True, Pc, c_on
                )
            hold_input(kind, r, ev_b[e], t, inp, held, t_vel, t_gyro)
        elif kind == K_INIT:
            r = ev_a[e]
            ix = 5 * r
            rows = np.array([ix, ix + 1, ix + 2, 5 * R + r])
            M = init_M[r]
            # cross covariance with everything the calibration is correlated with
            for q in range(4):
                for j in range(n):
                    v = 0.0
                    for c in range(2 * C):
                        v += M[q, c] * P[cal0 + c, j]
                    P[rows[q], j] = v
                    P[j, rows[q]] = v
            for i in range(NC):
                if not c_on[i]:
                    continue
                for q in range(4):
                    v = 0.0
                    for c in range(2 * C):
                        v += M[q, c] * Pc[i, cal0 + c]
                    Pc[i, rows[q]] = v
                Pc[i, ix + 3] = 0.0
                Pc[i, ix + 4] = 0.0
            for q in range(4):
                for q2 in range(4):
                    v = init_P[r, q, q2]
                    for c in range(2 * C):
                        for c2 in range(2 * C):
                            v += M[q, c] * P[cal0 + c, cal0 + c2] * M[q2, c2]
                    P[rows[q], rows[q2]] = v
            # yaw at the end of the window also carries the integrated bias error
            W = init_win[r]
            P[ix + 2, ix + 2] += W * W * priors[0]
            P[ix + 2, ix + 3] = -W * priors[0]
            P[ix + 3, ix + 2] = -W * priors[0]
            P[ix + 3, ix + 3] = priors[0]
            P[ix + 4, ix + 4] = priors[1]
            x[ix] = init_x[r, 0]
            x[ix + 1] = init_x[r, 1]
            x[ix + 2] = init_x[r, 2]
            x[ix + 3] = 0.0
            x[ix + 4] = 1.0
            x[5 * R + r] = init_x[r, 3]
            t_last[r] = t
            active[r] = True
        elif kind == K_RANGE:
            k = ev_a[e]
            a = rg_src[k]
            b = rg_dst[k]
            ok = a >= nb or b >= nb  # a beacon-beacon range has no robot state
            if a >= nb and not active[a - nb]:
                ok = False
            if b >= nb and not active[b - nb]:
                ok = False
            if not ok:
                continue
            propagate_ends(
                x, P, a, b, nb, t, t_last, held, t_vel, t_gyro, has_gyro, qv, qw, prm, True, Pc,
                c_on,
            )
            cal = rg_cal[k]
            m, zhat, d = range_jacobian(x, beacons, nb, R, a, b, cal, idx, hv)
            if m < 0:
                continue
            nu = rg_z[k] - zhat
            Rm = rg_var[k]
            # innovation variance first (no update), then gate and weight
            S = scalar_update(x, P, idx, hv, m, nu, Rm, 0.0, pht, False)
            v2 = nu * nu / S
            nis[k] = v2
            if v2 > gate:
                continue
            w = robust_weight(math.sqrt(v2), loss, loss_k)
            if w <= 0.0:
                continue
            Se = S - Rm + Rm / w
            g = nu / Se
            inv = 1.0 / Se
            for sl in range(n_slot if NC else 0):
                for rr in range(R):
                    i0 = (sl * R + rr) * 3
                    if not c_on[i0]:
                        continue
                    for q in range(3):
                        acc_q = 0.0
                        for qq in range(m):
                            acc_q += Pc[i0 + q, idx[qq]] * hv[qq]
                        gc[q] = acc_q
                    for q in range(3):
                        cx[i0 + q] += gc[q] * g
                        for q2 in range(3):
                            cP[sl, rr, q, q2] -= gc[q] * gc[q2] * inv
                        for j in range(n):
                            Pc[i0 + q, j] -= gc[q] * inv * pht[j]
            for i in range(n):
                x[i] += pht[i] * g
            for i in range(n):
                ki = pht[i] * inv
                for j in range(n):
                    P[i, j] -= ki * pht[j]
            for i in range(R):
                x[5 * i + 2] = _wrap(x[5 * i + 2])
            acc[k] = True
            if cal >= 0:
                dstat[cal, 0] += 1.0
                dstat[cal, 1] += d
                dstat[cal, 2] += d * d
        else:
            g_i = ev_a[e]
            for r in range(R):
                if not active[r]:
                    continue
                propagate(
                    x, P, r, t, t_last, held, t_vel, t_gyro, has_gyro, qv, qw, prm, True, Pc, c_on
                )
                ix = 5 * r
                out_on[g_i, r] = True
                for q in range(5):
                    out_x[g_i, r, q] = x[ix + q]
                for q in range(3):
                    for q2 in range(3):
                        out_P[g_i, r, q, q2] = P[ix + q, ix + q2]
                fresh_v = (t - t_vel[r]) <= prm[3]
                s = x[ix + 4]
                if fresh_v:
                    out_vel[g_i, r, 0] = s * held[r, 0]
                    out_vel[g_i, r, 1] = s * held[r, 1]
                w = held[r, 3] if has_gyro[r] else held[r, 2]
                fresh_w = ((t - t_gyro[r]) <= prm[3]) if has_gyro[r] else fresh_v
                if fresh_w:
                    out_vel[g_i, r, 2] = w - x[ix + 3]
            if NC:
                sl = g_i % n_slot
                _emit_clones(sl, c_grid, R, c_on, cx, cP, out_xs, out_Ps)
                c_grid[sl] = g_i
                for r in range(R):
                    if not active[r]:
                        continue
                    i0 = (sl * R + r) * 3
                    for q in range(3):
                        c_on[i0 + q] = True
                        cx[i0 + q] = x[5 * r + q]
                        for q2 in range(3):
                            cP[sl, r, q, q2] = P[5 * r + q, 5 * r + q2]
                        for j in range(n):
                            Pc[i0 + q, j] = P[5 * r + q, j]
    for sl in range(n_slot if NC else 0):
        _emit_clones(sl, c_grid, R, c_on, cx, cP, out_xs, out_Ps)


@njit(cache=True)
def _emit_clones(
    sl: int,
    c_grid: np.ndarray,
    R: int,
    c_on: np.ndarray,
    cx: np.ndarray,
    cP: np.ndarray,
    out_xs: np.ndarray,
    out_Ps: np.ndarray,
) -> None:
    """Write the clones of slot ``sl`` as the smoothed poses of their grid time; free it."""
    g0 = c_grid[sl]
    if g0 < 0:
        return
    for r in range(R):
        i0 = (sl * R + r) * 3
        if not c_on[i0]:
            continue
        for q in range(3):
            out_xs[g0, r, q] = _wrap(cx[i0 + q]) if q == 2 else cx[i0 + q]
            for q2 in range(3):
                out_Ps[g0, r, q, q2] = cP[sl, r, q, q2]
            c_on[i0 + q] = False
    c_grid[sl] = -1
