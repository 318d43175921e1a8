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

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]

__all__ = ["place_on_two_circles"]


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

    Returns
    -------
    (B, k) bool: the robots placed now.
    """
    B = pos.shape[0]
    k = pos.shape[1] - a
    w = meas & placed[:, end_p] & ~placed[:, a + end_r]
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
