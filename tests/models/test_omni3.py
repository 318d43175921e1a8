"""Omni3 against independent truths: printed constants, a Newton-Euler model, identities."""

from __future__ import annotations

import numpy as np
import pytest

import coopdiag as cd
from coopdiag.models.omni3 import Omni3Params

SQ3 = np.sqrt(3.0)


# ---------------------------------------------------------------------- constants (§5.1)
@pytest.mark.parametrize(
    ("which", "expected"),
    [
        ("physical", {"s1": -1.0714, "s2": 0.4286, "s3": -1.875, "v1": 18.5, "v2": 161.875}),
        ("paper", {"s1": -0.0034, "s2": 0.4286, "s3": -1.875, "v1": 18.5, "v2": 809.375}),
    ],
)
def test_coefficients_to_four_digits(which: str, expected: dict[str, float]) -> None:
    c = cd.Omni3(which).coefficients()  # type: ignore[arg-type]
    assert set(c) == set(expected)
    for k, v in expected.items():
        assert round(c[k], 4) == pytest.approx(v, abs=1e-12), k


def test_coefficients_hand_formulas() -> None:
    # Table 1: m=10, r=0.04, D=0.2, K=25.9, beta=0.02, I0=0.008, IQ=0.2
    lin = 3 * 0.008 + 2 * 10 * 0.04**2  # 0.056
    rot = 3 * 0.008 * 0.2**2 + 0.2 * 0.04**2  # 0.00128
    phys = cd.Omni3("physical").coefficients()
    assert phys["s1"] == pytest.approx(-3 * 0.02 / lin, rel=1e-14)
    assert phys["v2"] == pytest.approx(25.9 * 0.04 * 0.2 / rot, rel=1e-14)
    paper = cd.Omni3("paper").coefficients()
    assert paper["s1"] == pytest.approx(-3 * 0.02 * lin, rel=1e-14)
    assert paper["v2"] == pytest.approx(25.9 * 0.04 / rot, rel=1e-14)


def test_unknown_coefficient_set_is_an_error() -> None:
    with pytest.raises(cd.ArgumentError, match="physical"):
        cd.Omni3("printed")  # type: ignore[arg-type]


def test_bad_params_are_errors() -> None:
    with pytest.raises(cd.ArgumentError, match="mass"):
        Omni3Params(mass=-1.0)
    with pytest.raises(cd.ArgumentError, match="friction"):
        Omni3Params(friction=float("nan"))


# ---------------------------------------------------------------------- first principles
def newton_euler_rhs(x: np.ndarray, u: np.ndarray, p: Omni3Params) -> np.ndarray:
    """Independent model: three wheels with rolling constraints, solved as a linear system.

    Unknowns z = [vdot_x, vdot_y, phiddot, F1, F2, F3, omegadot1..3] (9), equations:
    differentiated rolling constraints r omegadot_i = d_i.vdot + d_i'.v + D phiddot (3),
    wheel dynamics I0 omegadot_i + r F_i = K tau_i - beta omega_i (3),
    body m vdot = sum F_i d_i (2), I_Q phiddot = D sum F_i (1).
    """
    m, r, D = p.mass, p.wheel_radius, p.wheel_distance
    K, beta, I0, IQ = p.torque_gain, p.friction, p.wheel_inertia, p.body_inertia
    phi, v, w = x[2], x[3:5], x[5]
    angles = phi + np.deg2rad([120.0, 240.0, 0.0])
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # drive directions
    d_dot = w * np.stack([-np.sin(angles), np.cos(angles)], axis=1)
    omega = (d @ v + D * w) / r
    M = np.zeros((9, 9))
    rhs = np.zeros(9)
    for i in range(3):
        # r omegadot_i - d_i.vdot - D phiddot = d_i'.v
        M[i, 6 + i] = r
        M[i, 0:2] = -d[i]
        M[i, 2] = -D
        rhs[i] = d_dot[i] @ v
        # I0 omegadot_i + r F_i = K tau_i - beta omega_i
        M[3 + i, 6 + i] = I0
        M[3 + i, 3 + i] = r
        rhs[3 + i] = K * u[i] - beta * omega[i]
    # m vdot - sum F_i d_i = 0
    M[6, 0] = M[7, 1] = m
    M[6, 3:6] = -d[:, 0]
    M[7, 3:6] = -d[:, 1]
    # I_Q phiddot - D sum F_i = 0
    M[8, 2] = IQ
    M[8, 3:6] = -D
    z = np.linalg.solve(M, rhs)
    return np.array([v[0], v[1], w, z[0], z[1], z[2]])


