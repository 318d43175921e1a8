"""Rank decisions and PBH modes independent of the magnitude and units of A and C."""

import warnings

import numpy as np
import pytest

import coopdiag as cd


def known(seed: int, n: int = 8, r: int = 5, p: int = 2):
    """Block-triangular (A, C) with (A11, C1) observable: rank r, modes eig(A22)."""
    rng = np.random.default_rng(seed)
    A11 = rng.standard_normal((r, r))
    A = np.block([[A11, np.zeros((r, n - r))],
                  [rng.standard_normal((n - r, r)), rng.standard_normal((n - r, n - r))]])
    C = np.hstack([rng.standard_normal((p, r)), np.zeros((p, n - r))])
    return A, C, np.sort_complex(np.linalg.eigvals(A[r:, r:]))


CASES = {"triangular": known(0, 6, 4, 1),
         "identity": (np.eye(3), np.ones((1, 3)), np.array([1.0, 1.0], dtype=complex))}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("e", [-300, -200, -150, -50, 0, 50, 154, 200, 300])
def test_the_magnitude_of_the_entries_does_not_change_the_decision(e: int, case: str) -> None:
    A, C, modes = CASES[case]
    s = 10.0 ** e
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no disagreement or unreliability warning
        for Am, Cm in ((s * A, s * C), (s * A, C)):
            rep = cd.observability(Am, Cm)
            assert rep.rank == A.shape[0] - modes.size and rep.reliable
            assert np.isfinite(rep.tol)
            np.testing.assert_allclose(np.sort_complex(rep.unobservable_modes) / s, modes,
                                       rtol=1e-6)
            pbh = cd.pbh_unobservable_modes(Am, Cm)
            np.testing.assert_allclose(np.sort_complex(pbh) / s, modes, rtol=1e-6)


@pytest.mark.parametrize("k", [3, 9, 12, 15])
def test_the_units_of_the_outputs_do_not_change_the_decision(k: int) -> None:
    # y -> D y with D diagonal and invertible: the same observability
    rng = np.random.default_rng(k)
    rob = cd.Omni3()
    A, C = np.asarray(rob.A(0.5)), np.asarray(rob.C_full)
    D = np.diag(10.0 ** rng.uniform(-k, k, C.shape[0]))
    rep = cd.observability(A, D @ C)
    assert rep.rank == cd.observability(A, C).rank == A.shape[0]
    assert rep.reliable


@pytest.mark.parametrize("seed", range(25))
def test_pbh_agrees_with_the_staircase_after_a_change_of_state_units(seed: int) -> None:
    A, C, modes = known(seed)
    T = np.diag(10.0 ** np.linspace(-2, 2, A.shape[0]))  # x = T z
    Az, Cz = np.linalg.solve(T, A @ T), C @ T
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pbh = cd.pbh_unobservable_modes(Az, Cz)
    assert pbh.size == modes.size == A.shape[0] - cd.observability(Az, Cz).rank


def test_pbh_of_a_team_is_decided_per_component() -> None:
    # block-diagonal team: each robot's modes once per robot, the same as the staircase's
    rob = cd.Omni3()
    R = 60
    A = np.kron(np.eye(R), rob.A(0.4))
    C = np.kron(np.eye(R), rob.C_full[:2])  # positions only: 2 unobservable modes each
    one = cd.pbh_unobservable_modes(rob.A(0.4), rob.C_full[:2])
    team = cd.pbh_unobservable_modes(A, C)
    assert team.size == R * one.size == A.shape[0] - cd.observability(A, C).rank
    np.testing.assert_allclose(np.sort_complex(team), np.sort_complex(np.tile(one, R)),
                               atol=1e-12)


@pytest.mark.parametrize("size", [4, 6])
def test_pbh_counts_a_defective_unobservable_block_once(size: int) -> None:
    # one Jordan block of `size` unobservable modes under a random similarity: its
    # computed eigenvalues spread by eps^(1/size) and must not be counted twice
    rng = np.random.default_rng(size)
    J = 2.8 * np.eye(size) + np.diag(np.ones(size - 1), 1)
    S = rng.standard_normal((size, size))
    A22 = S @ J @ np.linalg.inv(S)
    A = np.block([[np.array([[-1.0]]), np.zeros((1, size))],
                  [rng.standard_normal((size, 1)), A22]])
    C = np.hstack([np.ones((1, 1)), np.zeros((1, size))])
    Q, _ = np.linalg.qr(rng.standard_normal((size + 1, size + 1)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        modes = cd.pbh_unobservable_modes(Q @ A @ Q.T, C @ Q.T)
    assert modes.size == size


# review 10d F1: after state units x = diag(10^U(-4, 4)) z (condition 1e6) the staircase
# (reliable) found the 2 modes and PBH none: its eigenvalues were 1e-7 off in relative terms
SYS52_A = np.array([[1.3774032862564745e+00, -4.0330579508583091e+04, -1.1090824700139249e+06],
                    [-2.3947900634409111e-06, 8.1026790577801622e-01, 9.9417882503494273e+00],
                    [-1.1270636806804016e-06, 4.1898379887247164e-02, 6.1459832656191249e-01]])
SYS52_C = np.array([[1.1512746090481380e-04, 1.2840638345692319e+01, 5.0689553549332565e+01]])


def test_pbh_confirms_the_staircase_modes_of_the_reviewers_system() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rep = cd.observability(SYS52_A, SYS52_C)
        pbh = cd.pbh_unobservable_modes(SYS52_A, SYS52_C)
    assert rep.rank == 1 and rep.reliable
    np.testing.assert_allclose(np.sort_complex(pbh), [-0.263576958782485, 2.451779646414505],
                               rtol=1e-6)


@pytest.mark.parametrize("seed", range(40))
def test_pbh_counts_what_a_reliable_staircase_finds_under_wide_state_units(seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    n, r = int(rng.integers(3, 9)), 0
    r = int(rng.integers(1, n))
    A, C, modes = known(seed, n, r, int(rng.integers(1, 3)))
    Q = np.linalg.qr(rng.standard_normal((n, n)))[0]
    A, C = Q @ A @ Q.T, C @ Q.T
    d = 10.0 ** rng.uniform(-4, 4, n)  # x = diag(d) z
    Az, Cz = A * d[None, :] / d[:, None], C * d[None, :]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rep = cd.observability(Az, Cz)
    if not (rep.reliable and rep.rank == r):
        pytest.skip("the staircase itself is unreliable here (reported as such)")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no disagreement
        pbh = cd.pbh_unobservable_modes(Az, Cz)
    assert pbh.size == modes.size == n - r
    np.testing.assert_allclose(np.sort_complex(pbh), modes, rtol=1e-6, atol=1e-9)
