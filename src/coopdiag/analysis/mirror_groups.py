"""Robot groups that may hang on the rest of a range network by a (nearly) collinear set.

A group ``C`` of robots ranged to the rest of the network only through its *attachment*
``S`` (every node outside ``C`` that it ranges to) keeps every range when reflected across
the line of ``S`` if ``S`` is collinear (:mod:`coopdiag.analysis.flips` for the margins and
reflections). The searches here find such groups from the network's structure: every
group attached through exactly 2 nodes (an exact mirror, :func:`two_node_groups`), the
3-node vertex cuts (:func:`cut_groups`), the connected sets whose larger attachment's
known nodes are nearly collinear (:func:`flip_groups`), and the small connected sets the
integrity checks screen at each solution (:func:`small_groups`; docs/paper-notes.md L10,
L14, L17).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components

from coopdiag.analysis.flips import collinearity_margin
from coopdiag.errors import LocalizabilityWarning

__all__ = [
    "ANALYSIS_MAX_GROUPS",
    "CUT_SEARCH_BRUTE",
    "CUT_SEARCH_MAX_NODES",
    "GROUP_SCREEN",
    "MAX_GROUPS",
    "SMALL_GROUPS_MAX",
    "SMALL_GROUP_ROBOTS",
    "SUBSET_MAX_NODES",
    "SUBSET_MAX_ROBOTS",
    "TWO_CUT_MAX_NODES",
    "GroupSearch",
    "cut_groups",
    "flip_groups",
    "small_groups",
    "two_node_groups",
]

FloatArray = NDArray[np.float64]

#: Largest anchored graph (anchors + robots) searched for 2- and 3-vertex cuts.
CUT_SEARCH_MAX_NODES = 60
#: Up to this many nodes every 2- and 3-node set is tried (else minimum cuts only).
CUT_SEARCH_BRUTE = 12
#: Most robot groups kept beyond those attached through 2 nodes (which are all kept), in
#: the order of :func:`flip_groups`; any dropped is reported (``GroupSearch.reason``).
MAX_GROUPS = 32
#: Most such groups examined by :func:`coopdiag.analysis.localizability.localizability`
#: (an analysis: one refined mirror each, about 5 ms).
ANALYSIS_MAX_GROUPS = 256
#: Largest anchored graph searched for every 2-node attachment (one articulation-point pass
#: per node, networkx: 0.04 s at 55 nodes, 0.3 s at 105 nodes and 833 ranges).
TWO_CUT_MAX_NODES = 105
#: Every connected robot set is examined (attachments of any size) up to this many robots
#: and :data:`SUBSET_MAX_NODES` nodes (bit masks of one 64-bit word).
SUBSET_MAX_ROBOTS = 16
SUBSET_MAX_NODES = 64
#: A group attached through 4 or more nodes is kept only when the known nodes of its
#: attachment have a collinearity margin at most this (the integrity checks' screen).
GROUP_SCREEN = 0.25
#: :func:`small_groups`: connected robot sets of 2 up to this many robots ...
SMALL_GROUP_ROBOTS = 4
#: ... at most this many of them (the fewest attachment nodes first).
SMALL_GROUPS_MAX = 64


def cut_groups(
    n_anchors: int,
    n_robots: int,
    pairs: NDArray[np.intp],
    anchors: FloatArray | None = None,
    *,
    limit: bool = True,
    max_groups: int = MAX_GROUPS,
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
    (the robots' positions are not known at set-up): every 2-node group, then at most
    ``max_groups`` others by rank, with a :class:`coopdiag.errors.LocalizabilityWarning`
    giving the count when any is dropped.

    Parameters
    ----------
    n_anchors, n_robots : int
    pairs : ndarray of int, shape (m, 2)
        Validated node pairs.
    anchors : ndarray, shape (n_anchors, 2), optional
        Anchor positions: screen the attachments of 4 or more nodes (:func:`flip_groups`).
    limit : bool
        Keep at most :data:`MAX_GROUPS` groups.
    max_groups : int
        With ``anchors``: most groups kept beyond the 2-node ones.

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
        search = flip_groups(a, k, pairs, known, max_groups=max_groups)
        if search.dropped:
            warnings.warn(
                f"range network: {search.dropped} candidate mirror groups attached through 3 "
                f"or more nodes are not flip-tested (beyond the {max_groups} first by rank); "
                "their robots may be trusted in a mirror image. Add ranges between the "
                "groups and the rest of the team", LocalizabilityWarning, stacklevel=2)
        return search.groups
    if n > CUT_SEARCH_MAX_NODES:
        return []
    adj = _anchored_adjacency(a, n, pairs)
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
        for C in _cut_off(a, adj, S):
            seen.setdefault(tuple(C.tolist()), (C, np.asarray(S, dtype=np.intp)))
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
    dropped : int
        Groups found but not kept (beyond :data:`MAX_GROUPS`).
    """

    groups: list[tuple[NDArray[np.intp], NDArray[np.intp]]]
    complete: bool
    reason: str
    dropped: int = 0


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


