"""Compiled (numba) pieces shared by the compiled solvers: residuals, units, cost.

Per problem and per equation ``s = (i, j)``: ``p_i - p_j = c_s + X[ri0_s] - X[ri1_s]``
(``ri = -1`` for an anchor end, whose position is folded into ``c``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_GOLDEN = math.pi * (3.0 - math.sqrt(5.0))


@njit(cache=True, inline="always")
def _offset(X: np.ndarray, c: np.ndarray, ri0: np.ndarray, ri1: np.ndarray,
            s: int) -> tuple[float, float]:
    """The vector of pair ``s`` at X: its constant part plus robot ri0 minus robot ri1."""
    dx = c[s, 0]
    dy = c[s, 1]
    if ri0[s] >= 0:
        dx += X[ri0[s], 0]
        dy += X[ri0[s], 1]
    if ri1[s] >= 0:
        dx -= X[ri1[s], 0]
        dy -= X[ri1[s], 1]
    return dx, dy


@njit(cache=True)
def residuals(
    X: np.ndarray,
    c: np.ndarray,
    ri0: np.ndarray,
    ri1: np.ndarray,
    d: np.ndarray,
    squared: bool,
    tiny: float,
    r: np.ndarray,
    u: np.ndarray,
) -> None:
    """Residuals ``r`` (m,) and Jacobian directions ``u`` (m, 2) at X (k, 2), in place.

    A pair closer than ``tiny`` takes the fixed direction at angle ``s * golden_angle``.
    """
    m = c.shape[0]
    for s in range(m):
        dx, dy = _offset(X, c, ri0, ri1, s)
        dist = math.hypot(dx, dy)
        if squared:
            r[s] = dist * dist - d[s] * d[s]
            u[s, 0] = 2.0 * dx
            u[s, 1] = 2.0 * dy
        else:
            r[s] = dist - d[s]
            if dist <= tiny:
                u[s, 0] = math.cos(s * _GOLDEN)
                u[s, 1] = math.sin(s * _GOLDEN)
            else:
                u[s, 0] = dx / dist
                u[s, 1] = dy / dist


@njit(cache=True)
def cost(
    X: np.ndarray,
    c: np.ndarray,
    ri0: np.ndarray,
    ri1: np.ndarray,
    d: np.ndarray,
    w: np.ndarray,
    squared: bool,
) -> float:
    """Least-squares cost ``0.5 sum_s w_s r_s^2`` at X (k, 2)."""
    m = c.shape[0]
    total = 0.0
    for s in range(m):
        dx, dy = _offset(X, c, ri0, ri1, s)
        dist = math.hypot(dx, dy)
        rr = dist * dist - d[s] * d[s] if squared else dist - d[s]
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
