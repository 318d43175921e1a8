"""The sparse and iterative paths' dilution of precision is the dense path's (exact blocks).

Up to ``_loc_structure.EXACT_DOP_MAX_ROBOTS`` robots the sparse and iterative solvers take
each robot's 2x2 block of ``(J^T W J)^{-1}`` for the DOP, as the dense path does, instead
of the inverse of the robot's own block (a lower bound that held other robots fixed):
docs/paper-notes.md L19.
"""

from __future__ import annotations

import numpy as np
import pytest

import coopdiag as cd

# review 10e's chain layout (4 anchors, 7 robots in a row; sigma 0.1 m): the far end's
# DOP is 2.77 dense, 0.80 from its own block; its fix 25 sigma off was trusted by sparse
A = np.array([[-0.0359, -0.1791], [4.2155, 0.0565], [0.0400, 3.6165], [3.8538, 4.1355]])
X = np.array([[4.0494, 0.5993], [6.4623, -0.3279], [8.4301, 2.0822], [12.8691, 3.3291],
              [13.3193, 2.1697], [13.8323, 1.7126], [15.2847, 0.4328]])
P = np.array([[0, 4], [0, 5], [1, 4], [1, 5], [1, 6], [1, 8], [3, 4], [3, 5], [3, 7], [4, 5],
              [4, 6], [4, 7], [5, 6], [5, 7], [5, 8], [6, 7], [6, 8], [6, 9], [7, 8], [7, 9],
              [7, 10], [8, 9], [8, 10], [9, 10]])


def _ranges(n: int, seed: int, sigma: float) -> np.ndarray:
    nodes = np.vstack([A, X])
    d = np.hypot(*(nodes[P[:, 0]] - nodes[P[:, 1]]).T)
    return np.abs(d + sigma * np.random.default_rng(seed).standard_normal((n, len(d))))


@pytest.mark.parametrize("solver", ["sparse", "iterative"])
def test_dop_and_statuses_equal_the_dense_paths(solver: str) -> None:
    D = _ranges(60, 1, 0.1)
    dense = cd.localize(A, P, D, sigma=0.1, solver="dense")
    other = cd.localize(A, P, D, sigma=0.1, solver=solver)
    same = np.all(np.hypot(*(dense.positions - other.positions).transpose(2, 0, 1)) < 1e-6,
                  axis=1)
    assert same.mean() > 0.9  # the same minimum in most problems
    np.testing.assert_allclose(other.dop[same], dense.dop[same], rtol=1e-5)
    np.testing.assert_array_equal(other.status[same], dense.status[same])
    # the chain's far end is beyond max_dop = 2.5: never trusted on either path
    assert not other.trusted[:, 6].any()
    assert (other.dop[:, 6] > 2.5).all()

