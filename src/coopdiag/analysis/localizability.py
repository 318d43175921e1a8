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
  group that it ranges to), whatever its size
  (:func:`coopdiag.analysis.mirror_groups.flip_groups`:
  every 2-node attachment up to 105 nodes, 3-node cuts up to 60 nodes, larger attachments
  up to 16 robots and 64 nodes; at most 256 groups beyond the 2-node ones) (``groups``);
  a group on 2 nodes is an exact mirror at any positions (docs/paper-notes.md L14);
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
incomplete (limits above, or more than 256 groups) a verdict that would be True is None
with the reason. For the review's layout (a robot ranging to beacons (0,0), (10,0) and to
a robot at (5, 1e-3)) the margin is ``1e-3 / sqrt(75) = 1.15e-4``.
"""

from __future__ import annotations

import math
from itertools import combinations

import networkx as nx
import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation import as_matrix, as_real_array, svd_rank
from coopdiag.analysis._loc_report import FlipGroup, LocalizabilityReport
from coopdiag.analysis.flips import collinearity_margin, range_jacobian, reflect, reflection_gap
from coopdiag.analysis.mirror_groups import ANALYSIS_MAX_GROUPS, GROUP_SCREEN, flip_groups
from coopdiag.analysis.mirror_search import refined_alternative
from coopdiag.analysis.paper_rule import PAPER_INCONSISTENCIES, PaperRuleReport, paper_rule
from coopdiag.analysis.range_network import (
    COLLINEAR_RTOL,
    GENERIC_SEED,
    _partners,
    check_anchor_geometry,
    generic_positions,
    null_space_robots,
    robot_name,
    structural_problems,
    validate_pairs,
)
from coopdiag.errors import ArgumentError, DegenerateGeometryError, DimensionError

__all__ = [
    "GENERIC_SEED",
    "MIRROR_GAP_MIN",
    "NEAR_COLLINEAR",
    "PAPER_INCONSISTENCIES",
    "FlipGroup",
    "LocalizabilityReport",
    "PaperRuleReport",
    "check_anchor_geometry",
    "generic_positions",
    "localizability",
    "null_space_robots",
    "paper_rule",
    "range_jacobian",
    "robot_name",
    "structural_problems",
    "validate_pairs",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: Largest graph (anchors + robots) for which the dense rigidity test is run.
MAX_RIGIDITY_NODES = 600
#: Anchors, a robot's partners or a group's attachment nodes whose collinearity margin
#: is below this are reported near-degenerate (with or without a noise level).
NEAR_COLLINEAR = 1e-2
#: Likelihood-ratio threshold of the mirror test, ``2 log(999)`` (false alarm 1e-3; the
#: same rule as :func:`coopdiag.cooperation.integrity.flip_threshold`).
MIRROR_GAP_MIN = 2.0 * math.log(999.0)
#: Joint flips are tried for every pair of this many robots (lowest partner margins).
PAIR_ROBOTS = 8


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


def _check_apart(A: FloatArray, X: FloatArray, P: NDArray[np.intp]) -> None:
    """Refuse positions where two ranged nodes coincide: their range has no derivative.

    Coincident within ``1e-9`` of the nodes' spread (the rank test's relative level).
    """
    N = np.vstack([A, X])
    scale = max(float(np.ptp(N, axis=0).max()), 1e-300)
    d = np.hypot(*(N[P[:, 0]] - N[P[:, 1]]).T)
    bad = np.flatnonzero(d <= 1e-9 * scale)
    if bad.size:
        i, j = (int(v) for v in P[bad[0]])
        a = A.shape[0]

        def name(q: int) -> str:
            return f"anchor {q}" if q < a else robot_name(q - a, a)

        raise DegenerateGeometryError(
            f"localizability: {name(i)} and {name(j)} are ranged to each "
            f"other but coincide at the given positions ({N[i, 0]:g}, {N[i, 1]:g}): the "
            f"range between them has no direction there, so the rank test is undefined "
            f"({bad.size} such range(s)); pass positions where ranged nodes are apart, or "
            "positions=None for generic ones")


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
    DegenerateGeometryError
        Two ranged nodes coincide at the given ``positions`` (the range has no derivative
        there).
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
    if not generic:
        _check_apart(A, X, P)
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
    search = flip_groups(a, k, P, nodes, max_groups=ANALYSIS_MAX_GROUPS)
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
