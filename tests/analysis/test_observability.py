"""Observability analysis against independent truths (paper's ranks, known random systems)."""

from __future__ import annotations

import control
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import coopdiag as cd

PHIDOTS = [-2.0, -0.5, 0.0, 0.157, 1.0, 3.0]
SETS = ["physical", "paper"]


# ---------------------------------------------------------------------- the paper's robot
@pytest.mark.parametrize("which", SETS)
@pytest.mark.parametrize("phidot", PHIDOTS)
def test_paper_outputs_rank_4_of_6(which: str, phidot: float) -> None:
    robot = cd.Omni3(which)  # type: ignore[arg-type]
    rep = cd.observability(robot.A(phidot), robot.C_paper)
    assert (rep.rank, rep.n, rep.observable) == (4, 6, False)
    # unobservable: eigenvalue 0 twice, directions xQ and yQ
    assert rep.unobservable_modes.shape == (2,)
    np.testing.assert_allclose(rep.unobservable_modes, [0.0, 0.0], atol=1e-12)
    N = rep.unobservable_subspace
    np.testing.assert_allclose(N @ N.T, np.diag([1.0, 1, 0, 0, 0, 0]), atol=1e-12)
    pbh = cd.pbh_unobservable_modes(robot.A(phidot), robot.C_paper)
    np.testing.assert_allclose(pbh, [0.0, 0.0], atol=1e-12)
    # by hand: C sees xQ_dot, yQ_dot, phi (3 directions), C A adds phi_dot (phi' =
    # phi_dot), nothing else is ever reached; every decision far from its tolerance
    assert rep.block_sizes == (3, 1)
    assert rep.margin > 1e6
    assert rep.method == "staircase"


@pytest.mark.parametrize("which", SETS)
@pytest.mark.parametrize("phidot", PHIDOTS)
def test_x1_subsystem_rank_4_of_4(which: str, phidot: float) -> None:
    robot = cd.Omni3(which)  # type: ignore[arg-type]
    A11 = robot.A(phidot)[2:, 2:]  # x1 = [phi, xQ_dot, yQ_dot, phi_dot]
    C1 = robot.C_paper[:, 2:]
    rep = cd.observability(A11, C1)
    assert (rep.rank, rep.n, rep.observable) == (4, 4, True)
    assert rep.unobservable_modes.size == 0
    assert cd.pbh_unobservable_modes(A11, C1).size == 0


@pytest.mark.parametrize("which", SETS)
def test_full_outputs_rank_6(which: str) -> None:
    robot = cd.Omni3(which)  # type: ignore[arg-type]
    for w in PHIDOTS:
        assert cd.observability(robot.A(w), robot.C_full).rank == 6


def test_positions_alone_need_phi() -> None:
    # paper-check: [xQ, yQ] alone gives 4/6 (phi, phi_dot unobservable); with phi: 6/6
    robot = cd.Omni3()
    C = np.zeros((2, 6))
    C[0, 0] = C[1, 1] = 1.0
    assert cd.observability(robot.A(0.5), C).rank == 4
    C3 = np.vstack([C, np.eye(6)[2]])
    assert cd.observability(robot.A(0.5), C3).rank == 6


def test_robot_kalman_decomposition_is_remark_1_permutation() -> None:
    robot = cd.Omni3()
    A, B = robot.A(0.7), robot.B(0.3)
    kd = cd.kalman_decomposition(A, B, robot.C_paper)
    assert kd.n_observable == 4
    assert kd.permutation == (2, 3, 4, 5, 0, 1)
    np.testing.assert_array_equal(kd.A11, A[2:, 2:])  # the paper's A11 of §5.2
    np.testing.assert_array_equal(kd.B1, B[2:])  # the paper's B1
    np.testing.assert_array_equal(kd.C1, robot.C_paper[:, 2:])
    np.testing.assert_array_equal(kd.A22, np.zeros((2, 2)))
    assert kd.coupling_residual == 0.0
    svd_kd = cd.kalman_decomposition(A, B, robot.C_paper, prefer_permutation=False)
    assert svd_kd.permutation is None
    assert svd_kd.n_observable == 4


