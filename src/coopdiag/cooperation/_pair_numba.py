# mypy: allow-untyped-defs
"""Compiled pair-line flip search of :mod:`coopdiag.cooperation.integrity` (paper-notes L12).

A robot with few range partners can sit in a wrong local minimum of its own cost (its
partners held) that the reflection across the *best-fit* line of its partners does not
reach: with 3-6 partners spread around it, the other minima lie near the reflections of
its position across the line of a *pair* of partners (the second intersection of those
two range circles). :func:`pair_flip` reflects the robot across the line of every pair
of its measured partners, refines each reflection by damped Gauss–Newton on the robot's 2
unknowns and returns the lowest-cost point that converged (final step below
:data:`CONVERGED` of the robot's position standard deviation) farther than ``rad`` from
the solution: a distinct local minimum. Called once per robot of every problem from
:func:`coopdiag.cooperation._flip_numba.flips` when the robot has at most
``integrity.PAIR_MAX`` partners.
"""

from __future__ import annotations

import math

from numba import njit

from coopdiag.cooperation._distance import dist2d
from coopdiag.cooperation._flip_numba_core import _own, _step

#: A refined reflection is a minimum when its last Gauss–Newton step is below this
#: fraction of the distinctness radius ``rad`` (``rad`` is 4 standard deviations).
CONVERGED = 0.025
#: Step halvings tried when a Gauss–Newton step raises the cost.
_HALVINGS = 4


@njit(cache=True)
def pair_flip(r, px, py, xs, ys, n, N, ptr, eqs, parts, d, wn, tiny, iters, rad, acc,
              one, out):  # pragma: no cover
    """Best distinct converged minimum reached from robot r's pair-line reflections.

    Parameters
    ----------
    r : robot; px, py : its position at the solution; xs, ys : (>= n,) its measured
    partners' positions; N : (a + k, 2) nodes at the solution (the partners held);
    ptr, eqs, parts, d, wn : as in ``_own``; tiny : distance floor; iters : refinement
    iterations per reflection; rad : distinctness radius (metres); acc (6,), one (2,):
    work arrays; out (3,): the result ``[x, y, cost]``, cost ``inf`` when no reflection
    converged to a distinct minimum.
    """
    out[0] = px
    out[1] = py
    out[2] = math.inf
    for i in range(n):
        for j in range(i + 1, n):
            ex = xs[j] - xs[i]
            ey = ys[j] - ys[i]
            ln = dist2d(ex, ey)
            if ln <= tiny:
                continue
            ex /= ln
            ey /= ln
            vx = px - xs[i]
            vy = py - ys[i]
            t = 2.0 * (vx * ex + vy * ey)
            qx = xs[i] + t * ex - vx
            qy = ys[i] + t * ey - vy
            if dist2d(qx - px, qy - py) <= rad:
                continue  # the robot is (nearly) on this pair's line
            _own(r, qx, qy, N, ptr, eqs, parts, d, wn, tiny, acc)
            c = acc[5]
            conv = False
            stuck = False
            for _ in range(iters):
                _step(acc, one)
                sx = one[0]
                sy = one[1]
                if dist2d(sx, sy) <= CONVERGED * rad:
                    conv = True
                    break
                moved = False
                for _h in range(_HALVINGS):
                    _own(r, qx + sx, qy + sy, N, ptr, eqs, parts, d, wn, tiny, acc)
                    if acc[5] < c:
                        qx += sx
                        qy += sy
                        c = acc[5]
                        moved = True
                        break
                    sx *= 0.5
                    sy *= 0.5
                if not moved:  # no descent along the step: not a clean minimum
                    stuck = True
                    break
                if dist2d(qx - px, qy - py) <= rad or (
                        out[2] < math.inf and dist2d(qx - out[0], qy - out[1]) <= rad):
                    # back onto the solution, or onto a minimum already found: the same
                    # minimum (within rad), nothing new to refine
                    stuck = True
                    break
            if not (conv or stuck):  # iterations used up: converged if the next step is small
                _step(acc, one)
                conv = dist2d(one[0], one[1]) <= CONVERGED * rad
            if conv and c < out[2] and dist2d(qx - px, qy - py) > rad:
                out[0] = qx
                out[1] = qy
                out[2] = c

