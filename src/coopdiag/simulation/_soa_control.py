# mypy: allow-untyped-defs
"""Computed torque + PID on a chunk of robots, structure of arrays (numba).

The law of :mod:`coopdiag.simulation.controllers` (``tracking_error``,
``computed_torque``) as the one-robot kernel up to commit 9f30284 computed it (a 3 x 3
least-squares solve by Gaussian elimination with partial pivoting), with the chunk's
robot as the last, contiguous axis of every array, so that the loops over it vectorize.
Each lane performs the one-robot operations in the same order (no ``fastmath``), so a
lane's bits are the scalar code's: the pivot choice of the elimination is made per lane
and the row swaps are per-lane selects; the errors ``e_p`` are computed once per control
update (the scalar code computed the same function of the same arguments twice) and the
cosine and sine of the reference heading once per lane.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["control", "solve_small", "tracking_error"]

_TWO_PI = 2.0 * math.pi


@njit(cache=True)
def tracking_error(XR, XF, wrap, lookahead, EP, cr, sr):  # pragma: no cover
    """``EP[:, b]``: the errors the PID regulates (``controllers.tracking_error``) per lane.

    ``cr``, ``sr`` receive ``cos``/``sin`` of the reference heading when ``lookahead > 0``.
    """
    L = EP.shape[1]
    for b in range(L):
        EP[0, b] = XR[0, b] - XF[0, b]
        EP[1, b] = XR[1, b] - XF[1, b]
        EP[2, b] = XR[2, b] - XF[2, b]
    if lookahead > 0.0:
        for b in range(L):
            cr[b] = math.cos(XR[2, b])
            sr[b] = math.sin(XR[2, b])
        for b in range(L):
            lat = -sr[b] * (XR[0, b] - XF[0, b]) + cr[b] * (XR[1, b] - XF[1, b])
            EP[2, b] += math.atan2(lat, lookahead)
    if wrap:
        for b in range(L):
            EP[2, b] = (EP[2, b] + math.pi) % _TWO_PI - math.pi
    if lookahead > 0.0:  # path heading: along the reference heading only
        for b in range(L):
            a = cr[b] * EP[0, b] + sr[b] * EP[1, b]
            EP[0, b] = a * cr[b]
            EP[1, b] = a * sr[b]


@njit(cache=True)
def solve_small(A, v, out, best, piv):  # pragma: no cover
    """``out = A^-1 v`` per lane (``A`` (m, m, L), ``v`` (m, L), both overwritten).

    Partial pivoting with each lane's own pivot (``piv``, ``best``: (L,) work); a swap
    is a select per lane, the elimination the scalar code's operations.
    """
    m = v.shape[0]
    L = v.shape[1]
    for col in range(m):
        for b in range(L):
            piv[b] = col
            best[b] = abs(A[col, col, b])
        for row in range(col + 1, m):
            for b in range(L):
                a = abs(A[row, col, b])
                if a > best[b]:
                    best[b] = a
                    piv[b] = row
        for row in range(col + 1, m):
            for j in range(m):
                Ac = A[col, j]
                Ar = A[row, j]
                for b in range(L):
                    sel = piv[b] == row
                    tc = Ac[b]
                    tr = Ar[b]
                    Ac[b] = tr if sel else tc
                    Ar[b] = tc if sel else tr
            for b in range(L):
                sel = piv[b] == row
                tc = v[col, b]
                tr = v[row, b]
                v[col, b] = tr if sel else tc
                v[row, b] = tc if sel else tr
        for row in range(col + 1, m):
            for b in range(L):
                fac = A[row, col, b] / A[col, col, b]
                for j in range(col, m):
                    A[row, j, b] -= fac * A[col, j, b]
                v[row, b] -= fac * v[col, b]
    for row in range(m - 1, -1, -1):
        for b in range(L):
            acc = v[row, b]
            for j in range(row + 1, m):
                acc -= A[row, j, b] * out[j, b]
            out[row, b] = acc / A[row, row, b]


@njit(cache=True)
def control(
    XF, XR, AR, IN, kp, ki, kd, g, A0, A1, B0, Bc, Bs, pa, ca, phi_i, phidot_i, lead, wrap,
    lookahead, U, EP, ACMD, RHS, BV, BTB, BTR, cs, sn, cr, sr, piv,
):  # pragma: no cover
    """Computed torque + PID per lane (``controllers.computed_torque``); ``EP`` keeps ``e_p``.

    ``XF`` fed-back state, ``XR`` reference (n, L), ``AR`` reference acceleration,
    ``IN`` PID integrals (3, L); ``U`` (r, L) out. ``A0|A1``'s nonzero columns of the
    dynamic rows from ``pa``, ``ca`` (``_soa.pattern``); the rest are work arrays.
    """
    L = XF.shape[1]
    r = U.shape[0]
    tracking_error(XR, XF, wrap, lookahead, EP, cr, sr)
    for b in range(L):
        ev0 = XR[3, b] - XF[3, b]
        ev1 = XR[4, b] - XF[4, b]
        i0 = IN[0, b]
        i1 = IN[1, b]
        if lookahead > 0.0:  # the position PID acts along the reference heading only
            c = cr[b]
            s = sr[b]
            a = c * ev0 + s * ev1
            ev0 = a * c
            ev1 = a * s
            a = c * i0 + s * i1
            i0 = a * c
            i1 = a * s
        ACMD[0, b] = AR[0, b] + kd * ev0 + kp * EP[0, b] + ki * i0
        ACMD[1, b] = AR[1, b] + kd * ev1 + kp * EP[1, b] + ki * i1
        ACMD[2, b] = AR[2, b] + kd * (XR[5, b] - XF[5, b]) + kp * EP[2, b] + ki * IN[2, b]
    W = XF[phidot_i]
    P = XF[phi_i]
    for b in range(L):
        cs[b] = math.cos(P[b] + lead * W[b])
        sn[b] = math.sin(P[b] + lead * W[b])
    for a in range(3):
        i = 3 + a
        Ra = RHS[a]
        Aa = ACMD[a]
        for b in range(L):
            Ra[b] = Aa[b]
        for t in range(pa[g, i], pa[g, i + 1]):
            j = ca[g, t]
            a0 = A0[g, i, j]
            a1 = A1[g, i, j]
            Xj = XF[j]
            for b in range(L):
                Ra[b] -= (a0 + W[b] * a1) * Xj[b]
        for j in range(r):
            b0 = B0[g, i, j]
            bc = Bc[g, i, j]
            bs = Bs[g, i, j]
            Bj = BV[a, j]
            for b in range(L):
                Bj[b] = b0 + cs[b] * bc + sn[b] * bs
    for i in range(r):
        Ti = BTR[i]
        for b in range(L):
            Ti[b] = 0.0
        for k in range(3):
            Bk = BV[k, i]
            Rk = RHS[k]
            for b in range(L):
                Ti[b] += Bk[b] * Rk[b]
        for j in range(r):
            Tij = BTB[i, j]
            for b in range(L):
                Tij[b] = 0.0
            for k in range(3):
                Bki = BV[k, i]
                Bkj = BV[k, j]
                for b in range(L):
                    Tij[b] += Bki[b] * Bkj[b]
    solve_small(BTB, BTR, U, cr, piv)
