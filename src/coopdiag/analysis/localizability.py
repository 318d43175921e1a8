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

Near-degenerate geometry (docs/paper-notes.md, "Localizability: partner and group margins")
--------------------------------------------------------------------------------------------
Generic rigidity says nothing about a layout that is *close* to a degenerate one: a set of
nodes whose attachment is nearly collinear has a mirror image that nearly fits the ranges.
These flips are examined at ``positions`` (or the generic ones), each by its margin and,
with ``sigma``, by the cost of its *refined* mirror (:mod:`coopdiag.analysis.flips`,
:mod:`coopdiag.analysis.mirror_search`):

* the whole team across the anchors' best-fit line (``anchor_margin``, ``mirror_gap``);
* each robot alone across the best-fit line of its distinct range partners, anchors and
  robots (``partner_margin``, ``partner_gap``);
* each group of >= 2 robots across the line of its attachment (every node outside the
  group that it ranges to), whatever its size (:func:`coopdiag.analysis.flips.flip_groups`:
  2- and 3-node cuts up to 60 nodes, larger attachments up to 16 robots and 64 nodes)
  (``groups``);
* with ``sigma``, pairs of the :data:`PAIR_ROBOTS` robots of lowest partner margin
  (at most 0.25), each across its own partners' line, refined together.

