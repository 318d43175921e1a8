"""Mirror flips of a planar range network: collinearity margins, reflections, the Jacobian.

A set of nodes that is moved rigidly while the rest stays put preserves every range when
it is reflected across a line through all the nodes it is ranged to (its *attachment*):
a single robot across the line of its range partners, the whole team across the anchors'
line, a group of robots across the line of the nodes through which it hangs on the rest
of the network (its attachment: every node outside the group that it ranges to, any
number; the searches for such groups are in :mod:`coopdiag.analysis.mirror_groups`).
When the attachment is only *nearly* collinear, the reflection nearly preserves the
ranges: the mirror fits the data within noise (docs/paper-notes.md,
section "Localizability: partner and group margins").

Definitions
-----------
* **Collinearity margin** of points ``p_1..p_n``: ``s_2 / s_1``, the ratio of the second to
  the first singular value of the centred ``(n, 2)`` matrix (``sqrt(lambda_min /
  lambda_max)`` of their scatter). 0 for collinear points (and for 2 points), 1 for
  points spread evenly in every direction; unchanged by a rotation, translation,
  reflection or scaling of the points (a *relative* measure: the points' width across
  their best-fit line over their length along it).
* **Best-fit line**: through the centroid, along the first right singular vector.
* **Reflection gap** at range standard deviation ``sigma``:
  ``G = sum_s (d_s(flip) - d_s)^2 / sigma^2`` over the range equations, with the moved
  nodes reflected across the best-fit line of the attachment and the others in place
  (chi-square units; equations inside the moved set or outside it contribute 0).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "collinearity_margin",
    "range_jacobian",
    "reflect",
    "reflection_gap",
]

FloatArray = NDArray[np.float64]


def range_jacobian(
    anchors: FloatArray, positions: FloatArray, pairs: NDArray[np.intp], *, fallback: bool = True
) -> FloatArray:
    """Jacobian of the ranges ``||p_i - p_j||`` with respect to the robot positions.

    Parameters
    ----------
    anchors : ndarray, shape (a, 2)
    positions : ndarray, shape (k, 2)
        Robot positions.
    pairs : ndarray of int, shape (m, 2)
        Validated node pairs.
    fallback : bool
        For coincident nodes the unit vector is undefined; with ``fallback`` a fixed
        direction at angle ``p * golden_angle`` (p = pair index) is used, otherwise the
        row is zero.

    Returns
    -------
    ndarray, shape (m, 2k)
        Row p: ``u^T`` in the columns of node ``i`` and ``-u^T`` in those of node ``j``,
        with ``u = (p_i - p_j) / ||p_i - p_j||``; anchor columns are dropped.
    """
    a = anchors.shape[0]
    k = positions.shape[0]
    nodes = np.vstack([anchors, positions])
    diff = nodes[pairs[:, 0]] - nodes[pairs[:, 1]]
    dist = np.hypot(diff[:, 0], diff[:, 1])
    u = np.zeros_like(diff)
    ok = dist > 0
    u[ok] = diff[ok] / dist[ok, None]
    if fallback and not np.all(ok):
        ang = np.flatnonzero(~ok) * _GOLDEN
        u[~ok] = np.column_stack([np.cos(ang), np.sin(ang)])
    m = pairs.shape[0]
    J = np.zeros((m, k, 2))
    rows = np.arange(m)
    for e, sign in ((0, 1.0), (1, -1.0)):
        isr = pairs[:, e] >= a
        J[rows[isr], pairs[isr, e] - a, :] = sign * u[isr]
    return J.reshape(m, 2 * k)


_GOLDEN = math.pi * (3.0 - math.sqrt(5.0))


def collinearity_margin(points: FloatArray) -> float:
    """Second over first singular value of the centred points (0 when collinear).

    Parameters
    ----------
    points : ndarray, shape (n, 2)

    Returns
    -------
    float
        In [0, 1]; exactly 0 for fewer than 3 points (2 points are always collinear) and
        for coincident points.
    """
    if points.shape[0] < 3:
        return 0.0
    sv = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
    return float(sv[1] / sv[0]) if sv.size > 1 and sv[0] > 0 else 0.0


def reflect(points: FloatArray, line_points: FloatArray) -> FloatArray:
    """Reflect ``points`` (n, 2) across the best-fit line of ``line_points`` (>= 2 rows)."""
    c = line_points.mean(axis=0)
    _, _, vt = np.linalg.svd(line_points - c)
    e = vt[0]
    v = points - c
    return np.asarray(c + 2.0 * (v @ e)[:, None] * e - v, dtype=np.float64)


def reflection_gap(
    nodes: FloatArray,
    pairs: NDArray[np.intp],
    moved: NDArray[np.intp],
    attachment: NDArray[np.intp],
    sigma: float,
) -> float:
    """Chi-square cost of reflecting ``moved`` nodes across the line of ``attachment``.

    Parameters
    ----------
    nodes : ndarray, shape (N, 2)
        Every node's position (``[anchors..., robots...]``).
    pairs : ndarray of int, shape (m, 2)
        The range equations (node indices).
    moved, attachment : ndarray of int
        Node indices reflected, and those whose best-fit line they are reflected across.
    sigma : float
        Range standard deviation (m).

    Returns
    -------
    float
        ``sum_s (d_s(flip) - d_s)^2 / sigma^2`` (module notes). It is the cost of the
        reflection itself: a local refinement of the reflected nodes can only lower it.
    """
    flip = nodes.copy()
    flip[moved] = reflect(nodes[moved], nodes[attachment])
    d = np.hypot(*(nodes[pairs[:, 0]] - nodes[pairs[:, 1]]).T)
    df = np.hypot(*(flip[pairs[:, 0]] - flip[pairs[:, 1]]).T)
    return float(np.sum((df - d) ** 2) / sigma**2)
