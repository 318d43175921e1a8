"""Second solutions of a range network near its mirror images (docs/paper-notes.md L10).

A reflection (:mod:`coopdiag.analysis.flips`) is only a *start*: the mirror configuration
that competes with the true positions is the local minimum of the range cost reached from
it. :func:`refined_alternative` refines the reflected robots on the exact ranges (scipy's
trust-region least squares, ``scipy.optimize.least_squares``, with the analytic range
Jacobian; the project's Gauss–Newton lives in ``coopdiag.cooperation``, which
``coopdiag.analysis`` may not import) and measures

* the **refined gap** ``G = sum_s (d_s(Y) - d_s)^2 / sigma^2`` of the refined configuration
  ``Y`` (chi-square units; no larger than the bare reflection's cost), and
* its **distance** from the positions ``X`` in Cramér–Rao standard deviations:
  ``delta = sqrt(dX^T F dX)`` with ``F = J^T J / sigma^2`` the Fisher information of the
  ranges at ``X``. A refined mirror within :data:`SAME_SOLUTION` (4) standard deviations is
  the same solution (a robot on its partners' line reflects onto itself), not a second
  one: its gap is reported as ``inf``.

The robots *moved* by an alternative are those whose own displacement exceeds
:data:`SAME_SOLUTION` standard deviations of their 2x2 Cramér–Rao block.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from coopdiag.analysis.flips import range_jacobian

__all__ = ["MAX_NFEV", "SAME_SOLUTION", "refined_alternative"]

FloatArray = NDArray[np.float64]
#: A refined mirror within this many Cramér–Rao standard deviations is the same solution.
SAME_SOLUTION = 4.0
#: Most cost evaluations of one refinement (trust-region steps; a few suffice near a flip).
MAX_NFEV = 30


def _ranges(nodes: FloatArray, pairs: NDArray[np.intp]) -> FloatArray:
    return np.asarray(np.hypot(*(nodes[pairs[:, 0]] - nodes[pairs[:, 1]]).T), dtype=np.float64)


def refined_alternative(
    nodes: FloatArray,
    pairs: NDArray[np.intp],
    n_anchors: int,
    moved: NDArray[np.intp],
    start: FloatArray,
    sigma: float,
    fisher_pinv: FloatArray,
    fisher: FloatArray,
) -> tuple[float, NDArray[np.bool_], FloatArray]:
    """Refine a flipped configuration on the exact ranges and measure it.

    Parameters
    ----------
    nodes : ndarray, shape (N, 2)
        ``[anchors..., robots...]`` at the positions (the ranges are theirs).
    pairs : ndarray of int, shape (m, 2)
    n_anchors : int
    moved : ndarray of int
        Robots (0-based) that are free in the refinement (the others held).
    start : ndarray, shape (len(moved), 2)
        Their start (the reflection).
    sigma : float
        Range standard deviation (m).
    fisher_pinv, fisher : ndarray, shape (2k, 2k)
        ``pinv(J^T J)`` and ``J^T J`` at the positions (unit noise).

    Returns
    -------
    gap : float
        Refined chi-square cost, ``inf`` when the refined configuration is within
        :data:`SAME_SOLUTION` standard deviations of the positions.
    displaced : ndarray of bool, shape (k,)
        Robots moved by more than :data:`SAME_SOLUTION` of their own standard deviations.
    positions : ndarray, shape (k, 2)
        The refined robot positions.
    """
    a = n_anchors
    k = nodes.shape[0] - a
    d = _ranges(nodes, pairs)
    rows = np.flatnonzero(np.isin(pairs, a + moved).any(axis=1))
    P, dr = pairs[rows], d[rows]
    cols = (2 * moved[:, None] + np.arange(2)).ravel()

    def place(x: FloatArray) -> FloatArray:
        Y = nodes.copy()
        Y[a + moved] = x.reshape(-1, 2)
        return Y

    def fun(x: FloatArray) -> FloatArray:
        return _ranges(place(x), P) - dr

    def jac(x: FloatArray) -> FloatArray:
        Y = place(x)
        return range_jacobian(Y[:a], Y[a:], P)[:, cols]

    sol = least_squares(fun, start.ravel(), jac=jac, method="trf", max_nfev=MAX_NFEV,
                        xtol=1e-12, ftol=1e-12, gtol=1e-12)
    Y = place(sol.x)
    gap = float(np.sum((_ranges(Y, pairs) - d) ** 2) / sigma**2)
    dX = (Y[a:] - nodes[a:]).ravel()
    delta = math.sqrt(max(float(dX @ fisher @ dX), 0.0)) / sigma
    blocks = fisher_pinv.reshape(k, 2, k, 2)[np.arange(k), :, np.arange(k), :]  # (k, 2, 2)
    dr2 = dX.reshape(k, 2)
    own = np.einsum("ri,rij,rj->r", dr2, np.linalg.pinv(blocks), dr2) / sigma**2
    displaced = np.sqrt(np.maximum(own, 0.0)) > SAME_SOLUTION
    if delta <= SAME_SOLUTION:
        return math.inf, np.zeros(k, dtype=bool), Y[a:]
    return gap, displaced, Y[a:]
