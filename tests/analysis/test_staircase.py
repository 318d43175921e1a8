"""The observability staircase and the coupling split against hand values and slycot."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import coopdiag as cd
from coopdiag.analysis import default_observability_tol
from coopdiag.analysis.staircase import (
    coupling_components,
    observability_staircase,
    staircase_tolerances,
)


def _sparse_system(seed: int, n: int, p: int, density: float) -> tuple[np.ndarray, np.ndarray]:
    """Random (A, C) with exact zeros: decisions are structural (clear) generically."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) * (rng.uniform(size=(n, n)) < density)
    C = rng.normal(size=(p, n)) * (rng.uniform(size=(p, n)) < density)
    return A, C


def _orthogonal(seed: int, n: int) -> np.ndarray:
    Q, R = np.linalg.qr(np.random.default_rng(seed).normal(size=(n, n)))
    return np.asarray(Q * np.sign(np.diag(R)))


def test_chain_by_hand() -> None:
    # x1' = x2, x2' = x3, x3' = 0, x4' = -x4 with y = x1: chain 1, 1, 1; x4 unobservable
    A = np.zeros((4, 4))
    A[0, 1] = A[1, 2] = 1.0
    A[3, 3] = -1.0
    C = np.array([[1.0, 0.0, 0.0, 0.0]])
    s = observability_staircase(A, C)
    assert s.rank == 3 and s.block_sizes == (1, 1, 1, 0)
    for sv in s.step_singular_values[:3]:
        np.testing.assert_allclose(sv, [1.0])
    np.testing.assert_allclose(s.Q.T @ s.Q, np.eye(4), atol=1e-15)
    np.testing.assert_allclose(s.Q.T @ A @ s.Q, s.A, atol=1e-15)
    np.testing.assert_allclose(C @ s.Q, s.C, atol=1e-15)
    np.testing.assert_array_equal(s.A[:3, 3:], 0.0)
    np.testing.assert_allclose(s.A[3, 3], -1.0)
    assert s.residual == 0.0 and s.gap == np.inf
    rep = cd.observability(A, C)
    assert rep.block_sizes == (1, 1, 1)  # trailing zero step dropped in the report
    np.testing.assert_allclose(rep.unobservable_modes, [-1.0])


def test_tolerances_are_the_documented_formula() -> None:
    A, C = _sparse_system(0, 7, 3, 1.0)  # dense: one component
    tc, ta = staircase_tolerances(A, C)
    eps = np.finfo(float).eps
    assert tc == pytest.approx(490 * eps * np.linalg.norm(C), rel=1e-14)
    assert ta == pytest.approx(490 * eps * np.linalg.norm(A), rel=1e-14)
    # the observability decision takes C with unit rows (the outputs' units removed)
    Cu = C / np.max(np.abs(C), axis=1, keepdims=True)
    want = max(staircase_tolerances(A, Cu))
    assert default_observability_tol(A, C) == want
    rep = cd.observability(A, C)
    assert rep.n_components == 1 and rep.tol == want


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    n=st.integers(1, 9),
    p=st.integers(1, 3),
    density=st.sampled_from([0.15, 0.3, 0.5]),
)
def test_rank_agrees_with_slycot_and_is_orthogonally_invariant(
    seed: int, n: int, p: int, density: float
) -> None:
    slycot = pytest.importorskip("slycot")
    A, C = _sparse_system(seed, n, p, density)
    nr = slycot.tb01pd(n, 1, p, A.copy(), np.zeros((n, p)), C.copy(), job="O", equil="N",
                       tol=0.0)[3]
    rep = cd.observability(A, C)
    assert rep.rank == nr
    Q = _orthogonal(seed + 1, n)
    rot = cd.observability(Q.T @ A @ Q, C @ Q)
    assert rot.rank == nr
    assert rot.block_sizes == rep.block_sizes
    kd = cd.kalman_decomposition(A, np.zeros((n, 1)), C)
    assert kd.n_observable == nr
    assert kd.coupling_residual <= 1e-12 * max(1.0, float(np.linalg.norm(A)))


@pytest.mark.parametrize(
    ("A", "C", "groups"),
    [
        # a chain 0 - 1 through A, 2 alone, 3 - 4 through a shared output row
        (
            [[0, 1, 0, 0, 0], [0, 0, 0, 0, 0], [0, 0, 5, 0, 0], [0, 0, 0, 0, 0],
             [0, 0, 0, 0, 0]],
            [[1, 0, 0, 0, 0], [0, 0, 0, 1, 1]],
            [[0, 1], [2], [3, 4]],
        ),
        # A[j, i] alone links i and j (one direction is enough)
        ([[0, 0], [2, 0]], [[0, 0]], [[0, 1]]),
        # interleaved: 0 - 2 and 1 - 3
        ([[0, 0, 1, 0], [0, 0, 0, 0], [0, 0, 0, 0], [0, 1, 0, 0]], [[0, 0, 0, 0]],
         [[0, 2], [1, 3]]),
    ],
)
def test_coupling_components_by_hand(
    A: list[list[float]], C: list[list[float]], groups: list[list[int]]
) -> None:
    Am, Cm = np.asarray(A, float), np.asarray(C, float)
    got = coupling_components(Am, Cm)
    assert [S.tolist() for S, _ in got] == groups
    for S, R in got:  # the rows are exactly the non-zero output rows touching S
        assert R.tolist() == np.flatnonzero(np.any(Cm[:, S] != 0, axis=1)).tolist()


def test_components_decide_at_their_own_scale() -> None:
    # two decoupled observable chains at scales 1e-8 and 1e8: one dense staircase over
    # both would drop the small one (its blocks below eps * 1e8); per component both count
    chain = np.array([[0.0, 1.0], [0.0, 0.0]])
    A = np.zeros((4, 4))
    A[:2, :2] = 1e-8 * chain
    A[2:, 2:] = 1e8 * chain
    C = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    rep = cd.observability(A, C)
    assert rep.rank == 4 and rep.n_components == 2
    whole = observability_staircase(A, C)
    assert whole.rank == 3  # the scale problem the split avoids


def test_explicit_tol_and_bad_tol() -> None:
    A, C = _sparse_system(3, 5, 2, 0.5)
    s = observability_staircase(A, C, tol=1e300)
    assert s.rank == 0 and s.step_tols == (1e300,)
    with pytest.raises(cd.ArgumentError, match="tol"):
        observability_staircase(A, C, tol=-1.0)


def test_balanced_staircase_is_a_similarity() -> None:
    A, C = _sparse_system(5, 6, 2, 0.7)
    d = np.logspace(-5, 5, 6)
    Ad, Cd = (d[:, None] * A) / d[None, :], C / d[None, :]
    s = observability_staircase(Ad, Cd, balance=True)
    D = s.scaling
    assert np.all(np.log2(D) == np.round(np.log2(D)))  # powers of two: exact
    Ab = (Ad * D[None, :]) / D[:, None]
    np.testing.assert_allclose(s.Q.T @ Ab @ s.Q, s.A, atol=1e-9 * np.linalg.norm(Ab))
    assert s.rank == observability_staircase(A, C).rank
