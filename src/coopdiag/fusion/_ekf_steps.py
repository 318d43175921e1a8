"""Compiled (numba) steps of the asynchronous team filter: propagation, range Jacobian,
scalar update, robust weight, the input hold of a VEL/GYRO event and the propagation of a
range's robot ends (used by the loop ``_kernel.py`` and the CRLB ``_crlb_kernel.py``; the
last two compiled inline into their callers).

State layout (``n = 6 R + 2 C``): robot ``r`` owns ``x[5r:5r+5] = (x, y, yaw, b, s)``
(position, heading, yaw-rate bias, velocity scale), ``x[5R + r]`` is the clone of its initial
heading, calibration device ``c`` owns ``x[6R + 2c] = scale`` and ``x[6R + 2c + 1] =
offset``. The covariance ``P`` is dense; the process model of one robot touches only its own
rows and columns, so robots are propagated lazily (each to the time of the event that needs
it), which is exact because the transition and the process noise are block diagonal.

The event kinds (``K_*``) and the robust losses (``LOSS_*``) are the codes of the loop's
arrays (``events.py``, ``estimator.py``).

numba's on-disk cache (``cache=True``) of a caller is keyed by the caller's own file only: an
edit here does not invalidate the cached ``run_filter`` / ``run_crlb`` compiled against the
old steps (touch ``_kernel.py`` and ``_crlb_kernel.py``, or clear their ``__pycache__``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

K_VEL = 0
K_GYRO = 1
K_INIT = 2
K_RANGE = 3
K_OUT = 4

LOSS_NONE = 0
LOSS_HUBER = 1
LOSS_TUKEY = 2


@njit(cache=True)
def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def propagate(
    x: np.ndarray,
    P: np.ndarray,
    r: int,
    t: float,
    t_last: np.ndarray,
    held: np.ndarray,
    t_vel: np.ndarray,
    t_gyro: np.ndarray,
    has_gyro: np.ndarray,
    qv: np.ndarray,
    qw: np.ndarray,
    prm: np.ndarray,
    update_mean: bool,
    Pc: np.ndarray,
    c_on: np.ndarray,
) -> None:
    """Propagate robot ``r`` from ``t_last[r]`` to ``t`` (mean if ``update_mean``, and P;
    the columns of the clones' cross covariances ``Pc`` (rows with ``c_on``) likewise).

    ``held[r] = (vx, vy, wz_twist, wz_gyro)``; ``prm = (q_none, q_bias, q_scale, timeout,
    max_step)``.
    """
    dt_tot = t - t_last[r]
    if dt_tot <= 0.0:
        return
    q_none, qb, qs, timeout, max_step = prm[0], prm[1], prm[2], prm[3], prm[4]
    n_sub = math.ceil(dt_tot / max_step)
    h = dt_tot / n_sub
    n = P.shape[0]
    ix = 5 * r
    iy, ith, ib, isc = ix + 1, ix + 2, ix + 3, ix + 4
    for k in range(n_sub):
        tk = t_last[r] + k * h
        fresh_v = (tk - t_vel[r]) <= timeout
        if has_gyro[r]:
            use_w = (tk - t_gyro[r]) <= timeout
            w = held[r, 3]
        else:
            use_w = fresh_v
            w = held[r, 2]
        s = x[isc]
        b = x[ib]
        th = x[ith]
        wc = (w - b) if use_w else 0.0
        thm = th + 0.5 * wc * h
        c = math.cos(thm)
        sn = math.sin(thm)
        if fresh_v:
            gx = c * held[r, 0] - sn * held[r, 1]
            gy = sn * held[r, 0] + c * held[r, 1]
        else:
            gx = 0.0
            gy = 0.0
        if update_mean:
            x[ix] += s * h * gx
            x[iy] += s * h * gy
            x[ith] = _wrap(th + wc * h)
        fxt = -s * h * gy
        fyt = s * h * gx
        fxb = -0.5 * h * fxt if use_w else 0.0
        fyb = -0.5 * h * fyt if use_w else 0.0
        fxs = h * gx
        fys = h * gy
        ftb = -h if use_w else 0.0
        for j in range(n):
            pt = P[ith, j]
            pb = P[ib, j]
            ps = P[isc, j]
            P[ix, j] += fxt * pt + fxb * pb + fxs * ps
            P[iy, j] += fyt * pt + fyb * pb + fys * ps
            P[ith, j] = pt + ftb * pb
        for i in range(n):
            pt = P[i, ith]
            pb = P[i, ib]
            ps = P[i, isc]
            P[i, ix] += fxt * pt + fxb * pb + fxs * ps
            P[i, iy] += fyt * pt + fyb * pb + fys * ps
            P[i, ith] = pt + ftb * pb
        for i in range(Pc.shape[0]):
            if not c_on[i]:
                continue
            pt = Pc[i, ith]
            pb = Pc[i, ib]
            ps = Pc[i, isc]
            Pc[i, ix] += fxt * pt + fxb * pb + fxs * ps
            Pc[i, iy] += fyt * pt + fyb * pb + fys * ps
            Pc[i, ith] = pt + ftb * pb
        qp = (qv[r] * s) ** 2 if fresh_v else q_none * q_none
        if fresh_v:
            # hold error of a body twist held while the robot turns: its world direction is
            # uncertain by up to wc * age when the body twist changes during the turn (the
            # faulty paper robot, 16 m/s at 62 rad/s); variance (wc |v| age)^2 / 3, negligible
            # for ordinary turn rates (docs/logs.md, "Design")
            age = tk + 0.5 * h - t_vel[r]
            dv = s * wc * age * math.hypot(held[r, 0], held[r, 1])
            qd = dv * dv / 3.0 * h
            P[ix, ix] += qd * h
            P[iy, iy] += qd * h
        qt = qw[r] ** 2 if use_w else q_none * q_none
        P[ix, ix] += qp * h
        P[iy, iy] += qp * h
        P[ith, ith] += qt * h
        P[ib, ib] += qb * qb * h
        P[isc, isc] += qs * qs * h
    t_last[r] = t


@njit(cache=True)
def range_jacobian(
    x: np.ndarray,
    beacons: np.ndarray,
    nb: int,
    R: int,
    a: int,
    b: int,
    cal: int,
    idx: np.ndarray,
    hv: np.ndarray,
) -> tuple[int, float, float]:
    """Sparse Jacobian of ``scale * ||p_a - p_b|| + offset``: returns (nnz, zhat, dist)."""
    if a < nb:
        ax, ay = beacons[a, 0], beacons[a, 1]
    else:
        ax, ay = x[5 * (a - nb)], x[5 * (a - nb) + 1]
    if b < nb:
        bx, by = beacons[b, 0], beacons[b, 1]
    else:
        bx, by = x[5 * (b - nb)], x[5 * (b - nb) + 1]
    dx = ax - bx
    dy = ay - by
    d = math.hypot(dx, dy)
    if d < 1e-9:
        return -1, 0.0, 0.0
    ux = dx / d
    uy = dy / d
    sc = 1.0
    of = 0.0
    if cal >= 0:
        sc = x[6 * R + 2 * cal]
        of = x[6 * R + 2 * cal + 1]
    m = 0
    if a >= nb:
        idx[m] = 5 * (a - nb)
        hv[m] = sc * ux
        idx[m + 1] = 5 * (a - nb) + 1
        hv[m + 1] = sc * uy
        m += 2
    if b >= nb:
        idx[m] = 5 * (b - nb)
        hv[m] = -sc * ux
        idx[m + 1] = 5 * (b - nb) + 1
        hv[m + 1] = -sc * uy
        m += 2
    if cal >= 0:
        idx[m] = 6 * R + 2 * cal
        hv[m] = d
        idx[m + 1] = 6 * R + 2 * cal + 1
        hv[m + 1] = 1.0
        m += 2
    return m, sc * d + of, d


@njit(cache=True)
def scalar_update(
    x: np.ndarray,
    P: np.ndarray,
    idx: np.ndarray,
    hv: np.ndarray,
    m: int,
    nu: float,
    Rm: float,
    w: float,
    pht: np.ndarray,
    update_mean: bool,
) -> float:
    """Kalman update with one scalar measurement (variance ``Rm / w``); returns S (with Rm)."""
    n = P.shape[0]
    for i in range(n):
        acc = 0.0
        for q in range(m):
            acc += P[i, idx[q]] * hv[q]
        pht[i] = acc
    S0 = 0.0
    for q in range(m):
        S0 += hv[q] * pht[idx[q]]
    S = S0 + Rm
    if w <= 0.0:
        return S
    Se = S0 + Rm / w
    if update_mean:
        g = nu / Se
        for i in range(n):
            x[i] += pht[i] * g
    inv = 1.0 / Se
    for i in range(n):
        ki = pht[i] * inv
        for j in range(n):
            P[i, j] -= ki * pht[j]
    return S


@njit(cache=True)
def robust_weight(e: float, loss: int, k: float) -> float:
    """IRLS weight of a normalized innovation ``e`` (Huber or Tukey)."""
    e = abs(e)
    if loss == LOSS_HUBER:
        return 1.0 if e <= k else k / e
    if loss == LOSS_TUKEY:
        if e >= k:
            return 0.0
        u = 1.0 - (e / k) ** 2
        return max(u * u, 1e-3)
    return 1.0


@njit(cache=True, inline="always")
def hold_input(
    kind: int,
    r: int,
    row: int,
    t: float,
    inp: np.ndarray,
    held: np.ndarray,
    t_vel: np.ndarray,
    t_gyro: np.ndarray,
) -> None:
    """Hold the input row ``inp[row]`` of a ``VEL`` event (the body twist) or a ``GYRO``
    event (its yaw rate, column 2) as robot ``r``'s latest, received at ``t``."""
    if kind == K_VEL:
        held[r, 0] = inp[row, 0]
        held[r, 1] = inp[row, 1]
        held[r, 2] = inp[row, 2]
        t_vel[r] = t
    else:
        held[r, 3] = inp[row, 2]
        t_gyro[r] = t


@njit(cache=True, inline="always")
def propagate_ends(
    x: np.ndarray,
    P: np.ndarray,
    a: int,
    b: int,
    nb: int,
    t: float,
    t_last: np.ndarray,
    held: np.ndarray,
    t_vel: np.ndarray,
    t_gyro: np.ndarray,
    has_gyro: np.ndarray,
    qv: np.ndarray,
    qw: np.ndarray,
    prm: np.ndarray,
    update_mean: bool,
    Pc: np.ndarray,
    c_on: np.ndarray,
) -> None:
    """:func:`propagate` to ``t`` the robot ends of a range between nodes ``a`` and ``b``
    (node ids: the ``nb`` beacons first, then the robots; a beacon end is left out)."""
    if a >= nb:
        propagate(
            x, P, a - nb, t, t_last, held, t_vel, t_gyro, has_gyro, qv, qw, prm, update_mean, Pc,
            c_on,
        )
    if b >= nb:
        propagate(
            x, P, b - nb, t, t_last, held, t_vel, t_gyro, has_gyro, qv, qw, prm, update_mean, Pc,
            c_on,
        )
