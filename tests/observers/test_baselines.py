"""Baselines: Luenberger observer (robot and LTI), AFE on the robot design."""

from __future__ import annotations

import numpy as np
import pytest

import coopdiag as cd
from coopdiag.observers import design_afe, design_luenberger, design_robot_luenberger


def test_luenberger_pole_placement() -> None:
    A = np.array([[0.0, 1.0], [-2.0, -0.1]])
    C = np.array([[1.0, 0.0]])
    d = design_luenberger(A, C, poles=[-3.0, -4.0])
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(d.M).real), [-4.0, -3.0], atol=1e-9)
    np.testing.assert_allclose(d.M, A - d.L0 @ C, atol=1e-14)


def test_luenberger_rejects_undetectable() -> None:
    m = cd.Omni3()
    with pytest.raises(cd.NotObservableError, match="not detectable"):
        design_robot_luenberger(m, m.C_paper)


def test_robot_luenberger_scheduled_gain_keeps_M_constant() -> None:
    m = cd.Omni3()
    d = design_robot_luenberger(m, m.C_full)
    for w in (-5.0, 0.0, 7.0):
        L = d.L0 + w * d.L1
        np.testing.assert_allclose(m.A(w) - L @ m.C_full, d.M, atol=1e-12)
    assert np.max(np.linalg.eigvals(d.M).real) < 0
    # online: the estimation error obeys e' = M e - Dx d - Fx f (no decoupling)
    rng = np.random.default_rng(2)
    x = rng.normal(size=(3, 6))
    x_hat = rng.normal(size=(3, 6))
    u = rng.normal(size=(3, 3))
    dist = rng.normal(size=(3, 2))
    z_dot, xi_dot, xh, f_hat = cd.observer_rhs(d, np.eye(3), x_hat, np.zeros((3, 3)), x, u)
    np.testing.assert_allclose(xh, x_hat)
    assert np.all(f_hat == 0) and np.all(xi_dot == 0)
    for i in range(3):
        x_dot = m.f(x[i], u[i]) + m.Dx @ dist[i]
        e_dot = z_dot[i] - x_dot
        np.testing.assert_allclose(e_dot, d.M @ (x_hat[i] - x[i]) - m.Dx @ dist[i], atol=1e-9)


def test_afe_on_robot_design_has_no_proportional_term() -> None:
    m = cd.Omni3()
    fafe = cd.design_robot_observer(m, m.C_full, n_phi=12, verify_n_phi=37, verify_n_phidot=3)
    afe = design_afe(fafe)
    rng = np.random.default_rng(4)
    z, xi, y, u = (rng.normal(size=(2, k)) for k in (6, 3, 6, 3))
    Psi = 1e-3 * np.eye(3)
    _, xi_dot, _, f_hat = cd.observer_rhs(afe, Psi, z, xi, y, u)
    _, e_y, _ = cd.observer_outputs(afe, Psi, z, xi, y)
    np.testing.assert_allclose(f_hat, -xi @ Psi.T, atol=1e-15)
    for i in range(2):
        np.testing.assert_allclose(xi_dot[i], fafe.sigma * fafe.F(y[i, 2]) @ e_y[i],
                                   rtol=1e-10, atol=1e-10)
    _, xi0 = cd.initial_state(afe, y, y + 0.1)
    assert np.all(xi0 == 0)  # f_hat0 = -Psi xi0 = 0


def test_luenberger_rejects_bad_input() -> None:
    A = np.array([[0.0, 1.0], [-2.0, -0.1]])
    C = np.array([[1.0, 0.0]])
    with pytest.raises(cd.DimensionError, match="C: expected 2 columns"):
        design_luenberger(A, np.ones((1, 3)))
    with pytest.raises(cd.DimensionError, match="A: expected a square matrix"):
        design_luenberger(np.ones((2, 3)), C)
    with pytest.raises(cd.DimensionError, match="A: expected finite values"):
        design_luenberger(A * np.nan, C)
    with pytest.raises(cd.DimensionError, match="poles: expected 2 values"):
        design_luenberger(A, C, poles=[-1.0])
    with pytest.raises(cd.ArgumentError, match="decay"):
        design_luenberger(A, C, decay=-1.0)
    with pytest.raises(cd.ArgumentError, match="n_faults"):
        design_luenberger(A, C, n_faults=-1)
    # an unstable unobserved mode (x2' = x2, only x1 measured): not detectable
    with pytest.raises(cd.NotObservableError, match="not detectable"):
        design_luenberger(np.eye(2), C)
