"""Engine stage: the numpy reference path and the observers' initial state.

:func:`numpy_steps` is the compiled kernel's loop (:mod:`coopdiag.simulation._kernels`)
written with numpy over the robots, the models' nonlinear ``f`` and the observers'
``observer_rhs`` (same order of operations per step): ``engine="numpy"`` computes the same
numbers as the kernel and is the reference it is tested against.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from coopdiag.errors import DimensionError
from coopdiag.simulation._setup import Setup
from coopdiag.simulation._state import Block, Series, TeamState
from coopdiag.simulation.controllers import computed_torque, tracking_error

__all__ = ["initialize", "numpy_steps"]

FloatArray = NDArray[np.float64]


def initialize(S: Setup, st: TeamState, noise: FloatArray) -> None:
    """Outputs at t = 0, ``x_hat0`` from them, ``z0 = x_hat0 + L_y y0``, ``xi0 = -F e_y0``."""
    x, y = st.x, st.y
    om, ob = S.outputs, S.observer
    pos = om.out_pos_axis >= 0
    y[:, pos] = st.fix[:, om.out_pos_axis[pos]]
    y[:, ~pos] = x[:, om.out_state[~pos]] + noise[0][:, ~pos]
    xh0 = y @ np.linalg.pinv(ob.C).T
    gid = S.gid
    st.z[:] = xh0 + np.einsum("rij,rj->ri", ob.Ly[gid], y)
    ey0 = xh0 @ ob.C.T - y
    phi = y[:, ob.phi_out]
    F = (ob.F0[gid] + np.cos(phi)[:, None, None] * ob.F1[gid]
         + np.sin(phi)[:, None, None] * ob.F2[gid])
    st.xi[:] = -np.einsum("rij,rj->ri", F, ey0)


def numpy_steps(S: Setup, k0: int, k1: int, blk: Block, st: TeamState, out: Series) -> int:
    """Advance steps ``[k0, k1)`` with numpy over robots (the kernel's loop, same order).

    Returns
    -------
    int
        -1 when every state stayed finite, else the first step whose result was not.
    """
    import coopdiag.observers as obs

    x, z, xi, y = st.x, st.z, st.xi, st.y
    integ, resid, odo, fix, odo_fix = st.integ, st.resid, st.odo, st.fix, st.odo_fix
    tm, pl, om, cp = S.timing, S.plant, S.outputs, S.control
    Psi = S.observer.Psi
    pos_cols = np.flatnonzero(om.out_pos_axis >= 0)
    pos_ax = om.out_pos_axis[pos_cols]
    loc_cols = np.flatnonzero(om.out_pos_axis < 0)
    dt, half = tm.dt, 0.5 * tm.dt
    xh = np.empty((S.R, S.n))
    fh = np.empty((S.R, S.r))
    ey = np.empty((S.R, S.p))
    gid = S.gid
    A0, A1, B0, Bc, Bs = pl.A0[gid], pl.A1[gid], pl.B0[gid], pl.Bc[gid], pl.Bs[gid]
    fault_half, dist_half, noise = blk.fault_half, blk.dist_half, blk.noise
    ref_x, ref_a = blk.ref_x, blk.ref_a

    def plant(xx: FloatArray, uu: FloatArray, ff: FloatArray, dd: FloatArray) -> FloatArray:
        der = np.empty_like(xx)
        for g, grp in enumerate(S.groups):  # a loop over robot *models*
            idx = grp.members
            der[idx] = grp.model.f(xx[idx], uu[idx] + ff[idx]) + dd[idx] @ pl.Dx[g].T
        return der

    def observer(zz: FloatArray, xx: FloatArray, uu: FloatArray) -> tuple[FloatArray, FloatArray]:
        dz = np.empty_like(zz)
        dxi = np.empty_like(xx)
        for g, grp in enumerate(S.groups):
            idx = grp.members
            dz[idx], dxi[idx], _, _ = obs.observer_rhs(grp.design, Psi[g], zz[idx], xx[idx],
                                                       y[idx], uu[idx])
        return dz, dxi

    for k in range(k0, k1):
        kk = k - blk.kb
        y[:, pos_cols] = fix[:, pos_ax] + odo[:, pos_ax] - odo_fix[:, pos_ax]
        if k % tm.sensor_every == 0:
            jn = k // tm.sensor_every - blk.j0
            y[:, loc_cols] = x[:, om.out_state[loc_cols]] + noise[jn][:, loc_cols]
        for g, grp in enumerate(S.groups):
            idx = grp.members
            xh[idx], ey[idx], fh[idx] = obs.observer_outputs(grp.design, Psi[g], z[idx],
                                                             xi[idx], y[idx])
        resid += tm.alpha * (np.linalg.norm(ey, axis=1) - resid)
        if k % tm.control_every == 0:
            t_ctrl = tm.control_every * dt
            xfb = y.copy() if cp.feedback_y else xh
            u = computed_torque(xfb, ref_x[kk], ref_a[kk], integ, S.gains, A0, A1, B0, Bc, Bs,
                                pl.phi_i, pl.phidot_i, 0.5 * t_ctrl, cp.wrap_heading,
                                cp.lookahead)
            if cp.fault_tolerant:
                u = u - fh
            u = np.clip(u, -cp.u_max, cp.u_max)
            st.uh[:] = u
            integ += tracking_error(ref_x[kk], xfb, cp.wrap_heading, cp.lookahead) * t_ctrl
        else:
            u = st.uh.copy()
        if k % tm.store_every == 0:
            ks = k // tm.store_every
            out.x[ks] = x
            out.xh[ks] = xh
            out.y[ks] = y
            out.u[ks] = u
            out.fh[ks] = fh
            out.res[ks] = resid
        if k >= tm.n_steps:
            continue
        f0, fm, f1 = fault_half[2 * kk], fault_half[2 * kk + 1], fault_half[2 * kk + 2]
        d0, dm, d1 = dist_half[2 * kk], dist_half[2 * kk + 1], dist_half[2 * kk + 2]
        try:
            k1x = plant(x, u, f0, d0)
            k2x = plant(x + half * k1x, u, fm, dm)
            k3x = plant(x + half * k2x, u, fm, dm)
            k4x = plant(x + dt * k3x, u, f1, d1)
            a1, b1 = observer(z, xi, u)
            a2, b2 = observer(z + half * a1, xi + half * b1, u)
            a3, b3 = observer(z + half * a2, xi + half * b2, u)
            a4, b4 = observer(z + dt * a3, xi + dt * b3, u)
        except DimensionError:  # a model refused a non-finite intermediate state
            return k + 1
        x += dt / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
        z += dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        xi += dt / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
        odo += y[:, om.vel_out] * dt
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(z)) and np.all(np.isfinite(xi))):
            return k + 1
    return -1
