# mypy: allow-untyped-defs
"""Compiled inner loop of the team engine (numba), between two localization events.

The kernel integrates, for every robot (looped inside the compiled code) and every step of
``[k0, k1)``: sensors (ZOH at the sensor rate) and the position outputs (last fix +
dead reckoning), the UIO/FAFE outputs, the residual filter, the computed-torque + PID
controller, storage, then one RK4 step of the plant (LPV form of model (11), which equals
the nonlinear right-hand side exactly) and one RK4 step of the observers (16), (21)-(22)
with the measurement and the input held. The equations are those of
:mod:`coopdiag.simulation.engine` (pure numpy reference path), written out as loops.

Per robot-step cost ~2.3 µs (``benchmarks/bench_engine.py``): the matrices are indexed per
robot *model* (``gid``), the observer's scheduled matrices ``F(phi)``, ``E B(phi)``,
``P_y(phi_dot)`` are formed once per step (the measurement is held over the RK4 stages),
and no array is allocated per robot or step. Compiled without ``fastmath`` and without
``parallel`` so that a run is bit-for-bit reproducible (sums in a fixed order).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["run_steps"]

_TWO_PI = 2.0 * math.pi


@njit(cache=True)
def _plant_rhs(x, u, f, d, A0, A1, B0, Bc, Bs, Dx, phi_i, phidot_i, out):  # pragma: no cover
    n = x.shape[0]
    r = u.shape[0]
    q = d.shape[0]
    w = x[phidot_i]
    c = math.cos(x[phi_i])
    s = math.sin(x[phi_i])
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += (A0[i, j] + w * A1[i, j]) * x[j]
        for j in range(r):
            acc += (B0[i, j] + c * Bc[i, j] + s * Bs[i, j]) * (u[j] + f[j])
        for j in range(q):
            acc += Dx[i, j] * d[j]
        out[i] = acc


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
def _solve_small(A, v, out):  # pragma: no cover
    """Gaussian elimination with partial pivoting (a few unknowns); A and v overwritten."""
    m = v.shape[0]
    for col in range(m):
        piv = col
        best = abs(A[col, col])
        for row in range(col + 1, m):
            if abs(A[row, col]) > best:
                best = abs(A[row, col])
                piv = row
        if piv != col:
            for j in range(m):
                tmp = A[col, j]
                A[col, j] = A[piv, j]
                A[piv, j] = tmp
            tmp = v[col]
            v[col] = v[piv]
            v[piv] = tmp
        for row in range(col + 1, m):
            fac = A[row, col] / A[col, col]
            for j in range(col, m):
                A[row, j] -= fac * A[col, j]
            v[row] -= fac * v[col]
    for row in range(m - 1, -1, -1):
        acc = v[row]
        for j in range(row + 1, m):
            acc -= A[row, j] * out[j]
        out[row] = acc / A[row, row]


@njit(cache=True)
def _heading_error(xr, xh, wrap, lookahead):  # pragma: no cover
    """phi_ref (+ atan(lateral error / lookahead) when lookahead > 0) - phi, maybe wrapped."""
    ep = xr[2] - xh[2]
    if lookahead > 0.0:
        lat = -math.sin(xr[2]) * (xr[0] - xh[0]) + math.cos(xr[2]) * (xr[1] - xh[1])
        ep += math.atan2(lat, lookahead)
    if wrap:
        ep = (ep + math.pi) % _TWO_PI - math.pi
    return ep


@njit(cache=True)
def _tracking_error(xr, xh, wrap, lookahead, ep):  # pragma: no cover
    """ep[:] = the errors the PID regulates (controllers.tracking_error, one robot)."""
    ep[0] = xr[0] - xh[0]
    ep[1] = xr[1] - xh[1]
    ep[2] = _heading_error(xr, xh, wrap, lookahead)
    if lookahead > 0.0:  # path heading: along the reference heading only
        c = math.cos(xr[2])
        s = math.sin(xr[2])
        a = c * ep[0] + s * ep[1]
        ep[0] = a * c
        ep[1] = a * s


@njit(cache=True)
def _control(
    xh, xr, ar, integ, kp, ki, kd, A0, A1, B0, Bc, Bs, phi_i, phidot_i, lead, wrap, lookahead,
    u, acmd, rhs, Bv, BtB, Btr,
):  # pragma: no cover
    """Computed torque + PID (see controllers.computed_torque); the last five: workspaces."""
    n = xh.shape[0]
    r = u.shape[0]
    _tracking_error(xr, xh, wrap, lookahead, acmd)  # acmd holds e_p until overwritten
    ev0 = xr[3] - xh[3]
    ev1 = xr[4] - xh[4]
    i0 = integ[0]
    i1 = integ[1]
    if lookahead > 0.0:  # the position PID acts along the reference heading only
        c = math.cos(xr[2])
        s = math.sin(xr[2])
        a = c * ev0 + s * ev1
        ev0 = a * c
        ev1 = a * s
        a = c * i0 + s * i1
        i0 = a * c
        i1 = a * s
    acmd[0] = ar[0] + kd * ev0 + kp * acmd[0] + ki * i0
    acmd[1] = ar[1] + kd * ev1 + kp * acmd[1] + ki * i1
    acmd[2] = ar[2] + kd * (xr[5] - xh[5]) + kp * acmd[2] + ki * integ[2]
    w = xh[phidot_i]
    c = math.cos(xh[phi_i] + lead * w)
    s = math.sin(xh[phi_i] + lead * w)
    for a in range(3):
        i = 3 + a
        acc = acmd[a]
        for j in range(n):
            acc -= (A0[i, j] + w * A1[i, j]) * xh[j]
        rhs[a] = acc
        for j in range(r):
            Bv[a, j] = B0[i, j] + c * Bc[i, j] + s * Bs[i, j]
    for i in range(r):
        acc = 0.0
        for k in range(3):
            acc += Bv[k, i] * rhs[k]
        Btr[i] = acc
        for j in range(r):
            acc = 0.0
            for k in range(3):
                acc += Bv[k, i] * Bv[k, j]
            BtB[i, j] = acc
    _solve_small(BtB, Btr, u)


@njit(cache=True)
def run_steps(
    k0, k1, kb, j0, n_steps, dt, sensor_every, store_every, control_every, gid,
    # plant (per model group)
    A0, A1, B0, Bc, Bs, Dx, phi_i, phidot_i,
    # fault and disturbance at the half steps of the block starting at step kb
    fault_half, dist_half,
    # outputs; noise rows of the block's sensor samples, the first being sample j0
    out_state, out_pos_axis, vel_out, noise,
    # observer (per model group) and common
    M, Ly, C, Py0, Py1, EB0, EBc, EBs, F0, F1, F2, Psi, sigma, phi_out, phidot_out,
    # controller; references at the block's steps
    ref_x, ref_a, kp, ki, kd, ftc, u_max, feedback_y, wrap_heading, lookahead,
    # residual filter
    alpha,
    # state (updated in place)
    x, z, xi, y, integ, uh, resid, odo, fix, odo_fix,
    # storage (filled in place)
    S_x, S_xh, S_y, S_u, S_fh, S_res,
):  # pragma: no cover
    """Advance the team from step ``k0`` to ``k1`` (see the module docstring).

    The per-robot matrices are stored once per model group (``gid[i]`` is robot ``i``'s
    group), so a team of one model reads one set of matrices from cache. Every workspace is
    allocated once per call, none per robot or step.

    Returns
    -------
    int
        -1 when every state stayed finite, else the first step whose result was not.
    """
    R = x.shape[0]
    n = x.shape[1]
    p = y.shape[1]
    r = xi.shape[1]
    half = 0.5 * dt
    t_ctrl = control_every * dt
    xh = np.empty(n)
    xfb = np.empty(n)
    ey = np.empty(p)
    fh = np.empty(r)
    u = np.empty(r)
    gw = np.empty(r)
    k1x = np.empty(n)
    k2x = np.empty(n)
    k3x = np.empty(n)
    k4x = np.empty(n)
    xs = np.empty(n)
    dz1 = np.empty(n)
    dz2 = np.empty(n)
    dz3 = np.empty(n)
    dz4 = np.empty(n)
    dx1 = np.empty(r)
    dx2 = np.empty(r)
    dx3 = np.empty(r)
    dx4 = np.empty(r)
    zs = np.empty(n)
    xis = np.empty(r)
    xh_s = np.empty(n)
    ey_s = np.empty(p)
    fh_s = np.empty(r)
    Pym = np.empty((n, p))
    EBm = np.empty((n, r))
    Fm = np.empty((r, p))
    Fdm = np.empty((r, p))
    acmd = np.empty(3)
    rhs = np.empty(3)
    Bv = np.empty((3, r))
    BtB = np.empty((r, r))
    Btr = np.empty(r)
    for k in range(k0, k1):
        sample = k % sensor_every == 0
        store = k % store_every == 0
        ks = k // store_every
        kk = k - kb
        jn = k // sensor_every - j0
        diverged = False  # finish the step for every robot, then stop
        for i in range(R):
            g = gid[i]
            # ---- outputs: local sensors (held) and positions (fix + dead reckoning)
            for j in range(p):
                ax = out_pos_axis[j]
                if ax >= 0:
                    y[i, j] = fix[i, ax] + odo[i, ax] - odo_fix[i, ax]
                elif sample:
                    y[i, j] = x[i, out_state[j]] + noise[jn, i, j]
            phi = y[i, phi_out]
            phidot = y[i, phidot_out] if phidot_out >= 0 else 0.0
            _schedule(phi, phidot, Py0[g], Py1[g], EB0[g], EBc[g], EBs[g], F0[g], F1[g],
                      F2[g], Pym, EBm, Fm, Fdm)
            # ---- observer outputs and residual
            _observer_out(z[i], xi[i], y[i], Ly[g], C, Fm, Psi[g], xh, ey, fh, gw)
            nrm = 0.0
            for j in range(p):
                nrm += ey[j] * ey[j]
            resid[i] = resid[i] + alpha * (math.sqrt(nrm) - resid[i])
            # ---- control at the control rate, held in between (feedback of the measured
            #      state or of the estimate)
            if k % control_every == 0:
                if feedback_y:
                    for j in range(n):
                        xfb[j] = y[i, j]
                else:
                    for j in range(n):
                        xfb[j] = xh[j]
                _control(xfb, ref_x[kk, i], ref_a[kk, i], integ[i], kp, ki, kd, A0[g], A1[g],
                         B0[g], Bc[g], Bs[g], phi_i, phidot_i, 0.5 * t_ctrl, wrap_heading,
                         lookahead, u, acmd, rhs, Bv, BtB, Btr)
                for j in range(r):
                    if ftc:
                        u[j] -= fh[j]
                    if u[j] > u_max:
                        u[j] = u_max
                    elif u[j] < -u_max:
                        u[j] = -u_max
                    uh[i, j] = u[j]
                _tracking_error(ref_x[kk, i], xfb, wrap_heading, lookahead, acmd)
                for ax in range(3):
                    integ[i, ax] += acmd[ax] * t_ctrl
            else:
                for j in range(r):
                    u[j] = uh[i, j]
            if store:
                for j in range(n):
                    S_x[ks, i, j] = x[i, j]
                    S_xh[ks, i, j] = xh[j]
                for j in range(p):
                    S_y[ks, i, j] = y[i, j]
                for j in range(r):
                    S_u[ks, i, j] = u[j]
                    S_fh[ks, i, j] = fh[j]
                S_res[ks, i] = resid[i]
            if k >= n_steps:
                continue
            # ---- plant: RK4, input held, fault and disturbance at the stage times
            f0 = fault_half[2 * kk, i]
            fm = fault_half[2 * kk + 1, i]
            f1 = fault_half[2 * kk + 2, i]
            d0 = dist_half[2 * kk, i]
            dm = dist_half[2 * kk + 1, i]
            d1 = dist_half[2 * kk + 2, i]
            xi_ = x[i]
            _plant_rhs(xi_, u, f0, d0, A0[g], A1[g], B0[g], Bc[g], Bs[g], Dx[g], phi_i,
                       phidot_i, k1x)
            for j in range(n):
                xs[j] = xi_[j] + half * k1x[j]
            _plant_rhs(xs, u, fm, dm, A0[g], A1[g], B0[g], Bc[g], Bs[g], Dx[g], phi_i,
                       phidot_i, k2x)
            for j in range(n):
                xs[j] = xi_[j] + half * k2x[j]
            _plant_rhs(xs, u, fm, dm, A0[g], A1[g], B0[g], Bc[g], Bs[g], Dx[g], phi_i,
                       phidot_i, k3x)
            for j in range(n):
                xs[j] = xi_[j] + dt * k3x[j]
            _plant_rhs(xs, u, f1, d1, A0[g], A1[g], B0[g], Bc[g], Bs[g], Dx[g], phi_i,
                       phidot_i, k4x)
            # ---- observer: RK4 with y and u held
            zi = z[i]
            xii = xi[i]
            yi = y[i]
            Mg = M[g]
            Lyg = Ly[g]
            Psig = Psi[g]
            sg = sigma[g]
            _observer_stages(zi, xii, yi, u, Mg, Lyg, C, Pym, EBm, Fm, Fdm, Psig, sg, dt,
                             zs, xis, dz1, dx1, dz2, dx2, dz3, dx3, dz4, dx4,
                             xh_s, ey_s, fh_s, gw)
            finite = True
            for j in range(n):
                xi_[j] += dt / 6.0 * (k1x[j] + 2.0 * k2x[j] + 2.0 * k3x[j] + k4x[j])
                zi[j] += dt / 6.0 * (dz1[j] + 2.0 * dz2[j] + 2.0 * dz3[j] + dz4[j])
                if not (math.isfinite(xi_[j]) and math.isfinite(zi[j])):
                    finite = False
            for j in range(r):
                xii[j] += dt / 6.0 * (dx1[j] + 2.0 * dx2[j] + 2.0 * dx3[j] + dx4[j])
                if not math.isfinite(xii[j]):
                    finite = False
            # ---- dead reckoning with the measured velocities (held)
            odo[i, 0] += yi[vel_out[0]] * dt
            odo[i, 1] += yi[vel_out[1]] * dt
            if not finite:
                diverged = True
        if diverged:
            return k + 1
    return -1
