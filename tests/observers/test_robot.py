"""Robot observer (UIO + scheduled FAFE) for Omni3: design, rejection, online equations."""

from __future__ import annotations

import numpy as np
import pytest

import coopdiag as cd
from coopdiag.observers import online_form


@pytest.fixture(scope="module")
def physical_design() -> cd.RobotObserverDesign:
    m = cd.Omni3("physical")
    return cd.design_robot_observer(m, m.C_full)


def test_full_sensor_set_feasible(physical_design: cd.RobotObserverDesign) -> None:
    d = physical_design
    assert d.margin < 0
    assert d.eta <= 1e-6
    assert d.checks["solver"] == "CLARABEL"
    assert np.max(np.linalg.eigvals(d.M).real) < 0
    assert (d.phi_output, d.phidot_output) == (2, 5)


def test_paper_outputs_rejected_with_reasons() -> None:
    m = cd.Omni3()
    with pytest.raises(cd.UIOConditionError) as exc:
        cd.design_robot_observer(m, m.C_paper)
    msg = str(exc.value)
    assert "s = [0, 0]" in msg
    assert "xQ and yQ" in msg
    assert "rank(C F_x) = 2" in msg
    assert "phi_dot" in msg
    # what would fix it: the position (cooperative localization) and phi_dot (gyro)
    assert "measuring xQ, yQ, phi_dot as well" in msg
    assert "cooperative localization" in msg and "gyro" in msg


