# mypy: allow-untyped-defs
"""Compiled inner loop of the team engine (numba), between two localization events.

The kernel integrates, for every robot and every step of ``[k0, k1)``: sensors (ZOH at
the sensor rate) and the position outputs (last fix + dead reckoning), the UIO/FAFE
outputs, the residual filter, the computed-torque + PID controller, storage, then one RK4
step of the plant (LPV form of model (11), which equals the nonlinear right-hand side
exactly) and one RK4 step of the observers (16), (21)-(22) with the measurement and the
input held. The equations are those of
:mod:`coopdiag.simulation._numpy_path` (pure numpy reference path), written out as loops.

Between two localization events the robots do not interact (ranging and the fixes happen
at the events), so the loop is robots outside, steps inside (:func:`_robot_steps`): a
robot's state stays in cache over the interval, and the robots can run on all cores
(:func:`run_steps_parallel`, numba ``prange``) with the same numbers bit for bit as the
single-thread :func:`run_steps` (each robot's arithmetic is the same sequence; nothing is
summed across robots). The matrices are indexed per robot *model* (``gid``), the
observer's scheduled matrices ``F(phi)``, ``E B(phi)``, ``P_y(phi_dot)`` are formed once
per step (the measurement is held over the RK4 stages), and one workspace is allocated per
robot and call, none per step. No ``fastmath`` (a run is bit-for-bit reproducible).

The arguments are the typed structures of :mod:`coopdiag.simulation._state` (numba
compiles ``NamedTuple`` arguments as tuples).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

__all__ = ["run_steps", "run_steps_parallel"]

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
def _robot_steps(i, k0, k1, tm, pl, ob, om, cp, gid, blk, st, ser):  # pragma: no cover
    """Advance robot ``i`` from step ``k0`` to ``k1``; -1, or the first non-finite step + 1.

    ``tm`` Timing, ``pl`` PlantMats, ``ob`` ObserverMats, ``om`` OutputMap, ``cp``
    ControlParams, ``blk`` Block, ``st`` TeamState (row ``i`` updated), ``ser`` Series
    (robot ``i``'s samples written).
    """
    n = st.x.shape[1]
    p = st.y.shape[1]
    r = st.xi.shape[1]
    dt = tm.dt
    half = 0.5 * dt
    t_ctrl = tm.control_every * dt
    g = gid[i]
    # this robot's matrices (its model group) and state rows
    A0 = pl.A0[g]
    A1 = pl.A1[g]
    B0 = pl.B0[g]
    Bc = pl.Bc[g]
    Bs = pl.Bs[g]
    Dx = pl.Dx[g]
    M = ob.M[g]
    Ly = ob.Ly[g]
    Psi = ob.Psi[g]
    sg = ob.sigma[g]
    C = ob.C
    x = st.x[i]
    z = st.z[i]
    xi = st.xi[i]
    y = st.y[i]
    integ = st.integ[i]
    uh = st.uh[i]
    odo = st.odo[i]
    fix = st.fix[i]
    odo_fix = st.odo_fix[i]
    # one workspace per robot and call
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
    resid = st.resid[i]
    for k in range(k0, k1):
        kk = k - blk.kb
        # ---- outputs: local sensors (held) and positions (fix + dead reckoning)
        sample = k % tm.sensor_every == 0
        jn = k // tm.sensor_every - blk.j0
        for j in range(p):
            ax = om.out_pos_axis[j]
            if ax >= 0:
                y[j] = fix[ax] + odo[ax] - odo_fix[ax]
            elif sample:
                y[j] = x[om.out_state[j]] + blk.noise[jn, i, j]
        phi = y[ob.phi_out]
        phidot = y[ob.phidot_out] if ob.phidot_out >= 0 else 0.0
        _schedule(phi, phidot, ob.Py0[g], ob.Py1[g], ob.EB0[g], ob.EBc[g], ob.EBs[g],
                  ob.F0[g], ob.F1[g], ob.F2[g], Pym, EBm, Fm, Fdm)
        # ---- observer outputs and residual
        _observer_out(z, xi, y, Ly, C, Fm, Psi, xh, ey, fh, gw)
        nrm = 0.0
        for j in range(p):
            nrm += ey[j] * ey[j]
        resid = resid + tm.alpha * (math.sqrt(nrm) - resid)
        # ---- control at the control rate, held in between (feedback of the measured
        #      state or of the estimate)
        if k % tm.control_every == 0:
            if cp.feedback_y:
                for j in range(n):
                    xfb[j] = y[j]
            else:
                for j in range(n):
                    xfb[j] = xh[j]
            xr = blk.ref_x[kk, i]
            _control(xfb, xr, blk.ref_a[kk, i], integ, cp.kp, cp.ki, cp.kd, A0, A1, B0, Bc,
                     Bs, pl.phi_i, pl.phidot_i, 0.5 * t_ctrl, cp.wrap_heading, cp.lookahead,
                     u, acmd, rhs, Bv, BtB, Btr)
            for j in range(r):
                if cp.fault_tolerant:
                    u[j] -= fh[j]
                if u[j] > cp.u_max:
                    u[j] = cp.u_max
                elif u[j] < -cp.u_max:
                    u[j] = -cp.u_max
                uh[j] = u[j]
            _tracking_error(xr, xfb, cp.wrap_heading, cp.lookahead, acmd)
            for ax in range(3):
                integ[ax] += acmd[ax] * t_ctrl
        else:
            for j in range(r):
                u[j] = uh[j]
        if k % tm.store_every == 0:
            ks = k // tm.store_every
            for j in range(n):
                ser.x[ks, i, j] = x[j]
                ser.xh[ks, i, j] = xh[j]
            for j in range(p):
                ser.y[ks, i, j] = y[j]
            for j in range(r):
                ser.u[ks, i, j] = u[j]
                ser.fh[ks, i, j] = fh[j]
            ser.res[ks, i] = resid
        if k >= tm.n_steps:
            continue
        # ---- plant: RK4, input held, fault and disturbance at the stage times
        f0 = blk.fault_half[2 * kk, i]
        fm = blk.fault_half[2 * kk + 1, i]
        f1 = blk.fault_half[2 * kk + 2, i]
        d0 = blk.dist_half[2 * kk, i]
        dm = blk.dist_half[2 * kk + 1, i]
        d1 = blk.dist_half[2 * kk + 2, i]
        _plant_rhs(x, u, f0, d0, A0, A1, B0, Bc, Bs, Dx, pl.phi_i, pl.phidot_i, k1x)
        for j in range(n):
            xs[j] = x[j] + half * k1x[j]
        _plant_rhs(xs, u, fm, dm, A0, A1, B0, Bc, Bs, Dx, pl.phi_i, pl.phidot_i, k2x)
        for j in range(n):
            xs[j] = x[j] + half * k2x[j]
        _plant_rhs(xs, u, fm, dm, A0, A1, B0, Bc, Bs, Dx, pl.phi_i, pl.phidot_i, k3x)
        for j in range(n):
            xs[j] = x[j] + dt * k3x[j]
        _plant_rhs(xs, u, f1, d1, A0, A1, B0, Bc, Bs, Dx, pl.phi_i, pl.phidot_i, k4x)
        # ---- observer: RK4 with y and u held
        _observer_stages(z, xi, y, u, M, Ly, C, Pym, EBm, Fm, Fdm, Psi, sg, dt,
                         zs, xis, dz1, dx1, dz2, dx2, dz3, dx3, dz4, dx4, xh_s, ey_s, fh_s, gw)
        finite = True
        for j in range(n):
            x[j] += dt / 6.0 * (k1x[j] + 2.0 * k2x[j] + 2.0 * k3x[j] + k4x[j])
            z[j] += dt / 6.0 * (dz1[j] + 2.0 * dz2[j] + 2.0 * dz3[j] + dz4[j])
            if not (math.isfinite(x[j]) and math.isfinite(z[j])):
                finite = False
        for j in range(r):
            xi[j] += dt / 6.0 * (dx1[j] + 2.0 * dx2[j] + 2.0 * dx3[j] + dx4[j])
            if not math.isfinite(xi[j]):
                finite = False
        # ---- dead reckoning with the measured velocities (held)
        odo[0] += y[om.vel_out[0]] * dt
        odo[1] += y[om.vel_out[1]] * dt
        if not finite:
            st.resid[i] = resid
            return k + 1
    st.resid[i] = resid
    return -1


@njit(cache=True)
def _first_stop(stops):  # pragma: no cover
    """-1 when no robot stopped, else the earliest stop (every robot's series up to it)."""
    stop = -1
    for i in range(stops.shape[0]):
        if stops[i] >= 0 and (stop < 0 or stops[i] < stop):
            stop = stops[i]
    return stop


@njit(cache=True)
def run_steps(k0, k1, tm, pl, ob, om, cp, gid, blk, st, ser):  # pragma: no cover
    """Advance the team from step ``k0`` to ``k1``, one robot after the other.

    Parameters
    ----------
    k0, k1 : int
        Steps ``[k0, k1)``; ``blk`` holds their inputs.
    tm, pl, ob, om, cp : Timing, PlantMats, ObserverMats, OutputMap, ControlParams
    gid : ndarray of int64, shape (R,)
        Model group of each robot (the matrices are stacked per group).
    blk : Block
    st : TeamState
        Updated in place.
    ser : Series
        The samples of the stored steps written in place.

    Returns
    -------
    int
        -1 when every state stayed finite, else the first step whose result was not (the
        series of every robot are complete up to it; a robot that did not diverge may
        have advanced further, which the caller discards).
    """
    R = st.x.shape[0]
    stops = np.empty(R, dtype=np.int64)
    for i in range(R):
        stops[i] = _robot_steps(i, k0, k1, tm, pl, ob, om, cp, gid, blk, st, ser)
    return _first_stop(stops)


@njit(cache=True, parallel=True)
def run_steps_parallel(k0, k1, tm, pl, ob, om, cp, gid, blk, st, ser):  # pragma: no cover
    """:func:`run_steps` with the robots spread over the cores (``prange``; same numbers)."""
    R = st.x.shape[0]
    stops = np.empty(R, dtype=np.int64)
    for i in prange(R):
        stops[i] = _robot_steps(i, k0, k1, tm, pl, ob, om, cp, gid, blk, st, ser)
    return _first_stop(stops)
