"""Redundant rigidity: robots a flex of the measured network moves are ambiguous."""

import numpy as np
import pytest
from scipy.linalg import null_space

import coopdiag as cd
from coopdiag.analysis.localizability import generic_positions, range_jacobian
from coopdiag.cooperation._loc_structure import flexible
from coopdiag.cooperation.localization import LocalizationProblem

A = np.array([[0.0, 0.0], [12.0, 0.0], [6.0, 11.0]])
# a rigid triangle of robots (nodes 3, 4, 5) held by one range to each anchor: rigid, but
# every attaching range is a bridge (3 rigid-body dof, 3 ranges)
TRIANGLE = np.array([[3, 4], [3, 5], [4, 5], [0, 3], [1, 4], [2, 5]])


def brute_force(anchors: np.ndarray, pairs: np.ndarray, k: int) -> np.ndarray:
    """Robots with a null-space component once one range is removed (numpy SVDs)."""
    J = range_jacobian(anchors, generic_positions(anchors, k), pairs)
    out = np.zeros(k, dtype=bool)
    rank = np.linalg.matrix_rank(J)
    for e in range(len(pairs)):
        Je = np.delete(J, e, axis=0)
        if np.linalg.matrix_rank(Je) < rank:
            N = null_space(Je)
            out |= np.abs(N).reshape(k, 2, -1).max(axis=(1, 2)) > 1e-6
    return out


@pytest.mark.parametrize("extra, want", [
    ([], [True, True, True]),                   # three bridges: the triangle flexes
    ([[0, 4], [1, 5], [2, 3]], [False] * 3),    # redundantly rigid
    ([[0, 4]], None),                           # one more range: the brute force says
])
def test_flexible_robots_are_those_of_a_brute_force_search(extra, want) -> None:
    P = np.vstack([TRIANGLE, np.array(extra, dtype=int).reshape(-1, 2)])
    prob = LocalizationProblem(A, P, 3)
    got = flexible(prob, np.ones((1, len(P)), dtype=bool))[0]
    np.testing.assert_array_equal(got, brute_force(A, P, 3))
    if want is not None:
        np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("seed", range(8))
def test_flexible_under_dropouts_matches_the_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a, k = 4, 5
    anchors = rng.uniform(0, 10, (a, 2))
    P = np.array([(i, j) for i in range(a + k) for j in range(max(i + 1, a), a + k)])
    prob = LocalizationProblem(anchors, P, k)
    masks = rng.random((5, len(P))) < 0.45
    got = flexible(prob, masks)
    for b, mask in enumerate(masks):
        J = range_jacobian(anchors, generic_positions(anchors, k), P[mask])
        if np.linalg.matrix_rank(J) < 2 * k:
            continue  # undetermined robots: unlocalizable, not this test's
        np.testing.assert_array_equal(got[b], brute_force(anchors, P[mask], k))


def test_a_flexible_network_is_never_trusted() -> None:
    X = np.array([[5.0, 3.0], [7.5, 4.0], [6.0, 6.0]])
    nodes = np.vstack([A, X])
    d = np.hypot(*(nodes[TRIANGLE[:, 0]] - nodes[TRIANGLE[:, 1]]).T)
    res = cd.localize(A, TRIANGLE, d[None] + 0.01 * np.random.default_rng(1).standard_normal(
        (50, len(d))), sigma=0.01)
    assert not res.trusted.any()
    assert np.all(res.status == 3)
