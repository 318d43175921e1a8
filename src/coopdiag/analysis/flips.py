"""Mirror flips of a planar range network: collinearity margins, reflections, cut groups.

A set of nodes that is moved rigidly while the rest stays put preserves every range when
it is reflected across a line through all the nodes it is ranged to (its *attachment*):
a single robot across the line of its range partners, the whole team across the anchors'
line, a group of robots across the line of the 2 or 3 nodes through which it hangs on the
rest of the network. When the attachment is only *nearly* collinear, the reflection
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

from itertools import combinations
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components

__all__ = [
    "CUT_SEARCH_BRUTE",
    "CUT_SEARCH_MAX_NODES",
    "MAX_GROUPS",
    "collinearity_margin",
    "cut_groups",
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
    n_anchors: int, n_robots: int, pairs: NDArray[np.intp]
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

    Parameters
    ----------
    n_anchors, n_robots : int
    pairs : ndarray of int, shape (m, 2)
        Validated node pairs.

    Returns
    -------
    list of (robots of C, nodes of S)
        Robot indices (0-based among robots) of each group and the node indices
        (into ``[anchors..., robots...]``) of its attachment.
    """
    import networkx as nx

    a, k = n_anchors, n_robots
    n = a + k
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
    return groups[:MAX_GROUPS]
