"""Localizability of a team from range measurements (paper §4.2, Algorithm 1; paper-notes L3).

Two answers are given side by side:

* **The paper's rule** (Algorithm 1 as printed): 4 unknowns per robot, the conditions
  ``p >= 4`` (one robot), ``q >= 8`` (neighbours) and ``n >= 9 - 2p`` (several robots).
  It is reported, labelled as the paper's, with its inconsistencies listed.
* **The rigorous answer.** A 2-D robot has 2 unknowns. The positions are *locally* unique
  when the range Jacobian has full column rank ``2 * n_robots``; they are *globally* unique
  when, in addition, the anchored network is generically globally rigid.

Conventions
-----------
Nodes are numbered ``[anchors..., robots...]``: node ``i < n_anchors`` is anchor ``i``, node
``n_anchors + r`` is robot ``r``. ``pairs`` is an ``(m, 2)`` integer array of node indices,
one row per range equation ``d_ij = ||p_i - p_j||`` (eq. in §5.3). Unknowns are ordered
``[x_0, y_0, x_1, y_1, ...]`` (robot 0 first).

Criteria and tolerances
-----------------------
* ``jacobian_rank``: SVD rank of the ``(m, 2 n_robots)`` range Jacobian (rows
  ``(p_i - p_j)^T / ||p_i - p_j||``) with :func:`coopdiag._validation.svd_rank`'s default
  tolerance ``max(m, 2n) * eps * s_max``. Evaluated at ``positions`` if given, else at
  generic positions drawn from a fixed seed (:data:`GENERIC_SEED`) in the anchors' bounding
  box (enlarged), so the answer is reproducible.
* ``globally_unique``: the anchors' mutual distances are known, so they are joined into a
  clique; the resulting graph is tested for generic global rigidity in the plane with the
  Jackson–Jordán characterization (2005): a graph on at least 4 vertices is generically
  globally rigid iff it is 3-connected (networkx ``node_connectivity``) and redundantly
  rigid (rigid, and rigid after deleting any one edge). Redundancy is a single SVD: an edge
  whose row is a *coloop* of the rigidity matrix (zero row in its left null space) is not
  redundant. On 2 or 3 vertices, global rigidity means the complete graph. Anchors must
  also contain 3 non-collinear points, otherwise a reflection (or rotation) of the whole
  network preserves every range. Limits: the criterion is *generic* — a special
  configuration (e.g. robots exactly collinear with anchors) can be worse than reported at
  ``positions``, which the Jacobian rank at ``positions`` then shows; the rigidity matrix
  is dense, so graphs above :data:`MAX_RIGIDITY_NODES` nodes are not tested
  (``globally_unique = None`` with a reason).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import networkx as nx
import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components

from coopdiag._validation import as_matrix, svd_rank
from coopdiag.errors import ArgumentError, DegenerateGeometryError, DimensionError

__all__ = [
    "GENERIC_SEED",
    "LocalizabilityReport",
    "PaperRuleReport",
    "check_anchor_geometry",
    "localizability",
    "paper_rule",
    "range_jacobian",
    "validate_pairs",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: Seed of the generic positions used when ``positions`` is not given.
GENERIC_SEED = 20170505
#: Largest graph (anchors + robots) for which the dense rigidity test is run.
MAX_RIGIDITY_NODES = 600
#: Relative tolerance on the anchors' second singular value for collinearity.
COLLINEAR_RTOL = 1e-9
#: Anchors (or a robot's partners) whose collinearity margin is below this are reported
#: near-degenerate when no noise level is given.
NEAR_COLLINEAR = 1e-2
#: Likelihood-ratio threshold of the mirror test, ``2 log(999)`` (false alarm 1e-3; the
#: same rule as :func:`coopdiag.cooperation.integrity.flip_threshold`).
MIRROR_GAP_MIN = 2.0 * math.log(999.0)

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


@dataclass(frozen=True)
class LocalizabilityReport:
    """Result of :func:`localizability`.

    Attributes
    ----------
    paper_rule : PaperRuleReport
        Algorithm 1 as printed (the paper's rule, labelled as such).
    n_unknowns : int
        2 per robot.
    n_equations : int
        Number of range equations (rows of ``pairs``).
    jacobian_rank : int
        Rank of the range Jacobian (tolerance in ``rank_tol``).
    rank_tol : float
        Singular-value tolerance used for ``jacobian_rank``.
    singular_values : ndarray
        Singular values of the range Jacobian, descending.
    locally_unique : bool
        ``jacobian_rank == n_unknowns``.
    globally_unique : bool or None
        Generic global rigidity of the anchored network (see module notes); None when the
        graph is too large for the dense test.
    generic_positions : bool
        True when the rank was evaluated at generic (seeded random) positions.
    unlocalizable : tuple of (int, str)
        Robots whose position is not determined, with the reason.
    ambiguous : tuple of int
        Robots with a discrete ambiguity (mirror image): ranges to only 2 nodes.
    reasons : tuple of str
        Human-readable explanation of every conclusion.
    anchor_margin : float
        Collinearity margin of the anchors: second over first singular value of the
        centred anchor matrix (0: collinear).
    partner_margin : tuple of float
        Per robot, the same margin of its range partners' positions (at ``positions``,
        or the generic ones; anchors and robots).
    mirror_gap : float or None
        With ``sigma``: the chi-square cost of the whole team's reflection across the
        anchors' best-fit line, ``sum_s (d_s(flip) - d_s)^2 / sigma^2`` at the
        positions; below ``2 log(999)`` the data cannot tell the mirror (near-degenerate).
    near_degenerate : bool
        The anchors are near collinear (``anchor_margin < NEAR_COLLINEAR`` without sigma,
        ``mirror_gap < 2 log(999)`` with it): ``globally_unique`` is then False.
    """

    paper_rule: PaperRuleReport
    n_unknowns: int
    n_equations: int
    jacobian_rank: int
    rank_tol: float
    singular_values: FloatArray = field(repr=False)
    locally_unique: bool
    globally_unique: bool | None
    generic_positions: bool
    unlocalizable: tuple[tuple[int, str], ...]
    ambiguous: tuple[int, ...]
    reasons: tuple[str, ...]
    anchor_margin: float = float("nan")
    partner_margin: tuple[float, ...] = ()
    mirror_gap: float | None = None
    near_degenerate: bool = False


def collinearity_margin(points: FloatArray) -> float:
    """Second over first singular value of the centred points (0 when collinear).

    Parameters
    ----------
    points : ndarray, shape (n, 2)

    Returns
    -------
    float
        In [0, 1]; 0 for fewer than 2 distinct points.
    """
    if points.shape[0] < 2:
        return 0.0
    sv = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
    return float(sv[1] / sv[0]) if sv[0] > 0 and sv.size > 1 else 0.0


def _mirror_gap(A: FloatArray, X: FloatArray, P: IntArray, sigma: float) -> float:
    """Chi-square gap of the team's reflection across the anchors' best-fit line."""
    c = A.mean(axis=0)
    _, _, vt = np.linalg.svd(A - c)
    e = vt[0]
    v = X - c
    Y = c + 2.0 * (v @ e)[:, None] * e - v
    nodes = np.vstack([A, X])
    flip = np.vstack([A, Y])
    d = np.hypot(*(nodes[P[:, 0]] - nodes[P[:, 1]]).T)
    df = np.hypot(*(flip[P[:, 0]] - flip[P[:, 1]]).T)
    return float(np.sum((df - d) ** 2) / sigma**2)


# --------------------------------------------------------------------------- helpers


def robot_name(robot: int, n_anchors: int) -> str:
    """Return ``"robot r (node a+r)"`` for messages."""
    return f"robot {robot} (node {n_anchors + robot})"


def check_anchor_geometry(anchors: FloatArray) -> None:
    """Raise :class:`DegenerateGeometryError` unless 3 anchors are non-collinear.

    Parameters
    ----------
    anchors : ndarray, shape (a, 2)
        Anchor (beacon) positions, validated finite.

    Raises
    ------
    DegenerateGeometryError
        Fewer than 3 anchors, or all anchors collinear/coincident: the second singular
        value of the centred anchor matrix is at most ``COLLINEAR_RTOL`` times the spread
        (or the spread is 0). Then a reflection of the whole network preserves every range.
    """
    a = anchors.shape[0]
    if a < 3:
        raise DegenerateGeometryError(
            f"anchors: expected at least 3 non-collinear anchors, received {a}; with fewer, "
            "a reflection (or rotation) of the team preserves every range. Add anchors."
        )
    centred = anchors - anchors.mean(axis=0)
    s = np.linalg.svd(centred, compute_uv=False)
    if s[0] == 0.0 or s[1] <= COLLINEAR_RTOL * s[0]:
        what = "coincident" if s[0] == 0.0 else "collinear"
        raise DegenerateGeometryError(
            f"anchors: expected 3 non-collinear anchors, received {a} {what} anchors "
            f"(singular values of the centred anchors {s.tolist()}); a reflection across "
            "their line preserves every range. Move one anchor off the line."
        )


def validate_pairs(
    pairs: ArrayLike, n_anchors: int, n_robots: int | None = None
) -> tuple[IntArray, int]:
    """Validate range pairs and infer the number of robots.

    Parameters
    ----------
    pairs : array_like, shape (m, 2)
        Integer node indices into ``[anchors..., robots...]``.
    n_anchors : int
        Number of anchors.
    n_robots : int, optional
        Number of robots; default ``max(pairs) + 1 - n_anchors``.

    Returns
    -------
    pairs : ndarray of intp, shape (m, 2)
    n_robots : int

    Raises
    ------
    DimensionError
        Not an (m, 2) integer array, an index that names no node, a self-pair, or an
        anchor-anchor pair (it carries no information about robots).
    """
    arr = np.asarray(pairs)
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] == 0:
        raise DimensionError(
            f"pairs: expected a non-empty (m, 2) integer array of node indices, received "
            f"shape {arr.shape}"
        )
    if arr.dtype.kind not in "iu":
        if arr.dtype.kind == "f" and np.all(np.isfinite(arr)) and np.all(arr == np.round(arr)):
            arr = arr.astype(np.intp)
        else:
            raise DimensionError(
                f"pairs: expected integer node indices, received dtype {arr.dtype}"
            )
    arr = arr.astype(np.intp, copy=True)
    if n_robots is None:
        n_robots = int(arr.max()) + 1 - n_anchors
        if n_robots < 1:
            raise DimensionError(
                f"pairs: expected indices of robots (>= {n_anchors}, after the {n_anchors} "
                f"anchors), received max index {int(arr.max())}"
            )
    n_nodes = n_anchors + n_robots
    bad = np.flatnonzero(np.any((arr < 0) | (arr >= n_nodes), axis=1))
    if bad.size:
        p = int(bad[0])
        raise DimensionError(
            f"pairs: expected node indices in [0, {n_nodes}) ({n_anchors} anchors + "
            f"{n_robots} robots), received pair {p} = {arr[p].tolist()}"
        )
    selfp = np.flatnonzero(arr[:, 0] == arr[:, 1])
    if selfp.size:
        p = int(selfp[0])
        raise DimensionError(
            f"pairs: expected two different nodes per pair, received pair {p} = "
            f"{arr[p].tolist()}"
        )
    aa = np.flatnonzero(np.all(arr < n_anchors, axis=1))
    if aa.size:
        p = int(aa[0])
        raise DimensionError(
            f"pairs: expected at least one robot per pair, received anchor-anchor pair {p} "
            f"= {arr[p].tolist()} (anchor distances are known; drop the pair)"
        )
    return arr, n_robots


def range_jacobian(
    anchors: FloatArray, positions: FloatArray, pairs: IntArray, *, fallback: bool = True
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


def generic_positions(anchors: FloatArray, n_robots: int, seed: int = GENERIC_SEED) -> FloatArray:
    """Seeded random robot positions in the anchors' bounding box, enlarged by 50 %.

    Parameters
    ----------
    anchors : ndarray, shape (a, 2)
    n_robots : int
    seed : int

    Returns
    -------
    ndarray, shape (n_robots, 2)
    """
    lo = anchors.min(axis=0)
    hi = anchors.max(axis=0)
    span = np.maximum(hi - lo, 1.0)
    centre = 0.5 * (lo + hi)
    rng = np.random.default_rng(seed)
    return np.asarray(centre + (rng.random((n_robots, 2)) - 0.5) * 1.5 * span, dtype=np.float64)


def _edge_graph(n_nodes: int, pairs: IntArray) -> sp.csr_matrix:
    data = np.ones(pairs.shape[0])
    g = sp.coo_matrix((data, (pairs[:, 0], pairs[:, 1])), shape=(n_nodes, n_nodes))
    return (g + g.T).tocsr()


def structural_problems(
    n_anchors: int, n_robots: int, pairs: IntArray
) -> tuple[list[tuple[int, str]], list[int]]:
    """Robots that cannot be localized for a structural (graph) reason, and mirror robots.

    Parameters
    ----------
    n_anchors, n_robots : int
    pairs : ndarray of int, shape (m, 2)
        Validated pairs.

    Returns
    -------
    problems : list of (robot, reason)
        Robots with no path to any anchor, or with fewer than 2 distinct range partners.
    mirror : list of int
        Robots with exactly 2 distinct range partners (a mirror image across the line
        through the partners preserves their ranges).
    """
    n_nodes = n_anchors + n_robots
    und = np.sort(pairs, axis=1)
    und = np.unique(und, axis=0)
    deg = np.bincount(und.ravel(), minlength=n_nodes)[n_anchors:]
    # anchors joined into one component (their distances are known)
    extra = np.column_stack([np.zeros(max(n_anchors - 1, 0), np.intp), np.arange(1, n_anchors)])
    g = _edge_graph(n_nodes, np.vstack([und, extra]) if extra.size else und)
    _, labels = connected_components(g, directed=False)
    anchor_label = labels[0]
    problems: list[tuple[int, str]] = []
    mirror: list[int] = []
    for ri in np.flatnonzero((labels[n_anchors:] != anchor_label) | (deg < 2)):
        r = int(ri)
        if deg[r] == 0:
            why = "appears in no range pair"
        elif labels[n_anchors + r] != anchor_label:
            why = "has no path of range pairs to any anchor"
        else:
            why = f"has only {int(deg[r])} range partner (needs at least 2 for 2 unknowns)"
        problems.append((r, why))
    bad = {r for r, _ in problems}
    mirror = [int(r) for r in np.flatnonzero(deg == 2) if int(r) not in bad]
    return problems, mirror


def null_space_robots(
    J: FloatArray, rank: int, n_robots: int, rtol: float = 1e-6
) -> list[int]:
    """Robots with a non-negligible component in the null space of ``J``.

    Parameters
    ----------
    J : ndarray, shape (m, 2k)
    rank : int
        Numerical rank of ``J``.
    n_robots : int
    rtol : float
        A robot is named when the norm of its 2 rows of the null-space basis exceeds
        ``rtol`` (the basis has orthonormal columns).

    Returns
    -------
    list of int
    """
    if rank >= 2 * n_robots:
        return []
    _, _, vt = np.linalg.svd(J, full_matrices=True)
    null = vt[rank:].T.reshape(n_robots, 2, -1)
    weight = np.sqrt(np.sum(null**2, axis=(1, 2)))
    return [int(r) for r in np.flatnonzero(weight > rtol)]


# --------------------------------------------------------------------------- paper rule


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


# --------------------------------------------------------------------------- rigidity


def _rigidity_matrix(pos: FloatArray, edges: IntArray) -> FloatArray:
    n = pos.shape[0]
    e = edges.shape[0]
    R = np.zeros((e, n, 2))
    d = pos[edges[:, 0]] - pos[edges[:, 1]]
    rows = np.arange(e)
    R[rows, edges[:, 0]] = d
    R[rows, edges[:, 1]] = -d
    return R.reshape(e, 2 * n)


def _globally_rigid(n_nodes: int, edges: IntArray, seed: int) -> tuple[bool, str]:
    """Generic global rigidity in the plane (Jackson–Jordán); returns (verdict, reason)."""
    if n_nodes <= 3:
        full = edges.shape[0] == n_nodes * (n_nodes - 1) // 2
        return full, ("complete graph" if full else "fewer than 3 vertices pairwise ranged")
    g: nx.Graph[int] = nx.Graph()
    g.add_nodes_from(range(n_nodes))
    g.add_edges_from(map(tuple, edges.tolist()))
    conn = nx.node_connectivity(g)
    if conn < 3:
        return False, (
            f"the anchored network is only {conn}-connected (needs 3): a partial reflection "
            "across a 2-vertex cut preserves every range"
        )
    pos = np.random.default_rng(seed).random((n_nodes, 2))
    R = _rigidity_matrix(pos, edges)
    u, s, _ = np.linalg.svd(R, full_matrices=True)
    tol = max(R.shape) * np.finfo(float).eps * s[0]
    r = int(np.sum(s > tol))
    if r < 2 * n_nodes - 3:
        return False, f"the anchored network is not rigid (rigidity rank {r} < {2 * n_nodes - 3})"
    left_null = u[:, r:]
    coloop = np.sqrt(np.sum(left_null**2, axis=1)) <= 1e-8
    if np.any(coloop):
        i = int(np.flatnonzero(coloop)[0])
        return False, (
            f"the anchored network is not redundantly rigid: removing edge "
            f"{edges[i].tolist()} makes it flexible"
        )
    return True, "3-connected and redundantly rigid (Jackson–Jordán)"


# --------------------------------------------------------------------------- public


def localizability(
    anchors: ArrayLike,
    n_robots: int,
    pairs: ArrayLike,
    positions: ArrayLike | None = None,
    sigma: float | None = None,
) -> LocalizabilityReport:
    """Decide whether range equations determine the robots' positions (docs/paper-notes.md L3).

    Parameters
    ----------
    anchors : array_like, shape (a, 2)
        Anchor (beacon) positions, finite.
    n_robots : int
        Number of robots k (unknowns: 2 k).
    pairs : array_like of int, shape (m, 2)
        Range equations as node indices into ``[anchors..., robots...]`` (as in
        :func:`coopdiag.localize`).
    positions : array_like, shape (k, 2), optional
        Robot positions at which to evaluate the Jacobian rank. Default: generic positions
        from the fixed seed :data:`GENERIC_SEED`.
    sigma : float, optional
        Range standard deviation (m): near-degenerate anchors are then judged by the
        mirror's chi-square gap at the positions instead of the margin
        :data:`NEAR_COLLINEAR`.

    Returns
    -------
    LocalizabilityReport
        Paper's rule (Algorithm 1 as printed) and the rigorous answer. Unlike
        :func:`coopdiag.localize`, collinear anchors or too few equations are *reported*,
        not raised.

    Raises
    ------
    DimensionError
        Malformed anchors, pairs (index naming no node, self-pair, anchor-anchor pair) or
        positions, or ``n_robots < 1``.
    """
    A = as_matrix(anchors, "anchors", cols=2)
    if isinstance(n_robots, bool) or not isinstance(n_robots, (int, np.integer)) or n_robots < 1:
        raise ArgumentError(f"n_robots: expected a positive integer, received {n_robots!r}")
    k = int(n_robots)
    a = A.shape[0]
    P, _ = validate_pairs(pairs, a, k)
    generic = positions is None
    X = generic_positions(A, k) if positions is None else as_matrix(
        positions, "positions", rows=k, cols=2
    )
    m = P.shape[0]
    reasons: list[str] = []
    rule = paper_rule(k, a)
    reasons.append(
        f"paper's rule (Algorithm 1 as printed, branch {rule.branch}): "
        f"{'resolved' if rule.resolved else 'not resolved'} with u = {rule.unknowns} "
        f"unknowns, e = {rule.equations} equations"
    )
    n_unknowns = 2 * k
    reasons.append(f"{m} equations for {n_unknowns} unknowns (2 per robot)")
    if m < n_unknowns:
        reasons.append("fewer equations than unknowns: positions cannot be unique")

    J = range_jacobian(A, X, P)
    rank, s, tol = svd_rank(J)
    where = "generic positions (fixed seed)" if generic else "the given positions"
    locally = rank == n_unknowns
    reasons.append(
        f"range Jacobian rank {rank} of {n_unknowns} at {where}: "
        + ("locally unique" if locally else "not locally unique")
    )

    problems, mirror = structural_problems(a, k, P)
    unloc: dict[int, str] = dict(problems)
    for r in null_space_robots(J, rank, k):
        unloc.setdefault(r, f"lies in the null space of the range Jacobian (rank {rank})")
    anchors_ok = True
    try:
        check_anchor_geometry(A)
    except DegenerateGeometryError as exc:
        anchors_ok = False
        reasons.append(str(exc))
        if locally:
            # every range is preserved by the reflection across the anchors' line
            mirror = list(range(k))

    anchor_margin = collinearity_margin(A)
    partner_margin: list[float] = []
    nodes = np.vstack([A, X])
    for r in range(k):  # report only, O(m) each
        partners = np.concatenate([P[P[:, 0] == a + r, 1], P[P[:, 1] == a + r, 0]])
        partner_margin.append(collinearity_margin(nodes[np.unique(partners)]))
    mirror_gap: float | None = None
    if sigma is not None:
        if not (np.isfinite(sigma) and sigma > 0):
            raise ArgumentError(f"sigma: expected a positive number, received {sigma!r}")
        mirror_gap = _mirror_gap(A, X, P, float(sigma))
        near = anchors_ok and mirror_gap < MIRROR_GAP_MIN
    else:
        near = anchors_ok and anchor_margin < NEAR_COLLINEAR
    if near:
        reasons.append(
            f"near-degenerate: the anchors are nearly collinear (margin {anchor_margin:.3g}"
            + (f", mirror cost gap {mirror_gap:.3g} < {MIRROR_GAP_MIN:.3g} at sigma = "
               f"{sigma:g} m" if mirror_gap is not None else f" < {NEAR_COLLINEAR:g}")
            + "): the team's reflection across their line fits the ranges within noise"
        )
    for r, pm in enumerate(partner_margin):
        if pm < NEAR_COLLINEAR and r not in unloc:
            reasons.append(
                f"{robot_name(r, a)}: its range partners are nearly collinear (margin "
                f"{pm:.3g}): its mirror image across their line nearly fits"
            )

    globally: bool | None
    if not locally:
        globally = False
    elif a + k > MAX_RIGIDITY_NODES:
        globally = None
        reasons.append(
            f"global uniqueness not tested: {a + k} nodes > {MAX_RIGIDITY_NODES} (dense test)"
        )
    else:
        und = np.unique(np.sort(P, axis=1), axis=0)
        clique = np.array(
            [(i, j) for i in range(a) for j in range(i + 1, a)], dtype=np.intp
        ).reshape(-1, 2)
        edges = np.vstack([und, clique])
        verdict, why = _globally_rigid(a + k, edges, GENERIC_SEED)
        globally = verdict and anchors_ok and not near
        reasons.append(
            ("globally unique: " if globally else "not globally unique: ")
            + (why if anchors_ok or not verdict else "anchors are collinear")
            + ("; but near-degenerate (above)" if verdict and near else "")
        )
    if not anchors_ok and locally:
        reasons.append(
            "every robot has a mirror image: the reflection across the anchors' line "
            "preserves every range"
        )
    else:
        for r in mirror:
            if r not in unloc:
                reasons.append(
                    f"{robot_name(r, a)} ranges to only 2 nodes: its mirror image across "
                    "their line fits the same ranges"
                )
    for r, why in sorted(unloc.items()):
        reasons.append(f"{robot_name(r, a)} is not localizable: {why}")
    return LocalizabilityReport(
        paper_rule=rule,
        n_unknowns=n_unknowns,
        n_equations=m,
        jacobian_rank=rank,
        rank_tol=tol,
        singular_values=s,
        locally_unique=locally,
        globally_unique=globally,
        generic_positions=generic,
        unlocalizable=tuple(sorted(unloc.items())),
        ambiguous=tuple(sorted(set(mirror) - set(unloc))),
        reasons=tuple(reasons),
        anchor_margin=anchor_margin,
        partner_margin=tuple(partner_margin),
        mirror_gap=mirror_gap,
        near_degenerate=bool(near),
    )