def test_robot_observability_over_phidot_grid() -> None:
    for which in SETS:
        robot = cd.Omni3(which)  # type: ignore[arg-type]
        rep = cd.robot_observability(robot, "paper", phidot_grid=PHIDOTS)
        assert (rep.min_rank, rep.n, rep.observable_everywhere) == (4, 6, False)
        np.testing.assert_array_equal(rep.ranks, 4)
        assert rep.worst_value in PHIDOTS
        full = cd.robot_observability(robot, "full")
        assert full.observable_everywhere and full.min_rank == 6
        # the registry's augmented set: positions + the paper's sensors (observable: the
        # unobservable positions of "paper" are measured)
        aug = cd.robot_observability(robot, "augmented")
        assert aug.observable_everywhere and aug.min_rank == 6
    with pytest.raises(cd.ArgumentError, match=r'C: expected an output set \("paper", "aug'):
        cd.robot_observability(cd.Omni3(), "gyro")  # type: ignore[arg-type]
    with pytest.raises(cd.DimensionError, match="phidot_grid"):
        cd.robot_observability(cd.Omni3(), "paper", phidot_grid=[])


def test_lpv_reports_the_worst_grid_point() -> None:
    # A(theta) = [[0, theta], [0, -1]], C = [1, 0]: O = [[1, 0], [0, theta]], rank 1 at 0 only
    def A_of(theta: float) -> np.ndarray:
        return np.array([[0.0, theta], [0.0, -1.0]])

    grid = [-1.0, -0.5, 0.0, 0.25, 1.0]
    rep = cd.lpv_observability(A_of, [[1.0, 0.0]], grid)
    np.testing.assert_array_equal(rep.ranks, [2, 2, 1, 2, 2])
    assert (rep.min_rank, rep.worst_index, rep.worst_value) == (1, 2, 0.0)
    assert not rep.observable_everywhere
    np.testing.assert_allclose(rep.worst.unobservable_modes, [-1.0], atol=1e-12)
    # without the singular point the weakest is the smallest |theta|
    rep2 = cd.lpv_observability(A_of, [[1.0, 0.0]], [-1.0, 0.25, 1.0])
    assert rep2.observable_everywhere and rep2.worst_value == 0.25
    with pytest.raises(cd.DimensionError, match="at least one"):
        cd.lpv_observability(A_of, [[1.0, 0.0]], [])
    with pytest.raises(cd.ArgumentError, match="callable"):
        cd.lpv_observability(np.eye(2), [[1.0, 0.0]], [0.0])  # type: ignore[arg-type]


# ---------------------------------------------------------------------- random known systems
def _chain(r: int, p: int) -> tuple[int, ...]:
    """Observability indices of the construction: p, p, ..., the rest (sum r)."""
    out: list[int] = []
    while sum(out) < r:
        out.append(min(p, r - sum(out), out[-1] if out else p))
    return tuple(out)


