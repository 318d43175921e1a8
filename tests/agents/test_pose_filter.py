"""The agent's pose filter: dead reckoning, beacon update, covariance intersection."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coopdiag.agents import pose_filter as pf


def test_propagate_straight_and_arc_match_hand_values() -> None:
    x, P = np.array([1.0, 2.0, 0.0]), np.zeros((3, 3))
    x1, P1 = pf.propagate(x, P, np.array([0.5, 0.0, 0.0]), 2.0, 0.1, 0.0, 1.0)
    np.testing.assert_allclose(x1, [2.0, 2.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(np.diag(P1), [0.02, 0.02, 0.0], atol=1e-15)  # qv^2 dt
    # an arc of radius v / w in many small steps: the exact circle
    v, w, h = 0.5, 0.25, 0.01
    for _ in range(400):
        x, P = pf.propagate(x, P, np.array([v, 0.0, w]), h, 0.0, 0.0, 1.0)
    th = w * 4.0
    np.testing.assert_allclose(x[:2], [1.0 + v / w * math.sin(th), 2.0 + v / w *
                                       (1 - math.cos(th))], atol=1e-6)
    assert x[2] == pytest.approx(th)


def test_range_update_is_the_kalman_update_and_gates() -> None:
    x, P = np.array([3.0, 4.0, 0.1]), np.diag([0.04, 0.09, 0.01])
    b = np.zeros(2)
    x1, P1, nis, ok = pf.range_update(x, P, b, 5.1, 0.01, 100.0, None)
    H = np.array([0.6, 0.8, 0.0])
    S = H @ P @ H + 0.01
    K = P @ H / S
    assert ok and nis == pytest.approx(0.01 / S)
    np.testing.assert_allclose(x1, x + K * 0.1, atol=1e-14)
    np.testing.assert_allclose(P1, P - np.outer(K, K) * S, atol=1e-14)
    x2, P2, nis2, ok2 = pf.range_update(x, P, b, 9.0, 0.01, 10.0, None)
    assert not ok2 and nis2 > 10.0 and x2 is x and P2 is P


def _spd(rng: np.random.Generator, n: int) -> np.ndarray:
    A = rng.standard_normal((n, n))
    return A @ A.T + 0.05 * np.eye(n)


@pytest.mark.parametrize("seed", range(6))
def test_ci_weight_is_the_trace_minimum(seed: int) -> None:
    rng = np.random.default_rng(seed)
    P = _spd(rng, 3)
    H = np.r_[rng.standard_normal(2), 0.0]
    H /= np.linalg.norm(H)
    s = float(rng.uniform(0.01, 2.0))
    PH = P @ H
    c = float(H @ PH)
    T, q = float(P[0, 0] + P[1, 1]), float(PH[0] ** 2 + PH[1] ** 2)
    w = pf.ci_weight(T, q, c, s, 1e-3)
    grid = np.linspace(1e-3, 1.0, 4001)

    def trace(w: np.ndarray) -> np.ndarray:  # the CI covariance by its definition
        info = w[:, None, None] * np.linalg.inv(P) + (1 - w)[:, None, None] * np.outer(H, H) / s
        Pn = np.linalg.inv(info)
        return Pn[:, 0, 0] + Pn[:, 1, 1]

    assert trace(np.array([w]))[0] <= trace(grid).min() + 1e-9


@pytest.mark.parametrize("seed", range(8))
def test_ci_update_bounds_the_true_error_for_any_correlation(seed: int) -> None:
    """CI's guarantee: whatever the cross-covariance between our error and the
    neighbour's, the error covariance of the update stays below P_new."""
    rng = np.random.default_rng(100 + seed)
    P, Pj = _spd(rng, 3) * 0.1, _spd(rng, 2) * 0.1
    x = np.array([2.0, 1.0, 0.3])
    other = np.array([-1.0, 3.0])
    R = 0.01
    z = float(np.hypot(*(x[:2] - other)))
    _, Pn, _, ok, w = pf.ci_range_update(x, P, other, Pj, z, R, 1e9, 1e-3)
    assert ok
    d = (x[:2] - other) / z
    H = np.r_[d, 0.0]
    s = R + d @ Pj @ d
    K = (1 - w) * Pn @ H / s
    # linearized: nu = -H e + (u . e_j) + noise; e_new = (I - K H) e + K (u.e_j + n)
    for _ in range(20):
        # random joint covariance of (e, e_j) with the given marginals
        L1, L2 = np.linalg.cholesky(P), np.linalg.cholesky(Pj)
        C = rng.standard_normal((3, 2))
        C /= max(1.0, np.linalg.norm(C, 2)) * 1.0001
        X = L1 @ C @ L2.T  # cross-covariance, joint PSD since ||C|| <= 1
        A = np.eye(3) - np.outer(K, H)
        Bj = np.outer(K, d)
        cov = A @ P @ A.T + Bj @ Pj @ Bj.T + A @ X @ Bj.T + Bj @ X.T @ A.T + R * np.outer(K, K)
        assert np.linalg.eigvalsh(Pn - cov).min() > -1e-12


