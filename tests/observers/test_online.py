"""Online observer: RK4 step, step-size check, initialization, input validation."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

import coopdiag as cd
from coopdiag.observers import online_form, rk4_amplification


@pytest.fixture(scope="module")
def uio() -> cd.UIODesign:
    m = cd.Omni3()
    return cd.design_uio(m.A(0.0), m.C_full, m.Dx, B=m.B(0.0))


def test_rk4_amplification_values() -> None:
    # by hand: R(-1) = 1 - 1 + 1/2 - 1/6 + 1/24 = 0.375
    assert rk4_amplification(-1.0) == pytest.approx(0.375, abs=1e-15)
    assert rk4_amplification(0.0) == 1.0
    # the RK4 stability interval on the negative real axis ends near -2.785
    assert abs(rk4_amplification(-2.78)) < 1 < abs(rk4_amplification(-2.79))


def test_step_rk4_matches_exact_solution(uio: cd.UIODesign) -> None:
    """A bare UIO with y, u held: z' = M z + c; RK4 error is O(h^5) per step."""
    rng = np.random.default_rng(0)
    R = 3
    z0 = rng.normal(size=(R, 6))
    y = rng.normal(size=(R, 6))
    u = rng.normal(size=(R, 3))
    xi = np.zeros((R, 0))
    Psi = np.zeros((0, 0))
    h = 0.01
    z1, _ = cd.step_rk4(uio, Psi, z0, xi, y, u, h)
    c = u @ uio.N.T + y @ uio.Py.T
    # exact: z(h) = e^{Mh} z0 + M^{-1}(e^{Mh} - I) c
    eM = sla.expm(uio.M * h)
    exact = z0 @ eM.T + c @ (np.linalg.solve(uio.M, eM - np.eye(6))).T
    err = np.max(np.abs(z1 - exact))
    assert err < 1e-7  # ~ h |c| (h |M|)^4 / 120 with |c| ~ 1e2
    # halving the step twice cuts the error by about 2^4 (global order 4)
    zh = z0
    for _ in range(2):
        zh, _ = cd.step_rk4(uio, Psi, zh, xi, y, u, h / 2)
    assert np.max(np.abs(zh - exact)) < err / 8


def test_check_step_size_boundary(uio: cd.UIODesign) -> None:
    lam_fast = np.max(np.abs(np.linalg.eigvals(uio.M)))
    ok = cd.check_step_size(uio, 0.01)
    assert 0 < ok < 1
    with pytest.raises(cd.StepSizeError, match="use dt <") as exc:
        cd.check_step_size(uio, 3.0 / lam_fast)
    assert isinstance(exc.value, ValueError)
    assert isinstance(exc.value, cd.CoopdiagError)
    with pytest.raises(cd.ArgumentError):
        cd.check_step_size(uio, 0.0)


def test_check_step_size_with_learning_rate() -> None:
    m = cd.Omni3()
    d = cd.design_robot_observer(m, m.C_full, n_phi=12, verify_n_phi=37, verify_n_phidot=3)
    # the paper's 1 s sample time is too slow for the (z, xi) loop (docs/paper-notes.md S1)
    with pytest.raises(cd.StepSizeError):
        cd.check_step_size(d, 1.0, Psi=1e-4 * np.eye(3))
    rho = cd.check_step_size(d, 0.01, Psi=1e-4 * np.eye(3))
    assert rho < 1
    # a very large learning rate makes the (z, xi) loop too fast for dt = 0.01
    with pytest.raises(cd.StepSizeError):
        cd.check_step_size(d, 0.01, Psi=1.0 * np.eye(3))
    assert cd.check_step_size(d, 0.01) < 1  # M alone is fine


