"""The iterative solver's compaction of the measured equations, against numpy's."""

import numpy as np
import pytest

from coopdiag.cooperation.solvers.iterative import _compact


@pytest.mark.parametrize("B", [1, 3])
@pytest.mark.parametrize("fraction", [0.0, 0.37, 1.0])
def test_compact_keeps_the_equations_measured_in_some_problem_in_order(B, fraction):
    rng = np.random.default_rng(B + int(10 * fraction))
    m = 501
    W = (rng.random((B, m)) < fraction).astype(np.float64)
    D = np.where(W > 0, rng.uniform(0.0, 12.0, (B, m)), 0.0)
    c = rng.normal(size=(m, 2))
    ri0 = rng.integers(-1, 40, m)
    ri1 = rng.integers(0, 40, m)
    keep = (W != 0.0).any(axis=0)
    want = (D[:, keep], W[:, keep], c[keep], ri0[keep], ri1[keep])
    got = _compact(D, W, c, ri0, ri1)
    for g, w in zip(got, want, strict=True):
        assert g.dtype == w.dtype and np.array_equal(g, w)