def _anchored_adjacency(a: int, n: int, pairs: NDArray[np.intp]) -> NDArray[np.bool_]:
    """Node adjacency (n, n) of the ranges, the ``a`` anchors joined into a clique."""
    adj = np.zeros((n, n), dtype=bool)
    adj[pairs[:, 0], pairs[:, 1]] = adj[pairs[:, 1], pairs[:, 0]] = True
    adj[:a, :a] = True
    np.fill_diagonal(adj, False)
    return adj


def _cut_off(a: int, adj: NDArray[np.bool_], S: tuple[int, ...]) -> list[NDArray[np.intp]]:
    """Robot sets (>= 2 robots, 0-based) that removing nodes ``S`` cuts off every anchor."""
    keep = np.ones(adj.shape[0], dtype=bool)
    keep[list(S)] = False
    idx = np.flatnonzero(keep)
    _, lab = connected_components(sp.csr_matrix(adj[np.ix_(idx, idx)]), directed=False)
    anchor_labels = set(lab[idx < a].tolist())
    out = [(idx[lab == c] - a).astype(np.intp) for c in set(lab.tolist()) - anchor_labels]
    return [C for C in out if C.size >= 2]


def two_node_groups(
    n_anchors: int, n_robots: int, pairs: NDArray[np.intp]
) -> list[tuple[NDArray[np.intp], NDArray[np.intp]]] | None:
    """Every robot group attached to the rest of the network through exactly 2 nodes.

    A group ``C`` of at least 2 robots with no path to the anchors once the 2 nodes ``S``
    are removed (the anchors joined into a clique) keeps every range when reflected across
    the line of ``S``, wherever the nodes are: an *exact* mirror, so the graph is not
    globally rigid and ``C``'s robots are ambiguous in every solve (docs/paper-notes.md
    L14). The search is complete: for each node ``v``, the articulation points ``u`` of
    the graph without ``v`` are exactly the nodes forming a 2-node cut ``{u, v}`` (networkx
    ``articulation_points``, ``O(n (n + m))``). A cut made of every anchor (2 anchors) is
    skipped (that is the team-wide flip); single robots hanging on 2 nodes are those with 2
    range partners (:func:`coopdiag.analysis.range_network.structural_problems`).

    Parameters
    ----------
    n_anchors, n_robots : int
    pairs : ndarray of int, shape (m, 2)
        Validated node pairs.

    Returns
    -------
    list of (robots of C, nodes of S) or None
        Robot indices (0-based among robots, sorted) and the 2 attachment nodes (into
        ``[anchors..., robots...]``), each distinct group once, the smallest first; None
        above :data:`TWO_CUT_MAX_NODES` nodes (not searched).
    """
    if n_anchors + n_robots > TWO_CUT_MAX_NODES:
        return None
    P = np.ascontiguousarray(pairs, dtype=np.intp)
    found = _two_node_groups(int(n_anchors), int(n_robots), P.tobytes(), P.shape[0])
    return [(C.copy(), S.copy()) for C, S in found]


@lru_cache(maxsize=16)
def _two_node_groups(
    a: int, k: int, pair_bytes: bytes, m: int
) -> tuple[tuple[NDArray[np.intp], NDArray[np.intp]], ...]:
    """:func:`two_node_groups` by value (cached: a problem's set-up asks twice)."""
    import networkx as nx

    pairs = np.frombuffer(pair_bytes, dtype=np.intp).reshape(m, 2)
    n = a + k
    adj = _anchored_adjacency(a, n, pairs)
    g: Any = nx.from_numpy_array(adj.astype(np.int8))
    cuts: set[tuple[int, int]] = set()
    for v in range(n):  # set-up, one linear-time pass per node
        nbrs = list(g.adj[v])
        g.remove_node(v)
        cuts.update((min(u, v), max(u, v)) for u in nx.articulation_points(g))
        g.add_edges_from((v, u) for u in nbrs)
    seen: dict[tuple[int, ...], tuple[NDArray[np.intp], NDArray[np.intp]]] = {}
    for S in sorted(cuts):
        if a == 2 and S == (0, 1):
            continue  # both anchors: the team-wide flip (tested apart)
        for C in _cut_off(a, adj, S):
            seen.setdefault(tuple(C.tolist()), (C, np.asarray(S, dtype=np.intp)))
    return tuple(sorted(seen.values(), key=lambda grp: (grp[0].size, grp[0].tolist())))