def _known_z(
    rng: np.random.Generator, n: int, r: int, p: int, m: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A_z, B_z, C_z) with ``A_z = [[A11, 0], [A21, A22]]``, ``C_z = [C1, 0]``.

    (A11, C1) is observable by construction, in observability staircase form: C1 is
    non-zero on the first block only (full rank there), ``A11[i, i+1]`` (the pivot block
    from block i+1 to block i) holds ``diag(0.5..1.5)`` and ``A11[i, j] = 0`` for
    ``j > i + 1``. So the observability indices are ``_chain(r, p)`` and every pivot is in
    [0.5, 1.5]: each rank decision is well posed. A22 (eigenvalues near 2) is apart from
    A11 (near -1).
    """
    sizes = _chain(r, p)
    off = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    A11 = 0.3 * rng.normal(size=(r, r)) / np.sqrt(max(r, 1)) - np.eye(r)
    C1 = np.zeros((p, r))
    for i in range(len(sizes)):
        for j in range(i + 1, len(sizes)):
            A11[off[i] : off[i + 1], off[j] : off[j + 1]] = 0.0
        if i + 1 < len(sizes):
            b = sizes[i + 1]
            A11[off[i] : off[i] + b, off[i + 1] : off[i + 2]] = np.diag(rng.uniform(0.5, 1.5, b))
    if r:
        k = sizes[0]
        C1[:k, :k] = np.diag(rng.uniform(0.5, 1.5, k)) + 0.1 * np.triu(rng.normal(size=(k, k)), 1)
        C1[k:, :k] = 0.3 * rng.normal(size=(p - k, k))
    Az = np.zeros((n, n))
    Az[:r, :r] = A11
    Az[r:, :r] = rng.normal(size=(n - r, r)) / np.sqrt(n)
    Az[r:, r:] = 0.3 * rng.normal(size=(n - r, n - r)) / np.sqrt(max(n - r, 1)) + 2 * np.eye(
        n - r
    )
    Cz = np.zeros((p, n))
    Cz[:, :r] = C1
    return Az, rng.normal(size=(n, m)), Cz


def _orthogonal(rng: np.random.Generator, n: int) -> np.ndarray:
    Q, R = np.linalg.qr(rng.normal(size=(n, n)))
    return np.asarray(Q * np.sign(np.diag(R)))


def _known_system(
    seed: int, n: int, r: int, p: int, m: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Known system (:func:`_known_z`) in random orthogonal coordinates x = Q z.

    Returns A_x, B_x, C_x, Q and A22.
    """
    rng = np.random.default_rng(seed)
    Az, Bz, Cz = _known_z(rng, n, r, p, m)
    Q = _orthogonal(rng, n)
    return Q @ Az @ Q.T, Q @ Bz, Cz @ Q.T, Q, Az[r:, r:]


