# mypy: allow-untyped-defs
"""Compiled pieces of the team kernel on a *chunk* of robots, structure of arrays (numba).

Every array here has the robot of the chunk as its last, contiguous axis: ``X[j, b]`` is
state ``j`` of the chunk's robot ``b`` (``(n, L)``), ``Pym[i, j, b]`` entry ``(i, j)`` of
robot ``b``'s scheduled matrix (``(n, p, L)``). The innermost loops run over ``b``, so LLVM
turns them into vector instructions (several robots per instruction). Each robot's
arithmetic is exactly the sequence of the one-robot loop these replace (the kernel up to
commit 9f30284, and its observer pieces ``_schedule``, ``_observer_out``, ``_observer_rhs``
kept for the log replay up to commit 69c30ed): same operations, same order, no
``fastmath``, no contraction into FMA, so a lane computes the same bits as that loop. The
observer pieces are also the log replay's and the agents' step
(:mod:`coopdiag.logs._observer_kernel`, with a dense pattern of ``C``).

Structural zeros. The plant matrices (``A0, A1``; ``B0, Bc, Bs``; ``Dx``) and the output
map ``C`` are mostly exact zeros (the kinematic rows of the LPV form, inputs acting on the
dynamic rows only, ``C`` a selection). :func:`pattern` lists, per model group and row,
the columns where any of the combined matrices is nonzero (CSR index arrays), and the
products loop over those only. A skipped term is ``0.0 * v``: for a finite ``v`` it adds
a zero to an accumulator started at ``+0.0``, which changes no bit of a nonzero result
(at most the sign of an exact zero, which nothing downstream divides by). For a
non-finite ``v`` the dense product would have spread a NaN; to keep the divergence stop
at the same step, every value a skipped zero multiplies (stage states, inputs,
disturbances, ``x_hat``) is checked finite (:func:`mark_nonfinite`), which the dense
kernel's final check detected through that NaN.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["observer_out", "observer_stages", "pattern", "plant_rhs", "schedule"]


@njit(cache=True)
def pattern(M1, M2, M3):  # pragma: no cover
    """CSR columns of the nonzeros of ``M1 | M2 | M3`` per group: ``(ptr (G, m+1), col)``.

    ``M1, M2, M3`` are ``(G, m, k)``; row ``i`` of group ``g`` has the columns
    ``col[g, ptr[g, i]:ptr[g, i + 1]]``, ascending (the dense loop's order).
    """
    G, m, k = M1.shape
    ptr = np.zeros((G, m + 1), dtype=np.int64)
    col = np.zeros((G, m * k), dtype=np.int64)
    for g in range(G):
        t = 0
        for i in range(m):
            for j in range(k):
                if M1[g, i, j] != 0.0 or M2[g, i, j] != 0.0 or M3[g, i, j] != 0.0:
                    col[g, t] = j
                    t += 1
            ptr[g, i + 1] = t
    return ptr, col


@njit(cache=True)
def mark_nonfinite(V, chk):  # pragma: no cover
    """``chk[b]`` becomes NaN if a value of lane ``b`` of ``V`` (rows, L) is not finite.

    ``v - v`` is +0.0 for a finite ``v`` and NaN for +-inf or NaN; ``chk`` stays 0.0 while
    everything is finite (a vectorizable stand-in for ``isfinite``).
    """
    for i in range(V.shape[0]):
        Vi = V[i]
        for b in range(chk.shape[0]):
            chk[b] += Vi[b] - Vi[b]


@njit(cache=True)
def plant_rhs(X, UF, D, g, A0, A1, B0, Bc, Bs, Dx, pa, ca, pb, cb, pd, cd, phi_i, phidot_i,
              cs, sn, K):  # pragma: no cover
    """``K = (A0 + w A1) X + B(phi) UF + Dx D`` (``UF = u + f``), nonzero terms only.

    Model (11) in LPV form per lane, terms in the dense loop's order (``i``, then ``j``);
    ``cs``, ``sn`` (L,) work buffers.
    """
    n, L = X.shape
    Xp = X[phi_i]
    W = X[phidot_i]
    for b in range(L):
        cs[b] = math.cos(Xp[b])
        sn[b] = math.sin(Xp[b])
    for i in range(n):
        Ki = K[i]
        for b in range(L):
            Ki[b] = 0.0
        for t in range(pa[g, i], pa[g, i + 1]):
            j = ca[g, t]
            a0 = A0[g, i, j]
            a1 = A1[g, i, j]
            Xj = X[j]
            for b in range(L):
                Ki[b] += (a0 + W[b] * a1) * Xj[b]
        for t in range(pb[g, i], pb[g, i + 1]):
            j = cb[g, t]
            b0 = B0[g, i, j]
            bc = Bc[g, i, j]
            bs = Bs[g, i, j]
            Uj = UF[j]
            for b in range(L):
                Ki[b] += (b0 + cs[b] * bc + sn[b] * bs) * Uj[b]
        for t in range(pd[g, i], pd[g, i + 1]):
            j = cd[g, t]
            dx = Dx[g, i, j]
            Dj = D[j]
            for b in range(L):
                Ki[b] += dx * Dj[b]


@njit(cache=True)
def schedule(Y, g, phi_out, phidot_out, sigma, Py0, Py1, EB0, EBc, EBs, F0, F1, F2,
             Pym, EBm, Fm, Gm, cs, sn, pd):  # pragma: no cover
    """The scheduled matrices per lane at the measured phi, phi_dot (``phi_out >= 0``).

    ``Gm = sigma F(phi) - dF/dt`` (the factor of ``e_y`` in (22), held over the step).
    ``cs``, ``sn``, ``pd`` (L,) work buffers.
    """
    L = Y.shape[1]
    n = Py0.shape[1]
    p = Py0.shape[2]
    r = F0.shape[1]
    for b in range(L):
        cs[b] = math.cos(Y[phi_out, b])
        sn[b] = math.sin(Y[phi_out, b])
        pd[b] = Y[phidot_out, b] if phidot_out >= 0 else 0.0
    for i in range(n):
        for j in range(p):
            p0 = Py0[g, i, j]
            p1 = Py1[g, i, j]
            P = Pym[i, j]
            for b in range(L):
                P[b] = p0 + pd[b] * p1
        for j in range(r):
            e0 = EB0[g, i, j]
            ec = EBc[g, i, j]
            es = EBs[g, i, j]
            E = EBm[i, j]
            for b in range(L):
                E[b] = e0 + cs[b] * ec + sn[b] * es
    for i in range(r):
        for j in range(p):
            f0 = F0[g, i, j]
            f1 = F1[g, i, j]
            f2 = F2[g, i, j]
            Fv = Fm[i, j]
            Gv = Gm[i, j]
            for b in range(L):
                Fv[b] = f0 + cs[b] * f1 + sn[b] * f2
                Gv[b] = sigma * Fv[b] - pd[b] * (-sn[b] * f1 + cs[b] * f2)


@njit(cache=True)
def observer_out(Z, XI, Y, g, Ly, C, pc, cc, Fm, Psi, XH, EY, FH, GW):  # pragma: no cover
    """``x_hat = z - Ly y``, ``e_y = C x_hat - y``, ``f_hat = -Psi (F e_y + xi)`` per lane.

    ``C``'s nonzeros from :func:`pattern` (``pc``, ``cc``).
    """
    n, L = Z.shape
    p = Y.shape[0]
    r = XI.shape[0]
    for i in range(n):
        Xi = XH[i]
        Zi = Z[i]
        for b in range(L):
            Xi[b] = Zi[b]
        for j in range(p):
            lij = Ly[g, i, j]
            Yj = Y[j]
            for b in range(L):
                Xi[b] -= lij * Yj[b]
    for i in range(p):
        Ei = EY[i]
        Yi = Y[i]
        for b in range(L):
            Ei[b] = -Yi[b]
        for t in range(pc[0, i], pc[0, i + 1]):
            j = cc[0, t]
            cij = C[i, j]
            Xj = XH[j]
            for b in range(L):
                Ei[b] += cij * Xj[b]
    for i in range(r):
        Gi = GW[i]
        XIi = XI[i]
        for b in range(L):
            Gi[b] = XIi[b]
        for j in range(p):
            Fv = Fm[i, j]
            Ej = EY[j]
            for b in range(L):
                Gi[b] += Fv[b] * Ej[b]
    for i in range(r):
        Hi = FH[i]
        for b in range(L):
            Hi[b] = 0.0
        for j in range(r):
            psi = Psi[g, i, j]
            Gj = GW[j]
            for b in range(L):
                Hi[b] -= psi * Gj[b]


@njit(cache=True)
def _observer_rhs(Z, XI, Y, U, g, M, Ly, C, pc, cc, Pym, EBm, Fm, Gm, Psi, DZ, DXI,
                  XH, EY, FH, GW, UF, chk):  # pragma: no cover
    """Right-hand side of (16), (21)-(22) per lane."""
    n, L = Z.shape
    p = Y.shape[0]
    r = XI.shape[0]
    observer_out(Z, XI, Y, g, Ly, C, pc, cc, Fm, Psi, XH, EY, FH, GW)
    mark_nonfinite(XH, chk)
    for j in range(r):
        Uj = U[j]
        Hj = FH[j]
        Fj = UF[j]
        for b in range(L):
            Fj[b] = Uj[b] + Hj[b]
    for i in range(n):
        Di = DZ[i]
        for b in range(L):
            Di[b] = 0.0
        for j in range(n):
            mij = M[g, i, j]
            Zj = Z[j]
            for b in range(L):
                Di[b] += mij * Zj[b]
        for j in range(r):
            E = EBm[i, j]
            Fj = UF[j]
            for b in range(L):
                Di[b] += E[b] * Fj[b]
        for j in range(p):
            P = Pym[i, j]
            Yj = Y[j]
            for b in range(L):
                Di[b] += P[b] * Yj[b]
    for i in range(r):
        Di = DXI[i]
        for b in range(L):
            Di[b] = 0.0
        for j in range(p):
            Gv = Gm[i, j]
            Ej = EY[j]
            for b in range(L):
                Di[b] += Gv[b] * Ej[b]


@njit(cache=True)
def _stage_state(S, X, h, DX):  # pragma: no cover
    """``S = X + h DX`` (rows, L)."""
    for i in range(X.shape[0]):
        Si = S[i]
        Xi = X[i]
        Di = DX[i]
        for b in range(Si.shape[0]):
            Si[b] = Xi[b] + h * Di[b]


@njit(cache=True)
def observer_stages(Z, XI, Y, U, g, M, Ly, C, pc, cc, Pym, EBm, Fm, Gm, Psi, dt,
                    ZS, XIS, DZ, DXI, XH, EY, FH, GW, UF, chk):  # pragma: no cover
    """The four RK4 stages of the observers with y and u held.

    Stage ``s`` derivatives in ``DZ[s]`` (n, L) and ``DXI[s]`` (r, L); the stage states
    and the ``x_hat`` of every stage are checked finite into ``chk``.
    """
    half = 0.5 * dt
    _observer_rhs(Z, XI, Y, U, g, M, Ly, C, pc, cc, Pym, EBm, Fm, Gm, Psi, DZ[0], DXI[0],
                  XH, EY, FH, GW, UF, chk)
    for s in range(1, 4):
        h = dt if s == 3 else half
        _stage_state(ZS, Z, h, DZ[s - 1])
        _stage_state(XIS, XI, h, DXI[s - 1])
        mark_nonfinite(ZS, chk)
        mark_nonfinite(XIS, chk)
        _observer_rhs(ZS, XIS, Y, U, g, M, Ly, C, pc, cc, Pym, EBm, Fm, Gm, Psi, DZ[s],
                      DXI[s], XH, EY, FH, GW, UF, chk)


@njit(cache=True)
def rk4_update(X, K, dt):  # pragma: no cover
    """``X += dt/6 (K0 + 2 K1 + 2 K2 + K3)`` (rows, L), the one-robot expression."""
    for i in range(X.shape[0]):
        Xi = X[i]
        K0 = K[0, i]
        K1 = K[1, i]
        K2 = K[2, i]
        K3 = K[3, i]
        for b in range(Xi.shape[0]):
            Xi[b] += dt / 6.0 * (K0[b] + 2.0 * K1[b] + 2.0 * K2[b] + K3[b])
