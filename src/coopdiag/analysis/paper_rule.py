"""Algorithm 1 of the paper evaluated as printed (§4.2): its rule, with its errors.

Reported beside the rigorous answer of :func:`coopdiag.analysis.localizability.
localizability` (that module's docstring); importable from
:mod:`coopdiag.analysis.localizability` too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["PAPER_INCONSISTENCIES", "PaperRuleReport", "paper_rule"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

PAPER_INCONSISTENCIES: tuple[str, ...] = (
    "Remark 2 gives 2 unknowns per robot, but the counting (proof of Theorem 1, "
    "Algorithm 1 line 2) uses 4 per robot: a planar position has 2 unknowns.",
    "Eq. (10): p + (n-1)p + (n-1)n >= 4n simplifies to n >= 5 - p, not n >= 1/(p-3); "
    "'hence p > 3' does not follow (p = 3, n = 2 satisfies the printed inequality).",
    "Algorithm 1 line 13 sets u = q + 1 while the text counts 4(q + 1) unknowns.",
    "'q >= 8' neighbours: robot-robot ranges alone fix positions only up to a rigid motion "
    "(Jacobian rank 2N - 3), so no number of neighbours fixes absolute positions.",
    "One robot needs 3 non-collinear beacons (2 leave a mirror image), not 4.",
    "n >= 9 - 2p is correct algebra of n(n-1)/2 + np >= 4n, but rests on 4 unknowns per "
    "robot; with 2 unknowns the count gives n >= 5 - 2p, and a count is only necessary.",
)


@dataclass(frozen=True)
class PaperRuleReport:
    """Algorithm 1 of the paper, evaluated as printed (paper's rule, not a correct test).

    Attributes
    ----------
    n_master_robots : int
        The paper's n (robots to localize).
    n_beacons : int
        The paper's p.
    n_neighbors : int
        The paper's q (neighbour robots of a master robot), here ``n - 1``.
    unknowns : int
        The paper's u = 4 n (line 2), or u = q + 1 (line 13) in the neighbour branch.
    equations : int
        The paper's e for the branch taken (p, q + C(q, 2) or C(n, 2) + n p).
    branch : str
        Which test of Algorithm 1 decided (``"p >= 4"``, ``"q >= 8"``, ``"n >= 9 - 2p"``).
    resolved : bool
        Whether Algorithm 1 returns 'Problem Resolved'.
    inconsistencies : tuple of str
        The paper's errors in this counting (docs/paper-notes.md L3).
    """

    n_master_robots: int
    n_beacons: int
    n_neighbors: int
    unknowns: int
    equations: int
    branch: str
    resolved: bool
    inconsistencies: tuple[str, ...] = PAPER_INCONSISTENCIES


def paper_rule(n_robots: int, n_beacons: int, n_neighbors: int | None = None) -> PaperRuleReport:
    """Evaluate Algorithm 1 of the paper as printed (its rule, with its errors).

    Parameters
    ----------
    n_robots : int
        The paper's n (master robots).
    n_beacons : int
        The paper's p.
    n_neighbors : int, optional
        The paper's q; default ``n_robots - 1`` (every other robot is a neighbour).

    Returns
    -------
    PaperRuleReport
    """
    n, p = int(n_robots), int(n_beacons)
    q = n - 1 if n_neighbors is None else int(n_neighbors)
    if n == 1:
        if p >= 4:  # lines 4-9: u = 4, e = d(MR, B) = p
            return PaperRuleReport(n, p, q, 4, p, "p >= 4", True)
        # lines 11-18 as printed: u = q + 1, e = q + C(q, 2)
        e = q + math.comb(q, 2)
        return PaperRuleReport(n, p, q, q + 1, e, "q >= 8", q >= 8 and q + 1 <= e)
    # lines 19-21: e = C(n, 2) + n p, resolved iff n >= 9 - 2p
    e = math.comb(n, 2) + n * p
    return PaperRuleReport(n, p, q, 4 * n, e, "n >= 9 - 2p", n >= 9 - 2 * p)