def _rank_key(C: NDArray[np.intp], S: NDArray[np.intp], known: FloatArray | None
              ) -> tuple[int, int, float, int]:
    """Order of the groups tested by cost: the most likely exact mirrors first.

    3-node cuts first (the attachments the docs promise to test whatever their geometry),
    then the fewest attachment nodes of unknown position (their screen is the least
    informative: 2 known points are always collinear), the lowest margin of the known
    attachment nodes, the smallest group.
    """
    if known is None:
        n_unknown, margin = S.size, 0.0
    else:
        ok = np.all(np.isfinite(known[S]), axis=1)
        n_unknown = int(S.size - np.count_nonzero(ok))
        margin = collinearity_margin(known[S[ok]])
    return (0 if S.size == 3 else 1, n_unknown, margin, int(C.size))


def flip_groups(
    n_anchors: int,
    n_robots: int,
    pairs: NDArray[np.intp],
    known: FloatArray | None = None,
    *,
    max_groups: int = MAX_GROUPS,
) -> GroupSearch:
    """Robot groups whose reflection across their attachment's line may preserve the ranges.

    A group ``C`` (>= 2 robots) ranged to the rest of the network only through its
    *attachment* ``S`` (every node outside ``C`` that it ranges to) keeps every range when
    reflected across the line of ``S`` if ``S`` is collinear, whatever the size of ``S``.
    Three searches are merged, each distinct robot set once with its attachment
    ``S = N(C) \\ C``:

    * every group attached through exactly 2 nodes (:func:`two_node_groups`, complete up
      to :data:`TWO_CUT_MAX_NODES` nodes): an exact mirror whatever the geometry, all kept
      and listed first;
    * the 3-node vertex cuts of :func:`cut_groups` (kept whatever their geometry);
    * up to :data:`SUBSET_MAX_ROBOTS` robots and :data:`SUBSET_MAX_NODES` nodes, every
      connected robot set whose attachment has 4 or more nodes, kept when the attachment's
      known nodes (``known``) are nearly collinear (margin at most :data:`GROUP_SCREEN`);
      ``2^k`` bit-mask sets, vectorized (0.1 s at 16 robots).

    The groups beyond the 2-node ones are ranked (3-node cuts, then the fewest attachment
    nodes of unknown position, the lowest margin of the known ones, the smallest group)
    and at most ``max_groups`` kept; any dropped makes the search incomplete, with the
    count in ``reason``.

    Parameters
    ----------
    n_anchors, n_robots : int
    pairs : ndarray of int, shape (m, 2)
        Validated node pairs.
    known : ndarray, shape (n_anchors + n_robots, 2), optional
        Node positions where known (NaN rows: unknown, e.g. robots before a solve); the
        screen of the large attachments uses only the known nodes (at least 2 needed).
        None: the anchors are not known either and no large attachment is kept.
    max_groups : int
        Most groups kept beyond the 2-node ones (:data:`MAX_GROUPS` for the localizer's
        per-solve flip test, :data:`ANALYSIS_MAX_GROUPS` for the localizability analysis).

    Returns
    -------
    GroupSearch
        The groups (the 2-node ones first), and whether the search was complete (else the
        reason).
    """
    a, k = n_anchors, n_robots
    n = a + k
    reasons = []
    two = two_node_groups(a, k, pairs)
    if two is None:
        two = []
        reasons.append(f"2-node attachments not searched ({n} nodes > {TWO_CUT_MAX_NODES})")
    if n > CUT_SEARCH_MAX_NODES:
        reasons.append(f"3-node attachments not searched ({n} nodes > "
                       f"{CUT_SEARCH_MAX_NODES})")
    ranged = np.zeros((n, n), dtype=bool)  # the ranges alone (no anchors' clique)
    ranged[pairs[:, 0], pairs[:, 1]] = ranged[pairs[:, 1], pairs[:, 0]] = True
    taken = {tuple(C.tolist()) for C, _ in two}
    rest: dict[tuple[int, ...], tuple[NDArray[np.intp], NDArray[np.intp]]] = {}

    def add(C: NDArray[np.intp]) -> None:
        key = tuple(C.tolist())
        if key in taken or key in rest:
            return
        inside = np.zeros(n, dtype=bool)
        inside[a + C] = True
        S = np.flatnonzero(ranged[inside].any(axis=0) & ~inside).astype(np.intp)
        if S.size == 2:  # found by the complete 2-node search already
            return
        rest[key] = (C.astype(np.intp), S)

    for C, _ in cut_groups(a, k, pairs, limit=False):
        add(C)
    if k > SUBSET_MAX_ROBOTS or n > SUBSET_MAX_NODES:
        reasons.append(f"attachments of 4 or more nodes not searched ({k} robots, {n} nodes; "
                       f"limit {SUBSET_MAX_ROBOTS} robots, {SUBSET_MAX_NODES} nodes)")
    elif known is not None and k >= 2:
        for C, _ in _subset_groups(a, k, ranged, known):
            add(C)
    ranked = sorted(rest.values(), key=lambda grp: _rank_key(grp[0], grp[1], known))
    dropped = max(len(ranked) - max_groups, 0)
    if dropped:
        reasons.append(f"{dropped} groups attached through 3 or more nodes not examined "
                       f"(beyond the {max_groups} first by rank)")
    return GroupSearch(two + ranked[:max_groups], not reasons, "; ".join(reasons), dropped)


