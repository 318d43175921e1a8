"""Per-pair range noise: the fix is weighted least squares (docs/paper-notes.md L15).

Independent truths: ``scipy.optimize.least_squares`` on the residuals divided by sigma
(started from the truth), the inverse weighted Fisher information ``(J^T S^-1 J)^-1`` with
a Jacobian written out here, and the chi-square law of the weighted residual sum.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.optimize import least_squares

import coopdiag as cd

A = np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 9.0], [0.0, 9.0], [10.0, 9.0]])
TRUTH = np.random.default_rng(3).uniform(1.0, 9.0, (4, 2))
P = np.array([(i, j) for i in range(9) for j in range(i + 1, 9) if j >= 5])
NODES = np.vstack([A, TRUTH])
D0 = np.linalg.norm(NODES[P[:, 0]] - NODES[P[:, 1]], axis=1)
SIG = np.where(np.arange(len(P)) % 2 == 0, 0.02, 0.2)  # the reviewer's alternating case


def _noisy(n: int, seed: int, sig: NDArray[np.float64] = SIG) -> NDArray[np.float64]:
    return D0 + sig * np.random.default_rng(seed).standard_normal((n, len(P)))


def _dist(x: NDArray[np.float64]) -> NDArray[np.float64]:
    nd = np.vstack([A, x.reshape(-1, 2)])
    return np.asarray(np.linalg.norm(nd[P[:, 0]] - nd[P[:, 1]], axis=1))


def _fisher_inverse(x: NDArray[np.float64], sig: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(J^T diag(1/sigma^2) J)^{-1}`` (m^2) at positions x (k, 2), J written out."""
    nd = np.vstack([A, x])
    k = x.shape[0]
    J = np.zeros((len(P), 2 * k))
    for s, (i, j) in enumerate(P):  # test truth, set-up size only
        u = (nd[i] - nd[j]) / np.linalg.norm(nd[i] - nd[j])
        if i >= 5:
            J[s, 2 * (i - 5): 2 * (i - 5) + 2] += u
        if j >= 5:
            J[s, 2 * (j - 5): 2 * (j - 5) + 2] -= u
    return np.asarray(np.linalg.inv(J.T @ (J / (sig * sig)[:, None])))


@pytest.mark.parametrize(
    ("solver", "backend", "method"),
    [("dense", "numba", "gauss-newton"), ("dense", "numpy", "gauss-newton"),
     ("dense", "numba", "levenberg-marquardt"), ("sparse", "auto", "gauss-newton"),
     ("iterative", "numba", "gauss-newton")],
)
def test_positions_are_the_weighted_least_squares_fix(solver: str, backend: str,
                                                      method: str) -> None:
    D = _noisy(6, 9)
    r = cd.localize(A, P, D, sigma=SIG, solver=solver, backend=backend, method=method)
    for b in range(D.shape[0]):
        ref = least_squares(lambda x, d=D[b]: (_dist(x) - d) / SIG, TRUTH.ravel(),
                            method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
        np.testing.assert_allclose(r.positions[b].ravel(), ref.x, atol=1e-6)
        unweighted = least_squares(lambda x, d=D[b]: _dist(x) - d, TRUTH.ravel(), method="lm")
        assert np.max(np.abs(unweighted.x - ref.x)) > 1e-3  # the case separates the two


def test_chi2_has_its_law_and_accurate_fixes_are_trusted() -> None:
    n = 400
    r = cd.localize(A, P, _noisy(n, 11), sigma=SIG)
    dof = int(r.dof[0])
    assert dof == len(P) - 8
    # E[chi2] = dof (std of the mean sqrt(2 dof / n) = 0.3); unweighted positions give ~112
    assert abs(float(np.mean(r.chi2)) - dof) < 1.5
    err = np.linalg.norm(r.positions - TRUTH, axis=-1)
    accurate = err < 10 * 0.2
    assert accurate.all()
    assert float(np.mean(r.trusted[accurate])) >= 0.97


def test_covariance_is_the_inverse_weighted_fisher_information() -> None:
    r = cd.localize(A, P, _noisy(3, 12), sigma=SIG)
    assert r.covariance is not None
    for b in range(3):
        want = _fisher_inverse(r.positions[b], SIG)
        # documented unit: per sigma_ref^2 = min(sigma)^2
        np.testing.assert_allclose(r.covariance[b] * SIG.min() ** 2, want, rtol=1e-9,
                                   atol=1e-15)


@pytest.mark.parametrize("solver", ["dense", "sparse"])
def test_scalar_sigma_equals_the_same_sigma_per_pair(solver: str) -> None:
    D = _noisy(20, 13, np.full(len(P), 0.05))
    a = cd.localize(A, P, D, sigma=0.05, solver=solver)
    b = cd.localize(A, P, D, sigma=np.full(len(P), 0.05), solver=solver)
    c = cd.localize(A, P, D, solver=solver)  # unweighted
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.positions, c.positions)
    np.testing.assert_array_equal(a.chi2, b.chi2)
    np.testing.assert_array_equal(a.status, b.status)
    if a.covariance is not None and b.covariance is not None:
        np.testing.assert_array_equal(a.covariance, b.covariance)


@pytest.mark.parametrize("solver", ["dense", "sparse"])
def test_huber_thresholds_scale_with_each_pairs_sigma(solver: str) -> None:
    """``sum_s rho_c(r_s / sigma_s)``: scipy's Huber on r / sigma, f_scale c / min sigma."""
    D = _noisy(4, 14)
    D[:, 3] += 1.5  # an outlier on a 0.2 m pair
    delta = 0.03  # metres at min sigma = 0.02 m: 1.5 sigma
    r = cd.localize(A, P, D, sigma=SIG, loss="huber", huber_delta=delta, solver=solver,
                    tol=1e-14)
    for b in range(D.shape[0]):
        ref = least_squares(lambda x, d=D[b]: (_dist(x) - d) / SIG, TRUTH.ravel(),
                            loss="huber", f_scale=delta / SIG.min(), method="trf",
                            xtol=1e-15, ftol=1e-15, gtol=1e-15)
        # IRLS converges linearly and stops on a flat cost (solvers.rule COST_FTOL): up
        # to 3.4e-6 m short here (Nelder-Mead agrees with scipy to 1e-8)
        np.testing.assert_allclose(r.positions[b].ravel(), ref.x, atol=1e-5)
