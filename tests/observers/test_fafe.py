"""FAFE (19)-(23): LMI solution checked independently, rejection, linear-system estimation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import coopdiag as cd
from coopdiag.observers import design_afe, design_luenberger, xi_matrix


def _linear_system() -> dict[str, np.ndarray]:
    """A stable 4-state plant, one disturbance, one fault, three outputs (seeded)."""
    rng = np.random.default_rng(42)
    n = 4
    Q = np.linalg.qr(rng.normal(size=(n, n)))[0]
    A = Q @ np.diag([-0.5, -1.0, -1.5, -2.0]) @ Q.T + 0.3 * rng.normal(size=(n, n))
    A -= max(0.0, float(np.max(np.linalg.eigvals(A).real)) + 0.4) * np.eye(n)  # Hurwitz
    return {
        "A": A,
        "B": rng.normal(size=(n, 2)),
        "C": rng.normal(size=(3, n)),
        "D": rng.normal(size=(n, 1)),
        "Fx": rng.normal(size=(n, 1)),
    }


@pytest.fixture(scope="module")
def lin() -> dict[str, object]:
    s = _linear_system()
    uio = cd.design_uio(s["A"], s["C"], s["D"], B=s["B"], decay=0.5)
    fafe = cd.design_fafe(uio, s["Fx"], sigma=2.0)
    return {**s, "uio": uio, "fafe": fafe}


def test_solution_feasible_by_independent_check(lin: dict) -> None:
    fafe: cd.FAFEDesign = lin["fafe"]
    P, G, M, sigma, mu = fafe.P, fafe.G, fafe.uio.M, fafe.sigma, fafe.mu
    N = fafe.uio.E @ lin["Fx"]
    # Xi assembled by hand (docs/paper-notes.md F1), eigenvalues in numpy
    X11 = M.T @ P + P @ M
    X12 = -(1 / sigma) * M.T @ P @ N
    X22 = -(2 / sigma) * N.T @ P @ N + G / (sigma * mu)
    Xi = np.block([[X11, X12], [X12.T, X22]])
    lam = np.linalg.eigvalsh(Xi)
    assert lam.max() < 0
    assert fafe.margin == pytest.approx(lam.max(), rel=1e-9, abs=1e-12)
    np.testing.assert_allclose(xi_matrix(M, N, P, G, sigma, mu), Xi, atol=1e-9)
    assert np.linalg.eigvalsh(P).min() >= 1 - 1e-6  # P >= I
    assert np.linalg.eigvalsh(G).min() > 0
    eta = np.linalg.norm(N.T @ P - fafe.F @ fafe.uio.C, 2)
    assert eta <= 1e-6
    assert fafe.eta == pytest.approx(eta, abs=1e-12)
    assert fafe.checks["solver"] == "CLARABEL"  # never SCS by default
    assert fafe.checks["status"] == "optimal"
    assert fafe.solve_time > 0


def test_structural_rejection_rank_CEFx() -> None:
    m = cd.Omni3()
    C5 = np.eye(6)[:5]  # no gyro: rank(C E F_x) = 2 < 3
    uio = cd.design_uio(m.A(0.0), C5, m.Dx)
    with pytest.raises(cd.InfeasibleLMIError, match=r"rank\(C E F_x\) = 2 < 3"):
        cd.design_fafe(uio, m.B(0.3), sigma=2.0)


def test_rank_deficient_fault_matrix_rejected() -> None:
    m = cd.Omni3()
    _, B_max = m.polytope_bounds()  # the paper's (24): columns 1, 2 equal, rank 2
    F = np.zeros((6, 3))
    F[2:] = B_max
    uio = cd.design_uio(m.A(0.0), m.C_full, m.Dx)
    with pytest.raises(cd.InfeasibleLMIError, match=r"rank\(F_x\) = 2 < 3"):
        cd.design_fafe(uio, F, sigma=2.0)


def test_bad_scalars(lin: dict) -> None:
    with pytest.raises(cd.ArgumentError, match="sigma"):
        cd.design_fafe(lin["uio"], lin["Fx"], sigma=0.0)
    with pytest.raises(cd.ArgumentError, match="mu"):
        cd.design_fafe(lin["uio"], lin["Fx"], sigma=1.0, mu=-1.0)
    with pytest.raises(cd.ArgumentError, match="UIODesign"):
        cd.design_fafe("uio", lin["Fx"], sigma=1.0)  # type: ignore[arg-type]


def _simulate(lin: dict, design: object, d_of_t, f_step: float, T: float = 25.0):
    """Plant + observer as one ODE (y = C x continuous), fault step at t = 1 s."""
    A, B, C, D, Fx = lin["A"], lin["B"], lin["C"], lin["D"], lin["Fx"]
    fafe = lin["fafe"]
    N = fafe.uio.E @ Fx
    Psi = np.array([[8.0 / float((N.T @ fafe.P @ N)[0, 0])]])
    n = A.shape[0]
    u = np.array([0.3, -0.2])
    x0 = np.array([0.5, -0.3, 0.2, 0.1])
    y0 = (C @ x0)[None]
    z0, xi0 = cd.initial_state(design, y0, x_hat0=x0[None])  # exact start

    def rhs(t: float, s: np.ndarray, f: float) -> np.ndarray:
        x, z, xi = s[:n], s[n : 2 * n], s[2 * n :]
        y = C @ x
        zd, xid, _, _ = cd.observer_rhs(design, Psi, z[None], xi[None], y[None], u[None])
        xd = A @ x + B @ u + Fx[:, 0] * f + D[:, 0] * d_of_t(t)
        return np.concatenate([xd, zd[0], xid[0]])

    s0 = np.concatenate([x0, z0[0], xi0[0]])
    t_eval = np.linspace(0, T, 501)
    seg1 = solve_ivp(rhs, (0, 1), s0, args=(0.0,), rtol=1e-10, atol=1e-12,
                     t_eval=t_eval[t_eval <= 1])
    seg2 = solve_ivp(rhs, (1, T), seg1.y[:, -1], args=(f_step,), rtol=1e-10, atol=1e-12,
                     t_eval=t_eval[t_eval > 1])
    S = np.hstack([seg1.y, seg2.y]).T
    x, z, xi = S[:, :n], S[:, n : 2 * n], S[:, 2 * n :]
    x_hat, _, f_hat = cd.observer_outputs(design, Psi, z, xi, x @ C.T)
    return t_eval, x, x_hat, f_hat


def test_step_fault_estimated_and_disturbance_decoupled(lin: dict) -> None:
    def d1(t: float) -> float:
        return 0.0

    def d2(t: float) -> float:
        return 2.0 * np.sin(1.3 * t) + 1.0 * (t > 5.0)

    t, x1, xh1, fh1 = _simulate(lin, lin["fafe"], d1, 2.0)
    _, x2, xh2, fh2 = _simulate(lin, lin["fafe"], d2, 2.0)
    assert abs(fh1[-1, 0] - 2.0) <= 0.01 * 2.0
    assert abs(fh2[-1, 0] - 2.0) <= 0.01 * 2.0
    assert np.max(np.abs(fh1[t < 1])) <= 1e-6  # no fault yet: nothing estimated
    # decoupling: the estimation error and f_hat do not see d
    np.testing.assert_allclose(fh1, fh2, atol=1e-6)
    np.testing.assert_allclose(xh1 - x1, xh2 - x2, atol=1e-6)
    assert np.max(np.abs(x1 - x2)) > 0.5  # while the plant state does
    # a Luenberger observer (no decoupling) is disturbed by the same d
    s = lin
    lu = design_luenberger(s["A"], s["C"], B=s["B"], n_faults=1)
    _, xa, xha, fha = _simulate(lin, lu, d1, 0.0)
    _, xb, xhb, _ = _simulate(lin, lu, d2, 0.0)
    assert np.max(np.abs((xha - xa) - (xhb - xb))) > 0.05
    assert np.all(fha == 0)


def test_afe_baseline_law(lin: dict) -> None:
    afe = design_afe(lin["fafe"])
    rng = np.random.default_rng(3)
    z, xi, y, u = (rng.normal(size=(2, k)) for k in (4, 1, 3, 2))
    Psi = np.array([[0.7]])
    _, xi_dot, _, f_hat = cd.observer_rhs(afe, Psi, z, xi, y, u)
    _, e_y, _ = cd.observer_outputs(afe, Psi, z, xi, y)
    F = lin["fafe"].F
    np.testing.assert_allclose(f_hat, -xi @ Psi.T, atol=1e-14)  # no proportional term
    np.testing.assert_allclose(xi_dot, 2.0 * e_y @ F.T, atol=1e-12)  # sigma F e_y
    # FAFE: f_hat = -Psi (F e_y + xi)
    _, _, _, f_fafe = cd.observer_rhs(lin["fafe"], Psi, z, xi, y, u)
    np.testing.assert_allclose(f_fafe, -(e_y @ F.T + xi) @ Psi.T, atol=1e-12)
    with pytest.raises(cd.ArgumentError):
        design_afe(lin["uio"])  # type: ignore[arg-type]


def test_both_structural_reasons_are_separate_sentences() -> None:
    from coopdiag.observers.fafe import fafe_structure

    # two equal fault directions (rank F_x = 1 < 2) that the output sees once (rank 1 < 2)
    C = np.eye(2)
    EFx = np.array([[1.0, 1.0], [0.0, 0.0]])
    out = fafe_structure(C, [EFx], 1)
    assert not out["ok"]
    assert "merge dependent fault channels. rank(C E F_x) = 1 < 2 faults" in out["reason"]
