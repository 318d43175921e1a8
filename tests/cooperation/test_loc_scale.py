"""A localization does not depend on the unit of length (the floors follow the layout)."""

from __future__ import annotations

import numpy as np
import pytest

import coopdiag as cd

# review 10e's layout (4 anchors in a 10 m field, 6 robots; noise 0.01 m of fixed draws):
# scaled by 1e-3 (a 1 cm field, 10 um noise) it stopped after 127 iterations far from the
# minimum, every robot inconsistent, while the 10 m field converges in 7 (the solver's
# floors took a length scale of at least 1 m)
A = np.array([[9.1265, 6.0379], [4.7943, 9.1881], [3.1252, 5.5383], [9.5448, 5.7140]])
X = np.array([[4.4821, 9.7586], [0.9009, 1.2496], [3.6285, 8.2667], [7.0138, 1.0604],
              [5.8823, 3.2569], [1.9778, 0.5243]])
P = np.array([[0, 4], [1, 4], [2, 4], [3, 4], [2, 5], [0, 6], [1, 6], [2, 6], [3, 6], [4, 6],
              [0, 7], [2, 7], [3, 7], [5, 7], [0, 8], [1, 8], [2, 8], [3, 8], [4, 8], [5, 8],
              [6, 8], [7, 8], [2, 9], [5, 9], [7, 9], [8, 9]])


@pytest.mark.parametrize("solver", ["dense", "sparse", "iterative"])
@pytest.mark.parametrize("factor", [1e-4, 1e-3, 1e3])
def test_a_scaled_layout_gives_the_scaled_answer(factor: float, solver: str) -> None:
    nodes = np.vstack([A, X])
    d = np.hypot(*(nodes[P[:, 0]] - nodes[P[:, 1]]).T)
    D = d + 0.01 * np.random.default_rng(5).standard_normal((20, len(d)))
    ref = cd.localize(A, P, D, sigma=0.01, solver=solver)
    got = cd.localize(A * factor, P, D * factor, sigma=0.01 * factor, solver=solver)
    np.testing.assert_array_equal(got.status, ref.status)
    np.testing.assert_allclose(got.positions / factor, ref.positions, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(got.chi2, ref.chi2, rtol=1e-6)
    assert ref.trusted.mean() > 0.9
