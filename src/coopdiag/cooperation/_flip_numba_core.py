# mypy: allow-untyped-defs
"""A robot's own range cost and Gauss–Newton step, compiled (shared by the flip tests).

:func:`_own` sums one robot's equations at a trial position (the other nodes held):
its 2x2 Gauss–Newton block, gradient and cost; :func:`_step` is the Gauss–Newton step of
such a block (zero when the block is singular); :func:`_jacobi` refines a set of robots
together (every robot its own step at once; :func:`_touched`, :func:`_evaluate`). Used by
:mod:`coopdiag.cooperation._flip_numba` and :mod:`coopdiag.cooperation._pair_numba`.
"""

from __future__ import annotations

from numba import njit

from coopdiag.cooperation._distance import dist2d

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
        dist = dist2d(vx, vy)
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
def _touched(N, a, move, pi, pj, wn, term0, eq):  # pragma: no cover
    """The measured equations a robot of ``move`` is in -> eq[:n]; returns (n, rest).

    ``rest`` is the sum of the other measured equations' terms ``term0[s]`` (their
    terms at the solution, where the robots not in ``move`` still are).
    """
    n = 0
    rest = 0.0
    for s in range(pi.shape[0]):
        if wn[s] == 0.0:
            continue
        i = pi[s]
        j = pj[s]
        if (i >= a and move[i - a]) or (j >= a and move[j - a]):
            eq[n] = s
            n += 1
        else:
            rest += term0[s]
    return n, rest


@njit(cache=True)
def _evaluate(N, a, move, pi, pj, d, wn, tiny, eq, n, H):  # pragma: no cover
    """Cost of the equations eq[:n] at the nodes N; each moving robot's block -> H.

    One ``hypot`` per equation, shared by its two robots: ``H[r] = [hxx, hxy, hyy, gx,
    gy]`` of robot r's equations among eq[:n] (those of :func:`_own`, the unit vector
    from the partner to the robot), for the robots with ``move``.
    """
    k = N.shape[0] - a
    for r in range(k):
        if move[r]:
            for e in range(5):
                H[r, e] = 0.0
    total = 0.0
    for t in range(n):
        s = eq[t]
        w = wn[s]
        i = pi[s]
        j = pj[s]
        vx = N[i, 0] - N[j, 0]
        vy = N[i, 1] - N[j, 1]
        dist = dist2d(vx, vy)
        dd = max(dist, tiny)
        ux = vx / dd
        uy = vy / dd
        res = dist - d[s]
        wr = w * res
        total += wr * res
        hxx = w * ux * ux
        hxy = w * ux * uy
        hyy = w * uy * uy
        if i >= a and move[i - a]:
            r = i - a
            H[r, 0] += hxx
            H[r, 1] += hxy
            H[r, 2] += hyy
            H[r, 3] += wr * ux
            H[r, 4] += wr * uy
        if j >= a and move[j - a]:
            r = j - a
            H[r, 0] += hxx
            H[r, 1] += hxy
            H[r, 2] += hyy
            H[r, 3] -= wr * ux
            H[r, 4] -= wr * uy
    return total


@njit(cache=True)
def _jacobi(N, move, a, d, wn, pi, pj, iters, tiny, best, H, eq, one,
            term0):  # pragma: no cover
    """Refine the robots with ``move`` together from the nodes N (robots N[a:], in place).

    Every moving robot takes its own Gauss–Newton step (its 2x2 block, the others held)
    at once; the team cost and the next blocks come from one pass over the equations
    the moving robots are in (:func:`_evaluate`). The best point met -> best (k, 2);
    ``H`` (k, 5), ``eq`` (m,), ``one`` (2,): work arrays; ``term0``: the equations'
    terms at the solution (:func:`_touched`). Returns the team cost at ``best``.
    """
    k = N.shape[0] - a
    n, rest = _touched(N, a, move, pi, pj, wn, term0, eq)
    cost = rest + _evaluate(N, a, move, pi, pj, d, wn, tiny, eq, n, H)
    best[:, :] = N[a:]
    scale = 1.0
    for _ in range(iters):
        for r in range(k):
            if move[r]:
                _step(H[r], one)
                N[a + r, 0] += scale * one[0]
                N[a + r, 1] += scale * one[1]
        cn = rest + _evaluate(N, a, move, pi, pj, d, wn, tiny, eq, n, H)
        if cn < cost:
            done = cost - cn <= _SETTLED * cost
            cost = cn
            best[:, :] = N[a:]
            if done and scale == 1.0:
                break
            scale = min(1.0, 2.0 * scale)
        else:
            # the robots' simultaneous steps overshot (coupled robots): back to the
            # best point, its blocks again, half the step (a descent method)
            N[a:] = best
            _evaluate(N, a, move, pi, pj, d, wn, tiny, eq, n, H)
            scale *= 0.5
    return cost