The **margin** of a point set is ``s_2 / s_1``, the second over the first singular value of
the centred points: their width across the best-fit line relative to their length along
it, 0 when collinear, unchanged by rotation, translation and scaling. The **gap** is the
chi-square cost ``sum_s (d_s(Y) - d_s)^2 / sigma^2`` of the reflected configuration
refined on the exact ranges (no larger than the bare reflection's); ``inf`` when the
refinement returns within 4 Cramér–Rao standard deviations of the positions (the mirror is
the same solution, e.g. a robot on its partners' line). A flip is *exact* when it preserves
every range (2 partners or attachment nodes, or a margin at most :data:`COLLINEAR_RTOL` =
1e-9): the robots go to ``ambiguous``. It is *near-degenerate* when the margin is below
:data:`NEAR_COLLINEAR` (1e-2), or, with ``sigma``, the gap is below :data:`MIRROR_GAP_MIN`
= ``2 log(999)`` = 13.8 (likelihood ratio of 999: the same rule as the localizer's flip
test); either makes ``near_degenerate`` True and ``globally_unique`` False, the robots the
refined mirror moves (all robots for nearly collinear anchors) listed in
``near_degenerate_robots``. The margin rule always applies: the refinement is local, so a
large gap alone does not clear a nearly collinear attachment. When the group search is
incomplete (limits above, or more than 32 groups) a verdict that would be True is None
with the reason. For the review's layout (a robot ranging to beacons (0,0), (10,0) and to
a robot at (5, 1e-3)) the margin is ``1e-3 / sqrt(75) = 1.15e-4``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import combinations

import networkx as nx
import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components

from coopdiag._validation import as_matrix, as_real_array, check_int, svd_rank
from coopdiag.analysis.flips import (
    GROUP_SCREEN,
    collinearity_margin,
    flip_groups,
    range_jacobian,
    reflect,
    reflection_gap,
)
from coopdiag.analysis.mirror_search import refined_alternative
from coopdiag.errors import ArgumentError, DegenerateGeometryError, DimensionError

__all__ = [
    "GENERIC_SEED",
    "MIRROR_GAP_MIN",
    "NEAR_COLLINEAR",
    "FlipGroup",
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
#: Anchors, a robot's partners or a group's attachment nodes whose collinearity margin
#: is below this are reported near-degenerate (with or without a noise level).
NEAR_COLLINEAR = 1e-2
#: Likelihood-ratio threshold of the mirror test, ``2 log(999)`` (false alarm 1e-3; the
#: same rule as :func:`coopdiag.cooperation.integrity.flip_threshold`).
MIRROR_GAP_MIN = 2.0 * math.log(999.0)
#: Joint flips are tried for every pair of this many robots (lowest partner margins).
PAIR_ROBOTS = 8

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
class FlipGroup:
    """A robot group that hangs on the rest of the network through its attachment nodes.

    Attributes
    ----------
    robots : tuple of int
        The group's robots (0-based among robots).
    attachment : tuple of int
        The nodes (into ``[anchors..., robots...]``) outside the group that it ranges to.
    margin : float
        Collinearity margin of the attachment at the positions (0 for 2 nodes).
    gap : float or None
        With ``sigma``: chi-square cost of the group's reflection across the attachment's
        best-fit line, refined (module notes; ``inf``: it refines back onto the positions).
    exact : bool
        The reflection preserves every range: 2 attachment nodes, or collinear ones
        (margin at most ``COLLINEAR_RTOL``).
    near_degenerate : bool
        Not exact, but the margin is below ``NEAR_COLLINEAR`` or the gap below
        ``MIRROR_GAP_MIN``.
    """

    robots: tuple[int, ...]
    attachment: tuple[int, ...]
    margin: float
    gap: float | None
    exact: bool
    near_degenerate: bool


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
        graph is too large for the dense test, or the group-flip search was incomplete
        (a reason says so).
    generic_positions : bool
        True when the rank was evaluated at generic (seeded random) positions.
    unlocalizable : tuple of (int, str)
        Robots whose position is not determined, with the reason.
    ambiguous : tuple of int
        Robots with an exact discrete ambiguity (a mirror image that preserves every
        range): ranges to only 2 nodes, partners collinear at the positions, or member of a
        group attached through 2 nodes or 3 collinear ones (module notes).
    reasons : tuple of str
        Human-readable explanation of every conclusion.
    anchor_margin : float
        Collinearity margin of the anchors (:func:`coopdiag.analysis.flips.collinearity_margin`:
        second over first singular value of the centred anchor matrix; 0: collinear).
    partner_margin : tuple of float
        Per robot, the same margin of its distinct range partners (anchors and robots, the
        robots at ``positions`` or the generic ones); 0 with fewer than 3 partners.
    mirror_gap : float or None
        With ``sigma``: the chi-square cost of the whole team's reflection across the
        anchors' best-fit line, refined (every robot free; module notes; ``inf``: same
        solution). The bare reflection's cost when not locally unique or anchors collinear.
    partner_gap : tuple of float or None
        With ``sigma``: per robot, the chi-square cost of reflecting that robot alone
        across its partners' best-fit line, refined (the others in place; ``inf``: it
        refines back onto its position); NaN for an unlocalizable robot. None without
        ``sigma``.
    groups : tuple of FlipGroup
        Robot groups (2 or more robots) attached to the rest through 2 or 3 nodes, or
        through 4 or more nearly collinear ones (margin <= 0.25), each with its
        attachment's margin and, with ``sigma``, its refined reflection's gap.
    near_degenerate_robots : tuple of int
        Robots whose mirror *nearly* fits (not exactly: those are in ``ambiguous``): their
        partners, or the attachment of a group they belong to, have a margin in
        ``(COLLINEAR_RTOL, NEAR_COLLINEAR)``, or (with ``sigma``) the reflection's gap is
        below ``MIRROR_GAP_MIN = 2 log(999)`` (13.8).
    near_degenerate : bool
        The anchors are near collinear (margin below :data:`NEAR_COLLINEAR`, or with sigma
        ``mirror_gap`` below :data:`MIRROR_GAP_MIN`) or ``near_degenerate_robots`` is not
        empty: ``globally_unique`` is then False.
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
    partner_gap: tuple[float, ...] | None = None
    groups: tuple[FlipGroup, ...] = ()
    near_degenerate_robots: tuple[int, ...] = ()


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
        value of the centred anchor matrix is at most ``COLLINEAR_RTOL`` times the spread,
        or the spread (its first singular value) is at most ``COLLINEAR_RTOL`` times
        ``max(1 m, largest |coordinate|)`` (anchors within a nanometre of each other are
        one point, whatever their shape). Then a reflection (or a rotation) of the whole
        network preserves every range.
    """
    a = anchors.shape[0]
    if a < 3:
        raise DegenerateGeometryError(
            f"anchors: expected at least 3 non-collinear anchors, received {a}; with fewer, "
            "a reflection (or rotation) of the team preserves every range. Add anchors."
        )
    centred = anchors - anchors.mean(axis=0)
    s = np.linalg.svd(centred, compute_uv=False)
    size = max(1.0, float(np.abs(anchors).max()))
    if s[0] <= COLLINEAR_RTOL * size or s[1] <= COLLINEAR_RTOL * s[0]:
        if s[0] <= COLLINEAR_RTOL * size:
            raise DegenerateGeometryError(
                f"anchors: expected 3 non-collinear anchors, received {a} coincident anchors "
                f"(all within {s[0]:.3g} m of {anchors[0].tolist()}); they coincide, so a "
                "rotation about that point preserves every range. Move two anchors apart, "
                "off one line."
            )
        raise DegenerateGeometryError(
            f"anchors: expected 3 non-collinear anchors, received {a} collinear anchors "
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
        Not an (m, 2) array, an index that names no node, a self-pair, or an
        anchor-anchor pair (it carries no information about robots).
    ArgumentError
        Indices that are not integers (strings, ``0.5``); ``n_robots`` not an
        integer >= 1.
    """
    if n_robots is not None:
        check_int(n_robots, "n_robots", low=1)
    if pairs is None or isinstance(pairs, (str, bytes)):
        raise ArgumentError(f"pairs: expected an (m, 2) integer array of node indices, "
                            f"received {pairs!r}")
    arr = np.asarray(pairs)
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] == 0:
        raise DimensionError(
            f"pairs: expected a non-empty (m, 2) integer array of node indices, received "
            f"shape {arr.shape}"
        )
    if arr.dtype.kind not in "iu":
        if arr.dtype.kind == "f" and np.all(np.isfinite(arr)) and np.all(arr == np.round(arr)):
            arr = arr.astype(np.intp)
        else:  # the wrong type (docs/architecture.md, "Errors")
            raise ArgumentError(
                f"pairs: expected integer node indices, received dtype {arr.dtype}"
                + ("" if arr.dtype.kind != "f" else
                   f" with non-integer or non-finite values (e.g. "
                   f"{float(arr[~(arr == np.round(arr))][0])!r})")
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
    widest = float(np.max(hi - lo))
    # scale-free: each side at least 5 % of the widest (1 m when the anchors coincide)
    span = np.maximum(hi - lo, 0.05 * widest if widest > 0 else 1.0)
    centre = 0.5 * (lo + hi)
    rng = np.random.default_rng(seed)
    return np.asarray(centre + (rng.random((n_robots, 2)) - 0.5) * 1.5 * span, dtype=np.float64)


def _partners(P: IntArray, node: int) -> IntArray:
    """Distinct range partners of ``node``."""
    return np.unique(np.concatenate([P[P[:, 0] == node, 1], P[P[:, 1] == node, 0]]))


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
        Range standard deviation (m), a positive finite number: the team's, each robot's
        and each group's reflection is then also judged by its chi-square cost gap at the
        positions (below :data:`MIRROR_GAP_MIN`: near-degenerate), in addition to the
        margin rule :data:`NEAR_COLLINEAR` (module notes).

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
        positions.
    ArgumentError
        ``n_robots < 1``, or ``sigma`` not a positive finite number.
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

    sig = _check_sigma(sigma)
    nodes = np.vstack([A, X])
    # refined mirrors (docs/paper-notes.md L10): only with sigma, at a locally unique point
    fis = J.T @ J
    fis_pinv = np.asarray(np.linalg.pinv(fis), dtype=np.float64)
    refine = sig is not None and locally and anchors_ok

    def gap_of(moved: IntArray, line: IntArray) -> tuple[float | None, np.ndarray]:
        """Refined gap of reflecting robots ``moved`` across the line of nodes ``line``."""
        if sig is None:
            return None, np.zeros(k, dtype=bool)
        if not refine:
            return reflection_gap(nodes, P, a + moved, line, sig), np.zeros(k, dtype=bool)
        start = reflect(nodes[a + moved], nodes[line])
        g, disp, _ = refined_alternative(nodes, P, a, moved, start, sig, fis_pinv, fis)
        return g, disp

    anchor_margin = collinearity_margin(A)
    mirror_gap, team_disp = gap_of(np.arange(k), np.arange(a))
    exact: dict[int, str] = {}  # robots with an exact mirror at the positions
    near_r: dict[int, str] = {}
    near = False
    if anchors_ok and anchor_margin < NEAR_COLLINEAR:
        near = True  # every robot, as when the anchors are exactly collinear
        what = "the anchors are nearly collinear (" + _margin_text(anchor_margin, mirror_gap, sig)
        reasons.append("near-degenerate: " + what + "): the team's reflection across their "
                       "line fits the ranges within noise")
        near_r.update(dict.fromkeys(range(k), what))
    elif anchors_ok and _is_near(anchor_margin, mirror_gap):
        # the refined team mirror is a second solution: name the robots it moves
        what = ("the team's reflection across the anchors' line refines to a second solution "
                "(" + _margin_text(anchor_margin, mirror_gap, sig))
        near = not refine
        for r in (np.flatnonzero(team_disp).tolist() if refine else range(k)):
            near_r[r] = what
        if not refine:
            reasons.append("near-degenerate: " + what + ")")
    partner_margin: list[float] = []
    partner_gap: list[float] = []
    for r in range(k):  # analysis, not a hot path: O(m) per robot
        partners = np.unique(np.concatenate([P[P[:, 0] == a + r, 1], P[P[:, 1] == a + r, 0]]))
        pm = collinearity_margin(nodes[partners])
        partner_margin.append(pm)
        if r in unloc or partners.size < 2:
            partner_gap.append(math.nan)
            continue
        g, _ = gap_of(np.array([r], dtype=np.intp), partners)
        partner_gap.append(math.nan if g is None else g)
        if partners.size == 2 or not anchors_ok:
            continue  # an exact mirror already (2 partners, or collinear anchors)
        if pm <= COLLINEAR_RTOL:
            exact[r] = f"its {partners.size} range partners are collinear at {where}"
        elif _is_near(pm, g):
            near_r[r] = "its range partners are nearly collinear (" + _margin_text(pm, g, sig)
    groups: list[FlipGroup] = []
    search = flip_groups(a, k, P, nodes)
    if not search.complete:
        reasons.append("group flips not fully searched: " + search.reason)
    for C, S in search.groups:
        if any(int(c) in unloc for c in C):
            continue
        gm = collinearity_margin(nodes[S])
        gg, gdisp = gap_of(C, S)
        is_exact = S.size == 2 or gm <= COLLINEAR_RTOL
        is_near = not is_exact and _is_near(gm, gg)
        groups.append(FlipGroup(tuple(int(c) for c in C), tuple(int(v) for v in S), gm, gg,
                                is_exact, is_near))
        what = f"robots {[int(c) for c in C]} hang on the rest through nodes {S.tolist()}"
        by_margin = gm < NEAR_COLLINEAR or not refine
        for c in map(int, C):
            if is_exact and anchors_ok:
                exact.setdefault(c, what + (" (2 nodes)" if S.size == 2 else ", collinear"))
            elif is_near and by_margin:
                near_r.setdefault(c, what + ", nearly collinear (" + _margin_text(gm, gg, sig))
            elif is_near and gdisp[c]:  # only the robots the refined mirror moves
                near_r.setdefault(c, what + "; their reflection refines to a second "
                                  "solution (" + _margin_text(gm, gg, sig))
    if refine and sig is not None:
        # joint flips: pairs of the PAIR_ROBOTS robots of lowest partner margin below the
        # screen, each reflected across its own partners' line, refined together
        low = [r for r in np.argsort(partner_margin, kind="stable").tolist()
               if partner_margin[r] <= GROUP_SCREEN and r not in unloc][:PAIR_ROBOTS]
        for r1, r2 in combinations(sorted(low), 2):
            moved = np.array([r1, r2], dtype=np.intp)
            start = np.vstack([
                reflect(nodes[[a + r]], nodes[_partners(P, a + r)]) for r in (r1, r2)
            ])
            g, disp, _ = refined_alternative(nodes, P, a, moved, start, sig, fis_pinv, fis)
            if g < MIRROR_GAP_MIN:
                for c in np.flatnonzero(disp).tolist():
                    near_r.setdefault(
                        c, f"robots {[r1, r2]} flipped together across their partners' lines "
                        f"refine to a second solution (flip cost gap {g:.3g} < "
                        f"{MIRROR_GAP_MIN:.3g} at sigma = {sig:g} m"
                    )
    near_robots = sorted(set(near_r) - set(exact) - set(mirror) - set(unloc))
    for r in near_robots:
        reasons.append(
            f"{robot_name(r, a)} is near-degenerate: {near_r[r]}): its mirror image "
            "nearly fits the ranges"
        )
    mirror = sorted(set(mirror) | set(exact))
    near = near or bool(near_robots)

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
        exact_here = bool(set(exact) - set(unloc)) and anchors_ok
        globally = verdict and anchors_ok and not near and not exact_here
        if globally and not search.complete:
            globally = None
            why += "; but the group-flip search was not complete (above): not decided"
        reasons.append(
            ("globally unique: " if globally else "not globally unique: ")
            + (why if anchors_ok or not verdict else "anchors are collinear")
            + ("; but near-degenerate (above)" if verdict and near else "")
            + ("; but a mirror image fits exactly at the positions (below)"
               if verdict and exact_here else "")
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
                    f"{robot_name(r, a)}: "
                    + exact.get(r, "ranges to only 2 nodes")
                    + ": its mirror image across their line fits the same ranges"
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
        partner_gap=None if sig is None else tuple(partner_gap),
        groups=tuple(groups),
        near_degenerate_robots=tuple(near_robots),
    )


def _check_sigma(sigma: float | None) -> float | None:
    """``sigma`` as a positive finite float, or None."""
    if sigma is None:
        return None
    bad = isinstance(sigma, bool | np.bool_)
    if not bad:
        try:
            val = as_real_array(sigma, "sigma")
        except (ArgumentError, DimensionError):
            bad = True
        else:
            bad = val.ndim != 0 or not (0.0 < float(val) < math.inf)
    if bad:
        raise ArgumentError(
            f"sigma: expected the range standard deviation in metres (a positive finite "
            f"number), received {sigma!r}; pass None to judge by the margin alone"
        )
    return float(sigma)


def _is_near(margin: float, gap: float | None) -> bool:
    """Near-degenerate: margin below NEAR_COLLINEAR, or the reflection gap below MIRROR_GAP_MIN."""
    return margin < NEAR_COLLINEAR or (gap is not None and gap < MIRROR_GAP_MIN)


def _margin_text(margin: float, gap: float | None, sigma: float | None) -> str:
    """``margin 1.2e-04 < 0.01, flip cost gap 3e-04 < 13.8 at sigma = 0.1 m``."""
    text = f"margin {margin:.3g}" + (f" < {NEAR_COLLINEAR:g}" if margin < NEAR_COLLINEAR else "")
    if gap is not None:
        text += f", flip cost gap {gap:.3g}" + (
            f" < {MIRROR_GAP_MIN:.3g}" if gap < MIRROR_GAP_MIN else "") + f" at sigma = {sigma:g} m"
    return text
