"""Kinematic robot models: f against the rotation-matrix kinematics, the LPV form, the UIO /
FAFE design's identities and conditions, fault estimation in a short simulation."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from coopdiag.errors import DimensionError
from coopdiag.models.kinematic import (
    KinematicOmni,
    KinematicRobot,
    KinematicUnicycle,
    effectiveness,
)
from coopdiag.observers.online import check_step_size, initial_state, observer_outputs, step_rk4
from coopdiag.observers.robot import (
    RobotObserverDesign,
    design_robot_observer,
    observer_conditions,
)
from coopdiag.simulation.engine import learning_rate
from coopdiag.simulation.scenario import ObserverConfig

MODELS = [KinematicUnicycle(), KinematicOmni()]


def _rot(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


def _truth_f(model: KinematicRobot, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Independent kinematics: world velocity = R(yaw) body velocity."""
    body = np.array([u[0], 0.0]) if model.n_inputs == 2 else u[:2]
    w = u[-1]
    return np.concatenate([_rot(x[2]) @ body, [w, 0.0]])


@cache
def _design(kind: str) -> RobotObserverDesign:
    model = KinematicUnicycle() if kind == "unicycle" else KinematicOmni()
    return design_robot_observer(model, model.C_full, n_phi=12, verify_n_phi=73,
                                 verify_n_phidot=1)


@pytest.mark.parametrize("model", MODELS, ids=lambda m: type(m).__name__)
def test_f_matches_rotation_kinematics_and_lpv_form(model: KinematicRobot) -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = rng.normal(size=4) * np.array([5, 5, 4, 1])
        u = rng.normal(size=model.n_inputs)
        want = _truth_f(model, x, u)
        np.testing.assert_allclose(model.f(x, u), want, atol=1e-12)
        # exactly LPV: f = A x + B(yaw) u with A = 0
        np.testing.assert_allclose(model.A(x[3]) @ x + model.B(x[2]) @ u, want, atol=1e-12)
    # batched
    X = rng.normal(size=(7, 4))
    U = rng.normal(size=(7, model.n_inputs))
    np.testing.assert_allclose(
        model.f(X, U), np.stack([_truth_f(model, a, b) for a, b in zip(X, U, strict=True)]),
        atol=1e-12,
    )


@pytest.mark.parametrize("model", MODELS, ids=lambda m: type(m).__name__)
def test_B_affine_in_cos_sin(model: KinematicRobot) -> None:
    B0, Bc, Bs = model.B_affine()
    # B(phi) sampled at 3 headings determines the affine parts; check at random others
    for phi in np.random.default_rng(0).uniform(-7, 7, 9):
        np.testing.assert_allclose(model.B(phi), B0 + np.cos(phi) * Bc + np.sin(phi) * Bs,
                                   atol=1e-14)
        cols = np.stack([_truth_f(model, np.array([0, 0, phi, 0]), e)
                         for e in np.eye(model.n_inputs)], axis=1)
        np.testing.assert_allclose(model.B(phi), cols, atol=1e-12)


@pytest.mark.parametrize("kind", ["unicycle", "omni"])
def test_design_identities_and_conditions(kind: str) -> None:
    model = KinematicUnicycle() if kind == "unicycle" else KinematicOmni()
    d = _design(kind)
    ver = d.uio.verify()
    assert ver["M E + Py C - E A"] < 1e-9
    assert ver["E Dx"] < 1e-9
    assert ver["N - E B"] < 1e-9
    assert d.checks["max ||M E + Py(phidot) C - E A(phidot)||"] < 1e-9
    assert np.max(np.linalg.eigvals(d.M).real) < 0
    assert d.margin < 0 and d.eta < 1e-6
    # (E B(phi))^T P = F(phi) C, the FAFE equality (19), at random headings
    for phi in (0.3, 2.0, -2.5):
        np.testing.assert_allclose(d.EB(phi).T @ d.P, d.F(phi) @ d.C, atol=1e-6)
    if kind == "unicycle":  # (the report re-runs the design: once is enough)
        cond = observer_conditions(model, model.C_full, n_phi=8, verify_n_phi=19,
                                   verify_n_phidot=1)
        assert cond.uio_exists and cond.fafe_exists
        assert all(cond.holds.values())
    # without the yaw rate the scheduling variable and Assumption 1 are missing
    bad = observer_conditions(model, model.C_paper)
    assert not bad.holds["phi and phi_dot measured"]
    assert not bad.fafe_exists
    assert any("yaw_rate" in r for r in bad.reasons)


