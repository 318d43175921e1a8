"""Unicycle: an independent Newton-Euler differential drive, the LPV form, the interface."""

from __future__ import annotations

import numpy as np
import pytest

import coopdiag as cd
from coopdiag.models.unicycle import UnicycleParams


def diff_drive_rhs(
    x: np.ndarray, u: np.ndarray, p: UnicycleParams, *, wheel_inertia: float, lateral: float
) -> np.ndarray:
    """General differential drive with lateral slip damping, solved as a linear system.

    Unknowns z = [vdot_x, vdot_y, phiddot, F_R, F_L, omegadot_R, omegadot_L] (7):
    r omegadot_R = e_f.vdot + e_f'.v + D phiddot, r omegadot_L = e_f.vdot + e_f'.v - D phiddot,
    I0 omegadot_i + r F_i = K tau_i - beta omega_i,
    m vdot = (F_R + F_L) e_f - lateral (e_l.v) e_l, I_Q phiddot = D (F_R - F_L).
    """
    m, r, D = p.mass, p.wheel_radius, p.wheel_distance
    K, beta, IQ = p.torque_gain, p.friction, p.body_inertia
    phi, v, w = x[2], x[3:5], x[5]
    ef = np.array([np.cos(phi), np.sin(phi)])
    el = np.array([-np.sin(phi), np.cos(phi)])
    vf, vl = ef @ v, el @ v
    omega = np.array([vf + D * w, vf - D * w]) / r
    sign = np.array([1.0, -1.0])
    M = np.zeros((7, 7))
    rhs = np.zeros(7)
    for i in range(2):
        M[i, 5 + i] = r
        M[i, 0:2] = -ef
        M[i, 2] = -sign[i] * D
        rhs[i] = w * (el @ v)  # e_f' . v = phi_dot e_l . v
        M[2 + i, 5 + i] = wheel_inertia
        M[2 + i, 3 + i] = r
        rhs[2 + i] = K * u[i] - beta * omega[i]
    M[4, 0] = M[5, 1] = m
    M[4, 3:5] = -ef[0]
    M[5, 3:5] = -ef[1]
    rhs[4:6] = -lateral * vl * el
    M[6, 2] = IQ
    M[6, 3:5] = -D * sign
    z = np.linalg.solve(M, rhs)
    return np.array([v[0], v[1], w, z[0], z[1], z[2]])