def _random_xu(rng: np.random.Generator, k: int) -> tuple[np.ndarray, np.ndarray]:
    x = rng.normal(size=(k, 6)) * np.array([3, 3, 3, 1, 1, 2])
    u = rng.normal(size=(k, 3))
    return x, u


def test_physical_coefficients_match_newton_euler() -> None:
    rng = np.random.default_rng(11)
    robot = cd.Omni3("physical")
    x, u = _random_xu(rng, 50)
    ne = np.array([newton_euler_rhs(xi, ui, robot.params) for xi, ui in zip(x, u, strict=True)])
    np.testing.assert_allclose(robot.f(x, u), ne, rtol=0, atol=1e-9)


def test_paper_coefficients_do_not_match_newton_euler() -> None:
    rng = np.random.default_rng(12)
    robot = cd.Omni3("paper")
    x, u = _random_xu(rng, 20)
    ne = np.array([newton_euler_rhs(xi, ui, robot.params) for xi, ui in zip(x, u, strict=True)])
    assert np.max(np.abs(robot.f(x, u) - ne)) > 1.0


@pytest.mark.parametrize("which", ["physical", "paper"])
def test_f_equals_lpv_form(which: str) -> None:
    rng = np.random.default_rng(13)
    robot = cd.Omni3(which)  # type: ignore[arg-type]
    x, u = _random_xu(rng, 40)
    lpv = np.array(
        [robot.A(xi[5]) @ xi + robot.B(xi[2]) @ ui for xi, ui in zip(x, u, strict=True)]
    )
    np.testing.assert_allclose(robot.f(x, u), lpv, rtol=0, atol=1e-12)


def test_f_is_batched_and_broadcasts() -> None:
    robot = cd.Omni3()
    rng = np.random.default_rng(14)
    x = rng.normal(size=(4, 5, 6))
    u = rng.normal(size=(3,))
    out = robot.f(x, u)
    assert out.shape == (4, 5, 6)
    np.testing.assert_allclose(out[2, 3], robot.f(x[2, 3], u), atol=0)


def test_f_rejects_bad_input() -> None:
    robot = cd.Omni3()
    with pytest.raises(cd.DimensionError, match=r"\(\.\.\., 6\)"):
        robot.f(np.zeros(5), np.zeros(3))
    with pytest.raises(cd.DimensionError, match=r"\(\.\.\., 3\)"):
        robot.f(np.zeros(6), np.zeros(2))
    with pytest.raises(cd.DimensionError, match="finite"):
        robot.f(np.full(6, np.nan), np.zeros(3))


# ---------------------------------------------------------------------- A, B, betas, Dx
def test_A_structure_and_parts() -> None:
    robot = cd.Omni3()
    c = robot.coefficients()
    A0, A1 = robot.A_parts()
    w = 0.7
    A = robot.A(w)
    np.testing.assert_array_equal(A, A0 + w * A1)
    # positions integrate velocities, phi integrates phi_dot (rows not printed in the paper)
    np.testing.assert_array_equal(A[:3], np.hstack([np.zeros((3, 3)), np.eye(3)]))
    # the printed A11 on x1 = [phi, xQ_dot, yQ_dot, phi_dot]
    A11 = np.array(
        [
            [0, 0, 0, 1],
            [0, c["s1"], -c["s2"] * w, 0],
            [0, c["s2"] * w, c["s1"], 0],
            [0, 0, 0, c["s3"]],
        ]
    )
    np.testing.assert_array_equal(A[2:, 2:], A11)
    np.testing.assert_array_equal(A[2:, :2], 0.0)  # A12 = 0


