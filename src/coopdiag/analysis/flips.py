"""Mirror flips of a planar range network: collinearity margins, reflections, cut groups.

A set of nodes that is moved rigidly while the rest stays put preserves every range when
it is reflected across a line through all the nodes it is ranged to (its *attachment*):
a single robot across the line of its range partners, the whole team across the anchors'
line, a group of robots across the line of the nodes through which it hangs on the rest
of the network (its attachment: every node outside the group that it ranges to, any
number; :func:`flip_groups`). When the attachment is only *nearly* collinear, the reflection
nearly preserves the ranges: the mirror fits the data within noise (docs/paper-notes.md,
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
from dataclasses import dataclass
from itertools import combinations
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components

__all__ = [
    "CUT_SEARCH_BRUTE",
    "CUT_SEARCH_MAX_NODES",
    "GROUP_SCREEN",
    "MAX_GROUPS",
    "SUBSET_MAX_NODES",
    "SUBSET_MAX_ROBOTS",
    "GroupSearch",
    "collinearity_margin",
    "cut_groups",
    "flip_groups",
    "range_jacobian",
    "reflect",
    "reflection_gap",
]

FloatArray = NDArray[np.float64]

#: Largest anchored graph (anchors + robots) searched for 2- and 3-vertex cuts.
CUT_SEARCH_MAX_NODES = 60
#: Up to this many nodes every 2- and 3-node set is tried (else minimum cuts only).
CUT_SEARCH_BRUTE = 12
#: Most robot groups kept (the smallest groups first).
MAX_GROUPS = 32
#: Every connected robot set is examined (attachments of any size) up to this many robots
#: and :data:`SUBSET_MAX_NODES` nodes (bit masks of one 64-bit word).
SUBSET_MAX_ROBOTS = 16
SUBSET_MAX_NODES = 64
#: A group attached through 4 or more nodes is kept only when the known nodes of its
#: attachment have a collinearity margin at most this (the integrity checks' screen).
GROUP_SCREEN = 0.25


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


def cut_groups(
    n_anchors: int,
    n_robots: int,
    pairs: NDArray[np.intp],
    anchors: FloatArray | None = None,
    *,
    limit: bool = True,
) -> list[tuple[NDArray[np.intp], NDArray[np.intp]]]:
    """Robot groups attached to the rest of the network through 2 or 3 nodes.

    The anchors are joined into a clique (their distances are known). When removing the
    nodes ``S`` (2 or 3 of them) leaves a group ``C`` of at least 2 robots without a path
    to the remaining anchors, reflecting ``C`` across the line of ``S`` preserves every
    range when ``S`` is collinear (always for 2 nodes): a mirror ambiguity of the group,
    exact or near. Up to :data:`CUT_SEARCH_BRUTE` nodes every set of 2 and 3 nodes is
    tried; above, only the minimum vertex cuts (networkx ``all_node_cuts``) when the
    graph's vertex connectivity is at most 3 (a 4-connected graph has no such group);
    above :data:`CUT_SEARCH_MAX_NODES` nodes none is searched (the team-wide and
    single-robot flip tests still run). At most :data:`MAX_GROUPS` groups, the smallest
    first. A cut made of all the anchors is skipped (that is the team-wide flip).

    With ``anchors`` (their positions), the groups of :func:`flip_groups` are returned
    instead: also those hanging off 4 or more nodes whose anchors are nearly collinear
    (the robots' positions are not known at set-up).

    Parameters
    ----------
    n_anchors, n_robots : int
    pairs : ndarray of int, shape (m, 2)
        Validated node pairs.
    anchors : ndarray, shape (n_anchors, 2), optional
        Anchor positions: screen the attachments of 4 or more nodes (:func:`flip_groups`).
    limit : bool
        Keep at most :data:`MAX_GROUPS` groups.

    Returns
    -------
    list of (robots of C, nodes of S)
        Robot indices (0-based among robots) of each group and the node indices
        (into ``[anchors..., robots...]``) of its attachment.
    """
    import networkx as nx

    a, k = n_anchors, n_robots
    n = a + k
    if anchors is not None:
        known = np.full((n, 2), np.nan)
        known[:a] = anchors
        return flip_groups(a, k, pairs, known).groups
    if n > CUT_SEARCH_MAX_NODES:
        return []
    adj = np.zeros((n, n), dtype=bool)
    adj[pairs[:, 0], pairs[:, 1]] = adj[pairs[:, 1], pairs[:, 0]] = True
    adj[:a, :a] = True
    np.fill_diagonal(adj, False)
    if n <= CUT_SEARCH_BRUTE:
        sets: list[tuple[int, ...]] = [S for size in (2, 3) for S in combinations(range(n), size)]
    else:
        g: Any = nx.from_numpy_array(adj.astype(np.int8))
        conn = int(nx.node_connectivity(g))
        if conn >= 4 or conn < 1:
            return []
        sets = [tuple(sorted(c)) for c in nx.all_node_cuts(g, k=conn) if len(c) <= 3]
    seen: dict[tuple[int, ...], tuple[NDArray[np.intp], NDArray[np.intp]]] = {}
    for S in sets:
        if sum(c < a for c in S) == a:
            continue  # no anchor left: the team-wide flip (tested apart)
        keep = np.ones(n, dtype=bool)
        keep[list(S)] = False
        idx = np.flatnonzero(keep)
        _, lab = connected_components(sp.csr_matrix(adj[np.ix_(idx, idx)]), directed=False)
        anchor_labels = set(lab[idx < a].tolist())
        for c in set(lab.tolist()) - anchor_labels:
            C = idx[lab == c] - a
            key = tuple(C.tolist())
            if C.size >= 2 and key not in seen:
                seen[key] = (C.astype(np.intp), np.asarray(S, dtype=np.intp))
    groups = sorted(seen.values(), key=lambda g: g[0].size)
    return groups[:MAX_GROUPS] if limit else groups


@dataclass(frozen=True)
class GroupSearch:
    """Result of :func:`flip_groups`.

    Attributes
    ----------
    groups : list of (robots of C, nodes of S)
        As :func:`cut_groups`.
    complete : bool
        Every group with a (nearly) collinear attachment was examined: False when the
        network is too large for a search (``reason`` says which) or groups were dropped
        beyond :data:`MAX_GROUPS`.
    reason : str
        Why the search is incomplete ("" when complete).
    """

    groups: list[tuple[NDArray[np.intp], NDArray[np.intp]]]
    complete: bool
    reason: str


def _popcount(x: NDArray[np.uint64]) -> NDArray[np.int64]:
    """Number of set bits of each 64-bit word."""
    b = x.view(np.uint8).reshape((*x.shape, 8))
    counts: NDArray[np.int64] = np.unpackbits(b, axis=-1).sum(axis=-1).astype(np.int64)
    return counts


def _subset_groups(
    a: int, k: int, adj: NDArray[np.bool_], known: FloatArray | None
) -> list[tuple[NDArray[np.intp], NDArray[np.intp]]]:
    """Connected robot sets whose attachment has 4 or more nodes, screened by collinearity.

    Every robot subset ``C`` (bit masks, ``2^k - 1`` of them, vectorized): its
    attachment ``S = N(C) \\ C`` (all nodes outside ``C`` that ``C`` ranges to), kept when
    ``C`` is connected, ``|S| >= 4``, ``S`` is not every anchor with ``C`` the whole team
    (the team flip), and the nodes of ``S`` whose position is known (``known``: (n, 2),
    NaN rows unknown) number at least 2 with margin at most :data:`GROUP_SCREEN`.
    """
    n = a + k
    one = np.uint64(1)
    adjm = np.array([sum(1 << int(j) for j in np.flatnonzero(adj[i])) for i in range(n)],
                    dtype=np.uint64)
    sub = np.arange(1, 1 << k, dtype=np.uint64)
    cn = sub << np.uint64(a)
    nb = np.zeros_like(sub)
    for r in range(k):  # set-up, over the robots (vectorized over the 2^k subsets)
        nb |= np.where((sub >> np.uint64(r)) & one, adjm[a + r], np.uint64(0))
    S = nb & ~cn
    keep = (_popcount(sub) >= 2) & (_popcount(S) >= 4)
    all_anchors = np.uint64((1 << a) - 1)
    team = sub == np.uint64((1 << k) - 1)
    keep &= ~(team & ((S & all_anchors) == all_anchors))
    sub, cn, S = sub[keep], cn[keep], S[keep]
    reach = cn & (~cn + one)  # the lowest robot of each set
    for _ in range(k):
        step = reach.copy()
        for r in range(k):
            step |= np.where((reach >> np.uint64(a + r)) & one, adjm[a + r], np.uint64(0))
        reach = step & cn
    conn = reach == cn
    sub, S = sub[conn], S[conn]
    if known is not None and sub.size:
        ok = np.all(np.isfinite(known), axis=1)
        cnt = np.zeros(sub.size)
        sx = np.zeros(sub.size)
        sy = np.zeros(sub.size)
        sxx = np.zeros(sub.size)
        sxy = np.zeros(sub.size)
        syy = np.zeros(sub.size)
        for v in np.flatnonzero(ok):  # over the known nodes, vectorized over the sets
            w = ((S >> np.uint64(v)) & one).astype(np.float64)
            x, y = known[v]
            cnt += w
            sx += w * x
            sy += w * y
            sxx += w * x * x
            sxy += w * x * y
            syy += w * y * y
        c = np.maximum(cnt, 1.0)
        cxx = sxx / c - (sx / c) ** 2
        cyy = syy / c - (sy / c) ** 2
        cxy = sxy / c - (sx / c) * (sy / c)
        half = 0.5 * (cxx + cyy)
        rad = np.sqrt(np.maximum((0.5 * (cxx - cyy)) ** 2 + cxy**2, 0.0))
        lmax, lmin = half + rad, np.maximum(half - rad, 0.0)
        margin = np.sqrt(np.divide(lmin, lmax, out=np.ones_like(lmax), where=lmax > 0))
        sel = (cnt >= 2) & (margin <= GROUP_SCREEN)
        sub, S = sub[sel], S[sel]
    out = []
    for cm, sm in zip(sub.tolist(), S.tolist(), strict=True):  # the kept sets only
        C = np.array([r for r in range(k) if cm >> r & 1], dtype=np.intp)
        out.append((C, np.array([v for v in range(n) if sm >> v & 1], dtype=np.intp)))
    return out


def flip_groups(
    n_anchors: int,
    n_robots: int,
    pairs: NDArray[np.intp],
    known: FloatArray | None = None,
) -> GroupSearch:
    """Robot groups whose reflection across their attachment's line may preserve the ranges.

    A group ``C`` (>= 2 robots) ranged to the rest of the network only through its
    *attachment* ``S`` (every node outside ``C`` that it ranges to) keeps every range when
    reflected across the line of ``S`` if ``S`` is collinear, whatever the size of ``S``.
    Two searches are merged (by group, the smallest groups first, at most
    :data:`MAX_GROUPS`):

    * the 2- and 3-node vertex cuts of :func:`cut_groups` (kept whatever their geometry:
      a 2-node attachment is always collinear);
    * up to :data:`SUBSET_MAX_ROBOTS` robots and :data:`SUBSET_MAX_NODES` nodes, every
      connected robot set whose attachment has 4 or more nodes, kept when the attachment's
      known nodes (``known``) are nearly collinear (margin at most :data:`GROUP_SCREEN`);
      ``2^k`` bit-mask sets, vectorized (0.1 s at 16 robots).

    Parameters
    ----------
    n_anchors, n_robots : int
    pairs : ndarray of int, shape (m, 2)
        Validated node pairs.
    known : ndarray, shape (n_anchors + n_robots, 2), optional
        Node positions where known (NaN rows: unknown, e.g. robots before a solve); the
        screen of the large attachments uses only the known nodes (at least 2 needed).
        None: the anchors are not known either and no large attachment is kept.

    Returns
    -------
    GroupSearch
        The groups, and whether the search was complete (else the reason).
    """
    a, k = n_anchors, n_robots
    n = a + k
    reasons = []
    seen: dict[tuple[int, ...], tuple[NDArray[np.intp], NDArray[np.intp]]] = {}
    if n > CUT_SEARCH_MAX_NODES:
        reasons.append(f"2- and 3-node attachments not searched ({n} nodes > "
                       f"{CUT_SEARCH_MAX_NODES})")
    for C, S in cut_groups(a, k, pairs, limit=False):
        seen.setdefault(tuple(C.tolist()), (C, S))
    if k > SUBSET_MAX_ROBOTS or n > SUBSET_MAX_NODES:
        reasons.append(f"attachments of 4 or more nodes not searched ({k} robots, {n} nodes; "
                       f"limit {SUBSET_MAX_ROBOTS} robots, {SUBSET_MAX_NODES} nodes)")
    elif known is not None and k >= 2:
        adj = np.zeros((n, n), dtype=bool)
        adj[pairs[:, 0], pairs[:, 1]] = adj[pairs[:, 1], pairs[:, 0]] = True
        for C, S in _subset_groups(a, k, adj, known):
            seen.setdefault(tuple(C.tolist()), (C, S))
    groups = sorted(seen.values(), key=lambda g: g[0].size)
    if len(groups) > MAX_GROUPS:
        reasons.append(f"{len(groups) - MAX_GROUPS} groups beyond the {MAX_GROUPS} smallest "
                       "not examined")
    return GroupSearch(groups[:MAX_GROUPS], not reasons, "; ".join(reasons))
