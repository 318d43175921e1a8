"""Integrity of a Huber fix: can the data tell which ranges were the outliers?

With ``loss="huber"`` and ``sigma`` the consistency test runs on the *inliers*, the ranges
whose residual is within ``z sigma`` (:func:`coopdiag.cooperation.integrity.inliers`);
the others are *excluded*. Excluding ranges removes redundancy, and the test on the
inliers cannot see what the exclusion removed (docs/paper-notes.md L24, the RAIM
fault-exclusion argument). Two checks, run by
:func:`~coopdiag.cooperation._loc_flat.solve_flat` on the problems with an excluded
range:

* **Structure on the inliers** (:func:`inlier_structure`): the structural tests of the
  dropouts (:mod:`coopdiag.cooperation._loc_structure`) on the inlier ranges. A robot
  with fewer than 2 distinct inlier partners or no inlier path to an anchor is placed
  by excluded ranges only (*lost*: reported inconsistent); its ranges then verify
  nothing and leave the inlier set, and the test repeats. One with exactly 2 (a mirror
  across its partners' line), hanging on 2 nodes, moved by a flex of the inlier network
  or attached through 3 nearly collinear nodes is ambiguous. The dilution of precision
  is computed on the inliers too (the caller).
* **Identifiability of the exclusion** (:func:`swap_gaps`): for each excluded range ``e``
  and each robot end ``j`` of it, each inlier range ``t`` of ``j`` is tried as the
  outlier instead: ``e`` back in, ``t`` out, robot ``j`` refined on its own equations
  (the others held) by Gauss–Newton. Both hypotheses exclude the same number of ranges,
  so the cost gap ``G = T(alternative) - T(solution)`` (chi-square units, over robot
  ``j``'s equations, the rest unchanged) is ``-2 log`` of their likelihood ratio, as for
  the mirror flips (:func:`~coopdiag.cooperation.integrity.flip_threshold`): an
  alternative that moves the robot farther than ``SAME_NOISE`` standard deviations with
  a gap below the flip threshold (13.8 at 1e-3) means the data cannot tell which range
  was the outlier, and the robot is *ambiguous*. (The refinement with the others held
  bounds the joint alternative's cost from above: a gap found small is small.)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from coopdiag.cooperation._loc_structure import (
    collinear_attachments,
    degrees,
    disconnected,
    flexible,
    hanging,
)

if TYPE_CHECKING:
    from coopdiag.cooperation.localization import LocalizationProblem

__all__ = ["SWAP_ITERS", "drop_robots", "inlier_structure", "swap_gaps"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Gauss–Newton iterations of a robot refined under an alternative exclusion.
SWAP_ITERS = 12


def inlier_structure(
    problem: LocalizationProblem, Win: FloatArray, X: FloatArray, unloc: BoolArray
) -> tuple[BoolArray, BoolArray, FloatArray]:
    """Robots the inlier ranges ``Win`` (B, m; 1 inlier, 0 not) do not place; the mirrors.

    Returns ``lost`` (B, k): fewer than 2 distinct inlier partners or no inlier path to
    an anchor, repeated until none is added with the lost robots' ranges left out (a
    range to a robot that only excluded ranges place verifies nothing); ``mirror``
    (B, k): on what is left, exactly 2 partners, hanging on 2 nodes, moved by a flex of
    the inlier network, or attached through 3 nearly collinear nodes at ``X`` (B, k, 2);
    and the inlier mask without the lost robots' ranges (B, m). ``lost`` and ``mirror``
    exclude the robots already ``unloc``.
    """
    lost = np.zeros_like(unloc)
    while True:
        deg = degrees(problem, Win > 0.0)
        new = ((deg < 2) | disconnected(problem, Win > 0.0)) & ~unloc & ~lost
        if not new.any():
            break
        lost |= new
        Win = drop_robots(problem, Win, lost)
    inl = Win > 0.0
    gone = unloc | lost
    mirror = (deg == 2) | hanging(problem, inl) | flexible(problem, inl)
    mirror |= collinear_attachments(problem, inl, X, gone)
    return lost, mirror & ~gone, Win


def drop_robots(problem: LocalizationProblem, W: FloatArray, robots: BoolArray) -> FloatArray:
    """``W`` (B, m) with the equations of the ``robots`` (B, k) set to 0 (a copy)."""
    idx = problem._idx
    pad = np.concatenate([robots, np.zeros((robots.shape[0], 1), dtype=bool)], axis=1)
    out: FloatArray = np.where(pad[:, idx["ri0"]] | pad[:, idx["ri1"]], 0.0, W)  # -1: anchor
    return out


def swap_gaps(
    problem: LocalizationProblem,
    X: FloatArray,
    Dz: FloatArray,
    Wc: FloatArray,
    excluded: BoolArray,
    sigma: FloatArray,
    unloc: BoolArray,
    radius: FloatArray,
) -> tuple[FloatArray, FloatArray, NDArray[np.intp]]:
    """The lowest-cost alternative exclusion of each robot (module notes).

    ``X`` (B, k, 2) the solution (finite), ``Dz`` (B, m) the ranges, ``Wc`` (B, m) the
    inlier mask, ``excluded`` (B, m) the measured ranges out of it, ``sigma`` (m,),
    ``radius`` (B, k) the distance within which a refined position is the solution's
    (``SAME_NOISE sigma dop``). Returns ``gap`` (B, k), chi-square units, of the
    lowest-cost alternative that moved the robot beyond ``radius`` (+inf: none), and
    ``pos`` (B, k, 2) its refined position (the solution's where none), and ``swap``
    (B, k, 2) its pair of ranges ``(e, t)``: ``e`` back in, ``t`` out (-1: none; the
    recovery's inlier restarts start from it, :func:`coopdiag.cooperation.
    inlier_restarts.restart_inliers`). The robots ``unloc`` are not tried.
    """
    B, k = X.shape[0], problem.n_robots
    gap = np.full((B, k), np.inf)
    pos = X.copy()
    swap = np.full((B, k, 2), -1, dtype=np.intp)
    fi, idx = problem._flip_index, problem._idx
    ptr, eqs, parts = fi["ptr"], fi["eqs"], fi["parts"]
    b_e, e_e = np.nonzero(excluded)
    if b_e.size == 0:
        return gap, pos, swap
    # (problem, robot, excluded range) for each robot end of each excluded range
    ends = np.stack([idx["ri0"][e_e], idx["ri1"][e_e]])  # (2, E), -1: an anchor end
    pb = np.concatenate([b_e, b_e])
    pe = np.concatenate([e_e, e_e])
    pj = ends.reshape(-1)
    keep = pj >= 0
    pb, pe, pj = pb[keep], pe[keep], pj[keep]
    keep = ~unloc[pb, pj]
    pb, pe, pj = pb[keep], pe[keep], pj[keep]
    if pb.size == 0:
        return gap, pos, swap
    # each robot's equations, padded to the most of any robot: (C, L)
    n_eq = ptr[pj + 1] - ptr[pj]
    L = int(n_eq.max())
    slot = np.arange(L)
    valid = slot[None, :] < n_eq[:, None]
    at = np.where(valid, ptr[pj][:, None] + slot[None, :], 0)
    eq = eqs[at]  # (C, L)
    # the alternatives: each inlier equation t of the robot other than e, (A,) rows
    alt = valid & (Wc[pb[:, None], eq] > 0) & (eq != pe[:, None])
    c_of, t_slot = np.nonzero(alt)
    if c_of.size == 0:
        return gap, pos, swap
    ab, aj, ae = pb[c_of], pj[c_of], pe[c_of]
    aeq, aval = eq[c_of], valid[c_of]  # (A, L)
    w = np.where(aval, Wc[ab[:, None], aeq], 0.0)
    w[(aeq == ae[:, None]) & aval] = 1.0
    w[np.arange(c_of.size), t_slot] = 0.0
    inv_s2 = 1.0 / (sigma * sigma)
    wn = w * inv_s2[aeq]  # (A, L) the alternative's weights / sigma^2
    w0 = np.where(aval, Wc[ab[:, None], aeq], 0.0) * inv_s2[aeq]  # the solution's
    a = problem.n_anchors
    node = parts[np.where(aval, ptr[aj][:, None] + slot[None, :], 0)]  # partner node
    anchors = problem.anchors
    q = np.where((node < a)[..., None], anchors[np.minimum(node, a - 1)],
                 X[ab[:, None], np.maximum(node - a, 0)])  # (A, L, 2) partner positions
    d = Dz[ab[:, None], aeq]
    x0 = X[ab, aj]  # (A, 2)

    # starts: the solution, and the intersections of range e's circle with each other
    # range's circle of the alternative (the robot where e and that range both fit)
    A_n = c_of.size
    e_slot = np.argmax(aeq == ae[:, None], axis=1)
    ce, re = q[np.arange(A_n), e_slot], d[np.arange(A_n), e_slot]  # (A, 2), (A,)
    dv = q - ce[:, None, :]  # (A, L, 2)
    dd = np.maximum(np.hypot(dv[..., 0], dv[..., 1]), 1e-12 * problem.scale)
    along = (re[:, None] ** 2 - d**2 + dd**2) / (2.0 * dd)
    h = np.sqrt(np.maximum(re[:, None] ** 2 - along**2, 0.0))
    ev = dv / dd[..., None]
    perp = np.stack([-ev[..., 1], ev[..., 0]], axis=-1)
    mid = ce[:, None, :] + along[..., None] * ev
    cuts = np.concatenate([mid + h[..., None] * perp, mid - h[..., None] * perp], axis=1)
    usable = np.concatenate([wn > 0, wn > 0], axis=1) & (
        np.concatenate([aeq, aeq], axis=1) != ae[:, None])
    ua, us = np.nonzero(usable)
    rep = np.concatenate([np.arange(A_n), ua])  # each start's alternative
    x = np.concatenate([x0, cuts[ua, us]])
    qs, ds, ws = q[rep], d[rep], wn[rep]
    for _ in range(SWAP_ITERS):  # Gauss–Newton on the robot's 2 unknowns, vectorized
        r, u = _resid(x, qs, ds, problem.scale)
        wu0, wu1 = ws * u[..., 0], ws * u[..., 1]
        h00, h01, h11 = (wu0 * u[..., 0]).sum(1), (wu0 * u[..., 1]).sum(1), (
            wu1 * u[..., 1]).sum(1)
        g0, g1 = (wu0 * r).sum(1), (wu1 * r).sum(1)
        det = h00 * h11 - h01 * h01
        ok = det > 1e-12 * np.maximum(h00 + h11, 1e-300) ** 2
        sdet = np.where(ok, det, 1.0)
        x[:, 0] -= np.where(ok, (h11 * g0 - h01 * g1) / sdet, 0.0)
        x[:, 1] -= np.where(ok, (h00 * g1 - h01 * g0) / sdet, 0.0)
    r, _ = _resid(x, qs, ds, problem.scale)
    cost = np.sum(ws * r * r, axis=1)
    moved = np.hypot(*(x - x0[rep]).T) > radius[ab, aj][rep]
    cost = np.where(np.isfinite(cost) & moved, cost, np.inf)
    best = _argmin_by(rep, cost, A_n)
    x = x[best]
    r0, _ = _resid(x0, q, d, problem.scale)
    g_alt = cost[best] - np.sum(w0 * r0 * r0, axis=1)
    g_alt = np.where(np.isnan(g_alt), np.inf, g_alt)
    # per (problem, robot): the lowest gap and its position
    flat = ab * k + aj
    uniq, grp = np.unique(flat, return_inverse=True)
    pick = _argmin_by(grp, g_alt, uniq.size)
    gap.reshape(-1)[uniq] = g_alt[pick]
    pos.reshape(-1, 2)[uniq] = x[pick]
    swap.reshape(-1, 2)[uniq] = np.stack([ae[pick], aeq[pick, t_slot[pick]]], axis=1)
    return gap, pos, swap


def _resid(x: FloatArray, q: FloatArray, d: FloatArray, scale: float
           ) -> tuple[FloatArray, FloatArray]:
    """Residuals (N, L) and unit directions (N, L, 2) of points x (N, 2) to partners q."""
    diff = x[:, None, :] - q
    dist = np.hypot(diff[..., 0], diff[..., 1])
    u = diff / np.maximum(dist, 1e-12 * scale)[..., None]
    return dist - d, u


def _argmin_by(group: NDArray[np.intp], value: FloatArray, n: int) -> NDArray[np.intp]:
    """Index of the smallest ``value`` of each group ``0..n-1`` (every group non-empty)."""
    order = np.lexsort((value, group))
    first = np.ones(order.size, dtype=bool)
    first[1:] = group[order][1:] != group[order][:-1]
    out: NDArray[np.intp] = order[first]
    return out