def _xu(seed: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.normal(size=(k, 6)) * np.array([2, 2, 3, 1, 1, 2]), rng.normal(size=(k, 2))


def _isotropic(p: UnicycleParams) -> float:
    return 2 * p.friction / p.wheel_radius**2


def test_f_matches_newton_euler_under_the_documented_assumptions() -> None:
    robot = cd.Unicycle()
    p = robot.params
    x, u = _xu(1, 50)
    ne = np.array(
        [
            diff_drive_rhs(xi, ui, p, wheel_inertia=0.0, lateral=_isotropic(p))
            for xi, ui in zip(x, u, strict=True)
        ]
    )
    np.testing.assert_allclose(robot.f(x, u), ne, rtol=0, atol=1e-9)


def _velocity_map(p: UnicycleParams, phi: float, w: float, **kw: float) -> np.ndarray:
    """The 2x2 map v -> vdot of the general model at heading phi, rate w, zero input."""
    cols = []
    for e in np.eye(2):
        x = np.array([0.0, 0.0, phi, e[0], e[1], w])
        cols.append(diff_drive_rhs(x, np.zeros(2), p, **kw)[3:5])
    return np.array(cols).T


@pytest.mark.parametrize(
    ("wheel_inertia", "lateral_factor"),
    [(0.008, 1.0), (0.0, 3.0)],
    ids=["wheel-inertia", "anisotropic-slip"],
)
def test_general_diff_drive_is_not_of_the_A0_plus_phidot_A1_form(
    wheel_inertia: float, lateral_factor: float
) -> None:
    # Why the class makes its two assumptions: otherwise the velocity dynamics depend on phi.
    p = UnicycleParams()
    kw = {"wheel_inertia": wheel_inertia, "lateral": lateral_factor * _isotropic(p)}
    w = 0.8
    maps = [_velocity_map(p, phi, w, **kw) for phi in (0.0, 0.5, 1.3)]
    assert np.max(np.abs(maps[0] - maps[1])) > 1e-3
    assert np.max(np.abs(maps[0] - maps[2])) > 1e-3
    # ... whereas under the assumptions the map is the same at every heading
    iso = {"wheel_inertia": 0.0, "lateral": _isotropic(p)}
    same = [_velocity_map(p, phi, w, **iso) for phi in (0.0, 0.5, 1.3)]
    np.testing.assert_allclose(same[0], same[1], atol=1e-12)
    np.testing.assert_allclose(same[0], cd.Unicycle().A(w)[3:5, 3:5], atol=1e-12)


def test_f_equals_lpv_form_and_B_is_affine() -> None:
    robot = cd.Unicycle()
    x, u = _xu(2, 40)
    lpv = np.array([robot.A(xi[5]) @ xi + robot.B(xi[2]) @ ui for xi, ui in zip(x, u, strict=True)])
    np.testing.assert_allclose(robot.f(x, u), lpv, rtol=0, atol=1e-12)
    B0, Bc, Bs = robot.B_affine()
    for phi in (-2.0, 0.0, 0.9, 4.0):
        np.testing.assert_allclose(
            robot.B(phi), B0 + np.cos(phi) * Bc + np.sin(phi) * Bs, atol=1e-14
        )
    A0, A1 = robot.A_parts()
    np.testing.assert_array_equal(A1, 0.0)
    np.testing.assert_array_equal(robot.A(0.3), A0)


def test_coefficients_by_hand() -> None:
    # m=10, r=0.04, D=0.2, K=25.9, beta=0.02, I_Q=0.2
    c = cd.Unicycle().coefficients()
    assert c["s1"] == pytest.approx(-2 * 0.02 / (10 * 0.04**2), rel=1e-14)  # -2.5
    assert c["s2"] == 0.0
    assert c["s3"] == pytest.approx(-2 * 0.02 * 0.2**2 / (0.2 * 0.04**2), rel=1e-14)  # -5
    assert c["v1"] == pytest.approx(25.9 / (10 * 0.04), rel=1e-14)  # 64.75
    assert c["v2"] == pytest.approx(25.9 * 0.2 / (0.2 * 0.04), rel=1e-14)  # 647.5


def test_interface_matches_omni3() -> None:
    uni, omni = cd.Unicycle(), cd.Omni3()
    for name in (
        "n_states",
        "phi_index",
        "phidot_index",
        "position_indices",
        "state_names",
        "n_disturbances",
    ):
        assert getattr(uni, name) == getattr(omni, name), name
    assert uni.n_inputs == len(uni.input_names) == 2
    for name in ("A_parts", "A", "B_affine", "B", "f", "coefficients"):
        assert callable(getattr(uni, name))
    assert uni.Dx.shape == (6, 2)
    np.testing.assert_array_equal(uni.C_paper, omni.C_paper)
    np.testing.assert_array_equal(uni.C_full, np.eye(6))
    assert uni.B(0.4).shape == (6, 2)


def test_observability_like_omni3() -> None:
    uni = cd.Unicycle()
    assert cd.observability(uni.A(0.0), uni.C_paper).rank == 4
    assert cd.observability(uni.A(0.0), uni.C_full).rank == 6


def test_batched_and_errors() -> None:
    robot = cd.Unicycle()
    x, u = _xu(3, 6)
    assert robot.f(x.reshape(2, 3, 6), u.reshape(2, 3, 2)).shape == (2, 3, 6)
    with pytest.raises(cd.DimensionError, match=r"\(\.\.\., 2\)"):
        robot.f(np.zeros(6), np.zeros(3))
    with pytest.raises(cd.DimensionError, match="finite"):
        robot.f(np.zeros(6), [np.inf, 0.0])
    with pytest.raises(cd.ArgumentError, match="wheel_radius"):
        UnicycleParams(wheel_radius=0.0)
    with pytest.raises(cd.ArgumentError, match="UnicycleParams"):
        cd.Unicycle(params="default")  # type: ignore[arg-type]
