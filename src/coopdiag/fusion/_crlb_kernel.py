"""Compiled (numba) posterior-CRLB recursion on the filter's events (see ``crlb.py``).

It reuses the filter's steps (``_ekf_steps.py``): the propagation, the range Jacobian, the
scalar update, the input hold of a VEL/GYRO event and the propagation of a range's robot
ends, with every Jacobian evaluated at the true state and no mean update.

Why the event loop itself stays apart from the filter's ``run_filter`` (``_kernel.py``):
the two loops share only the dispatch on the event kind, and every branch does something
else here: no INIT (every robot active from the first event, prior ``P0``), the true state
set before every event, every range fused (no gate, no robust weight, no accept count or
calibration statistics), no smoother clones, only the (R, 3, 3) blocks written at a grid
time. One loop for both would put these as run-time switches in the filter's hot loop; the
shared steps above are the common code, compiled inline (``inline="always"``), so both loops
give the same bits as before the sharing (fuse / fusion_crlb on benchmarks/bench_fusion.py's
speed log and the tests' synthetic logs, every output array ``np.array_equal``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from coopdiag.fusion._ekf_steps import (
    K_GYRO,
    K_INIT,
    K_RANGE,
    K_VEL,
    _wrap,
    hold_input,
    propagate,
    propagate_ends,
    range_jacobian,
    scalar_update,
)


@njit(cache=True)
def _set_truth(
    x: np.ndarray, t: float, tr_t0: float, tr_dt: float, tr_pose: np.ndarray, R: int
) -> None:
    """Robot poses of ``x`` from the uniform truth table (linear interpolation, yaw
    unwrapped in the table, wrapped here)."""
    Tg = tr_pose.shape[0]
    u = (t - tr_t0) / tr_dt
    i = math.floor(u)
    if i < 0:
        i, f = 0, 0.0
    elif i >= Tg - 1:
        i, f = Tg - 2, 1.0
    else:
        f = u - i
    for r in range(R):
        for q in range(3):
            v = (1.0 - f) * tr_pose[i, r, q] + f * tr_pose[i + 1, r, q]
            x[5 * r + q] = _wrap(v) if q == 2 else v


@njit(cache=True)
def run_crlb(
    ev_t: np.ndarray,
    ev_kind: np.ndarray,
    ev_a: np.ndarray,
    ev_b: np.ndarray,
    inp: np.ndarray,
    x_true: np.ndarray,
    tr_t0: float,
    tr_dt: float,
    tr_pose: np.ndarray,
    beacons: np.ndarray,
    R: int,
    C: int,
    rg_src: np.ndarray,
    rg_dst: np.ndarray,
    rg_var: np.ndarray,
    rg_cal: np.ndarray,
    P0: np.ndarray,
    has_gyro: np.ndarray,
    qv: np.ndarray,
    qw: np.ndarray,
    prm: np.ndarray,
    out_P: np.ndarray,
    P: np.ndarray,
) -> None:
    """Posterior CRLB recursion on the same events: the filter's covariance recursion with
    every Jacobian at the true state (``x_true`` for biases and calibration, robot poses
    interpolated from ``tr_pose``, a (Tg, R, 3) table from ``tr_t0`` every ``tr_dt`` s) and
    every range fused with its variance (no gate, no loss). Robots are active from the
    first event with prior covariance ``P0``. ``out_P[g]`` gets the (R, 3, 3) blocks, ``P``
    the final covariance."""
    nb = beacons.shape[0]
    n = 6 * R + 2 * C
    t_last = np.zeros(R)
    held = np.zeros((R, 4))
    t_vel = np.full(R, -1e300)
    t_gyro = np.full(R, -1e300)
    idx = np.zeros(6, dtype=np.int64)
    hv = np.zeros(6)
    pht = np.zeros(n)
    P[:, :] = P0
    x = x_true.copy()
    no_c = np.zeros((0, n))
    no_on = np.zeros(0, dtype=np.bool_)
    if ev_t.shape[0] > 0:
        t_last[:] = ev_t[0]
    for e in range(ev_t.shape[0]):
        t = ev_t[e]
        kind = ev_kind[e]
        if kind == K_INIT:
            continue
        _set_truth(x, t, tr_t0, tr_dt, tr_pose, R)
        if kind in (K_VEL, K_GYRO):
            r = ev_a[e]
            # the interval ending at this event, linearized at the event's true state
            propagate(
                x, P, r, t, t_last, held, t_vel, t_gyro, has_gyro, qv, qw, prm, False, no_c, no_on
            )
            hold_input(kind, r, ev_b[e], t, inp, held, t_vel, t_gyro)
        elif kind == K_RANGE:
            k = ev_a[e]
            a = rg_src[k]
            b = rg_dst[k]
            propagate_ends(
                x, P, a, b, nb, t, t_last, held, t_vel, t_gyro, has_gyro, qv, qw, prm, False, no_c,
                no_on,
            )
            m, _, _ = range_jacobian(x, beacons, nb, R, a, b, rg_cal[k], idx, hv)
            if m < 0:
                continue
            scalar_update(x, P, idx, hv, m, 0.0, rg_var[k], 1.0, pht, False)
        else:
            g_i = ev_a[e]
            for r in range(R):
                propagate(
                    x,
                    P,
                    r,
                    t,
                    t_last,
                    held,
                    t_vel,
                    t_gyro,
                    has_gyro,
                    qv,
                    qw,
                    prm,
                    False,
                    no_c,
                    no_on,
                )
                for q in range(3):
                    for q2 in range(3):
                        out_P[g_i, r, q, q2] = P[5 * r + q, 5 * r + q2]
