"""Localizability (docs/paper-notes.md L3): the paper's rule vs Jacobian rank and rigidity."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopdiag.analysis.flips import reflection_gap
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


# ---------------------------------------------------------------- partner and group margins
# Robot 0 ranges to beacons (0,0), (10,0) and to robot 1 at (5, h); robot 1 ranges to the
# three beacons (0,0), (10,0), (5,8) and to robot 0. Robot 0's partners have the margin
# h / sqrt(75) (centred scatter diag(50, 2 h^2 / 3)); reflected across their best-fit line
# y = h / 3, robot 0 at (5, 4) goes to (5, 2h/3 - 4).
PARTNER_BEACONS = np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 8.0]])
PARTNER_PAIRS = np.array([[0, 3], [1, 3], [3, 4], [0, 4], [1, 4], [2, 4]])


def partner_layout(h: float) -> np.ndarray:
    return np.array([[5.0, 4.0], [5.0, h]])


def hand_gap(h: float, sigma: float) -> float:
    """Cost of robot 0's reflection: its ranges to (0,0), (10,0) and (5, h)."""
    side = math.hypot(5, 4 - 2 * h / 3) - math.hypot(5, 4)
    middle = (4 + h / 3) - abs(4 - h)
    return (2 * side**2 + middle**2) / sigma**2


@pytest.mark.parametrize(
    ("h", "sigma", "verdict"),
    [
        (0.0, None, "exact"),  # exactly collinear partners: the mirror fits exactly
        (1e-3, None, "near"),  # the review's layout: margin 1.15e-4
        (1e-3, 0.1, "near"),
        (0.1, None, "unique"),  # margin 0.0115 > 0.01 ...
        (0.1, 0.1, "near"),  # ... but the flip's gap 2.1 < 13.8 at sigma = 0.1 m
        (0.1, 0.01, "unique"),  # gap 212 at sigma = 0.01 m
        (6.0, None, "unique"),  # well spread: margin 0.69
        (6.0, 0.1, "unique"),
    ],
)
def test_nearly_collinear_range_partners(h: float, sigma: float | None, verdict: str) -> None:
    rep = localizability(PARTNER_BEACONS, 2, PARTNER_PAIRS, positions=partner_layout(h),
                         sigma=sigma)
    assert rep.locally_unique and rep.unlocalizable == ()
    assert rep.partner_margin[0] == pytest.approx(h / math.sqrt(75), rel=1e-9, abs=1e-15)
    if sigma is None:
        assert rep.partner_gap is None
    else:
        assert rep.partner_gap is not None
        # the bare reflection costs the hand value; the reported gap is the refined
        # mirror's, no larger (inf: it refines back onto the positions, h = 6)
        nodes = np.vstack([PARTNER_BEACONS, partner_layout(h)])
        bare = reflection_gap(nodes, PARTNER_PAIRS, np.array([3]), np.array([0, 1, 4]), sigma)
        assert bare == pytest.approx(hand_gap(h, sigma), rel=1e-8, abs=1e-12)
        assert rep.partner_gap[0] <= bare * (1 + 1e-9) or (
            rep.partner_gap[0] == math.inf and verdict == "unique")
    assert rep.globally_unique is (verdict == "unique")
    assert rep.near_degenerate is (verdict == "near")
    assert rep.near_degenerate_robots == ((0,) if verdict == "near" else ())
    assert rep.ambiguous == ((0,) if verdict == "exact" else ())
    if verdict == "near":
        assert any("robot 0 (node 3) is near-degenerate" in r for r in rep.reasons)
    # generically the network is globally rigid: the margin alone decides here
    assert any("3-connected and redundantly rigid" in r for r in rep.reasons)


def test_hand_gap_values_quoted_above() -> None:
    assert hand_gap(0.1, 0.1) == pytest.approx(2.121, rel=1e-3)
    assert hand_gap(0.1, 0.01) == pytest.approx(212.1, rel=1e-3)


# Robots 1 and 2 (nodes 4, 5) range to each other and to nodes {0, 1, 3} only (beacons
# (0,0), (10,0) and robot 0 at (5, h)): each robot's own partners are well spread, but the
# pair hangs on the 3 nodes {0, 1, 3}, whose margin is h / sqrt(75) again.
GROUP_PAIRS = np.array([[0, 3], [1, 3], [2, 3], [0, 4], [1, 4], [4, 5], [3, 5], [1, 5]])


@pytest.mark.parametrize(
    ("h", "verdict"), [(0.0, "exact"), (1e-3, "near"), (5e-2, "near"), (-3.0, "unique")]
)
def test_group_attached_through_three_nearly_collinear_nodes(h: float, verdict: str) -> None:
    X = np.array([[5.0, h], [3.0, 5.0], [7.0, 6.0]])
    rep = localizability(PARTNER_BEACONS, 3, GROUP_PAIRS, positions=X)
    assert rep.locally_unique
    assert min(rep.partner_margin) > 0.1  # no single robot's partners are near collinear
    group = [g for g in rep.groups if g.robots == (1, 2) and g.attachment == (0, 1, 3)]
    assert len(group) == 1
    assert group[0].margin == pytest.approx(abs(h) / math.sqrt(75), rel=1e-9, abs=1e-15)
    assert group[0].exact is (verdict == "exact")
    assert group[0].near_degenerate is (verdict == "near")
    assert rep.globally_unique is (verdict == "unique")
    assert rep.near_degenerate_robots == ((1, 2) if verdict == "near" else ())
    assert rep.ambiguous == ((1, 2) if verdict == "exact" else ())


