"""Neighbour selection (paper Remark 4): at most q_min range partners per robot.

In a dense team every robot could range to many neighbours and the system of equations
grows. Remark 4 asks to keep only ``q_min`` of them, enough to solve the system. Which ones
matters: with range noise independent of distance, the Cramér–Rao bound depends on the
*directions* of the ranges, not their lengths, so the nearest partners (often clustered
on one side) can be a poor choice.

Algorithm (``strategy="crlb"``, greedy A-optimal design): start from the regularized
information ``F = eps I`` (``eps = 1e-6`` in units of ``1/sigma^2``), and repeatedly add
the candidate pair that most decreases ``trace(F^{-1})`` — the sum of the robots' squared
CRLBs — *per unit of budget*, among the pairs whose robots still have budget (a
robot-robot pair uses one unit of each robot's budget, a beacon-robot pair one unit of the
robot's). The decrease of a rank-one update is ``||P j||^2 / (1 + j^T P j)`` with
``P = F^{-1}`` (Sherman–Morrison), evaluated for all candidates at once. Dividing by the
budget cost makes a beacon range (which anchors a robot) preferred over a robot-robot range
of equal information, so a team does not spend its budget on a floating rigid cluster.
The regularization makes the first picks fix undetermined directions (so the selection
tends to stay localizable; it is checked, not guaranteed), then the bound is refined.
Cost per pick: one sparse (candidates x 2k) by dense (2k x 2k) product.
``strategy="nearest"`` is the baseline (shortest candidates first, same budgets).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation import as_matrix
from coopdiag.analysis.localizability import range_jacobian, robot_name, validate_pairs
from coopdiag.errors import ArgumentError, NotLocalizableError

__all__ = ["NeighborSelection", "select_neighbors"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


@dataclass(frozen=True)
class NeighborSelection:
    """Result of :func:`select_neighbors`.

    Attributes
    ----------
    pairs : ndarray of intp, shape (s, 2)
        The selected range pairs, in the order of the candidates.
    index : ndarray of intp, shape (s,)
        Their rows in ``candidate_pairs``.
    bound : ndarray, shape (k,)
        Per-robot Cramér–Rao bound (m) of the selection at ``positions`` with ``sigma``.
    partners : ndarray of int, shape (k,)
        Number of selected pairs of each robot (<= q_min).
    strategy : str
    """

    pairs: IntArray
    index: IntArray
    bound: FloatArray = field(repr=False)
    partners: NDArray[np.int_]
    strategy: str


def select_neighbors(
    anchors: ArrayLike,
    positions: ArrayLike,
    candidate_pairs: ArrayLike,
    q_min: int,
    *,
    sigma: float = 1.0,
    strategy: Literal["crlb", "nearest"] = "crlb",
) -> NeighborSelection:
    """Keep at most ``q_min`` range partners per robot, localizable and with a low CRLB.

    Parameters
    ----------
    anchors : array_like, shape (a, 2)
        Anchor (beacon) positions.
    positions : array_like, shape (k, 2)
        Current robot positions (estimates: the selection is made before ranging).
    candidate_pairs : array_like of int, shape (c, 2)
        Pairs that could range (e.g. :func:`coopdiag.range_pairs_from_adjacency` of
        :func:`coopdiag.neighbors`), node indices into ``[anchors..., robots...]``.
    q_min : int
        Budget of range partners per robot (paper Remark 4), >= 2.
    sigma : float
        Range noise (m), only scales ``bound``.
    strategy : {"crlb", "nearest"}
        Greedy CRLB design (default, see the module notes), or the nearest-first baseline.

    Returns
    -------
    NeighborSelection

    Raises
    ------
    DimensionError
        Malformed input, ``q_min < 2``, ``sigma <= 0`` or an unknown strategy.
    ArgumentError
        ``q_min < 2``, ``sigma <= 0`` or an unknown strategy.
    NotLocalizableError
        The selection (within the budget) leaves robots undetermined; names them.
    """
    A = as_matrix(anchors, "anchors", cols=2)
    X = as_matrix(positions, "positions", cols=2)
    k = X.shape[0]
    a = A.shape[0]
    C, _ = validate_pairs(candidate_pairs, a, k)
    if isinstance(q_min, bool) or not isinstance(q_min, (int, np.integer)) or q_min < 2:
        raise ArgumentError(
            f"q_min: expected an integer >= 2 (2 unknowns per robot), received {q_min!r}"
        )
    if not (np.isfinite(sigma) and sigma > 0):
        raise ArgumentError(f"sigma: expected a positive finite number, received {sigma!r}")
    if strategy not in ("crlb", "nearest"):
        raise ArgumentError(f"strategy: expected 'crlb' or 'nearest', received {strategy!r}")
    c = C.shape[0]
    n = 2 * k
    J = range_jacobian(A, X, C)  # (c, 2k), unit rows
    budget = np.full(k, int(q_min))
    robots_of = [np.where(C[:, e] >= a, C[:, e] - a, -1) for e in (0, 1)]
    chosen = np.zeros(c, dtype=bool)

    def eligible() -> NDArray[np.bool_]:
        ok = ~chosen
        for r in robots_of:
            ok &= (r < 0) | (budget[np.maximum(r, 0)] > 0)
        return ok

    def take(i: int) -> None:
        chosen[i] = True
        for r in robots_of:
            if r[i] >= 0:
                budget[r[i]] -= 1

    if strategy == "nearest":
        nodes = np.vstack([A, X])
        length = np.linalg.norm(nodes[C[:, 0]] - nodes[C[:, 1]], axis=1)
        for i in np.argsort(length, kind="stable"):
            if eligible()[i]:
                take(int(i))
    else:
        eps = 1e-6
        P = np.eye(n) / eps
        Js = sp.csr_matrix(J)
        cost = (robots_of[0] >= 0).astype(float) + (robots_of[1] >= 0)
        while True:
            ok = eligible()
            if not ok.any():
                break
            PJ = np.asarray(Js @ P)  # rows: (P j_c)^T, P symmetric
            num = np.sum(PJ**2, axis=1)
            den = 1.0 + np.sum(PJ * J, axis=1)
            gain = np.where(ok, num / den / cost, -np.inf)
            i = int(np.argmax(gain))
            if not gain[i] > 0:
                break
            take(i)
            v = PJ[i]
            P -= np.outer(v, v) / den[i]
    index = np.flatnonzero(chosen).astype(np.intp)
    sel = C[index]
    Jsel = J[index]
    F = Jsel.T @ Jsel
    evals, evecs = np.linalg.eigh(F)
    small = evals <= 1e-12 * max(evals[-1], 1e-300)
    if np.any(small):
        null = evecs[:, small].reshape(k, 2, -1)
        bad = np.flatnonzero(np.sqrt(np.sum(null**2, axis=(1, 2))) > 1e-6)
        names = ", ".join(robot_name(int(r), a) for r in bad)
        raise NotLocalizableError(
            f"select_neighbors: expected a localizable selection within q_min = {q_min} "
            f"partners per robot, but {names} stay undetermined; raise q_min or add "
            "candidate pairs"
        )
    cov = (evecs / evals) @ evecs.T
    bound = sigma * np.sqrt(np.diagonal(cov).reshape(k, 2).sum(axis=1))
    partners = np.full(k, int(q_min)) - budget
    return NeighborSelection(
        pairs=sel, index=index, bound=bound, partners=partners, strategy=strategy
    )
