"""Robot groups hanging on a (nearly) collinear attachment (coopdiag.analysis.mirror_groups)."""

from __future__ import annotations

from itertools import combinations

import numpy as np
import pytest

from coopdiag.analysis.mirror_groups import (
    MAX_GROUPS,
    SMALL_GROUP_ROBOTS,
    SMALL_GROUPS_MAX,
    cut_groups,
    flip_groups,
    small_groups,
    two_node_groups,
)
from coopdiag.errors import LocalizabilityWarning


def test_cut_groups_finds_a_pair_hanging_on_two_nodes() -> None:
    # anchors 0-2, robot 0 (node 3) on all anchors; robots 1, 2 (nodes 4, 5) only on
    # anchor 0 and robot 0 (and each other): attached through {0, 3}
    pairs = np.array([[0, 3], [1, 3], [2, 3], [0, 4], [3, 4], [4, 5], [0, 5], [3, 5]])
    groups = cut_groups(3, 3, pairs)
    assert [(C.tolist(), S.tolist()) for C, S in groups] == [([1, 2], [0, 3])]
    # fully ranged: no group
    full = np.array([[b, 3 + r] for b in range(3) for r in range(3)])
    assert cut_groups(3, 3, full) == []


def _brute_two_node_groups(a: int, k: int, pairs: np.ndarray) -> set[tuple[tuple[int, ...], int]]:
    """Every node pair removed in turn (anchors joined): the anchor-free robot groups."""
    import networkx as nx

    g = nx.Graph()
    g.add_nodes_from(range(a + k))
    g.add_edges_from(map(tuple, pairs.tolist()))
    g.add_edges_from((i, j) for i in range(a) for j in range(i + 1, a))
    out = set()
    for S in combinations(range(a + k), 2):
        if a == 2 and S == (0, 1):
            continue
        h = g.subgraph(set(range(a + k)) - set(S))
        for comp in nx.connected_components(h):
            C = tuple(sorted(c - a for c in comp))
            if len(C) >= 2 and min(comp) >= a:
                out.add((C, 2))
    return out


def _random_pairs(seed: int, a: int, k: int, p: float) -> np.ndarray:
    """Each anchor-robot and robot-robot pair with probability ``p``."""
    rng = np.random.default_rng(seed)
    cand = np.array([(i, j) for i in range(a + k) for j in range(max(i + 1, a), a + k)])
    return cand[rng.random(len(cand)) < p]


@pytest.mark.parametrize("seed", range(6))
def test_two_node_groups_match_a_brute_force_search(seed: int) -> None:
    # sparse random graphs on 3 anchors and 7 robots: the articulation-point search finds
    # exactly the groups that some removed pair of nodes cuts off the anchors
    a, k = 3, 7
    pairs = _random_pairs(seed, a, k, 0.3)
    got = two_node_groups(a, k, pairs)
    assert got is not None
    assert {(tuple(C.tolist()), S.size) for C, S in got} == _brute_two_node_groups(a, k, pairs)
    assert len({tuple(C.tolist()) for C, _ in got}) == len(got)  # each group once


