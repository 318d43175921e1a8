"""UIO (16)-(17): existence checks, invariant zeros, identities, gains."""

from __future__ import annotations

import re

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import coopdiag as cd
from coopdiag.models import LinearModel
from coopdiag.observers import invariant_zeros, online_form, uio_conditions


def _system_with_zeros(
    zeros: np.ndarray, q: int, extra: int, seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, C, D) whose invariant zeros are ``zeros`` when extra == 0 (a subset otherwise).

    In coordinates x = [xi (k), eta (q)] with C0 = [0, I_q], D0 = [0; D2], the zero
    directions are x = [xi; 0], so the zeros are the eigenvalues of A11 (hand derivation:
    (A - sI)v + D w = 0 and C v = 0 force v = [xi; 0], (A11 - sI) xi = 0, w = -D2^-1 A21 xi).
    A random similarity and a random output mixing leave them unchanged; extra random
    output rows can only remove zeros.
    """
    rng = np.random.default_rng(seed)
    k = zeros.size
    n = k + q

    def well_conditioned(size: int) -> np.ndarray:  # condition number <= 4
        q1 = np.linalg.qr(rng.normal(size=(size, size)))[0]
        q2 = np.linalg.qr(rng.normal(size=(size, size)))[0]
        return q1 @ np.diag(rng.uniform(0.5, 2.0, size)) @ q2

    S = well_conditioned(k)
    A11 = S @ np.diag(zeros) @ np.linalg.inv(S)
    A = rng.normal(size=(n, n))
    A[:k, :k] = A11
    D = np.zeros((n, q))
    D[k:] = rng.normal(size=(q, q)) + 3 * np.eye(q)
    C = np.zeros((q, n))
    C[:, k:] = np.eye(q)
    if extra:
        C = np.vstack([C, rng.normal(size=(extra, n))])
    T = well_conditioned(n)
    Ti = np.linalg.inv(T)
    Sout = well_conditioned(C.shape[0])
    return T @ A @ Ti, Sout @ C @ Ti, T @ D


@st.composite
def stable_zero_systems(draw: st.DrawFn) -> tuple[np.ndarray, ...]:
    k = draw(st.integers(0, 4))
    q = draw(st.integers(1, 3))
    extra = draw(st.integers(0, 2))
    zeros = np.array(sorted(draw(st.lists(st.floats(-4.0, -0.2), min_size=k, max_size=k))))
    seed = draw(st.integers(0, 2**31 - 1))
    A, C, D = _system_with_zeros(zeros, q, extra, seed)
    return A, C, D, zeros, np.array([extra])


@settings(max_examples=40, deadline=None)
@given(stable_zero_systems())
def test_identities_and_zeros_on_random_systems(sys: tuple[np.ndarray, ...]) -> None:
    A, C, D, zeros, extra = sys
    B = np.random.default_rng(1).normal(size=(A.shape[0], 2))
    z = invariant_zeros(A, D, C)
    if extra[0] == 0:
        np.testing.assert_allclose(np.sort(z.real), zeros, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(z.imag, 0.0, atol=1e-6)
    d = cd.design_uio(A, C, D, B=B)
    res = d.verify()
    assert all(v <= 1e-9 for v in res.values()), res
    eig_M = np.linalg.eigvals(d.M)
    assert np.max(eig_M.real) < 0
    for zk in z:  # the zeros are eigenvalues of M whatever K1 (docs/paper-notes.md U1)
        assert np.min(np.abs(eig_M - zk)) <= 1e-5 * (1 + abs(zk))
    # (C, E A) detectable, by an independent PBH test on the non-stable eigenvalues
    EA = d.E @ A
    n = A.shape[0]
    for lam in np.linalg.eigvals(EA):
        if lam.real >= -1e-9:
            pencil = np.vstack([lam * np.eye(n) - EA, C])
            assert np.linalg.matrix_rank(pencil, tol=1e-8) == n


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.05, 3.0), st.integers(1, 2))
def test_unstable_zero_raises(seed: int, z_pos: float, q: int) -> None:
    A, C, D = _system_with_zeros(np.array([-1.0, z_pos]), q, 0, seed)
    with pytest.raises(cd.UIOConditionError) as exc:
        cd.design_uio(A, C, D)
    msg = str(exc.value)
    assert "invariant zero" in msg
    assert "(C, E A) detectable" in msg  # both fail together
    printed = [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?", msg)]
    assert any(abs(v - z_pos) <= 1e-4 * (1 + z_pos) for v in printed), (z_pos, msg)


def test_known_siso_zero_matches_python_control() -> None:
    # G(s) = (s + 2) / ((s + 1)(s + 3)): the only zero is s = -2 (by hand).
    sys = control.ss(control.tf([1.0, 2.0], [1.0, 4.0, 3.0]))
    A, B, C = np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C)
    z = invariant_zeros(A, B, C)
    np.testing.assert_allclose(z, [-2.0], atol=1e-12)
    np.testing.assert_allclose(np.sort(control.zeros(sys).real), [-2.0], atol=1e-10)


def test_paper_outputs_zero_at_origin_and_fix_hint() -> None:
    m = cd.Omni3()
    cond = uio_conditions(m.A(0.0), m.C_paper, m.Dx, state_names=m.state_names)
    assert cond.holds["rank(C Dx) = rank(Dx)"]
    assert not cond.holds["invariant zeros stable"]
    assert not cond.holds["(C, E A) detectable"]
    assert cond.values["invariant_zeros"] == "[0, 0]"
    assert "s = 0" in cond.reasons[0]
    assert "xQ and yQ" in cond.reasons[0]
    with pytest.raises(cd.UIOConditionError, match="invariant zero"):
        cd.design_uio(m.A(0.0), m.C_paper, m.Dx)
    # the augmented outputs (positions from localization added) have no zero
    C5 = np.vstack([np.eye(6)[:2], m.C_paper])
    assert invariant_zeros(m.A(0.0), m.Dx, C5).size == 0


def test_rank_condition_fails() -> None:
    A = -np.eye(3)
    D = np.array([[1.0], [0.0], [0.0]])
    C = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])  # C D = 0
    with pytest.raises(cd.UIOConditionError, match=r"rank\(C Dx\) = 0 < rank\(Dx\) = 1"):
        cd.design_uio(A, C, D)


def test_rank_deficient_dx_names_dependent_columns() -> None:
    m = cd.Omni3()
    with pytest.raises(cd.UIOConditionError, match=r"column\(s\) \[2\]"):
        cd.design_uio(m.A(0.0), m.C_full, m.Dx_printed)
    D = np.array([[1.0, 2.0, 0.0], [0.0, 0.0, 1.0], [1.0, 2.0, 0.0]])
    with pytest.raises(cd.UIOConditionError, match=r"column\(s\) \[1\]"):
        cd.design_uio(-np.eye(3), np.eye(3), D)


def test_pole_placement_places_the_movable_poles() -> None:
    zeros = np.array([-0.7])
    A, C, D = _system_with_zeros(zeros, 2, 0, seed=3)  # n = 3, one fixed eigenvalue
    with pytest.raises(cd.DimensionError, match="expected 2 values"):
        cd.design_uio(A, C, D, poles=[-1.0, -2.0, -3.0])
    d = cd.design_uio(A, C, D, poles=[-2.0, -5.0])
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(d.M).real), [-5.0, -2.0, -0.7],
                               atol=1e-8)
    assert d.checks["gain"].startswith("pole placement")
    with pytest.raises(cd.ArgumentError, match="Re < 0"):
        cd.design_uio(A, C, D, poles=[-2.0, 1.0])


def test_default_gain_reaches_decay() -> None:
    m = cd.Omni3()
    for decay in (0.5, 2.0):
        d = cd.design_uio(m.A(0.0), m.C_full, m.Dx, decay=decay)
        assert d.checks["max_re_eig_M"] < -decay


def test_lpv_gain_common_lyapunov_checked_independently() -> None:
    m = cd.Omni3()
    A0, A1 = m.A_parts()
    C5 = np.eye(6)[:5]  # phidot unmeasured: K1 cannot be scheduled, take the LMI
    verts = [A0 - 10 * A1, A0 + 10 * A1]
    d = cd.design_uio(A0, C5, m.Dx, A_vertices=verts, decay=0.5)
    assert d.checks["lmi_solver"] == "CLARABEL"
    P = d.P_lyap
    assert P is not None
    assert np.min(np.linalg.eigvalsh(P)) >= 1 - 1e-6
    for Ai in (A0, *verts):
        Mi = d.E @ Ai - d.K1 @ C5
        L = Mi.T @ P + P @ Mi + 2 * 0.5 * P
        assert np.max(np.linalg.eigvalsh((L + L.T) / 2)) < 0
    assert all(v <= 1e-9 for v in d.verify().values())
    # its identities hold at the nominal A only: no online form that would silently
    # lose the decoupling when A varies
    with pytest.raises(cd.UIOConditionError, match="A_vertices"):
        online_form(d)
    with pytest.raises(cd.ArgumentError, match="LTI"):
        cd.design_uio(A0, C5, m.Dx, A_vertices=verts, poles=[-1.0] * 6)


def test_lpv_decay_blocked_by_a_zero() -> None:
    A, C, D = _system_with_zeros(np.array([-0.3]), 1, 0, seed=5)
    with pytest.raises(cd.UIOConditionError, match="decay"):
        cd.design_uio(A, C, D, A_vertices=[A, 1.1 * A], decay=0.5)


def test_accepts_state_space_objects() -> None:
    m = cd.Omni3()
    A, B = m.A(0.0), m.B(0.0)
    d_ref = cd.design_uio(A, m.C_full, m.Dx, B=B)
    d_ss = cd.design_uio(control.ss(A, B, m.C_full, 0), Dx=m.Dx)
    d_lm = cd.design_uio(LinearModel(A, B, m.C_full, Dx=m.Dx))
    for d in (d_ss, d_lm):
        np.testing.assert_allclose(d.M, d_ref.M, atol=1e-12)
        np.testing.assert_allclose(d.N, d_ref.N, atol=1e-12)
    with pytest.raises(cd.DimensionError):
        cd.design_uio(control.ss(A, B, m.C_full, 0), m.C_full, m.Dx)


def test_bad_inputs() -> None:
    with pytest.raises(cd.DimensionError):
        cd.design_uio(np.eye(3), np.eye(2), np.ones((3, 1)))
    with pytest.raises(cd.DimensionError):
        cd.design_uio(np.eye(3), np.eye(3), np.ones((2, 1)))
    with pytest.raises(cd.ArgumentError, match="decay"):
        cd.design_uio(-np.eye(2), np.eye(2), np.ones((2, 1)), decay=-1.0)
    with pytest.raises(cd.ArgumentError, match="Dx"):
        cd.design_uio(-np.eye(2), np.eye(2))


def test_degenerate_pencil_every_s_is_a_zero() -> None:
    # two unknown inputs, one output: [[A - sI, D], [C, 0]] (3 x 4) loses rank for every s
    z = invariant_zeros(-np.eye(2), np.eye(2), np.array([[1.0, 0.0]]))
    assert z.shape == (1,) and np.isnan(z[0].real)


def test_invariant_zeros_and_conditions_reject_bad_input() -> None:
    A = np.array([[0.0, 1.0], [-2.0, -0.1]])
    C = np.array([[1.0, 0.0]])
    D = np.array([[0.0], [1.0]])
    with pytest.raises(cd.DimensionError, match="D: expected 2 rows"):
        invariant_zeros(A, np.ones((3, 1)), C)
    with pytest.raises(cd.DimensionError, match="C: expected 2 columns"):
        invariant_zeros(A, D, np.ones((1, 3)))
    with pytest.raises(cd.DimensionError, match="D: expected finite values"):
        invariant_zeros(A, np.array([[np.nan], [1.0]]), C)
    with pytest.raises(cd.DimensionError, match="A: expected a square matrix"):
        invariant_zeros(np.ones((2, 3)), D, C)
    with pytest.raises(cd.ArgumentError, match="tol: expected a finite number >= 0"):
        uio_conditions(A, C, D, tol=-1.0)
    with pytest.raises(cd.DimensionError, match="Dx: expected 2 rows"):
        uio_conditions(A, C, np.ones((3, 1)))
    with pytest.raises(cd.DimensionError, match="C: expected 2 columns"):
        uio_conditions(A, np.ones((1, 3)), D)
