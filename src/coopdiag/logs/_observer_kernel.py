# mypy: allow-untyped-defs
"""Compiled loops of the log diagnosis and of the agents: the UIO + FAFE observers.

The online equations (16), (21)-(22) and their RK4 step, with the measurement and the
input held over the step, driven by recorded measurements instead of a plant.

Log replay (:func:`run_observers`, the robots of one model over the grid): the engine's
own compiled pieces (:mod:`coopdiag.simulation._soa`: scheduled matrices at the measured
heading and yaw rate, observer outputs, the four RK4 stages, the update), the robots held
as structure of arrays (robot last). ``C``'s pattern is dense (:func:`_dense`): every
product of the one-robot loop this replaced is made, so the numbers are that loop's bit
for bit (a non-finite value spreads as there); the engine skips ``C``'s exact zeros.

Agents (:func:`observer_tick`, one robot and one sample per call): the one-robot loop
(:func:`_schedule`, :func:`_observer_out`, :func:`_observer_rhs`, :func:`_observer_stages`,
:func:`rk4_step`): the same operations in the same order as the structure-of-arrays
pieces, so both give the same bits (``tests/logs/test_observer_kernel.py``).

Speed. The structure-of-arrays pieces on one lane cost about twice the one-robot loop
per tick (measured 2026-12-16: 13.6 against 7.7 µs per ``observer_tick`` call of a
kinematic-omni robot), so the agents keep the loop; on a whole log they are faster
(``run_observers`` of 10 robots x 6000 samples: 0.23 of the one-robot loop's time, 3
robots: 0.65-0.77, 50 robots: 0.11).

Both are checked against the numpy reference (:func:`coopdiag.observers.online.step_rk4`,
``observer_outputs``) in ``tests/logs/test_observer_kernel.py``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from coopdiag.simulation import _soa

__all__ = ["observer_tick", "run_observers"]


@njit(cache=True)
def _stacked(a):  # pragma: no cover
    """``a`` as the one group of a stack, shape ``(1, *a.shape)`` (the engine's layout; a
    view of a C-contiguous ``a``)."""
    return np.ascontiguousarray(a).reshape((1, *a.shape))


@njit(cache=True)
def _dense(p, n):  # pragma: no cover
    """The pattern (:func:`coopdiag.simulation._soa.pattern`) of a dense ``C`` (p, n):
    every column of every row."""
    ptr = np.empty((1, p + 1), dtype=np.int64)
    col = np.empty((1, p * n), dtype=np.int64)
    for i in range(p + 1):
        ptr[0, i] = i * n
    for t in range(p * n):
        col[0, t] = t % n
    return ptr, col


@njit(cache=True)
def _group(M, Ly, C, Py0, Py1, EB0, EBc, EBs, F0, F1, F2, Psi):  # pragma: no cover
    """A design's matrices stacked as the engine's one model group, and ``C``'s pattern."""
    pc, cc = _dense(C.shape[0], C.shape[1])
    return (_stacked(M), _stacked(Ly), np.ascontiguousarray(C), _stacked(Py0),
            _stacked(Py1), _stacked(EB0), _stacked(EBc), _stacked(EBs), _stacked(F0),
            _stacked(F1), _stacked(F2), _stacked(Psi), pc, cc)


@njit(cache=True)
def _workspace(n, p, r, L):  # pragma: no cover
    """Work arrays of the structure-of-arrays pieces for ``L`` lanes (:func:`_outputs`,
    :func:`_step` read them by position)."""
    return (np.empty((n, p, L)), np.empty((n, r, L)), np.empty((r, p, L)),
            np.empty((r, p, L)), np.empty(L), np.empty(L), np.empty(L),
            np.empty((n, L)), np.empty((r, L)), np.empty((4, n, L)), np.empty((4, r, L)),
            np.empty((n, L)), np.empty((p, L)), np.empty((r, L)), np.empty((r, L)),
            np.empty((r, L)), np.zeros(L))


