# mypy: allow-untyped-defs
"""Compiled inner loop of the team engine (numba), between two localization events.

The kernel integrates, for every robot and every step of ``[k0, k1)``: sensors (ZOH at
the sensor rate) and the position outputs (last fix + dead reckoning), the UIO/FAFE
outputs, the residual filter, the computed-torque + PID controller, storage, then one RK4
step of the plant (LPV form of model (11), which equals the nonlinear right-hand side
exactly) and one RK4 step of the observers (16), (21)-(22) with the measurement and the
input held. The equations are those of :mod:`coopdiag.simulation._numpy_path` (pure numpy
reference path), written out as loops.

Between two localization events the robots do not interact (ranging and the fixes happen
at the events). The robots are ordered by model group (``gid``) and cut into *chunks* of
at most :data:`LANES` robots of one model (:func:`chunks`); a chunk is stepped over the
whole interval by :func:`_chunk_steps`, its state held in structure-of-arrays workspaces
(the robot as last, contiguous axis), so every loop over the chunk's robots compiles to
vector instructions (:mod:`coopdiag.simulation._soa`,
:mod:`coopdiag.simulation._soa_control`). The plant's and ``C``'s exact zeros are skipped
(:func:`patterns`). Each robot's arithmetic is the same sequence of IEEE operations as in
the one-robot loop this replaces (no ``fastmath``, nothing summed across robots), so the
numbers are those of that loop bit for bit, and :func:`run_steps_parallel` (``prange``
over chunks) gives :func:`run_steps`'s numbers bit for bit. The observer's scheduled
matrices ``F(phi)``, ``E B(phi)``, ``P_y(phi_dot)`` are formed once per step (the
measurement is held over the RK4 stages); workspaces are allocated per chunk and call,
none per step.

Measured (``benchmarks/bench_parallel.py --kernel-only``, README "Both cores"): per robot-step
the chunked kernel costs 1/7.3 of the one-robot loop's CPU time on one core, 1.15x that of a
compiled loop of the same arithmetic without inputs and storage (the machine limit).

The observer pieces of :mod:`coopdiag.simulation._soa` are also the log replay's and the
agents' (:mod:`coopdiag.logs._observer_kernel`): one compiled observer step. The arguments
are the typed structures of :mod:`coopdiag.simulation._state` (numba compiles ``NamedTuple``
arguments as tuples).
"""

from __future__ import annotations

import math

import numpy as np
from numba import config, njit, prange

from coopdiag.simulation import _soa, _soa_control

__all__ = ["run_steps", "run_steps_parallel"]

_THREADS = int(config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]  # frozen: cacheable
LANES = 64  #: robots per chunk (the length of the vector loops; measured: 16 -> 64 -38 %)


@njit(cache=True)
def chunks(gid, lanes):  # pragma: no cover
    """Robots ordered by model group and cut into chunks of at most ``lanes`` of one group.

    Returns ``(order, starts)``: chunk ``c`` is the robots ``order[starts[c]:starts[c+1]]``.
    """
    R = gid.shape[0]
    order = np.argsort(gid, kind="mergesort")
    starts = np.zeros(R + 1, dtype=np.int64)
    nc = 0
    size = 0
    for t in range(R):
        if t > 0 and (size == lanes or gid[order[t]] != gid[order[t - 1]]):
            nc += 1
            starts[nc] = t
            size = 0
        size += 1
    nc += 1
    starts[nc] = R
    return order, starts[: nc + 1]