def test_observer_rhs_matches_contract_equations(
    physical_design: cd.RobotObserverDesign,
) -> None:
    d = physical_design
    rng = np.random.default_rng(0)
    R = 4
    z, xi = rng.normal(size=(R, 6)), rng.normal(size=(R, 3))
    y, u = rng.normal(size=(R, 6)), rng.normal(size=(R, 3))
    Psi = np.diag([1e-4, 2e-4, 3e-4])
    z_dot, xi_dot, x_hat, f_hat = cd.observer_rhs(d, Psi, z, xi, y, u)
    for i in range(R):  # per robot, written out with matrices
        phi, w = y[i, 2], y[i, 5]
        F = d.F0 + np.cos(phi) * d.F1 + np.sin(phi) * d.F2
        Fdot = w * (-np.sin(phi) * d.F1 + np.cos(phi) * d.F2)
        xh = z[i] - d.Ly @ y[i]
        ey = d.C @ xh - y[i]
        fh = -Psi @ (F @ ey + xi[i])
        EB = d.E @ cd.Omni3().B(phi)
        zd = d.M @ z[i] + EB @ (u[i] + fh) + (d.Py0 + w * d.Py1) @ y[i]
        np.testing.assert_allclose(x_hat[i], xh, atol=1e-12)
        np.testing.assert_allclose(f_hat[i], fh, atol=1e-12)
        np.testing.assert_allclose(z_dot[i], zd, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(xi_dot[i], d.sigma * F @ ey - Fdot @ ey, rtol=1e-10, atol=1e-9)
    assert online_form(d).kappa == 1.0


def _xi_max_eig(d: cd.RobotObserverDesign, model: cd.Omni3, phi: float, w: float) -> float:
    """Largest eigenvalue of Xi assembled independently from the model's A, B."""
    E, C, P, G = d.E, d.C, d.P, d.G
    Mw = E @ model.A(w) - d.K1(w) @ C
    N = E @ model.B(phi)
    s, mu = d.sigma, d.mu
    top = np.hstack([Mw.T @ P + P @ Mw, -(1 / s) * Mw.T @ P @ N])
    bot = np.hstack([(-(1 / s) * Mw.T @ P @ N).T, -(2 / s) * N.T @ P @ N + G / (s * mu)])
    return float(np.linalg.eigvalsh(np.vstack([top, bot])).max())


@pytest.mark.parametrize("coef", ["physical", "paper"])
def test_both_coefficient_sets_feasible_checked_independently(coef: str) -> None:
    m = cd.Omni3(coef)
    d = cd.design_robot_observer(m, m.C_full)
    assert d.margin < 0
    assert d.eta <= 1e-6
    rng = np.random.default_rng(7)
    lams = [
        _xi_max_eig(d, m, phi, w)
        for phi, w in zip(rng.uniform(0, 2 * np.pi, 40), rng.uniform(-10, 10, 40), strict=True)
    ]
    assert max(lams) < 0
    assert max(lams) <= d.margin + 1e-9  # the reported margin covers random points
    for phi in rng.uniform(0, 2 * np.pi, 10):  # (19) holds exactly with C = I6
        assert np.linalg.norm((d.E @ m.B(phi)).T @ d.P - d.F(phi) @ d.C, 2) <= 1e-6
    # M constant: E A(phidot) - K1(phidot) C = M, and (17) at every phidot
    for w in (-10.0, -1.0, 3.0, 10.0):
        np.testing.assert_allclose(d.E @ m.A(w) - d.K1(w) @ d.C, d.M, atol=1e-12)
        r17 = d.M @ d.E + d.Py(w) @ d.C - d.E @ m.A(w)
        assert np.linalg.norm(r17, 2) <= 1e-9
    assert np.linalg.norm(d.E @ m.Dx, 2) <= 1e-12
    assert all(v <= 1e-9 for v in d.uio.verify().values())


def test_missing_gyro_raises_missing_measurement() -> None:
    m = cd.Omni3()
    C5 = np.eye(6)[:5]
    with pytest.raises(cd.MissingMeasurementError, match="gyro") as exc:
        cd.design_robot_observer(m, C5)
    assert "rank(C E F_x) = 2 < 3" in str(exc.value)


def test_observer_conditions_report() -> None:
    m = cd.Omni3()
    paper = cd.observer_conditions(m, m.C_paper)
    assert not paper.uio_exists and not paper.fafe_exists
    assert paper.holds["invariant zeros stable"] is False
    assert paper.holds["rank(C F_x) = r"] is False
    assert paper.values["rank(C F_x)"] == 2
    assert paper.solve_time is None
    assert any("s = [0, 0]" in r for r in paper.reasons)
    full = cd.observer_conditions(m, m.C_full, n_phi=12, verify_n_phi=37, verify_n_phidot=3)
    assert full.uio_exists and full.fafe_exists
    assert all(full.holds.values())
    assert full.margin is not None and full.margin < 0
    assert full.solve_time is not None and full.solve_time > 0
    import json

    json.dumps(full.as_dict())
    json.dumps(paper.as_dict())


def test_nonlinear_robot_step_fault_estimated() -> None:
    """Omni3.f plant, C = I6, step fault f1 = 5 at t = 1 s, disturbance on (noise-free)."""
    m = cd.Omni3()
    d = cd.design_robot_observer(m, m.C_full)
    Psi = 1e-4 * np.eye(3)
    dt, T, t_f = 0.01, 14.0, 1.0
    cd.check_step_size(d, dt, Psi)
    A0, A1 = m.A_parts()
    x = np.zeros((1, 6))
    z, xi = cd.initial_state(d, x.copy())
    fh = []
    ts = []
    for k in range(round(T / dt)):
        t = k * dt
        f = np.array([[5.0, 0.0, 0.0]]) if t >= t_f - 1e-12 else np.zeros((1, 3))
        # computed-torque regulator to the origin, poles (s + 20)^2 (fault unknown to it)
        acc = -400.0 * x[0, :3] - 40.0 * x[0, 3:]
        u = np.linalg.solve(m.B(x[0, 2])[3:], acc - ((A0 + x[0, 5] * A1) @ x[0])[3:])[None]
        y = x.copy()
        z, xi = cd.step_rk4(d, Psi, z, xi, y, u, dt)

        def plant(xx: np.ndarray, tt: float, u=u, f=f) -> np.ndarray:
            dist = 0.2 * np.array([np.sin(0.5 * tt) + 0.5 * np.sin(2.1 * tt), np.cos(0.3 * tt)])
            return m.f(xx, u + f) + dist @ m.Dx.T

        k1 = plant(x, t)
        k2 = plant(x + dt / 2 * k1, t + dt / 2)
        k3 = plant(x + dt / 2 * k2, t + dt / 2)
        k4 = plant(x + dt * k3, t + dt)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        fh.append(cd.observer_outputs(d, Psi, z, xi, x)[2][0])
        ts.append(t + dt)
    fh_a = np.array(fh)
    ts_a = np.array(ts)
    assert np.max(np.abs(fh_a[ts_a < t_f])) < 1e-3  # disturbance decoupled
    np.testing.assert_allclose(fh_a[-1], [5.0, 0.0, 0.0], atol=0.05)
    outside = np.flatnonzero(np.abs(fh_a[:, 0] - 5.0) > 0.25)
    settle = ts_a[outside[-1]] - t_f
    assert settle <= 4.0  # the README's targets: within 5 % in <= 4 s; measured 3.97 s


def test_robot_design_with_poles() -> None:
    m = cd.Omni3()
    poles = [-2.0, -2.5, -3.0, -3.5, -4.0, -4.5]
    d = cd.design_robot_observer(m, m.C_full, poles=poles, n_phi=12, verify_n_phi=37,
                                 verify_n_phidot=3)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(d.M).real), sorted(poles), atol=1e-8)
    assert d.margin < 0
    with pytest.raises(cd.ArgumentError, match="n_phi"):
        cd.design_robot_observer(m, m.C_full, n_phi=2)
    with pytest.raises(cd.ArgumentError, match="model"):
        cd.design_robot_observer(object(), np.eye(6))  # type: ignore[arg-type]


def test_unicycle_has_a_fault_estimator_with_full_sensors() -> None:
    # The method is not tied to one robot: the differential drive passes the same checks.
    m = cd.Unicycle()
    d = cd.design_robot_observer(m, m.C_full)
    assert d.margin < 0
    assert d.eta <= 1e-6
    assert np.linalg.matrix_rank(d.C @ d.E @ m.B(0.3)) == m.n_inputs


def test_observer_conditions_rejects_bad_input() -> None:
    m = cd.Omni3()
    with pytest.raises(cd.DimensionError, match="C: expected 6 columns"):
        cd.observer_conditions(m, np.eye(5))
    with pytest.raises(cd.ArgumentError, match="n_phi: expected an integer >= 3"):
        cd.observer_conditions(m, m.C_full, n_phi=0)
    with pytest.raises(cd.ArgumentError, match="phidot_max"):
        cd.observer_conditions(m, m.C_full, phidot_max=-1.0)
    with pytest.raises(cd.ArgumentError, match="model: expected a robot"):
        cd.observer_conditions(object(), m.C_full)  # type: ignore[arg-type]