@pytest.mark.parametrize("phi", [-3.0, -1.0, 0.0, 0.4, 2.5, 7.0])
def test_B_is_affine_in_cos_sin(phi: float) -> None:
    robot = cd.Omni3()
    c = robot.coefficients()
    b = robot.betas(phi)
    v1, v2 = c["v1"], c["v2"]
    printed = np.zeros((6, 3))
    printed[3] = [v1 * b[0], v1 * b[1], 2 * v1 * np.cos(phi)]
    printed[4] = [v1 * b[2], v1 * b[3], 2 * v1 * np.sin(phi)]
    printed[5] = v2
    B0, Bc, Bs = robot.B_affine()
    np.testing.assert_allclose(robot.B(phi), printed, rtol=0, atol=1e-14 * v2)
    np.testing.assert_allclose(B0 + np.cos(phi) * Bc + np.sin(phi) * Bs, printed, atol=1e-13)


def test_betas_printed_formulas_and_range() -> None:
    robot = cd.Omni3()
    phis = np.linspace(-np.pi, np.pi, 20001)
    b = np.array([robot.betas(p) for p in phis[::100]])
    s, c = np.sin(phis[::100]), np.cos(phis[::100])
    np.testing.assert_allclose(b[:, 0], -SQ3 * s - c, atol=1e-15)
    np.testing.assert_allclose(b[:, 3], -SQ3 * c - s, atol=1e-15)
    dense = np.stack(
        [-SQ3 * np.sin(phis) - np.cos(phis), SQ3 * np.sin(phis) - np.cos(phis)], axis=1
    )
    # each beta is 2 cos(phi - phase): range [-2, 2], not +-(sqrt3 + 1)
    assert np.max(np.abs(b)) <= 2.0 + 1e-12
    assert np.max(np.abs(dense)) == pytest.approx(2.0, abs=1e-6)


def test_Dx_printed_rank_two_with_zero_third_column() -> None:
    robot = cd.Omni3()
    Dp = robot.Dx_printed
    assert Dp.shape == (6, 3)
    np.testing.assert_array_equal(Dp[:, 2], 0.0)
    assert np.linalg.matrix_rank(Dp) == 2
    assert robot.Dx.shape == (6, 2)
    assert np.linalg.matrix_rank(robot.Dx) == 2
    np.testing.assert_array_equal(robot.Dx, Dp[:, :2])


def test_outputs() -> None:
    robot = cd.Omni3()
    x = np.arange(6.0)
    np.testing.assert_array_equal(robot.C_paper @ x, [3.0, 4.0, 2.0])  # [xQ_dot, yQ_dot, phi]
    np.testing.assert_array_equal(robot.C_full, np.eye(6))


def test_polytope_bounds_are_rank_two() -> None:
    B_min, B_max = cd.Omni3().polytope_bounds()
    assert B_min.shape == B_max.shape == (4, 3)
    np.testing.assert_array_equal(B_max[:, 0], B_max[:, 1])
    assert np.linalg.matrix_rank(B_max) == 2
    assert np.all(B_min <= B_max)


def test_interface_constants() -> None:
    robot = cd.Omni3()
    assert (robot.n_states, robot.n_inputs, robot.n_disturbances) == (6, 3, 2)
    assert robot.state_names[robot.phi_index] == "phi"
    assert robot.state_names[robot.phidot_index] == "phi_dot"
    assert [robot.state_names[i] for i in robot.position_indices] == ["xQ", "yQ"]