@njit(cache=True)
def _outputs(Z, XI, Y, grp, sigma, phi_out, phidot_out, ws, XH, EY, FH):  # pragma: no cover
    """x_hat, e_y, f_hat (n/p/r, L) of the lanes' states at the samples ``Y`` (p, L)."""
    _M, Ly, C, Py0, Py1, EB0, EBc, EBs, F0, F1, F2, Psi, pc, cc = grp
    Pym, EBm, Fm, Gm, cs, sn, pd = ws[:7]
    _soa.schedule(Y, 0, phi_out, phidot_out, sigma, Py0, Py1, EB0, EBc, EBs, F0, F1, F2,
                  Pym, EBm, Fm, Gm, cs, sn, pd)
    _soa.observer_out(Z, XI, Y, 0, Ly, C, pc, cc, Fm, Psi, XH, EY, FH, ws[14])


@njit(cache=True)
def _step(Z, XI, Y, U, dt, grp, sigma, phi_out, phidot_out, ws):  # pragma: no cover
    """One RK4 step of the lanes' ``(z, xi)`` (n/r, L), in place, ``Y`` and ``U`` held."""
    M, Ly, C, Py0, Py1, EB0, EBc, EBs, F0, F1, F2, Psi, pc, cc = grp
    Pym, EBm, Fm, Gm, cs, sn, pd, ZS, XIS, DZ, DXI, XHs, EYs, FHs, GW, UF, chk = ws
    _soa.schedule(Y, 0, phi_out, phidot_out, sigma, Py0, Py1, EB0, EBc, EBs, F0, F1, F2,
                  Pym, EBm, Fm, Gm, cs, sn, pd)
    _soa.observer_stages(Z, XI, Y, U, 0, M, Ly, C, pc, cc, Pym, EBm, Fm, Gm, Psi, dt,
                         ZS, XIS, DZ, DXI, XHs, EYs, FHs, GW, UF, chk)
    _soa.rk4_update(Z, DZ, dt)
    _soa.rk4_update(XI, DXI, dt)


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
    grp = _group(M, Ly, C, Py0, Py1, EB0, EBc, EBs, F0, F1, F2, Psi)
    ws = _workspace(n, p, r, R)
    Z = np.zeros((n, R))
    XI = np.zeros((r, R))
    Yk = np.empty((p, R))
    Uk = np.empty((r, R))
    XHk = np.empty((n, R))
    EYk = np.empty((p, R))
    FHk = np.empty((r, R))
    for k in range(T):
        for i in range(R):
            if start[k, i]:
                for j in range(n):
                    Z[j, i] = Z0[k, i, j]
                for j in range(r):
                    XI[j, i] = XI0[k, i, j]
            for j in range(p):
                Yk[j, i] = Y[k, i, j]
        _outputs(Z, XI, Yk, grp, sigma, phi_out, phidot_out, ws, XHk, EYk, FHk)
        for i in range(R):
            for j in range(n):
                XH[k, i, j] = XHk[j, i]
            for j in range(p):
                EY[k, i, j] = EYk[j, i]
            for j in range(r):
                FH[k, i, j] = FHk[j, i]
        if k + 1 == T:
            continue
        for i in range(R):
            for j in range(p):
                Yk[j, i] = Ystep[k, i, j]
            for j in range(r):
                Uk[j, i] = U[k, i, j]
        _step(Z, XI, Yk, Uk, dt, grp, sigma, phi_out, phidot_out, ws)


# ---- one robot per call: the agents' online tick (module docstring, "Speed")

@njit(cache=True)
def _observer_out(z, xi, y, Ly, C, Fm, Psi, xh, ey, fh, gw):  # pragma: no cover
    """x_hat = z - Ly y, e_y = C x_hat - y, f_hat = -Psi (F e_y + xi); F = F(phi) given."""
    n = z.shape[0]
    p = y.shape[0]
    r = xi.shape[0]
    for i in range(n):
        acc = z[i]
        for j in range(p):
            acc -= Ly[i, j] * y[j]
        xh[i] = acc
    for i in range(p):
        acc = -y[i]
        for j in range(n):
            acc += C[i, j] * xh[j]
        ey[i] = acc
    for i in range(r):
        acc = xi[i]
        for j in range(p):
            acc += Fm[i, j] * ey[j]
        gw[i] = acc
    for i in range(r):
        acc = 0.0
        for j in range(r):
            acc -= Psi[i, j] * gw[j]
        fh[i] = acc