def _transformed(
    seed: int, n: int, r: int, p: int, kind: str
) -> tuple[np.ndarray, np.ndarray, float | None, np.ndarray]:
    """Known system under a similarity ``x = S z``; returns A_x, C_x, tol, A22.

    kind ``"orth"``: S orthogonal; ``"units"``: S = diag(10^-2 .. 10^2) Q (a change of
    units after a rotation); ``"cond"``: S = U diag(1 .. 10^-3) Q, cond(S) = 1e3. Forming
    ``S A_z S^-1`` rounds at ``eps cond(S) ||A_z||``, so for ``"cond"`` the tolerance
    passed is 100 n eps cond(S) ||A_z||_F (from the construction, not the library);
    otherwise None (the default).
    """
    rng = np.random.default_rng(seed)
    Az, _, Cz = _known_z(rng, n, r, p, 1)
    Q = _orthogonal(rng, n)
    tol = None
    if kind == "orth":
        S, Si = Q, Q.T
    elif kind == "units":
        d = 10.0 ** rng.uniform(-2.0, 2.0, n)
        S, Si = d[:, None] * Q, Q.T / d[None, :]
    else:
        U = _orthogonal(rng, n)
        sv = np.logspace(0.0, -3.0, n)
        S, Si = (U * sv) @ Q.T, (Q / sv) @ U.T
        tol = 100 * n * float(np.finfo(float).eps) * 1e3 * float(np.linalg.norm(Az))
    return S @ Az @ Si, Cz @ Si, tol, Az[r:, r:]


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    n=st.integers(1, 7),
    data=st.data(),
)
def test_random_known_observable_dimension(seed: int, n: int, data: st.DataObject) -> None:
    r = data.draw(st.integers(0, n), label="r")
    p = data.draw(st.integers(max(1, -(-r // 4)), 4), label="p")  # chains of <= 4 steps
    m = data.draw(st.integers(1, 3), label="m")
    A, B, C, Q, A22 = _known_system(seed, n, r, p, m)
    rep = cd.observability(A, C)
    assert rep.rank == r
    assert rep.block_sizes == _chain(r, p)
    # python-control's obsv is the same matrix (display only: never ranked here)
    Oc = control.obsv(A, C)
    np.testing.assert_allclose(cd.observability_matrix(A, C), Oc, rtol=1e-12, atol=1e-12)
    # the unobservable subspace is span(Q[:, r:])
    N = rep.unobservable_subspace
    np.testing.assert_allclose(N @ N.T, Q[:, r:] @ Q[:, r:].T, atol=1e-8)
    kd = cd.kalman_decomposition(A, B, C)
    T = kd.T
    assert kd.n_observable == r
    np.testing.assert_allclose(T.T @ T, np.eye(n), atol=1e-12)
    # zero blocks, recomputed independently of the stored (zeroed) matrices
    Az, Cz = T.T @ A @ T, C @ T
    assert np.max(np.abs(Az[:r, r:]), initial=0.0) <= 1e-9
    assert np.max(np.abs(Cz[:, r:]), initial=0.0) <= 1e-9
    assert kd.coupling_residual <= 1e-9
    np.testing.assert_allclose(kd.A, Az, atol=1e-9)
    np.testing.assert_allclose(kd.B, T.T @ B, atol=1e-12)
    # unobservable modes = eig(A22) of the construction
    true_modes = np.linalg.eigvals(A22) if r < n else np.zeros(0)
    _assert_same_multiset(rep.unobservable_modes, true_modes, 1e-7)
    _assert_same_multiset(np.linalg.eigvals(kd.A22), true_modes, 1e-7)


def _assert_same_multiset(a: np.ndarray, b: np.ndarray, tol: float) -> None:
    a, b = np.asarray(a, dtype=complex), list(np.asarray(b, dtype=complex))
    assert a.size == len(b)
    for x in a:
        k = int(np.argmin([abs(x - y) for y in b]))
        assert abs(x - b[k]) <= tol * max(1.0, abs(x)), (a, b)
        b.pop(k)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 6), data=st.data())
def test_pbh_agrees_with_the_construction(seed: int, n: int, data: st.DataObject) -> None:
    r = data.draw(st.integers(0, n - 1), label="r")
    A, _, C, _, A22 = _known_system(seed, n, r, 2, 1)
    ev = np.linalg.eigvals(A)
    gaps = np.abs(ev[:, None] - ev[None, :]) + np.eye(n)
    assume(np.min(gaps) >= 1e-3)  # near-repeated eigenvalues: grouping would merge them
    _assert_same_multiset(cd.pbh_unobservable_modes(A, C), np.linalg.eigvals(A22), 1e-7)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_observable_part_has_the_same_transfer_function(seed: int) -> None:
    A, B, C, _, _ = _known_system(seed, 6, 3, 2, 2)
    kd = cd.kalman_decomposition(A, B, C)
    sub = kd.observable_part()
    assert sub.n_states == 3
    for s in (0.3 + 1.0j, 2.0j, -0.5 + 0.7j, 5.0):
        G = C @ np.linalg.solve(s * np.eye(6) - A, B)
        G1 = sub.C @ np.linalg.solve(s * np.eye(3) - sub.A, sub.B)
        np.testing.assert_allclose(G1, G, rtol=1e-9, atol=1e-10)
        Gc = control.evalfr(control.ss(A, B, C, 0), s)
        np.testing.assert_allclose(G1, Gc, rtol=1e-9, atol=1e-10)


def test_jordan_block_unobservable_mode_counted_algebraically() -> None:
    # z2 = [a, b] with a' = b, b' = 0 unobserved: mode 0 twice (one Jordan block)
    A = np.zeros((3, 3))
    A[0, 0] = -1.0
    A[1, 2] = 1.0
    C = np.array([[1.0, 0.0, 0.0]])
    rep = cd.observability(A, C)
    assert rep.rank == 1
    np.testing.assert_allclose(rep.unobservable_modes, [0.0, 0.0], atol=1e-12)


# ---------------------------------------------------------------------- interop and errors
def test_accepts_statespace_and_linearmodel() -> None:
    robot = cd.Omni3()
    sys = control.ss(robot.A(0.5), robot.B(0.2), robot.C_paper, 0)
    mdl = cd.LinearModel.from_robot(robot, phi=0.2, phidot=0.5)
    for obj in (sys, mdl):
        assert cd.observability(obj).rank == 4
        assert cd.kalman_decomposition(obj).n_observable == 4
        assert cd.observability_matrix(obj).shape == (18, 6)
        np.testing.assert_allclose(cd.pbh_unobservable_modes(obj), [0, 0], atol=1e-12)


def test_observability_matrix_by_hand() -> None:
    A = np.array([[1.0, 2.0], [3.0, 4.0]])
    C = np.array([[1.0, 1.0]])
    np.testing.assert_array_equal(cd.observability_matrix(A, C), [[1, 1], [4, 6]])
    np.testing.assert_allclose(cd.observability_matrix(A, C), control.obsv(A, C))


def test_explicit_tolerance_is_used_and_returned() -> None:
    # C = [1, d], A = diag(-1, -2): step 1 singular value sqrt(1 + d^2); step 2 ranks the
    # part of A^T u orthogonal to u = C^T / |C|, of norm |d| |(-2) - (-1)| / (1 + d^2)
    d = 1e-9
    A = np.diag([-1.0, -2.0])
    C = np.array([[1.0, d]])
    with pytest.warns(cd.ObservabilityWarning, match="step 2 kept a singular value 1e-09"):
        full = cd.observability(A, C)
    assert full.rank == 2 and full.block_sizes == (1, 1)
    np.testing.assert_allclose(
        full.singular_values, [np.sqrt(1 + d**2), d / (1 + d**2)], rtol=1e-6
    )
    rep = cd.observability(A, C, tol=1e-6)
    assert rep.rank == 1 and rep.tol == 1e-6 and rep.block_sizes == (1,)
    np.testing.assert_allclose(rep.unobservable_modes, [-2.0], atol=1e-6)
    # margin: the closest call is the dropped d / (1 + d^2) against tol
    np.testing.assert_allclose(rep.margin, 1e-6 / (d / (1 + d**2)), rtol=1e-6)
    # gap pooled over the steps: smallest kept (step 1) over largest dropped (step 2)
    np.testing.assert_allclose(rep.gap, np.sqrt(1 + d**2) / (d / (1 + d**2)), rtol=1e-6)
    assert rep.reliable and rep.tol_range[0] == pytest.approx(d / (1 + d**2))
    np.testing.assert_allclose(full.margin, (d / (1 + d**2)) / full.tol, rtol=1e-6)
    # the default decision keeps d ~ 5e4 x its tolerance: flagged, not confident
    assert not full.reliable and "step 2" in full.warning and "2 -> 1" in full.warning


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((np.ones((2, 3)), np.ones((1, 2))), "square"),
        ((np.eye(2), np.ones((1, 3))), "2 columns"),
        (([[np.nan, 0], [0, 0]], [[1, 0]]), "finite"),
        ((np.eye(2), np.ones(2)), "2-D"),
        (("eye", [[1, 0]]), "string"),
    ],
)
def test_bad_input_raises(args: tuple[object, object], match: str) -> None:
    # a string is the wrong type (ArgumentError), the rest the wrong shape/values
    err = cd.ArgumentError if match == "string" else cd.DimensionError
    with pytest.raises(err, match=match):
        cd.observability(*args)  # type: ignore[arg-type]
    with pytest.raises(err, match=match):
        cd.observability_matrix(*args)  # type: ignore[arg-type]