def small_groups(
    n_anchors: int,
    n_robots: int,
    pairs: NDArray[np.intp],
    known: list[tuple[NDArray[np.intp], NDArray[np.intp]]],
) -> list[tuple[NDArray[np.intp], NDArray[np.intp]]]:
    """Small connected robot groups, to be screened by their attachment at each solution.

    :func:`flip_groups` screens a group hanging on 4 or more nodes by its attachment's
    known positions, and before a solve only the anchors' are known: a group whose
    attachment holds fewer than 2 anchors is not kept, although at a solution its
    attachment can be nearly collinear and its mirror fit the ranges (docs/paper-notes.md
    L17). This returns every connected set of 2 to :data:`SMALL_GROUP_ROBOTS` robots
    (connected by ranges) with an attachment ``S = N(C) \\ C`` of 3 or more nodes holding
    at most one anchor (with 2 anchors :func:`flip_groups` keeps the group: 2 points are
    always collinear; a 3-node attachment is a cut of :func:`cut_groups`) that is not in
    ``known`` already, the fewest attachment nodes first (then the smallest group), at
    most :data:`SMALL_GROUPS_MAX`; none above :data:`SUBSET_MAX_NODES` nodes.

    Parameters
    ----------
    n_anchors, n_robots : int
    pairs : ndarray of int, shape (m, 2)
        Validated node pairs.
    known : list of (robots of C, nodes of S)
        Groups already kept (e.g. :func:`cut_groups`'), left out.

    Returns
    -------
    list of (robots of C, nodes of S)
        As :func:`cut_groups`.
    """
    a, k = n_anchors, n_robots
    n = a + k
    if n > SUBSET_MAX_NODES or k < 2:
        return []
    adj = np.zeros((n, n), dtype=bool)
    adj[pairs[:, 0], pairs[:, 1]] = adj[pairs[:, 1], pairs[:, 0]] = True
    radj = adj[a:, a:]
    seen = adj[a:, :a]  # (k, a) the anchors each robot ranges to

    def few_anchors(C: tuple[int, ...]) -> bool:
        # the anchors of an attachment only grow with the group (anchors are never in
        # it): a set ranging to 2 or more is dropped with every set grown from it
        return int(np.count_nonzero(seen[list(C)].any(axis=0))) <= 1

    level: set[tuple[int, ...]] = {
        C for i, j in zip(*np.nonzero(np.triu(radj)), strict=True)
        if few_anchors(C := (int(i), int(j)))}
    sets = set(level)
    for _ in range(SMALL_GROUP_ROBOTS - 2):  # grow each set by one ranged robot
        level = {G for C in level for t in np.flatnonzero(radj[list(C)].any(axis=0))
                 if t not in C and few_anchors(G := tuple(sorted((*C, int(t)))))}
        sets |= level
    have = {tuple(C.tolist()) for C, _ in known}
    out = []
    for key in sorted(sets - have):  # set-up, over the small sets
        inside = np.zeros(n, dtype=bool)
        inside[a + np.array(key)] = True
        S = np.flatnonzero(adj[inside].any(axis=0) & ~inside)
        if S.size >= 3 and np.count_nonzero(S < a) <= 1:  # noqa: SIM300 (nodes below a)
            out.append((np.array(key, dtype=np.intp), S.astype(np.intp)))
    out.sort(key=lambda grp: (grp[1].size, grp[0].size))
    return out[:SMALL_GROUPS_MAX]
