# mypy: allow-untyped-defs
"""A robot's own range cost and Gauss–Newton step, compiled (shared by the flip tests).

:func:`_own` sums one robot's equations at a trial position (the other nodes held):
its 2x2 Gauss–Newton block, gradient and cost; :func:`_step` is the Gauss–Newton step of
such a block (zero when the block is singular); :func:`_team_cost` and :func:`_jacobi`
refine a set of robots together (every robot its own step at once). Used by
:mod:`coopdiag.cooperation._flip_numba` and :mod:`coopdiag.cooperation._pair_numba`.
"""

from __future__ import annotations

import math

from numba import njit

#: A refinement stops when an iteration lowers the cost by less than this fraction.
_SETTLED = 1e-4

@njit(cache=True)
def _own(r, px, py, N, ptr, eqs, parts, d, wn, tiny, acc):  # pragma: no cover
    """Robot r at (px, py), the other nodes at ``N``: acc = [hxx, hxy, hyy, gx, gy, cost]."""
    for e in range(6):
        acc[e] = 0.0
    for li in range(ptr[r], ptr[r + 1]):
        s = eqs[li]
        w = wn[s]
        if w == 0.0:
            continue
        q = parts[li]
        vx = px - N[q, 0]
        vy = py - N[q, 1]
        dist = math.hypot(vx, vy)
        dd = max(dist, tiny)
        ux = vx / dd
        uy = vy / dd
        res = dist - d[s]
        acc[0] += w * ux * ux
        acc[1] += w * ux * uy
        acc[2] += w * uy * uy
        acc[3] += w * res * ux
        acc[4] += w * res * uy
        acc[5] += w * res * res


@njit(cache=True, inline="always")
def _step(acc, out):  # pragma: no cover
    hxx, hxy, hyy, gx, gy = acc[0], acc[1], acc[2], acc[3], acc[4]
    det = hxx * hyy - hxy * hxy
    tr = hxx + hyy
    if det > 1e-12 * tr * tr + 1e-300:
        out[0] = -(hyy * gx - hxy * gy) / det
        out[1] = -(-hxy * gx + hxx * gy) / det
    else:
        out[0] = 0.0
        out[1] = 0.0


@njit(cache=True)
def _team_cost(N, a, move, pi, pj, d, wn, term0):  # pragma: no cover
    """The team cost at the nodes ``N``; an equation no robot of ``move`` is in: term0[s].

    ``term0[s]`` is the equation's term at the solution, where the robots not in
    ``move`` still are: the same number, without the ``hypot``; summed in the same order.
    """
    total = 0.0
    for s in range(pi.shape[0]):
        w = wn[s]
        if w == 0.0:
            continue
        i = pi[s]
        j = pj[s]
        if (i >= a and move[i - a]) or (j >= a and move[j - a]):
            res = math.hypot(N[i, 0] - N[j, 0], N[i, 1] - N[j, 1]) - d[s]
            total += w * res * res
        else:
            total += term0[s]
    return total


@njit(cache=True)
def _jacobi(N, move, a, ptr, eqs, parts, d, wn, pi, pj, iters, tiny, best, acc, st, one,
            term0):  # pragma: no cover
    """Refine the robots with ``move`` together from the nodes N (robots N[a:], in place).

    The best point met -> best (k, 2); ``acc`` (6,), ``st`` (k, 2), ``one`` (2,): work
    arrays; ``term0``: the equations' terms at the solution (:func:`_team_cost`).
    """
    k = N.shape[0] - a
    cost = _team_cost(N, a, move, pi, pj, d, wn, term0)
    best[:, :] = N[a:]
    for _ in range(iters):
        for r in range(k):
            st[r, 0] = 0.0
            st[r, 1] = 0.0
            if move[r]:
                _own(r, N[a + r, 0], N[a + r, 1], N, ptr, eqs, parts, d, wn, tiny, acc)
                _step(acc, one)
                st[r, 0] = one[0]
                st[r, 1] = one[1]
        for r in range(k):
            N[a + r, 0] += st[r, 0]
            N[a + r, 1] += st[r, 1]
        cn = _team_cost(N, a, move, pi, pj, d, wn, term0)
        if cn < cost:
            done = cost - cn <= _SETTLED * cost
            cost = cn
            best[:, :] = N[a:]
            if done:
                break
    return cost
