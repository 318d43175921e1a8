"""Refined mirrors, joint flips and large attachments (docs/paper-notes.md L10).

Hand-constructed layouts of the independent review of issue 10, one per finding.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from coopdiag.analysis.localizability import localizability
from coopdiag.analysis.mirror_groups import SUBSET_MAX_ROBOTS, cut_groups, flip_groups
from coopdiag.cooperation.localization import localize

SIGMA = 0.05


def ranges(nodes: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    return np.asarray(np.linalg.norm(nodes[pairs[:, 0]] - nodes[pairs[:, 1]], axis=1))


# (b) robots 0-2 below 4 collinear beacons, robot 3 above: reflecting {0, 1, 2} across y = 0
# keeps every range exactly (an attachment of 4 nodes).
LINE4_A = np.array([[0, 0], [10, 0], [20, 0], [30, 0], [15, 40]], float)
LINE4_P = np.array([[a, r] for r in (5, 6, 7) for a in range(4)]
                   + [[5, 6], [6, 7], [5, 7], [4, 8], [0, 8], [3, 8], [1, 8]])
LINE4_X = np.array([[5, -6], [15, -9], [25, -5], [15, 20]], float)
# (c) group {2, 3} hangs off beacons 0, 1 and robots 0, 1, four nearly collinear nodes
NEAR4_A = np.array([[0, 0], [30, 0], [15, 30]], float)
NEAR4_P = np.array([[0, 3], [1, 3], [2, 3], [0, 4], [1, 4], [2, 4], [3, 4], [0, 5], [3, 5],
                    [4, 5], [1, 6], [3, 6], [4, 6], [5, 6]])
NEAR4_X = np.array([[10, 0.02], [20, -0.03], [6, -7], [22, -6]])


def test_exact_group_on_four_collinear_nodes() -> None:
    nodes = np.vstack([LINE4_A, LINE4_X])
    M = nodes.copy()
    M[5:8, 1] *= -1
    np.testing.assert_allclose(ranges(M, LINE4_P), ranges(nodes, LINE4_P), atol=1e-12)
    rep = localizability(LINE4_A, 4, LINE4_P, positions=LINE4_X, sigma=SIGMA)
    assert rep.globally_unique is False and rep.ambiguous == (0, 1, 2)
    g = [g for g in rep.groups if g.robots == (0, 1, 2)]
    assert g and g[0].attachment == (0, 1, 2, 3) and g[0].exact
    # without the noise level as well (the margin is 0)
    assert localizability(LINE4_A, 4, LINE4_P, positions=LINE4_X).ambiguous == (0, 1, 2)


def test_near_group_on_four_nodes_localizability_and_localize() -> None:
    rep = localizability(NEAR4_A, 4, NEAR4_P, positions=NEAR4_X, sigma=SIGMA)
    assert rep.globally_unique is False and rep.near_degenerate
    assert rep.near_degenerate_robots == (2, 3)
    # the integrity checks get the group at set-up (anchors known, robots not)
    groups = cut_groups(3, 4, NEAR4_P, NEAR4_A)
    assert any(C.tolist() == [2, 3] and S.tolist() == [0, 1, 3, 4] for C, S in groups)
    assert not any(C.tolist() == [2, 3] for C, _ in cut_groups(3, 4, NEAR4_P))
    # a fix in the mirror basin (exact ranges, started at the mirror, no recovery) is not
    # trusted: the group flip refines to the truth at a small cost gap
    nodes = np.vstack([NEAR4_A, NEAR4_X])
    x0 = NEAR4_X.copy()
    x0[2:, 1] *= -1
    f = localize(NEAR4_A, NEAR4_P, ranges(nodes, NEAR4_P), x0=x0, sigma=SIGMA, recover=False)
    assert np.linalg.norm(f.positions[2:] - NEAR4_X[2:], axis=1).min() > 10.0  # the mirror
    assert not f.trusted[2:].any()


def test_refined_gap_is_the_second_minimum() -> None:
    """Bare reflection gap 15.6 > 13.8, but the mirror refines to a minimum of cost 7.04."""
    A = np.array([[0, 0], [10, 0], [3.387, 0.34]])
    p = np.array([[-2.912, -1.658]])
    pairs = np.array([[0, 3], [1, 3], [2, 3]])
    rep = localizability(A, 1, pairs, positions=p, sigma=SIGMA)
    d = np.linalg.norm(A - p, axis=1)
    # independent truth: the project's solver started near the mirror
    f = localize(A, pairs, d, x0=[[-3.0, 1.5]], sigma=SIGMA, recover=False)
    q = f.positions[0]
    cost = float(np.sum((np.linalg.norm(A - q, axis=1) - d) ** 2) / SIGMA**2)
    assert np.linalg.norm(q - p[0]) > 3.0
    assert rep.partner_gap is not None
    assert rep.partner_gap[0] == pytest.approx(cost, rel=1e-6)
    assert rep.globally_unique is False and rep.near_degenerate_robots == (0,)


def test_joint_flip_of_two_robots() -> None:
    A = np.array([[0, 0], [20, 0], [20, 20], [0, 20]], float)
    X = np.array([[15.29, 14.528], [15.571, 13.311], [10.935, 5.676], [8.499, 2.311],
                  [12.712, 10.293]])
    P = np.array([[2, 4], [4, 5], [4, 6], [4, 8], [2, 5], [1, 5], [5, 6], [5, 8], [1, 6],
                  [6, 7], [6, 8], [0, 7], [1, 7], [7, 8], [2, 8]])
    rep = localizability(A, 5, P, positions=X, sigma=SIGMA)
    assert rep.partner_gap is not None and min(rep.partner_gap) > 13.8  # each alone: unique
    assert rep.globally_unique is False
    assert set(rep.near_degenerate_robots) == {0, 4}


@pytest.mark.parametrize(
    ("anchors", "pairs", "pos"),
    [
        # centre of a square of beacons: reflects onto itself (margin 1)
        ([[0, 0], [10, 0], [10, 10], [0, 10]], [[0, 4], [1, 4], [2, 4], [3, 4]], [[5, 5]]),
        # on / 0.03 m off the best-fit line of a triangle of beacons: a single minimum
        ([[0, 0], [20, 0], [10, 15]], [[0, 3], [1, 3], [2, 3]], [[3, 5]]),
        ([[0, 0], [20, 0], [10, 15]], [[0, 3], [1, 3], [2, 3]], [[3, 5.03]]),
    ],
)
def test_mirror_onto_itself_is_no_second_solution(anchors: list, pairs: list, pos: list) -> None:
    rep = localizability(anchors, 1, pairs, positions=pos, sigma=SIGMA)
    assert rep.globally_unique is True and not rep.near_degenerate
    assert rep.partner_gap == (math.inf,) and rep.mirror_gap == math.inf


def test_nearly_collinear_anchors_list_their_robots() -> None:
    pairs = [[0, 3], [1, 3], [2, 3], [0, 4], [1, 4], [2, 4], [3, 4]]
    pos = [[4, 5], [12, -3]]
    near = localizability([[0, 0], [10, 0], [20, 0.05]], 2, pairs, positions=pos, sigma=SIGMA)
    exact = localizability([[0, 0], [10, 0], [20, 0.0]], 2, pairs, positions=pos, sigma=SIGMA)
    assert exact.ambiguous == (0, 1)
    assert near.near_degenerate and near.near_degenerate_robots == exact.ambiguous


@pytest.mark.parametrize("scale", [1e-3, 1e-4, 1e3])
def test_generic_positions_scale_with_the_anchors(scale: float) -> None:
    B = np.array([[0, 0], [20, 0], [10, 15]], float)
    pairs = [[0, 3], [1, 3], [2, 3], [0, 4], [3, 4], [1, 5], [3, 5], [4, 5]]
    ref = localizability(B, 3, pairs)
    rep = localizability(scale * B, 3, pairs)
    assert rep.globally_unique == ref.globally_unique
    np.testing.assert_allclose(rep.partner_margin, ref.partner_margin, rtol=1e-6)
    assert [g.margin for g in rep.groups] == pytest.approx([g.margin for g in ref.groups])


def test_large_team_is_not_silently_globally_unique() -> None:
    """Above the group search's limits the verdict says the search was not complete."""
    B = np.array([[0, 0], [40, 0], [20, 30]], float)
    k = SUBSET_MAX_ROBOTS + 1
    pos = np.random.default_rng(3).uniform([5, 5], [35, 25], (k, 2))
    pairs = [[b, 3 + r] for r in range(k) for b in range(3)]
    pairs += [[3 + r, 4 + r] for r in range(k - 1)]
    search = flip_groups(3, k, np.array(pairs), np.vstack([B, pos]))
    assert not search.complete and "not searched" in search.reason
    rep = localizability(B, k, pairs, positions=pos, sigma=SIGMA)
    assert rep.globally_unique is None
    assert any("not fully searched" in r for r in rep.reasons)
    small = localizability(B, k - 1, [p for p in pairs if max(p) < 3 + k - 1],
                           positions=pos[:-1], sigma=SIGMA)
    assert small.globally_unique is True


