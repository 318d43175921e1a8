"""Neighbourhood test (paper §4.1): range and line of sight, dense and sparse."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from coopdiag.cooperation.neighborhood import neighbor_pairs, neighbors
from coopdiag.errors import ArgumentError, DimensionError


def brute_force(X: np.ndarray, r: float) -> np.ndarray:
    d = np.linalg.norm(X[:, None] - X[None], axis=-1)
    adj = d <= r
    np.fill_diagonal(adj, False)
    return adj


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 60), st.floats(0.5, 5.0))
def test_matches_brute_force(seed: int, k: int, r: float) -> None:
    X = np.random.default_rng(seed).uniform(0, 10, (k, 2))
    adj = neighbors(X, r)
    assert adj.dtype == bool and adj.shape == (k, k)
    np.testing.assert_array_equal(adj, brute_force(X, r))
    sparse = neighbors(X, r, sparse=True)
    assert sp.issparse(sparse)
    np.testing.assert_array_equal(sparse.toarray(), adj)


def test_line_of_sight_blocks_pairs() -> None:
    X = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 4.0], [4.0, 4.0]])
    wall = np.array([[1.5, -1.0], [2.5, -1.0], [2.5, 1.0], [1.5, 1.0]])  # between 0 and 1
    free = neighbors(X, 10.0)
    assert free[0, 1] and free[2, 3]
    blocked = neighbors(X, 10.0, [wall])
    assert not blocked[0, 1] and not blocked[1, 0]
    assert blocked[2, 3] and blocked[0, 2]
    # the diagonal 0-3 passes at (2, 2): clear of the wall
    assert blocked[0, 3]
    # shapely geometries work too, and give the same graph
    same = neighbors(X, 10.0, [shapely.Polygon(wall)])
    np.testing.assert_array_equal(same, blocked)
    np.testing.assert_array_equal(neighbors(X, 10.0, shapely.Polygon(wall)), blocked)


def test_touching_an_obstacle_counts_as_blocked() -> None:
    X = np.array([[0.0, 1.0], [4.0, 1.0]])
    box = [[1.0, -1.0], [3.0, -1.0], [3.0, 1.0], [1.0, 1.0]]  # top edge on the segment
    assert not neighbors(X, 10.0, [box])[0, 1]


def test_thousands_of_nodes_sparse() -> None:
    X = np.random.default_rng(1).uniform(0, 300, (3000, 2))
    adj = neighbors(X, 10.0, sparse=True)
    assert adj.shape == (3000, 3000)
    assert (adj != adj.T).nnz == 0 and adj.diagonal().sum() == 0
    p = neighbor_pairs(X, 10.0)
    assert adj.nnz == 2 * p.shape[0]
    d = np.linalg.norm(X[p[:, 0]] - X[p[:, 1]], axis=1)
    assert d.max() <= 10.0


def test_bad_input() -> None:
    with pytest.raises(ArgumentError, match="comm_range"):
        neighbors(np.zeros((2, 2)), -1.0)
    with pytest.raises(DimensionError, match="positions"):
        neighbors(np.zeros((2, 3)), 1.0)
    with pytest.raises(ArgumentError, match="obstacles"):
        neighbors(np.zeros((2, 2)), 1.0, 5)
    with pytest.raises(DimensionError, match=r"obstacles\[0\]"):
        neighbors(np.array([[0.0, 0.0], [1.0, 0.0]]), 2.0, [[[0.0, 0.0], [1.0, 1.0]]])