def _simulate(kind: str, fault: str, duration: float = 10.0, dt: float = 0.02):
    """Truth + observer; faults from t = 2 s on actuator 0."""
    model = KinematicUnicycle() if kind == "unicycle" else KinematicOmni()
    d = _design(kind)
    Psi = learning_rate(d, ObserverConfig(psi=3.0, psi_scaling="normalized"))
    check_step_size(d, dt, Psi)
    t = np.arange(0.0, duration, dt)
    m = model.n_inputs
    u = np.zeros((t.size, m))
    u[:, 0] = 0.5 + 0.2 * np.sin(0.7 * t)
    u[:, -1] = 0.4 * np.cos(0.5 * t)
    if m == 3:
        u[:, 1] = 0.2 * np.cos(0.9 * t)
    f = np.zeros_like(u)
    on = t >= 2.0
    if fault == "deficit":
        f[on, 0] = -0.15
    else:  # loss of effectiveness k = 0.6
        f[on, 0] = -(1 - 0.6) * u[on, 0]
    # truth first: RK4 on the kinematics with the achieved input held over each step
    X = np.zeros((t.size + 1, 4))
    for k in range(t.size):
        ua = u[k] + f[k]
        X[k, 3] = ua[-1]  # the yaw-rate copy = the achieved rate

        def rhs(s: np.ndarray, ua: np.ndarray = ua) -> np.ndarray:
            return model.f(s, ua)

        x = X[k]
        k1 = rhs(x)
        k2 = rhs(x + 0.5 * dt * k1)
        k3 = rhs(x + 0.5 * dt * k2)
        k4 = rhs(x + dt * k3)
        X[k + 1] = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        X[k + 1, 3] = ua[-1]
    z, xi = initial_state(d, X[:1])
    fh = np.zeros((t.size, m))
    for k in range(t.size):
        _, _, fh[k] = observer_outputs(d, Psi, z, xi, X[k][None, :])
        # measurement held at the step's midpoint (what the log pipeline does)
        y = 0.5 * (X[k] + X[k + 1])[None, :]
        z, xi = step_rk4(d, Psi, z, xi, y, u[k][None, :], dt)
    return t, u, f, fh


@pytest.mark.parametrize("kind", ["unicycle", "omni"])
def test_fault_estimate_converges_to_deficit(kind: str) -> None:
    t, _, f, fh = _simulate(kind, "deficit")
    late = t >= 6.0
    # converged: the estimate of the faulty channel within 1 cm/s, the others near zero
    assert np.max(np.abs(fh[late, 0] - f[late, 0])) < 0.01
    assert np.max(np.abs(fh[late, 1:])) < 0.01
    before = t < 2.0
    assert np.max(np.abs(fh[before])) < 1e-3


def test_loss_of_effectiveness_recovered() -> None:
    t, u, _, fh = _simulate("unicycle", "loe", duration=12.0)
    late = t >= 7.0
    k = effectiveness(fh[late], u[late])
    assert k[0] == pytest.approx(0.6, abs=0.03)
    assert k[1] == pytest.approx(1.0, abs=0.03)


def test_effectiveness_exact_and_errors() -> None:
    u = np.array([[1.0, 0.0], [2.0, 0.0], [-1.0, 0.0]])
    f = -(1 - np.array([0.7, 0.5])) * u
    k = effectiveness(f, u)
    assert k[0] == pytest.approx(0.7, abs=1e-12)
    assert np.isnan(k[1])  # no command on channel 1: undetermined
    with pytest.raises(DimensionError):
        effectiveness(f[:, :1], u)


def test_inputs_from_twist_and_errors() -> None:
    tw = np.array([[0.5, 0.1, 0.2]])
    np.testing.assert_array_equal(KinematicUnicycle().inputs_from_twist(tw), [[0.5, 0.2]])
    np.testing.assert_array_equal(KinematicOmni().inputs_from_twist(tw), tw)
    with pytest.raises(DimensionError):
        KinematicOmni().inputs_from_twist(np.zeros((2, 2)))
    with pytest.raises(DimensionError):
        KinematicOmni().f(np.zeros(3), np.zeros(3))