def test_pair_flip_alone_finds_the_joint_minimum() -> None:
    """Robots 0 and 4 reflected across their own partners' lines, refined together (the
    others held): the second minimum, whatever the team flip finds."""
    from coopdiag.analysis.flips import range_jacobian, reflect
    from coopdiag.analysis.mirror_search import refined_alternative

    A = np.array([[0, 0], [20, 0], [20, 20], [0, 20]], float)
    X = np.array([[15.29, 14.528], [15.571, 13.311], [10.935, 5.676], [8.499, 2.311],
                  [12.712, 10.293]])
    P = np.array([[2, 4], [4, 5], [4, 6], [4, 8], [2, 5], [1, 5], [5, 6], [5, 8], [1, 6],
                  [6, 7], [6, 8], [0, 7], [1, 7], [7, 8], [2, 8]])
    nodes = np.vstack([A, X])
    J = range_jacobian(A, X, P)
    F = J.T @ J

    def partners(v: int) -> np.ndarray:
        return np.unique(np.concatenate([P[P[:, 0] == v, 1], P[P[:, 1] == v, 0]]))

    start = np.vstack([reflect(nodes[[4 + r]], nodes[partners(4 + r)]) for r in (0, 4)])
    gap, moved, Y = refined_alternative(nodes, P, 4, np.array([0, 4]), start, SIGMA,
                                        np.linalg.pinv(F), F)
    assert gap < 13.8 and moved.tolist() == [True, False, False, False, True]
    # an independent check of the cost at the returned configuration
    cost = np.sum((ranges(np.vstack([A, Y]), P) - ranges(nodes, P)) ** 2) / SIGMA**2
    assert gap == pytest.approx(cost)
    assert np.linalg.norm(Y[[0, 4]] - X[[0, 4]], axis=1).min() > 1.0


