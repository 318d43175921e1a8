"""Start placement for robots with only two placed range partners (docs/paper-notes.md L9).

The linearized multilateration of :meth:`coopdiag.LocalizationProblem.initial_guess`
needs 3 placed partners per robot. A robot with 2 placed partners lies on one of the two
intersections of their range circles; before this round such robots started at a fixed
fallback point around the anchors' centroid, which on some well-posed layouts lies in a
wrong basin of the cost for almost every noise draw (a 2-robot layout in
``tests/cooperation/test_integrity.py``: 100 % of the solves far off at sigma 0.01 m).
Here each such robot takes the intersection that fits all its measured ranges best
(the partners at their current start positions), chosen twice so that two robots placed
in the same round see each other's choice. Vectorized over the batch and the robots.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]

if TYPE_CHECKING:
    from coopdiag.cooperation.localization import LocalizationProblem

__all__ = ["multilateration", "place_on_two_circles"]

_GOLDEN = math.pi * (3.0 - math.sqrt(5.0))


def _first_two(w: BoolArray, end_r: IntArray, k: int) -> tuple[IntArray, IntArray]:
    """Per (problem, robot) the first two equation entries where ``w`` (-1: none)."""
    B = w.shape[0]
    order = np.argsort(end_r, kind="stable")
    rob = end_r[order]
    ws = w[:, order].astype(np.int64)
    start = np.concatenate([[0], np.cumsum(np.bincount(rob, minlength=k))])[:-1]
    csum = np.cumsum(ws, axis=1)
    before = np.concatenate([np.zeros((B, 1), np.int64), csum[:, :-1]], axis=1)
    rank = csum - before[:, start[rob]] if rob.size else csum
    out = []
    for want in (1, 2):
        idx = np.full((B, k), -1, dtype=np.intp)
        bb, ll = np.nonzero((ws > 0) & (rank == want))
        idx[bb, rob[ll]] = order[ll]
        out.append(idx)
    return out[0], out[1]


def place_on_two_circles(
    pos: FloatArray,
    placed: BoolArray,
    d: FloatArray,
    meas: BoolArray,
    end_r: IntArray,
    end_p: IntArray,
    inc: sp.csr_matrix,
    a: int,
    rows: BoolArray | None = None,
) -> BoolArray:
    """Place the unplaced robots with 2 measured placed partners (in place).

    Parameters
    ----------
    pos : (B, a + k, 2) node positions (anchors first), updated in place
    placed : (B, a + k) bool, updated in place
    d, meas : (B, L) ranges and measured mask of the robots' equation ends
    end_r, end_p : (L,) robot and partner node of each end
    inc : (k, L) robot-end incidence (sparse)
    a : number of anchors
    rows : (B,) bool, optional
        The problems to place robots in (default: all).

    Returns
    -------
    (B, k) bool: the robots placed now.
    """
    B = pos.shape[0]
    k = pos.shape[1] - a
    w = meas & placed[:, end_p] & ~placed[:, a + end_r]
    if rows is not None:
        w &= rows[:, None]
    i1, i2 = _first_two(w, end_r, k)
    ok = (i1 >= 0) & (i2 >= 0)
    if not ok.any():
        return ok
    bb, rr = np.nonzero(ok)
    e1, e2 = i1[bb, rr], i2[bb, rr]
    c1, c2 = pos[bb, end_p[e1]], pos[bb, end_p[e2]]
    r1, r2 = d[bb, e1], d[bb, e2]
    v = c2 - c1
    L = np.maximum(np.hypot(v[:, 0], v[:, 1]), 1e-300)
    e = v / L[:, None]
    t = (r1 * r1 - r2 * r2 + L * L) / (2.0 * L)
    h = np.sqrt(np.maximum(r1 * r1 - t * t, 0.0))
    mid = c1 + t[:, None] * e
    nrm = np.column_stack([-e[:, 1], e[:, 0]])
    cand = np.stack([mid + h[:, None] * nrm, mid - h[:, None] * nrm])  # (2, n, 2)
    robot_of = end_r[None, :]
    for _ in range(2):  # the second pass sees the robots placed in the first
        costs = []
        for c in cand:
            trial = pos.copy()
            trial[bb, a + rr] = c
            q = trial[:, end_p]  # (B, L, 2)
            p = trial[np.arange(B)[:, None], a + robot_of]
            res = np.where(meas, np.hypot(*(p - q).transpose(2, 0, 1)) - d, 0.0)
            per = np.asarray((inc @ (res * res).T).T)  # (B, k)
            costs.append(per[bb, rr])
        pick = costs[1] < costs[0]
        pos[bb, a + rr] = np.where(pick[:, None], cand[1], cand[0])
    placed[bb, a + rr] = True
    return ok


def multilateration(
    problem: LocalizationProblem, distances: FloatArray, two_circles: bool = True
) -> FloatArray:
    """Deterministic start from the ranges (used when ``x0`` is None).

    Iterative linearized multilateration: in round 1 every robot with at least 3
    measured ranges to anchors is placed by the least-squares solution of
    ``-2 q_s^T p + z = d_s^2 - ||q_s||^2`` in ``(p, z)`` (``q_s`` the partner's position,
    ``z = ||p||^2`` treated as a third unknown; exact for noise-free ranges and
    non-collinear partners); in the next rounds, robots with at least 3 measured ranges
    to already placed nodes, and so on. When a round places no robot of a problem, that
    problem's robots with 2 measured placed partners take the intersection of the two
    range circles that fits all their measured ranges best
    (:mod:`coopdiag.cooperation.starts`), and its rounds go on. Robots never placed (or
    with an ill-conditioned system) start at the anchors' centroid plus ``0.25 *
    spread`` at angle ``r * golden_angle``. Rounds loop over the depth of the graph,
    never over the batch, and every decision is per problem: a problem's start does not
    depend on the others of its batch (review 11a: the two-circle step waited for a
    round where no problem of the batch placed a robot).

    Parameters
    ----------
    distances : ndarray, shape (B, m)
    two_circles : bool
        Place robots with 2 placed partners on a circle intersection (default);
        False: they take the fallback start (a further start of the recovery).

    Returns
    -------
    ndarray, shape (B, k, 2)
    """
    B = distances.shape[0]
    a, k = problem.n_anchors, problem.n_robots
    end_s, end_r, end_p = problem._idx["end_s"], problem._idx["end_r"], problem._idx["end_p"]
    L = end_s.size
    inc = problem._end_inc  # (k, L)
    centre = problem.anchors.mean(axis=0)
    sc = problem.scale
    ang = np.arange(k) * _GOLDEN
    fallback = 0.25 * np.column_stack([np.cos(ang), np.sin(ang)])
    pos = np.zeros((B, a + k, 2))
    pos[:, :a] = (problem.anchors - centre) / sc
    pos[:, a:] = fallback
    placed = np.zeros((B, a + k), dtype=bool)
    placed[:, :a] = True
    d = distances[:, end_s] / sc
    meas = np.isfinite(d)
    d = np.where(meas, d, 0.0)
    active = np.ones(B, dtype=bool)  # problems still placing robots
    for _ in range(k):
        w = (meas & placed[:, end_p] & ~placed[:, a + end_r] & active[:, None]
             ).astype(np.float64)
        if not w.any():
            break
        q = pos[:, end_p]  # (B, L, 2)
        phi = np.concatenate([-2.0 * q, np.ones((B, L, 1))], axis=2)  # (B, L, 3)
        y = d * d - np.sum(q * q, axis=2)
        outer = (w[..., None, None] * phi[..., :, None] * phi[..., None, :]).reshape(B, L, 9)
        N = (inc @ outer.transpose(1, 0, 2).reshape(L, B * 9)).reshape(k, B, 9)
        rhs = (inc @ (w[..., None] * y[..., None] * phi).transpose(1, 0, 2).reshape(L, B * 3))
        N = N.transpose(1, 0, 2).reshape(B, k, 3, 3)
        rhs = rhs.reshape(k, B, 3).transpose(1, 0, 2)
        count = (inc @ w.T).T  # (B, k)
        det = np.linalg.det(N)
        tr = np.trace(N, axis1=-2, axis2=-1)
        good = (count >= 3) & (np.abs(det) > 1e-9 * np.maximum(tr, 1e-300) ** 3)
        good &= active[:, None]
        stuck = active & ~good.any(axis=1)  # problems this round places no robot of
        if stuck.any():
            # their robots with 2 placed partners: the better of the circles' intersections
            moved: BoolArray = np.zeros(B, dtype=bool)
            if two_circles:
                moved = np.asarray(place_on_two_circles(
                    pos, placed, d, meas, end_r, end_p, inc, a, rows=stuck).any(axis=1))
            active &= ~(stuck & ~moved)  # nothing placed: that problem is done
        if not good.any():
            continue
        sol = np.linalg.solve(N[good], rhs[good][..., None])[..., 0]
        bb, rr = np.nonzero(good)
        pos[bb, a + rr] = sol[:, :2]
        placed[bb, a + rr] = True
    return np.asarray(pos[:, a:] * sc + centre, dtype=np.float64)
