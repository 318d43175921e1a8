"""Compiled (numba) pieces shared by the compiled solvers: pair geometry, residuals, cost.

Per problem and per equation ``s = (i, j)``: ``p_i - p_j = c_s + X[ri0_s] - X[ri1_s]``
(``ri = -1`` for an anchor end, whose position is folded into ``c``).

The pair vectors and distances at a point are computed once (:func:`pair_geometry`) and
shared by the cost and the residuals there: a solver evaluates the cost at a trial point,
and after accepting it takes its residuals at the same point, so one ``hypot`` per
equation and iteration is saved (``hypot`` is most of a pass over the equations). The
loops read the arrays inline: a call per equation to a helper taking arrays costs
reference counting on its arguments (a cost pass over 10 743 equations: 0.41 ms with
the former helper, 0.16 ms inline, the same numbers; ``benchmarks/bench_loc_instant.py
--helper-cost``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from coopdiag.cooperation._distance import dist2d

_GOLDEN = math.pi * (3.0 - math.sqrt(5.0))


@njit(cache=True)
def pair_geometry(
    X: np.ndarray,
    c: np.ndarray,
    ri0: np.ndarray,
    ri1: np.ndarray,
    diff: np.ndarray,
    dist: np.ndarray,
) -> None:
    """Pair vectors ``diff`` (m, 2) and their lengths ``dist`` (m,) at X (k, 2), in place."""
    m = c.shape[0]
    for s in range(m):
        dx = c[s, 0]
        dy = c[s, 1]
        a = ri0[s]
        b = ri1[s]
        if a >= 0:
            dx += X[a, 0]
            dy += X[a, 1]
        if b >= 0:
            dx -= X[b, 0]
            dy -= X[b, 1]
        diff[s, 0] = dx
        diff[s, 1] = dy
        dist[s] = dist2d(dx, dy)


@njit(cache=True)
def residuals(
    diff: np.ndarray,
    dist: np.ndarray,
    d: np.ndarray,
    squared: bool,
    tiny: float,
    r: np.ndarray,
    u: np.ndarray,
) -> None:
    """Residuals ``r`` (m,) and Jacobian directions ``u`` (m, 2) from :func:`pair_geometry`.

    A pair closer than ``tiny`` takes the fixed direction at angle ``s * golden_angle``.
    """
    m = dist.shape[0]
    for s in range(m):
        dx = diff[s, 0]
        dy = diff[s, 1]
        ds = dist[s]
        if squared:
            r[s] = ds * ds - d[s] * d[s]
            u[s, 0] = 2.0 * dx
            u[s, 1] = 2.0 * dy
        else:
            r[s] = ds - d[s]
            if ds <= tiny:
                u[s, 0] = math.cos(s * _GOLDEN)
                u[s, 1] = math.sin(s * _GOLDEN)
            else:
                u[s, 0] = dx / ds
                u[s, 1] = dy / ds


@njit(cache=True)
def cost(dist: np.ndarray, d: np.ndarray, w: np.ndarray, squared: bool) -> float:
    """Least-squares cost ``0.5 sum_s w_s r_s^2`` from the distances of :func:`pair_geometry`."""
    m = dist.shape[0]
    total = 0.0
    for s in range(m):
        ds = dist[s]
        rr = ds * ds - d[s] * d[s] if squared else ds - d[s]
        total += w[s] * rr * rr
    return 0.5 * total


@njit(cache=True)
def norms(Xb: np.ndarray, Xn: np.ndarray, step: np.ndarray, g: np.ndarray
          ) -> tuple[float, float, float, float]:
    """``||Xn||_inf``, ``||Xb||_inf``, ``||step||_inf``, ``||g||_inf``."""
    xn = 0.0
    xo = 0.0
    for i in range(Xb.shape[0]):
        xn = max(xn, abs(Xn[i, 0]), abs(Xn[i, 1]))
        xo = max(xo, abs(Xb[i, 0]), abs(Xb[i, 1]))
    snorm = 0.0
    gnorm = 0.0
    for i in range(step.shape[0]):
        snorm = max(snorm, abs(step[i]))
        gnorm = max(gnorm, abs(g[i]))
    return xn, xo, snorm, gnorm
