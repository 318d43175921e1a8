"""Localizability (docs/paper-notes.md L3): the paper's rule vs Jacobian rank and rigidity."""

from __future__ import annotations

import numpy as np
import pytest

from coopdiag.analysis.localizability import (
    PAPER_INCONSISTENCIES,
    localizability,
    paper_rule,
    range_jacobian,
)
from coopdiag.errors import ArgumentError, DimensionError

ANCHORS = np.array([[0.0, 0.0], [5.0, 8.0], [10.0, 0.0]])
PAPER_PAIRS = np.array(
    [[3, 4], [3, 5], [4, 5]] + [[b, 3 + r] for b in range(3) for r in range(3)]
)


def test_paper_scenario_rank_6_locally_and_globally_unique() -> None:
    rep = localizability(ANCHORS, 3, PAPER_PAIRS)
    assert rep.n_unknowns == 6 and rep.n_equations == 12
    assert rep.jacobian_rank == 6
    assert rep.locally_unique and rep.globally_unique
    assert rep.unlocalizable == () and rep.ambiguous == ()
    assert rep.generic_positions
    # the paper's 11 printed equations (d_b1r3 missing) are still enough locally
    eleven = np.delete(PAPER_PAIRS, 5, axis=0)
    assert localizability(ANCHORS, 3, eleven).jacobian_rank == 6


@pytest.mark.parametrize("n", [3, 5, 9, 12])
def test_robot_robot_only_has_rank_2n_minus_3(n: int) -> None:
    pairs = np.array([[3 + i, 3 + j] for i in range(n) for j in range(i + 1, n)])
    rep = localizability(ANCHORS, n, pairs)
    assert rep.jacobian_rank == 2 * n - 3
    assert not rep.locally_unique and rep.globally_unique is False
    assert {r for r, _ in rep.unlocalizable} == set(range(n))
    assert all("no path" in why for _, why in rep.unlocalizable)


def test_rank_equals_numpy_rank_at_given_positions() -> None:
    rng = np.random.default_rng(0)
    X = rng.uniform(0, 10, (3, 2))
    J = range_jacobian(ANCHORS, X, PAPER_PAIRS)
    # independent finite-difference Jacobian of the ranges
    def ranges(x: np.ndarray) -> np.ndarray:
        nodes = np.vstack([ANCHORS, x.reshape(3, 2)])
        return np.linalg.norm(nodes[PAPER_PAIRS[:, 0]] - nodes[PAPER_PAIRS[:, 1]], axis=1)
    h = 1e-6
    fd = np.column_stack(
        [(ranges(X.ravel() + h * e) - ranges(X.ravel() - h * e)) / (2 * h) for e in np.eye(6)]
    )
    np.testing.assert_allclose(J, fd, atol=1e-8)
    rep = localizability(ANCHORS, 3, PAPER_PAIRS, positions=X)
    assert rep.jacobian_rank == np.linalg.matrix_rank(fd)
    assert not rep.generic_positions


def test_one_robot_two_anchors_is_a_mirror() -> None:
    rep = localizability(ANCHORS, 1, np.array([[0, 3], [1, 3]]))
    assert rep.locally_unique and rep.globally_unique is False
    assert rep.ambiguous == (0,)
    assert any("mirror" in r for r in rep.reasons)
    # a third beacon removes the mirror
    rep3 = localizability(ANCHORS, 1, np.array([[0, 3], [1, 3], [2, 3]]))
    assert rep3.globally_unique and rep3.ambiguous == ()


def test_collinear_anchors_are_reported_not_raised() -> None:
    line = np.array([[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]])
    rep = localizability(line, 3, PAPER_PAIRS)
    assert rep.locally_unique and rep.globally_unique is False
    assert any("collinear" in r for r in rep.reasons)


