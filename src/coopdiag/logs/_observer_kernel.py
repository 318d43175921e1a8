# mypy: allow-untyped-defs
"""Compiled loop of the log diagnosis: the UIO + FAFE of one model's robots over the grid.

The same online equations (16), (21)-(22) and RK4 step as the simulation engine, with its
compiled pieces (:mod:`coopdiag.simulation._kernels`: the scheduled matrices at the measured
heading and yaw rate, the observer outputs and right-hand side), driven by recorded
measurements instead of a plant. Checked against the numpy reference
(:func:`coopdiag.observers.online.step_rk4`, ``observer_outputs``) in
``tests/logs/test_observer_kernel.py``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from coopdiag.simulation._kernels import _observer_out, _observer_stages, _schedule

__all__ = ["observer_tick", "outputs_at", "rk4_step", "run_observers"]


@njit(cache=True)
def outputs_at(
    z, xi, y, Ly, C, Py0, Py1, EB0, EBc, EBs, F0, F1, F2, Psi, phi_out, phidot_out,
    Pym, EBm, Fm, Fdm, xh, ey, fh, gw,
):  # pragma: no cover
    """x_hat, e_y, f_hat (into ``xh``, ``ey``, ``fh``) of one robot's state at sample ``y``."""
    phi = y[phi_out] if phi_out >= 0 else 0.0
    w = y[phidot_out] if phidot_out >= 0 else 0.0
    _schedule(phi, w, Py0, Py1, EB0, EBc, EBs, F0, F1, F2, Pym, EBm, Fm, Fdm)
    _observer_out(z, xi, y, Ly, C, Fm, Psi, xh, ey, fh, gw)


@njit(cache=True)
def rk4_step(
    zi, xii, y, u, dt, M, Ly, C, Py0, Py1, EB0, EBc, EBs, F0, F1, F2, Psi, sigma,
    phi_out, phidot_out, Pym, EBm, Fm, Fdm, zs, xis, dz1, dx1, dz2, dx2, dz3, dx3, dz4,
    dx4, xh, ey, fh, gw,
):  # pragma: no cover
    """One RK4 step of one robot's ``(z, xi)`` (in place), ``y`` and ``u`` held."""
    n = zi.shape[0]
    r = xii.shape[0]
    phi = y[phi_out] if phi_out >= 0 else 0.0
    w = y[phidot_out] if phidot_out >= 0 else 0.0
    _schedule(phi, w, Py0, Py1, EB0, EBc, EBs, F0, F1, F2, Pym, EBm, Fm, Fdm)
    _observer_stages(zi, xii, y, u, M, Ly, C, Pym, EBm, Fm, Fdm, Psi, sigma, dt,
                     zs, xis, dz1, dx1, dz2, dx2, dz3, dx3, dz4, dx4, xh, ey, fh, gw)
    for j in range(n):
        zi[j] += dt / 6.0 * (dz1[j] + 2.0 * dz2[j] + 2.0 * dz3[j] + dz4[j])
    for j in range(r):
        xii[j] += dt / 6.0 * (dx1[j] + 2.0 * dx2[j] + 2.0 * dx3[j] + dx4[j])


@njit(cache=True)
def observer_tick(
    z, xi, ystep, u, y, step, dt,
    M, Ly, C, Py0, Py1, EB0, EBc, EBs, F0, F1, F2, Psi, sigma, phi_out, phidot_out,
    xh, ey, fh,
):  # pragma: no cover
    """One online sample of one robot (``coopdiag.agents``): when ``step``, the RK4 step
    from the previous sample with ``ystep``/``u`` held, then the outputs at ``y``; ``z``,
    ``xi`` updated in place, ``xh``, ``ey``, ``fh`` filled."""
    n = M.shape[0]
    p = C.shape[0]
    r = F0.shape[0]
    Pym = np.empty((n, p))
    EBm = np.empty((n, r))
    Fm = np.empty((r, p))
    Fdm = np.empty((r, p))
    gw = np.empty(r)
    if step:
        rk4_step(z, xi, ystep, u, dt, M, Ly, C, Py0, Py1, EB0, EBc, EBs, F0, F1, F2, Psi,
                 sigma, phi_out, phidot_out, Pym, EBm, Fm, Fdm, np.empty(n), np.empty(r),
                 np.empty(n), np.empty(r), np.empty(n), np.empty(r), np.empty(n),
                 np.empty(r), np.empty(n), np.empty(r), xh, ey, fh, gw)
    outputs_at(z, xi, y, Ly, C, Py0, Py1, EB0, EBc, EBs, F0, F1, F2, Psi, phi_out,
               phidot_out, Pym, EBm, Fm, Fdm, xh, ey, fh, gw)


@njit(cache=True)
def run_observers(
    Y, Ystep, U, start, Z0, XI0, dt,
    M, Ly, C, Py0, Py1, EB0, EBc, EBs, F0, F1, F2, Psi, sigma, phi_out, phidot_out,
    XH, EY, FH,
):  # pragma: no cover
    """Step every robot over the grid (arrays filled in place).

    ``Y`` (T, R, p) the measurements at the samples (outputs), ``Ystep`` (T, R, p) the
    measurement held over the step from sample k, ``U`` (T, R, m) the held inputs,
    ``start`` (T, R) where the observer restarts from ``Z0``/``XI0`` (T, R, n / r; read at
    those samples only). ``XH``, ``EY``, ``FH``: x_hat, e_y, f_hat at every sample.
    """
    T, R, p = Y.shape
    n = M.shape[0]
    r = F0.shape[0]
    z = np.zeros((R, n))
    xi = np.zeros((R, r))
    Pym = np.empty((n, p))
    EBm = np.empty((n, r))
    Fm = np.empty((r, p))
    Fdm = np.empty((r, p))
    xh = np.empty(n)
    ey = np.empty(p)
    fh = np.empty(r)
    gw = np.empty(r)
    zs = np.empty(n)
    xis = np.empty(r)
    dz1 = np.empty(n)
    dz2 = np.empty(n)
    dz3 = np.empty(n)
    dz4 = np.empty(n)
    dx1 = np.empty(r)
    dx2 = np.empty(r)
    dx3 = np.empty(r)
    dx4 = np.empty(r)
    for k in range(T):
        for i in range(R):
            if start[k, i]:
                for j in range(n):
                    z[i, j] = Z0[k, i, j]
                for j in range(r):
                    xi[i, j] = XI0[k, i, j]
            outputs_at(z[i], xi[i], Y[k, i], Ly, C, Py0, Py1, EB0, EBc, EBs, F0, F1, F2,
                       Psi, phi_out, phidot_out, Pym, EBm, Fm, Fdm, xh, ey, fh, gw)
            for j in range(n):
                XH[k, i, j] = xh[j]
            for j in range(p):
                EY[k, i, j] = ey[j]
            for j in range(r):
                FH[k, i, j] = fh[j]
            if k + 1 == T:
                continue
            rk4_step(z[i], xi[i], Ystep[k, i], U[k, i], dt, M, Ly, C, Py0, Py1, EB0, EBc,
                     EBs, F0, F1, F2, Psi, sigma, phi_out, phidot_out, Pym, EBm, Fm, Fdm,
                     zs, xis, dz1, dx1, dz2, dx2, dz3, dx3, dz4, dx4, xh, ey, fh, gw)