@njit(cache=True)
def _observer_rhs(
    z, xi, y, u, M, Ly, C, Pym, EBm, Fm, Fdm, Psi, sigma, dz, dxi, xh, ey, fh, gw,
):  # pragma: no cover
    """Right-hand side of (16) and (21)-(22), scheduled matrices evaluated once per step.

    ``Pym = Py0 + phidot Py1``, ``EBm = E B(phi)``, ``Fm = F(phi)``, ``Fdm = dF/dt`` (the
    measurement is held over the step, so they are the same at the four RK4 stages).
    """
    n = z.shape[0]
    p = y.shape[0]
    r = xi.shape[0]
    _observer_out(z, xi, y, Ly, C, Fm, Psi, xh, ey, fh, gw)
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += M[i, j] * z[j]
        for j in range(r):
            acc += EBm[i, j] * (u[j] + fh[j])
        for j in range(p):
            acc += Pym[i, j] * y[j]
        dz[i] = acc
    for i in range(r):
        acc = 0.0
        for j in range(p):
            acc += (sigma * Fm[i, j] - Fdm[i, j]) * ey[j]
        dxi[i] = acc


@njit(cache=True)
def _observer_stages(
    z, xi, y, u, M, Ly, C, Pym, EBm, Fm, Fdm, Psi, sigma, dt,
    zs, xis, dz1, dx1, dz2, dx2, dz3, dx3, dz4, dx4, xh, ey, fh, gw,
):  # pragma: no cover
    """The four RK4 stages of the observers (16), (21)-(22) with y and u held.

    Writes the stage derivatives into ``dz1..dz4`` (of z) and ``dx1..dx4`` (of xi); the
    caller combines them (``z += dt/6 (dz1 + 2 dz2 + 2 dz3 + dz4)``, the same for xi).
    ``zs``, ``xis``, ``xh``, ``ey``, ``fh``, ``gw`` are work buffers.
    """
    n = z.shape[0]
    r = xi.shape[0]
    half = 0.5 * dt
    _observer_rhs(z, xi, y, u, M, Ly, C, Pym, EBm, Fm, Fdm, Psi, sigma, dz1, dx1, xh, ey, fh, gw)
    for j in range(n):
        zs[j] = z[j] + half * dz1[j]
    for j in range(r):
        xis[j] = xi[j] + half * dx1[j]
    _observer_rhs(zs, xis, y, u, M, Ly, C, Pym, EBm, Fm, Fdm, Psi, sigma, dz2, dx2, xh, ey, fh,
                  gw)
    for j in range(n):
        zs[j] = z[j] + half * dz2[j]
    for j in range(r):
        xis[j] = xi[j] + half * dx2[j]
    _observer_rhs(zs, xis, y, u, M, Ly, C, Pym, EBm, Fm, Fdm, Psi, sigma, dz3, dx3, xh, ey, fh,
                  gw)
    for j in range(n):
        zs[j] = z[j] + dt * dz3[j]
    for j in range(r):
        xis[j] = xi[j] + dt * dx3[j]
    _observer_rhs(zs, xis, y, u, M, Ly, C, Pym, EBm, Fm, Fdm, Psi, sigma, dz4, dx4, xh, ey, fh,
                  gw)


@njit(cache=True)
def _schedule(
    phi, phidot, Py0, Py1, EB0, EBc, EBs, F0, F1, F2, Pym, EBm, Fm, Fdm
):  # pragma: no cover
    """The observer's scheduled matrices at the measured phi, phi_dot (held over a step)."""
    c = math.cos(phi)
    s = math.sin(phi)
    n = Py0.shape[0]
    p = Py0.shape[1]
    r = F0.shape[0]
    for i in range(n):
        for j in range(p):
            Pym[i, j] = Py0[i, j] + phidot * Py1[i, j]
        for j in range(r):
            EBm[i, j] = EB0[i, j] + c * EBc[i, j] + s * EBs[i, j]
    for i in range(r):
        for j in range(p):
            Fm[i, j] = F0[i, j] + c * F1[i, j] + s * F2[i, j]
            Fdm[i, j] = phidot * (-s * F1[i, j] + c * F2[i, j])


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