@pytest.mark.parametrize("seed", range(4))
def test_subset_groups_match_brute_force(seed: int) -> None:
    """Every connected robot set with an attachment of >= 4 nodes (all anchors collinear
    here, so the screen keeps those whose known attachment nodes are the anchors only)."""
    from itertools import combinations

    rng = np.random.default_rng(seed)
    a, k = 4, 5
    anchors = np.column_stack([np.arange(a) * 10.0, np.zeros(a)])  # collinear: kept
    pairs = {(int(rng.integers(a + k)), a + int(r)) for r in range(k) for _ in range(3)}
    P = np.array(sorted((min(p), max(p)) for p in pairs if p[0] != p[1]))
    known = np.full((a + k, 2), np.nan)
    known[:a] = anchors
    search = flip_groups(a, k, P, known)
    assert search.complete
    got = {tuple(C.tolist()): tuple(S.tolist()) for C, S in search.groups if S.size >= 4}
    adj = {v: set() for v in range(a + k)}
    for i, j in P:
        adj[i].add(j)
        adj[j].add(i)
    want = {}
    for size in range(2, k + 1):
        for C in combinations(range(a, a + k), size):
            Cs = set(C)
            seen, todo = {C[0]}, [C[0]]
            while todo:  # connected through robot-robot ranges inside C
                v = todo.pop()
                for w in adj[v] & Cs - seen:
                    seen.add(w)
                    todo.append(w)
            S = set().union(*(adj[v] for v in C)) - Cs
            if seen != Cs or len(S) < 4 or len(S & set(range(a))) < 2:
                continue
            if size == k and set(range(a)) <= S:
                continue  # the team flip
            want[tuple(c - a for c in C)] = tuple(int(v) for v in sorted(S))
    assert want  # the layouts do have such groups
    assert got == want
