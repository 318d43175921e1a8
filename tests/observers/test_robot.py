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