@pytest.mark.parametrize("seed", range(4))
def test_propagate_covariance_is_the_linearized_product(seed: int) -> None:
    rng = np.random.default_rng(seed)
    P = _spd(rng, 3)
    x = np.array([0.3, -1.0, rng.uniform(-3, 3)])
    tw, h, qv, qw = rng.standard_normal(3), 0.05, 0.2, 0.1
    _, Pn = pf.propagate(x, P, tw, h, qv, qw, 1.0)
    th = x[2] + 0.5 * tw[2] * h
    c, s = math.cos(th), math.sin(th)
    F = np.eye(3)
    F[0, 2] = -(s * tw[0] + c * tw[1]) * h
    F[1, 2] = (c * tw[0] - s * tw[1]) * h
    Rm = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    Q = Rm @ np.diag([qv**2, qv**2, qw**2]) @ Rm.T * h
    np.testing.assert_allclose(Pn, F @ P @ F.T + Q, atol=1e-13)
    np.testing.assert_allclose(Pn, Pn.T, atol=0)


@pytest.mark.parametrize("seed", range(6))
def test_ci_update_is_the_information_form(seed: int) -> None:
    """The scalar-arithmetic update equals CI's definition, P_new^-1 = w P^-1 + (1 - w)
    H^T s^-1 H and x_new = x + (1 - w) P_new H^T s^-1 nu, at the weight it returns."""
    rng = np.random.default_rng(300 + seed)
    P, Pj = _spd(rng, 3) * 0.1, _spd(rng, 2) * 0.1
    x = np.array([rng.normal(), rng.normal(), rng.uniform(-3, 3)])
    other = rng.normal(size=2) * 4
    R = 0.01
    z = float(np.hypot(*(x[:2] - other))) + rng.normal() * 0.05
    xn, Pn, nis, ok, w = pf.ci_range_update(x, P, other, Pj, z, R, 1e9, 1e-3)
    assert ok
    u = (x[:2] - other) / np.hypot(*(x[:2] - other))
    H = np.r_[u, 0.0]
    s = R + u @ Pj @ u
    nu = z - np.hypot(*(x[:2] - other))
    P_ref = np.linalg.inv(w * np.linalg.inv(P) + (1 - w) * np.outer(H, H) / s)
    x_ref = x + (1 - w) * P_ref @ H * nu / s
    x_ref[2] = (x_ref[2] + math.pi) % (2 * math.pi) - math.pi
    np.testing.assert_allclose(Pn, P_ref, rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(xn, x_ref, rtol=1e-9, atol=1e-12)
    assert nis == pytest.approx(nu**2 / (H @ P @ H + s), rel=1e-12)