def test_two_vertex_cut_is_not_globally_unique() -> None:
    # robot 1 hangs on robot 0 and anchor 0 only: rank is full but it can flip
    pairs = np.array([[0, 3], [1, 3], [2, 3], [0, 4], [3, 4]])
    rep = localizability(ANCHORS, 2, pairs)
    assert rep.locally_unique and rep.globally_unique is False
    assert rep.ambiguous == (1,)


def test_flexible_but_counted_enough() -> None:
    # 6 equations for 6 unknowns, yet robots 1 and 2 rotate about anchor 0
    pairs = np.array([[0, 3], [1, 3], [2, 3], [0, 4], [0, 5], [4, 5]])
    rep = localizability(ANCHORS, 3, pairs)
    assert rep.n_equations == rep.n_unknowns
    assert rep.jacobian_rank == 5 and not rep.locally_unique
    assert {r for r, _ in rep.unlocalizable} == {1, 2}


def test_paper_rule_as_printed() -> None:
    # Proposition 2: n = 3 robots need p >= 3 by n >= 9 - 2p
    assert paper_rule(3, 3).resolved and paper_rule(3, 3).branch == "n >= 9 - 2p"
    assert not paper_rule(3, 2).resolved
    assert paper_rule(3, 3).equations == 12 and paper_rule(3, 3).unknowns == 12
    # one robot: p >= 4 beacons (the paper's rule; 3 suffice in truth)
    assert paper_rule(1, 4).resolved and not paper_rule(1, 3).resolved
    assert localizability(ANCHORS, 1, np.array([[0, 3], [1, 3], [2, 3]])).globally_unique
    # the neighbour branch: q >= 8 with u = q + 1 (line 13)
    r = paper_rule(1, 0, n_neighbors=8)
    assert r.resolved and r.unknowns == 9 and r.equations == 8 + 28
    assert len(paper_rule(2, 2).inconsistencies) == len(PAPER_INCONSISTENCIES) >= 5
    # eq. (10) algebra: p + (n-1)p + (n-1)n >= 4n  <=>  n >= 5 - p (not n >= 1/(p-3))
    for n in range(1, 8):
        for p in range(0, 8):
            assert (p + (n - 1) * p + (n - 1) * n >= 4 * n) == (n >= 5 - p)


def test_bad_input() -> None:
    with pytest.raises(ArgumentError, match="n_robots"):
        localizability(ANCHORS, 0, PAPER_PAIRS)
    with pytest.raises(DimensionError, match="anchor-anchor"):
        localizability(ANCHORS, 3, np.array([[0, 1], [0, 3]]))
    with pytest.raises(DimensionError, match="node indices"):
        localizability(ANCHORS, 1, PAPER_PAIRS)


def test_near_collinear_anchors_are_near_degenerate_not_globally_unique():
    # the review's layout: generically globally rigid, but a mirror 8 m off fits
    A = np.array([[0.0, 0.0], [5.0, 1e-4], [10.0, 0.0]])
    P = np.array([[0, 3], [1, 3], [2, 3]])
    rep = localizability(A, 1, P, positions=[[5.0, 4.0]])
    assert rep.near_degenerate and rep.globally_unique is False
    assert rep.anchor_margin < 1e-4
    assert any("near-degenerate" in r for r in rep.reasons)
    # with the noise level: the mirror's chi-square gap decides (hand value: the flip
    # changes the ranges by ~1e-4 m, far below sigma = 0.05 m)
    rep = localizability(A, 1, P, positions=[[5.0, 4.0]], sigma=0.05)
    assert rep.near_degenerate and rep.mirror_gap is not None and rep.mirror_gap < 1.0
    # well-spread anchors: a large gap, globally unique
    B = np.array([[0.0, 0.0], [5.0, 8.0], [10.0, 0.0]])
    rep = localizability(B, 1, P, positions=[[5.0, 4.0]], sigma=0.05)
    assert not rep.near_degenerate and rep.globally_unique is True
    assert rep.mirror_gap is not None and rep.mirror_gap > 1e3