def test_group_hanging_on_two_nodes_is_an_exact_mirror() -> None:
    # robots 1, 2 range only to anchor 0, robot 0 and each other: a 2-node cut {0, 3}
    pairs = np.array([[0, 3], [1, 3], [2, 3], [0, 4], [3, 4], [4, 5], [0, 5], [3, 5]])
    X = np.array([[5.0, 3.0], [2.0, 6.0], [6.0, 7.0]])
    rep = localizability(PARTNER_BEACONS, 3, pairs, positions=X, sigma=0.05)
    assert rep.locally_unique and rep.globally_unique is False
    assert rep.ambiguous == (1, 2) and rep.near_degenerate_robots == ()
    (g,) = rep.groups
    assert g.robots == (1, 2) and g.attachment == (0, 3) and g.exact
    assert g.margin == 0.0 and g.gap is not None and g.gap < 1e-20  # ranges preserved
    assert any("hang on the rest through nodes [0, 3] (2 nodes)" in r for r in rep.reasons)


def test_sigma_must_be_a_positive_number() -> None:
    for bad in (0.0, -1.0, math.inf, math.nan, True, "0.1", 1j, [0.1, 0.2]):
        with pytest.raises(ArgumentError, match="sigma: expected the range standard"):
            localizability(PARTNER_BEACONS, 2, PARTNER_PAIRS, sigma=bad)  # type: ignore[arg-type]


LAYOUTS = {
    "partners exact": (PARTNER_BEACONS, 2, PARTNER_PAIRS, partner_layout(0.0)),
    "partners near": (PARTNER_BEACONS, 2, PARTNER_PAIRS, partner_layout(1e-3)),
    "partners borderline": (PARTNER_BEACONS, 2, PARTNER_PAIRS, partner_layout(0.1)),
    "partners spread": (PARTNER_BEACONS, 2, PARTNER_PAIRS, partner_layout(6.0)),
    "group near": (PARTNER_BEACONS, 3, GROUP_PAIRS,
                   np.array([[5.0, 1e-3], [3.0, 5.0], [7.0, 6.0]])),
    "anchors near": (np.array([[0.0, 0.0], [5.0, 1e-4], [10.0, 0.0]]), 1,
                     np.array([[0, 3], [1, 3], [2, 3]]), np.array([[5.0, 4.0]])),
    "paper": (ANCHORS, 3, PAPER_PAIRS, np.array([[2.0, 3.0], [7.0, 2.0], [5.0, 6.0]])),
}


@settings(max_examples=16, deadline=None)
@given(
    name=st.sampled_from(sorted(LAYOUTS)),
    angle=st.floats(-math.pi, math.pi),
    shift=st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)),
    log_scale=st.floats(-2.0, 3.0),
    mirror=st.booleans(),
    with_sigma=st.booleans(),
)
def test_similarity_transform_keeps_verdict_and_relative_margins(
    name: str, angle: float, shift: tuple[float, float], log_scale: float, mirror: bool,
    with_sigma: bool,
) -> None:
    """A rotation (or reflection), translation and scaling of a layout (sigma scaled too)
    changes no verdict and no margin or gap."""
    A, k, P, X = LAYOUTS[name]
    scale = 10.0**log_scale
    c, s = math.cos(angle), math.sin(angle)
    Q = np.array([[c, -s], [s, c]]) @ (np.diag([1.0, -1.0]) if mirror else np.eye(2))

    def move(p: np.ndarray) -> np.ndarray:
        return scale * p @ Q.T + np.asarray(shift)

    sigma = 0.1 if with_sigma else None
    a = localizability(A, k, P, positions=X, sigma=sigma)
    b = localizability(move(A), k, P, positions=move(X),
                       sigma=None if sigma is None else sigma * scale)
    for attr in ("locally_unique", "globally_unique", "near_degenerate", "ambiguous",
                 "near_degenerate_robots", "unlocalizable", "jacobian_rank"):
        assert getattr(a, attr) == getattr(b, attr), attr
    np.testing.assert_allclose(b.partner_margin, a.partner_margin, rtol=1e-6, atol=1e-9)
    assert b.anchor_margin == pytest.approx(a.anchor_margin, rel=1e-6, abs=1e-9)
    assert [(g.robots, g.attachment, g.exact, g.near_degenerate) for g in a.groups] == [
        (g.robots, g.attachment, g.exact, g.near_degenerate) for g in b.groups]
    np.testing.assert_allclose([g.margin for g in b.groups], [g.margin for g in a.groups],
                               rtol=1e-6, atol=1e-9)
    if sigma is not None:
        assert a.partner_gap is not None and b.partner_gap is not None
        np.testing.assert_allclose(b.partner_gap, a.partner_gap, rtol=1e-6, atol=1e-6)
        assert b.mirror_gap == pytest.approx(a.mirror_gap, rel=1e-6, abs=1e-6)


@pytest.mark.parametrize(("pos", "who"), [
    ([[3.0, 3.0], [3.0, 3.0]], "robot 0 (node 3) and robot 1 (node 4)"),
    ([[0.0, 0.0], [5.0, 5.0]], "anchor 0 and robot 0 (node 3)"),
])
def test_coincident_ranged_nodes_are_refused(pos, who) -> None:
    # review 10f F8: the range between two nodes at one point has no derivative; the rank
    # test reported full rank and a locally unique layout
    from coopdiag.errors import DegenerateGeometryError

    A = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    P = np.array([[0, 3], [1, 3], [2, 3], [3, 4], [0, 4]])
    with pytest.raises(DegenerateGeometryError, match=re.escape(who)):
        localizability(A, 2, P, positions=np.array(pos))
    rep = localizability(A, 2, P, positions=np.array([[3.0, 3.0], [3.0, 4.0]]))
    assert rep.jacobian_rank == 4
