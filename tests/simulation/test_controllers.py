"""Computed torque + PID: gains from poles, exact tracking on the noise-free model."""

import numpy as np
import pytest
from scipy.linalg import expm

from coopdiag.errors import ArgumentError
from coopdiag.models import Omni3
from coopdiag.simulation.controllers import computed_torque, pid_gains
from coopdiag.simulation.scenario import CircleReference
from coopdiag.simulation.trajectories import circle_reference


def test_gains_place_the_poles():
    g = pid_gains([-2.0, -2.0, -2.0])
    assert (g.kd, g.kp, g.ki) == pytest.approx((6.0, 12.0, 8.0))
    g = pid_gains([-1.0, -2.0, -3.0])
    roots = np.roots([1.0, g.kd, g.kp, g.ki])
    np.testing.assert_allclose(np.sort(roots.real), [-3, -2, -1])
    with pytest.raises(ArgumentError):
        pid_gains([-1.0, 2.0, -3.0])


def _stack(model, R):
    A0, A1 = model.A_parts()
    B0, Bc, Bs = model.B_affine()
    return [np.repeat(M[None], R, axis=0) for M in (A0, A1, B0, Bc, Bs)]


@pytest.mark.parametrize("coefficients", ["physical", "paper"])
def test_tracks_a_circle_on_the_noise_free_model(coefficients):
    model = Omni3(coefficients)
    g = pid_gains([-2.0, -2.0, -2.0])
    ref = CircleReference(center=(0.0, 0.0), radius=4.0, period=50.0)
    dt, n = 0.001, 6000
    t = np.arange(n + 1) * dt
    xr, ar = circle_reference(ref, t)
    e0 = 0.3
    x = xr[0].copy()
    x[0] -= e0  # start 0.3 m inside the circle, with the reference velocity
    mats = _stack(model, 1)
    integ = np.zeros((1, 3))
    ex = []
    for k in range(n):
        u = computed_torque(x[None], xr[k][None], ar[k][None], integ, g, *mats)[0]
        ex.append(xr[k, 0] - x[0])
        integ[0] += (xr[k, :3] - x[:3]) * dt
        k1 = model.f(x, u)
        k2 = model.f(x + dt / 2 * k1, u)
        k3 = model.f(x + dt / 2 * k2, u)
        k4 = model.f(x + dt * k3, u)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    # the error of each axis obeys s''' + kd s'' + kp s' + ki s = 0 with s = integral of e
    Acl = np.array([[0, 1, 0], [0, 0, 1], [-g.ki, -g.kp, -g.kd]])
    for tk in (0.5, 1.0, 2.0):
        s = expm(Acl * tk) @ np.array([0.0, e0, 0.0])
        assert ex[round(tk / dt)] == pytest.approx(s[1], abs=2e-3 * e0)
    assert abs(xr[n, 0] - x[0]) < 1e-3 and abs(xr[n, 1] - x[1]) < 1e-3
    assert abs(xr[n, 2] - x[2]) < 1e-3


@pytest.mark.parametrize("phi_ref", [0.0, 0.7, -2.5])
def test_path_heading_leaves_a_lateral_error_to_the_steering(phi_ref):
    # A unicycle cannot push sideways: with the path heading (lookahead > 0) a lateral
    # position error or a lateral integral must not change the
    # forward torque (it did: the world-frame x/y integral of a lateral error turned into a
    # forward push as the path turned, 30 m excursions); an along-track error must.
    from coopdiag.models import Unicycle
    from coopdiag.simulation.controllers import tracking_error

    model = Unicycle()
    g = pid_gains([-3.0, -3.0, -3.0])
    mats = _stack(model, 1)
    t = np.array([np.cos(phi_ref), np.sin(phi_ref)])
    n = np.array([-t[1], t[0]])
    xr = np.array([[1.0, 2.0, phi_ref, 0.5 * t[0], 0.5 * t[1], 0.0]])
    ar = np.zeros((1, 3))
    zero = np.zeros((1, 3))

    def u(dx, integ=zero, lookahead=1.0):
        x = xr.copy()
        x[0, 2] += 0.3  # the robot faces 0.3 rad off the path (a crab angle, a turn)
        x[0, :2] -= dx
        return computed_torque(x, xr, ar, integ, g, *mats, lookahead=lookahead)[0]

    def forward(tau):  # the wheels' common mode pushes forward, their difference turns
        return tau.sum()

    base = u(np.zeros(2))
    lateral = np.hstack([0.3 * n, 0.0])[None]
    assert forward(u(0.3 * n)) == pytest.approx(forward(base), abs=1e-12)
    assert forward(u(np.zeros(2), integ=lateral)) == pytest.approx(forward(base), abs=1e-12)
    assert abs(forward(u(0.3 * t)) - forward(base)) > 1e-3  # along-track: pushes
    assert abs(np.diff(u(0.3 * n) - base)[0]) > 1e-3  # the lateral error steers
    assert abs(forward(u(0.3 * n, lookahead=0.0)) - forward(base)) > 1e-3  # omni law: pushes
    # the integrated error is the along-track part of the position error
    x = xr.copy()
    x[0, :2] -= 0.3 * n + 0.2 * t
    e = tracking_error(xr, x, lookahead=1.0)
    np.testing.assert_allclose(e[0, :2], 0.2 * t, atol=1e-12)
    assert e[0, 2] == pytest.approx(np.arctan2(0.3, 1.0))
    np.testing.assert_allclose(tracking_error(xr, x)[0, :2], 0.3 * n + 0.2 * t)  # omni: all
