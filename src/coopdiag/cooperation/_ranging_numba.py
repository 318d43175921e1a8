# mypy: allow-untyped-defs
"""Compiled (numba) arithmetic of the range model (:mod:`coopdiag.cooperation.ranging`).

The random draws stay numpy's (the same calls, shapes and order: the run's stream is
unchanged); the arithmetic on them — true ranges, the model, the clip, the loss and the
two-way average — is one pass instead of a dozen array temporaries. Each number is the one
of the numpy formulation (same operations in the same order; pinned by
``tests/cooperation/test_ranging.py``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Relative margin of the squared-distance screen of :func:`link` (far above rounding).
_SCREEN = 1e-12


@njit(cache=True)
def link(nodes, p0, p1, comm, linked):  # pragma: no cover
    """``linked[s] = hypot(nodes[p0[s]] - nodes[p1[s]]) <= comm``; returns the count.

    Screened exactly: ``q = dx^2 + dy^2`` carries a relative error below ``3 * 2^-53``
    and ``hypot`` below one unit in the last place, so ``q < comm^2 (1 - 1e-12)`` implies
    ``hypot <= comm`` and ``q > comm^2 (1 + 1e-12)`` implies ``hypot > comm``; only a
    pair within ``1e-12`` of the range (or non-finite, or a range whose square is not a
    normal number) takes the ``hypot``.
    """
    c2 = comm * comm
    lo = c2 * (1.0 - _SCREEN)
    hi = c2 * (1.0 + _SCREEN)
    screen = c2 > 1e-290 and c2 < 1e290
    count = 0
    for s in range(p0.shape[0]):
        i = p0[s]
        j = p1[s]
        dx = nodes[i, 0] - nodes[j, 0]
        dy = nodes[i, 1] - nodes[j, 1]
        q = dx * dx + dy * dy
        if screen and q < lo:
            ok = True
        elif screen and q > hi:
            ok = False
        else:
            ok = math.hypot(dx, dy) <= comm
        linked[s] = ok
        count += ok
    return count


@njit(cache=True)
def true_ranges(X, pi, pj, out):  # pragma: no cover
    """``out[b, s] = ||X[b, pi[s]] - X[b, pj[s]]||`` (``sqrt(dx^2 + dy^2)``), X (N, n, 2)."""
    for b in range(X.shape[0]):
        for s in range(pi.shape[0]):
            dx = X[b, pi[s], 0] - X[b, pj[s], 0]
            dy = X[b, pi[s], 1] - X[b, pj[s], 1]
            out[b, s] = math.sqrt(dx * dx + dy * dy)


@njit(cache=True)
def model(true, noise, nlos_u, excess, lost_u, scale, bias, sigma, p_nlos, dropout, two,
          out, used):  # pragma: no cover
    """The ranges from the true ones (N, m) and the draws (N, m, 2), into out (N, m).

    Per direction ``e``: ``max(scale t + bias + sigma n_e + (o_e if hit else 0), 0)``, NaN
    when lost; a two-way pair (``two[s]``) averages its directions that are not lost
    (NaN if both are), a one-way pair takes direction 0. ``used`` (N, m) int8: the number
    of directions each range averages (0 when lost).
    """
    N, m = true.shape
    for b in range(N):
        for s in range(m):
            t = true[b, s]
            v0 = scale * t + bias + sigma * noise[b, s, 0] + (
                excess[b, s, 0] if nlos_u[b, s, 0] < p_nlos else 0.0)
            v1 = scale * t + bias + sigma * noise[b, s, 1] + (
                excess[b, s, 1] if nlos_u[b, s, 1] < p_nlos else 0.0)
            v0 = v0 if v0 >= 0.0 else 0.0
            v1 = v1 if v1 >= 0.0 else 0.0
            lost0 = lost_u[b, s, 0] < dropout
            lost1 = lost_u[b, s, 1] < dropout
            if not two[s]:
                out[b, s] = np.nan if lost0 else v0
                used[b, s] = 0 if lost0 else 1
                continue
            n_ok = (0 if lost0 else 1) + (0 if lost1 else 1)
            used[b, s] = n_ok
            if n_ok == 0:
                out[b, s] = np.nan
            else:
                out[b, s] = ((0.0 if lost0 else v0) + (0.0 if lost1 else v1)) / n_ok