def test_initial_state_gives_zero_fault_estimate() -> None:
    m = cd.Omni3()
    d = cd.design_robot_observer(m, m.C_full, n_phi=12, verify_n_phi=37, verify_n_phidot=3)
    rng = np.random.default_rng(1)
    y0 = rng.normal(size=(5, 6))
    xh0 = y0 + 0.1 * rng.normal(size=(5, 6))
    z0, xi0 = cd.initial_state(d, y0, xh0)
    x_hat, e_y, f_hat = cd.observer_outputs(d, np.eye(3), z0, xi0, y0)
    np.testing.assert_allclose(x_hat, xh0, atol=1e-12)
    np.testing.assert_allclose(e_y, xh0 - y0, atol=1e-12)
    np.testing.assert_allclose(f_hat, 0.0, atol=1e-12)
    z0, _ = cd.initial_state(d, y0)  # default x_hat0 = C^+ y0 = y0
    np.testing.assert_allclose(cd.observer_outputs(d, np.eye(3), z0, xi0, y0)[0], y0,
                               atol=1e-12)


def test_shape_and_value_errors(uio: cd.UIODesign) -> None:
    z = np.zeros((2, 6))
    xi = np.zeros((2, 0))
    P = np.zeros((0, 0))
    with pytest.raises(cd.DimensionError, match="y"):
        cd.observer_rhs(uio, P, z, xi, np.zeros((2, 5)), np.zeros((2, 3)))
    with pytest.raises(cd.DimensionError, match="u"):
        cd.observer_rhs(uio, P, z, xi, np.zeros((2, 6)), np.zeros((3, 3)))
    with pytest.raises(cd.DimensionError, match="Psi"):
        cd.observer_rhs(uio, np.eye(2), z, xi, np.zeros((2, 6)), np.zeros((2, 3)))
    y = np.zeros((2, 6))
    y[0, 0] = np.nan
    with pytest.raises(cd.DimensionError, match="finite"):
        cd.observer_rhs(uio, P, z, xi, y, np.zeros((2, 3)))
    with pytest.raises(cd.ArgumentError, match="dt"):
        cd.step_rk4(uio, P, z, xi, np.zeros((2, 6)), np.zeros((2, 3)), -0.1)
    with pytest.raises(cd.ArgumentError, match="observer design"):
        online_form(object())


def test_check_step_size_rejects_spectral_radius_exactly_one() -> None:
    """``rho >= 1`` is rejected, including the tie: a pure-integrator observer (M = 0) has
    R(0 * dt) = 1 exactly for every step, so no step makes it asymptotically stable."""
    import dataclasses

    d = cd.design_luenberger(np.array([[0.0, 1.0], [-2.0, -0.1]]), np.eye(2))
    marginal = dataclasses.replace(d, M=np.zeros((2, 2)))
    with pytest.raises(cd.StepSizeError, match=r"spectral radius 1 >= 1.*no step is stable"):
        cd.check_step_size(marginal, 0.01)
    assert cd.check_step_size(d, 0.01) < 1  # the designed M is fine


def test_initial_state_and_outputs_reject_bad_input(uio: cd.UIODesign) -> None:
    y_nan = np.zeros((2, 6))
    y_nan[1, 2] = np.nan
    with pytest.raises(cd.DimensionError, match=r"y0: expected shape \(R, 6\)"):
        cd.initial_state(uio, np.zeros((2, 5)))
    with pytest.raises(cd.DimensionError, match=r"x_hat0: expected shape \(2, 6\)"):
        cd.initial_state(uio, np.zeros((2, 6)), np.zeros((3, 6)))
    with pytest.raises(cd.DimensionError, match="y0: expected finite values"):
        cd.initial_state(uio, y_nan)
    with pytest.raises(cd.ArgumentError, match="observer design"):
        cd.initial_state(object(), np.zeros((2, 6)))
    P, z, xi, y = np.zeros((0, 0)), np.zeros((2, 6)), np.zeros((2, 0)), np.zeros((2, 6))
    with pytest.raises(cd.DimensionError, match=r"z: expected shape \(R, 6\)"):
        cd.observer_outputs(uio, P, np.zeros((2, 5)), xi, y)
    with pytest.raises(cd.DimensionError, match="Psi"):
        cd.observer_outputs(uio, np.eye(1), z, xi, y)
    with pytest.raises(cd.DimensionError, match=r"xi: expected shape \(2, 0\)"):
        cd.observer_outputs(uio, P, z, np.zeros((3, 0)), y)
    with pytest.raises(cd.DimensionError, match="y: expected finite values"):
        cd.observer_outputs(uio, P, z, xi, y_nan)