def _cluster_layout(seed: int, tie: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Review 10's finding 1 shape: 8 robots on anchors 1, 2, 4; 6 hang on anchors 2, 4.

    The 6-robot cluster has 56 sub-groups attached through 3 or more nodes whose known
    nodes are just anchors 2 and 4 (2 points: always "collinear"); ``tie`` adds one range
    from the cluster to anchor 0 (no 2-node attachment left).
    """
    rng = np.random.default_rng(seed)
    A = np.array([[68.5, 6.5], [27.1, 72.5], [5.0, 34.7], [78.0, 39.3], [30.7, 14.8]])
    X = np.vstack([rng.uniform([24, 62], [32, 72], (8, 2)), rng.uniform([6, 0], [18, 6], (6, 2))])
    pairs = [[b, 5 + r] for r in range(8) for b in (1, 2, 4)]
    pairs += [[5 + i, 5 + j] for i, j in combinations(range(8), 2)]
    pairs += [[b, 13 + r] for r in range(6) for b in (2, 4)]
    pairs += [[13 + i, 13 + j] for i, j in combinations(range(6), 2)]
    if tie:
        pairs.append([0, 13])
    return A, X, np.array(pairs)


def test_flip_groups_keep_every_two_node_group_ahead_of_the_cap() -> None:
    A, X, pairs = _cluster_layout(3, tie=False)
    known = np.vstack([A, np.full_like(X, np.nan)])
    search = flip_groups(5, 14, pairs, known)
    C, S = search.groups[0]
    assert C.tolist() == list(range(8, 14)) and S.tolist() == [2, 4]
    # the rest is ranked and capped, and the drop is reported, not silent
    assert len(search.groups) == 1 + MAX_GROUPS
    assert not search.complete and "not examined" in search.reason
    with pytest.warns(LocalizabilityWarning, match="not flip-tested"):
        groups = cut_groups(5, 14, pairs, A)
    assert any(S.size == 2 and C.size == 6 for C, S in groups)
    A, X, pairs = _cluster_layout(3, tie=True)
    assert two_node_groups(5, 14, pairs) == []


def _brute_small_groups(
    a: int, k: int, pairs: np.ndarray
) -> set[tuple[tuple[int, ...], tuple[int, ...]]]:
    """Every set of 2 to 4 robots connected by ranges, attachment >= 3 nodes, <= 1 anchor."""
    import networkx as nx

    edges = {(int(i), int(j)) for i, j in pairs} | {(int(j), int(i)) for i, j in pairs}
    out = set()
    for size in range(2, SMALL_GROUP_ROBOTS + 1):
        for C in combinations(range(k), size):
            nodes = [a + r for r in C]
            g = nx.Graph()
            g.add_nodes_from(nodes)
            g.add_edges_from((u, v) for u in nodes for v in nodes if (u, v) in edges)
            if not nx.is_connected(g):
                continue
            S = tuple(sorted({v for u in nodes for v in range(a + k)
                              if (u, v) in edges and v not in nodes}))
            if len(S) >= 3 and sum(v < a for v in S) <= 1:
                out.add((C, S))
    return out


def test_the_brute_force_cases_hold_groups_of_every_size() -> None:
    sizes = {len(C) for seed in range(8)
             for C, _ in _brute_small_groups(3, 7, _random_pairs(seed, 3, 7, 0.35))}
    assert sizes == set(range(2, SMALL_GROUP_ROBOTS + 1))


@pytest.mark.parametrize("seed", range(8))
def test_small_groups_match_a_brute_force_search(seed: int) -> None:
    # random networks on 3 anchors and 7 robots (under the cap): the small groups are
    # exactly the connected sets of 2 to 4 robots with an attachment of 3 or more nodes
    # and at most one anchor, less the known ones, the fewest attachment nodes first
    a, k = 3, 7
    pairs = _random_pairs(seed, a, k, 0.35)
    truth = _brute_small_groups(a, k, pairs)
    assert len(truth) <= SMALL_GROUPS_MAX
    got = small_groups(a, k, pairs, [])
    assert {(tuple(C.tolist()), tuple(S.tolist())) for C, S in got} == truth
    sizes = [S.size for _, S in got]
    assert sizes == sorted(sizes)
    if got:  # a known group is left out
        C0 = got[0][0]
        assert tuple(C0.tolist()) not in {tuple(C.tolist()) for C, _ in
                                          small_groups(a, k, pairs, [got[0]])}


def test_small_groups_are_capped_and_skip_large_networks() -> None:
    a, k = 3, 12  # every robot-robot range, anchor 0 only: sets far beyond the cap
    pairs = np.array([(0, a + r) for r in range(k)]
                     + [(a + r, a + q) for r in range(k) for q in range(r + 1, k)])
    assert len(small_groups(a, k, pairs, [])) == SMALL_GROUPS_MAX
    pairs = np.array([(i, j) for i in range(a + k) for j in range(max(i + 1, a), a + k)])
    assert small_groups(a, k, pairs, []) == []  # 3 anchors in every attachment
    a, k = 4, 70  # above SUBSET_MAX_NODES: none
    pairs = np.array([(i, a + r) for r in range(k) for i in range(3)])
    assert small_groups(a, k, pairs, []) == []
