"""Reliability report, PBH/staircase agreement, per-component Kalman decomposition.

Truth from construction (known block structure, Jordan chains) or slycot, never from the
library's own tolerance.
"""

import warnings

import control
import numpy as np
import pytest

import coopdiag as cd


def _known(rng: np.random.Generator, n1: int, n2: int, p: int) -> tuple[np.ndarray, ...]:
    A11 = rng.standard_normal((n1, n1))
    C1 = rng.standard_normal((p, n1))
    A = np.block([[A11, np.zeros((n1, n2))], [rng.standard_normal((n2, n1)),
                                               rng.standard_normal((n2, n2))]])
    return A, np.hstack([C1, np.zeros((p, n2))])


@pytest.mark.parametrize("k", [2, 3])
@pytest.mark.parametrize("seed", range(8))
def test_units_in_rotated_basis_never_wrong_and_confident(k: int, seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    n1, n2, p = int(rng.integers(2, 9)), int(rng.integers(1, 9)), int(rng.integers(1, 4))
    n = n1 + n2
    A0, C0 = _known(rng, n1, n2, p)
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    S = np.diag(10.0 ** rng.uniform(-k, k, n)) @ Q
    A, C = np.linalg.solve(S, A0 @ S), C0 @ S
    for bal in (False, True):
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            r = cd.observability(A, C, balance=bal)
        if r.rank != n1:  # truth from the construction
            assert not r.reliable and "NOT RELIABLE" in str(r)
            assert any(issubclass(x.category, cd.ObservabilityWarning) for x in w)
            lo, hi = r.tol_range
            assert lo < hi and r.gap == pytest.approx(hi / lo if lo > 0 else np.inf)


def test_reviewer_p1_chain_weak_step_is_flagged() -> None:
    # p = 1 chain (one value per step): the observable-looking weak step must be flagged
    rng = np.random.default_rng(7)
    A0, C0 = _known(rng, 5, 6, 1)
    n = 11
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    S = np.diag(10.0 ** rng.uniform(-2, 2, n)) @ Q
    A, C = np.linalg.solve(S, A0 @ S), C0 @ S
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", cd.ObservabilityWarning)
        r = cd.observability(A, C)
        k = cd.kalman_decomposition(A, np.ones((n, 1)), C)
    assert k.n_observable == r.rank and k.report.reliable == r.reliable
    assert r.rank == 5 or not r.reliable


def test_clean_systems_are_reliable_and_agree_with_slycot() -> None:
    slycot = pytest.importorskip("slycot")
    rng = np.random.default_rng(3)
    for _ in range(5):
        A0, C0 = _known(rng, 4, 3, 2)
        Q, _ = np.linalg.qr(rng.standard_normal((7, 7)))
        A, C = Q.T @ A0 @ Q, C0 @ Q
        r = cd.observability(A, C)
        nr = slycot.tb01pd(7, 2, 2, A.copy(), np.zeros((7, 2)), C.copy(), job="O",
                           equil="N", tol=0.0)[3]
        assert r.rank == nr == 4 and r.reliable and r.warning == ""


N4 = np.diag(np.ones(3), 1)  # x' = [x2, x3, x4, 0]


@pytest.mark.parametrize(
    ("A", "C", "modes"),
    [
        (N4, np.array([[0.0, 0, 0, 1]]), [0, 0, 0]),  # x4 seen: N3 on x1..x3 unobserved
        (N4, np.array([[0.0, 1, 0, 0]]), [0]),  # x2, x3, x4 seen; x1 not
        (np.array([[1.0, 1, 0], [0, 1, 1], [0, 0, 1]]), np.array([[0.0, 0, 1]]), [1, 1]),
        (np.array([[-1.0, 0, 0], [0.5, 2, 1], [0, 0, 2]]), np.array([[1.0, 0, 0]]), [2, 2]),
    ],
)
@pytest.mark.parametrize("rotate", [False, True])
def test_defective_modes_algebraic_multiplicity_agree(
    A: np.ndarray, C: np.ndarray, modes: list[float], rotate: bool
) -> None:
    n = A.shape[0]
    if rotate:
        Q, _ = np.linalg.qr(np.random.default_rng(1).standard_normal((n, n)))
        A, C = Q.T @ A @ Q, C @ Q
    with warnings.catch_warnings():
        warnings.simplefilter("error", cd.ObservabilityWarning)
        r = cd.observability(A, C)
        pbh = cd.pbh_unobservable_modes(A, C)
        k = cd.kalman_decomposition(A, np.ones((n, 1)), C)
    assert r.rank == n - len(modes) == k.n_observable
    # a Jordan block of size 3 spreads computed eigenvalues by eps^(1/3) ~ 6e-6
    np.testing.assert_allclose(np.sort(np.abs(pbh)), np.abs(modes), atol=1e-4)
    np.testing.assert_allclose(np.sort(np.abs(r.unobservable_modes)), np.abs(modes), atol=1e-4)
    assert len(pbh) == len(r.unobservable_modes) == k.A22.shape[0]


def test_pbh_reports_disagreement() -> None:
    # staircase forced to call everything observable with a tiny tol is not PBH's concern;
    # an unobservable mode the staircase misses (coordinates cond 1e6) is warned about
    rng = np.random.default_rng(7)
    A0, C0 = _known(rng, 8, 3, 3)
    Q, _ = np.linalg.qr(rng.standard_normal((11, 11)))
    S = np.diag(10.0 ** np.linspace(-3, 3, 11)) @ Q
    A, C = np.linalg.solve(S, A0 @ S), C0 @ S
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        r = cd.observability(A, C)
        pbh = cd.pbh_unobservable_modes(A, C)
    if r.rank != 8:
        assert not r.reliable
    if len(pbh) != r.n_unobservable:
        assert any("disagree" in str(x.message) for x in w)


def test_kalman_per_component_matches_dense_similarity() -> None:
    lss = cd.LargeScaleSystem.from_team([cd.Omni3() for _ in range(3)], outputs="paper",
                                        phidot=[-1.0, 0.0, 2.0])
    k = cd.kalman_decomposition(lss.A, lss.B, lss.C)
    T = k.T
    np.testing.assert_allclose(T.T @ T, np.eye(T.shape[0]), atol=1e-14)
    np.testing.assert_allclose(k.A, T.T @ lss.A @ T, atol=1e-12)
    np.testing.assert_allclose(k.B, T.T @ lss.B, atol=1e-12)
    np.testing.assert_allclose(k.C, lss.C @ T, atol=1e-12)
    r = k.n_observable
    assert r == 12 and np.all(k.A[:r, r:] == 0) and np.all(k.C[:, r:] == 0)
    # generic coupled + decoupled mix, staircase T (no permutation)
    rng = np.random.default_rng(5)
    A1, C1 = _known(rng, 3, 2, 1)
    Q, _ = np.linalg.qr(rng.standard_normal((5, 5)))
    A = np.zeros((7, 7))
    A[:5, :5] = Q.T @ A1 @ Q
    A[5:, 5:] = [[0.0, 1], [0, 0]]
    C = np.zeros((2, 7))
    C[0, :5] = C1 @ Q
    C[1, 5] = 1.0
    B = rng.standard_normal((7, 2))
    k = cd.kalman_decomposition(A, B, C)
    assert k.n_observable == 3 + 2  # x6 seen, x6' = x7
    np.testing.assert_allclose(k.A, k.T.T @ A @ k.T, atol=1e-12)
    np.testing.assert_allclose(k.B, k.T.T @ B, atol=1e-12)
    np.testing.assert_allclose(k.C, C @ k.T, atol=1e-12)


def test_transfer_function_is_refused_with_the_fix() -> None:
    tf = control.tf([1], [1, 2, 1])
    for f in (cd.observability, cd.pbh_unobservable_modes, cd.kalman_decomposition):
        with pytest.raises(cd.DimensionError, match=r"transfer function.*control\.ss"):
            f(tf)
    assert cd.observability(control.ss(tf)).rank == 2


def test_report_text_says_observable_dimension() -> None:
    r = cd.observability(np.diag([-1.0, -2.0]), np.array([[1.0, 0.0]]))
    assert str(r).startswith("observable dimension 1 of 2")


def test_a_weakly_observable_mode_pbh_warning_says_why() -> None:
    """Review 11c F3: a block seen through C with weight 1e-6 is observable (by
    construction; the staircase says rank 6, reliable) and below PBH's sqrt(eps) margin.
    The warning names the two tolerances, not rounding of the data."""
    from scipy.stats import ortho_group

    r = np.random.default_rng(0)
    A11, A22, A21 = r.normal(size=(4, 4)), r.normal(size=(2, 2)), r.normal(size=(2, 4))
    A = np.block([[A11, np.zeros((4, 2))], [A21, A22]])
    C = np.hstack([r.normal(size=(1, 4)), [[1e-6, 0.0]]])
    Q = ortho_group.rvs(6, random_state=0)
    A, C = Q.T @ A @ Q, C @ Q
    rep = cd.observability(A, C)
    assert rep.rank == 6 and rep.reliable
    with pytest.warns(cd.errors.ObservabilityWarning, match="tolerances differ") as rec:
        modes = cd.pbh_unobservable_modes(A, C)
    assert modes.size == 1
    assert not any("within rounding" in str(w.message) for w in rec)