@njit(cache=True)
def parallel_lanes(R):  # pragma: no cover
    """Chunk size on all cores: :data:`LANES`, less for a small team (a chunk per thread)."""
    return max(8, min(LANES, -(-R // _THREADS)))


@njit(cache=True)
def patterns(pl, ob):  # pragma: no cover
    """The nonzero patterns the chunk loops use: A0|A1, B0|Bc|Bs, Dx, C (CSR per group)."""
    pa, ca = _soa.pattern(pl.A0, pl.A1, pl.A1)
    pb, cb = _soa.pattern(pl.B0, pl.Bc, pl.Bs)
    pd, cd = _soa.pattern(pl.Dx, pl.Dx, pl.Dx)
    C3 = ob.C.reshape((1, ob.C.shape[0], ob.C.shape[1]))
    pc, cc = _soa.pattern(C3, C3, C3)
    return pa, ca, pb, cb, pd, cd, pc, cc


@njit(cache=True)
def _chunk_steps(rob, k0, k1, tm, pl, ob, om, cp, g, pat, blk, st, ser):  # pragma: no cover
    """Advance the robots ``rob`` (one model group ``g``) from ``k0`` to ``k1``.

    Returns -1, or the first step whose result was not finite + 1 (the chunk stops there;
    the series of its robots are complete up to it). The state is gathered into
    structure-of-arrays workspaces (robot last), stepped, and scattered back.
    """
    pa, ca, pb, cb, pd, cd, pc, cc = pat
    L = rob.shape[0]
    n = st.x.shape[1]
    p = st.y.shape[1]
    r = st.xi.shape[1]
    q = blk.dist_half.shape[2]
    dt = tm.dt
    half = 0.5 * dt
    t_ctrl = tm.control_every * dt
    A0, A1, B0, Bc, Bs, Dx = pl.A0, pl.A1, pl.B0, pl.Bc, pl.Bs, pl.Dx
    sg = ob.sigma[g]
    # state, robot last
    X = np.empty((n, L))
    Z = np.empty((n, L))
    XI = np.empty((r, L))
    Y = np.empty((p, L))
    UH = np.empty((r, L))
    ODO = np.empty((2, L))
    FIX = np.empty((2, L))
    ODF = np.empty((2, L))
    RES = np.empty(L)
    INTEG = np.empty((3, L))
    for b in range(L):
        i = rob[b]
        for j in range(n):
            X[j, b] = st.x[i, j]
            Z[j, b] = st.z[i, j]
        for j in range(r):
            XI[j, b] = st.xi[i, j]
            UH[j, b] = st.uh[i, j]
        for j in range(p):
            Y[j, b] = st.y[i, j]
        for j in range(2):
            ODO[j, b] = st.odo[i, j]
            FIX[j, b] = st.fix[i, j]
            ODF[j, b] = st.odo_fix[i, j]
        RES[b] = st.resid[i]
        for j in range(3):
            INTEG[j, b] = st.integ[i, j]
    # workspaces, one set per chunk and call
    XH = np.empty((n, L))
    EY = np.empty((p, L))
    FH = np.empty((r, L))
    GW = np.empty((r, L))
    U = np.empty((r, L))
    UF = np.empty((r, L))
    DV = np.empty((q, L))
    KX = np.empty((4, n, L))
    XS = np.empty((n, L))
    DZ = np.empty((4, n, L))
    DXI = np.empty((4, r, L))
    ZS = np.empty((n, L))
    XIS = np.empty((r, L))
    XHs = np.empty((n, L))
    EYs = np.empty((p, L))
    FHs = np.empty((r, L))
    Pym = np.empty((n, p, L))
    EBm = np.empty((n, r, L))
    Fm = np.empty((r, p, L))
    Gm = np.empty((r, p, L))
    cs = np.empty(L)
    sn = np.empty(L)
    pdv = np.empty(L)
    chk = np.empty(L)
    # the controller's
    XR = np.empty((n, L))
    AR = np.empty((3, L))
    EP = np.empty((3, L))
    ACMD = np.empty((3, L))
    RHS = np.empty((3, L))
    BV = np.empty((3, r, L))
    BTB = np.empty((r, r, L))
    BTR = np.empty((r, L))
    cr = np.empty(L)
    sr = np.empty(L)
    piv = np.empty(L, dtype=np.int64)
    stop = -1
    for k in range(k0, k1):
        kk = k - blk.kb
        # ---- outputs: local sensors (held) and positions (fix + dead reckoning)
        sample = k % tm.sensor_every == 0
        jn = k // tm.sensor_every - blk.j0
        for j in range(p):
            ax = om.out_pos_axis[j]
            Yj = Y[j]
            if ax >= 0:
                for b in range(L):
                    Yj[b] = FIX[ax, b] + ODO[ax, b] - ODF[ax, b]
            elif sample:
                Xs = X[om.out_state[j]]
                for b in range(L):
                    Yj[b] = Xs[b] + blk.noise[jn, rob[b], j]
        _soa.schedule(Y, g, ob.phi_out, ob.phidot_out, sg, ob.Py0, ob.Py1, ob.EB0, ob.EBc,
                      ob.EBs, ob.F0, ob.F1, ob.F2, Pym, EBm, Fm, Gm, cs, sn, pdv)
        # ---- observer outputs and residual
        _soa.observer_out(Z, XI, Y, g, ob.Ly, ob.C, pc, cc, Fm, ob.Psi, XH, EY, FH, GW)
        for b in range(L):
            chk[b] = 0.0
        _soa.mark_nonfinite(XH, chk)
        for b in range(L):
            nrm = 0.0
            for j in range(p):
                nrm += EY[j, b] * EY[j, b]
            RES[b] = RES[b] + tm.alpha * (math.sqrt(nrm) - RES[b])
        # ---- control at the control rate, held in between (feedback of the measured
        #      state or of the estimate)
        if k % tm.control_every == 0:
            XF = Y if cp.feedback_y else XH
            for b in range(L):
                i = rob[b]
                for j in range(n):
                    XR[j, b] = blk.ref_x[kk, i, j]
                for j in range(3):
                    AR[j, b] = blk.ref_a[kk, i, j]
            _soa_control.control(XF, XR, AR, INTEG, cp.kp, cp.ki, cp.kd, g, A0, A1, B0, Bc,
                                 Bs, pa, ca, pl.phi_i, pl.phidot_i, 0.5 * t_ctrl,
                                 cp.wrap_heading, cp.lookahead, U, EP, ACMD, RHS, BV, BTB,
                                 BTR, cs, sn, cr, sr, piv)
            for j in range(r):
                Uj = U[j]
                Hj = FH[j]
                Sj = UH[j]
                for b in range(L):
                    v = Uj[b]
                    if cp.fault_tolerant:
                        v -= Hj[b]
                    if v > cp.u_max:
                        v = cp.u_max
                    elif v < -cp.u_max:
                        v = -cp.u_max
                    Sj[b] = v
            for ax in range(3):
                Ia = INTEG[ax]
                Ea = EP[ax]
                for b in range(L):
                    Ia[b] += Ea[b] * t_ctrl
        for j in range(r):
            for b in range(L):
                U[j, b] = UH[j, b]
        if k % tm.store_every == 0:
            ks = k // tm.store_every
            for b in range(L):
                i = rob[b]
                for j in range(n):
                    ser.x[ks, i, j] = X[j, b]
                    ser.xh[ks, i, j] = XH[j, b]
                for j in range(p):
                    ser.y[ks, i, j] = Y[j, b]
                for j in range(r):
                    ser.u[ks, i, j] = U[j, b]
                    ser.fh[ks, i, j] = FH[j, b]
                ser.res[ks, i] = RES[b]
        if k >= tm.n_steps:
            continue
        # ---- plant: RK4, input held, fault and disturbance at the stage times
        for s in range(4):
            hs = 2 * kk + (s + 1) // 2  # half steps 0, 1, 1, 2 of the step
            for j in range(r):
                Uj = U[j]
                Fj = UF[j]
                for b in range(L):
                    Fj[b] = Uj[b] + blk.fault_half[hs, rob[b], j]
            for j in range(q):
                Dj = DV[j]
                for b in range(L):
                    Dj[b] = blk.dist_half[hs, rob[b], j]
            _soa.mark_nonfinite(UF, chk)
            _soa.mark_nonfinite(DV, chk)
            if s == 0:
                _soa.plant_rhs(X, UF, DV, g, A0, A1, B0, Bc, Bs, Dx, pa, ca, pb, cb, pd, cd,
                               pl.phi_i, pl.phidot_i, cs, sn, KX[0])
            else:
                _soa._stage_state(XS, X, dt if s == 3 else half, KX[s - 1])
                _soa.mark_nonfinite(XS, chk)
                _soa.plant_rhs(XS, UF, DV, g, A0, A1, B0, Bc, Bs, Dx, pa, ca, pb, cb, pd,
                               cd, pl.phi_i, pl.phidot_i, cs, sn, KX[s])
        # ---- observer: RK4 with y and u held
        _soa.observer_stages(Z, XI, Y, U, g, ob.M, ob.Ly, ob.C, pc, cc, Pym, EBm, Fm, Gm,
                             ob.Psi, dt, ZS, XIS, DZ, DXI, XHs, EYs, FHs, GW, UF, chk)
        _soa.rk4_update(X, KX, dt)
        _soa.rk4_update(Z, DZ, dt)
        _soa.rk4_update(XI, DXI, dt)
        _soa.mark_nonfinite(X, chk)
        _soa.mark_nonfinite(Z, chk)
        _soa.mark_nonfinite(XI, chk)
        # ---- dead reckoning with the measured velocities (held)
        V0 = Y[om.vel_out[0]]
        V1 = Y[om.vel_out[1]]
        for b in range(L):
            ODO[0, b] += V0[b] * dt
            ODO[1, b] += V1[b] * dt
        finite = True
        for b in range(L):
            if chk[b] != 0.0:
                finite = False
        if not finite:
            stop = k + 1
            break
    # scatter the state back
    for b in range(L):
        i = rob[b]
        for j in range(n):
            st.x[i, j] = X[j, b]
            st.z[i, j] = Z[j, b]
        for j in range(r):
            st.xi[i, j] = XI[j, b]
            st.uh[i, j] = UH[j, b]
        for j in range(p):
            st.y[i, j] = Y[j, b]
        for j in range(2):
            st.odo[i, j] = ODO[j, b]
        st.resid[i] = RES[b]
        for j in range(3):
            st.integ[i, j] = INTEG[j, b]
    return stop


@njit(cache=True)
def _first_stop(stops):  # pragma: no cover
    """-1 when no chunk stopped, else the earliest stop (every robot's series up to it)."""
    stop = -1
    for i in range(stops.shape[0]):
        if stops[i] >= 0 and (stop < 0 or stops[i] < stop):
            stop = stops[i]
    return stop


@njit(cache=True)
def run_steps(k0, k1, tm, pl, ob, om, cp, gid, blk, st, ser):  # pragma: no cover
    """Advance the team from step ``k0`` to ``k1``, one chunk of robots after the other.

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
    order, starts = chunks(gid, LANES)
    pat = patterns(pl, ob)
    nc = starts.shape[0] - 1
    stops = np.empty(nc, dtype=np.int64)
    for c in range(nc):
        rob = order[starts[c]:starts[c + 1]]
        stops[c] = _chunk_steps(rob, k0, k1, tm, pl, ob, om, cp, gid[rob[0]], pat, blk, st,
                                ser)
    return _first_stop(stops)


@njit(cache=True, parallel=True)
def run_steps_parallel(k0, k1, tm, pl, ob, om, cp, gid, blk, st, ser):  # pragma: no cover
    """:func:`run_steps` with the chunks spread over the cores (``prange``; same numbers).

    Chunks of at most :data:`LANES` robots, smaller for a small team (every thread gets
    one); a robot's numbers do not depend on its chunk.
    """
    order, starts = chunks(gid, parallel_lanes(gid.shape[0]))
    pat = patterns(pl, ob)
    nc = starts.shape[0] - 1
    stops = np.empty(nc, dtype=np.int64)
    for c in prange(nc):
        rob = order[starts[c]:starts[c + 1]]
        stops[c] = _chunk_steps(rob, k0, k1, tm, pl, ob, om, cp, gid[rob[0]], pat, blk, st,
                                ser)
    return _first_stop(stops)