def test_bad_tolerance_and_missing_matrices() -> None:
    with pytest.raises(cd.ArgumentError, match="tol"):
        cd.observability(np.eye(2), np.eye(2), tol=-1.0)
    with pytest.raises(cd.ArgumentError, match="balance"):
        cd.observability(np.eye(2), np.eye(2), balance="yes")  # type: ignore[arg-type]
    with pytest.raises(cd.ArgumentError, match="tol"):
        cd.pbh_unobservable_modes(np.eye(2), np.eye(2), tol=float("nan"))
    with pytest.raises(cd.DimensionError, match="A only"):
        cd.observability(np.eye(2))
    with pytest.raises(cd.DimensionError, match="without B"):
        cd.kalman_decomposition(np.eye(2), C=np.eye(2))


def test_observable_part_of_an_unobservable_nothing() -> None:
    kd = cd.kalman_decomposition(np.eye(2), np.ones((2, 1)), np.zeros((1, 2)))
    assert kd.n_observable == 0
    with pytest.raises(cd.DimensionError, match="empty"):
        kd.observable_part()


# ---------------------------------------------------------------------- staircase truths
@pytest.mark.parametrize(
    ("kind", "n", "seed"),
    [
        (kind, n, seed)
        for kind in ("orth", "units", "cond")
        for n, seed in ((5, 0), (5, 1), (30, 2), (30, 3), (100, 4), (200, 5))
        if not (kind == "cond" and n == 200)  # kept fast: cond at n <= 100
    ],
)
def test_known_systems_under_similarity(kind: str, n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    r = int(rng.integers(0, n + 1))
    p = max(1, -(-r // 6)) if r else 2  # chains of <= 6 steps
    A, C, tol, A22 = _transformed(seed, n, r, p, kind)
    rep = cd.observability(A, C, tol=tol)
    assert rep.rank == r
    # observability indices are invariant under any similarity
    assert rep.block_sizes == _chain(r, p)
    assert rep.n_components == 1 and rep.margin > 1.0
    kd = cd.kalman_decomposition(A, np.ones((n, 1)), C, tol=tol)
    assert kd.n_observable == r
    T = kd.T
    np.testing.assert_allclose(T.T @ T, np.eye(n), atol=1e-10)
    scale = float(np.linalg.norm(A))
    assert kd.coupling_residual <= 1e-9 * scale
    N = rep.unobservable_subspace
    assert N.shape == (n, n - r)
    np.testing.assert_allclose(N @ N.T, T[:, r:] @ T[:, r:].T, atol=1e-8)
    if n <= 30:
        # modes: eig(A22) of the construction; kalman's A22 and PBH agree
        _assert_same_multiset(rep.unobservable_modes, np.linalg.eigvals(A22), 1e-6)
        _assert_same_multiset(np.linalg.eigvals(kd.A22), np.linalg.eigvals(A22), 1e-6)
        if kind != "cond":
            _assert_same_multiset(
                cd.pbh_unobservable_modes(A, C), np.linalg.eigvals(A22), 1e-6
            )


@pytest.mark.parametrize("k", [1, 8, 10, 100])
@pytest.mark.parametrize(("outputs", "per_robot"), [("paper", 4), ("full", 6)])
def test_robot_teams_exact(k: int, outputs: str, per_robot: int) -> None:
    # the review's failures of O: 8 robots -> 8 (truth 32), 10 -> 10 (truth 40)
    robot = cd.Omni3()
    Cr = robot.C_paper if outputs == "paper" else robot.C_full
    A = np.kron(np.eye(k), robot.A(0.0))
    C = np.kron(np.eye(k), Cr)
    rep = cd.observability(A, C)
    assert (rep.rank, rep.n) == (per_robot * k, 6 * k)
    assert rep.unobservable_modes.size == (6 - per_robot) * k
    np.testing.assert_allclose(rep.unobservable_modes, 0.0, atol=1e-12)
    assert rep.margin > 1e6


@pytest.mark.parametrize("s", [1e-6, 1e-3, 1e3, 1e6])
def test_rank_independent_of_time_and_output_units(s: float) -> None:
    A, _, C, _, _ = _known_system(7, 40, 23, 4, 1)
    # O would hold (s ||A||)^39: the old O-based decision overflowed or lost everything
    assert cd.observability(s * A, C).rank == 23
    assert cd.observability(A, s * C).rank == 23
    assert cd.observability(A, s * C).block_sizes == _chain(23, 4)


def test_units_changes_with_and_without_balancing() -> None:
    # the review's case: a random system after T = diag(10^-2 .. 10^2) ranked 0 (truth 5)
    rng = np.random.default_rng(11)
    A = rng.normal(size=(5, 5))
    C = rng.normal(size=(1, 5))
    d = np.logspace(-2, 2, 5)
    Ad, Cd = (d[:, None] * A) / d[None, :], C / d[None, :]
    for bal in (False, True):
        rep = cd.observability(Ad, Cd, balance=bal)
        assert rep.rank == 5
        assert rep.method == ("staircase, balanced" if bal else "staircase")
    # stronger: 10^-6 .. 10^6 on a known unobservable system; balancing recovers it
    Az, _, Cz = _known_z(np.random.default_rng(3), 8, 5, 2, 1)
    d = np.logspace(-6, 6, 8)
    Ad, Cd = (d[:, None] * Az) / d[None, :], Cz / d[None, :]
    rep = cd.observability(Ad, Cd, balance=True)
    assert rep.rank == 5 and rep.block_sizes == _chain(5, 2)
    _assert_same_multiset(rep.unobservable_modes, np.linalg.eigvals(Az[5:, 5:]), 1e-8)
    N = rep.unobservable_subspace  # in the original (unbalanced) coordinates
    np.testing.assert_allclose(N.T @ N, np.eye(3), atol=1e-12)
    assert float(np.max(np.abs(Cd @ N))) <= 1e-9 * float(np.linalg.norm(Cd))


def test_slycot_tb01pd_agrees_on_known_systems() -> None:
    slycot = pytest.importorskip("slycot")
    for seed, (n, r, p) in enumerate([(6, 3, 1), (12, 7, 2), (30, 17, 3), (60, 40, 8)]):
        A, _, C, _, _ = _known_system(100 + seed, n, r, p, 1)
        nr = slycot.tb01pd(n, 1, p, A.copy(), np.zeros((n, p)), C.copy(), job="O",
                           equil="N", tol=0.0)[3]
        assert nr == r
        assert cd.observability(A, C).rank == nr


def test_reports_pickle_with_their_lazy_subspace() -> None:
    # reports travel between processes (campaigns): the lazily built basis must survive
    import pickle

    robot = cd.Omni3()
    rep = cd.observability(robot.A(0.3), robot.C_paper)
    back = pickle.loads(pickle.dumps(rep))
    assert (back.rank, back.block_sizes, back.n_components) == (4, (3, 1), rep.n_components)
    np.testing.assert_array_equal(back.unobservable_subspace, rep.unobservable_subspace)


def test_kalman_decomposition_of_a_system_without_inputs() -> None:
    # review 11a finding 9: the documented B = np.zeros((n, 0)) was refused
    from coopdiag import kalman_decomposition

    A = np.array([[1.0, 2.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -3.0]])
    C = np.array([[1.0, 0.0, 0.0]])  # states 0 and 1 observable, state 2 not (truth)
    kd = kalman_decomposition(A, np.zeros((3, 0)), C)
    assert kd.n_observable == 2 and kd.B.shape == (3, 0)
    np.testing.assert_allclose(kd.T.T @ A @ kd.T, kd.A, atol=1e-12)
