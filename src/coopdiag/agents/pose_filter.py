"""The agent's own pose filter: an EKF on ``(x, y, yaw)`` with a covariance-intersection
update for ranges to neighbours.

Pure functions on ``(x, P)`` (no state of their own), so that the agent, its tests and the
benchmark use exactly the same equations.

* :func:`propagate`: odometry dead reckoning, body twist held over the step, white velocity
  noise of density ``qv`` (m/s/√Hz) and yaw-rate noise ``qw`` (rad/s/√Hz), the noise model
  of :class:`coopdiag.fusion.FusionOptions`.
* :func:`range_update`: an ordinary EKF update with a range to a fixed beacon (independent
  noise), Huber-weighted and χ²-gated like the centralized filter (``docs/logs.md``).
* :func:`ci_range_update`: a range to a neighbour whose position is only known through its
  own shared estimate. That estimate is correlated with ours in an unknown way (the two
  robots have used each other's estimates before), so the ordinary update would count
  the common information twice and become overconfident. We fuse with covariance
  intersection (CI; Julier & Uhlmann, "A non-divergent estimation algorithm in the
  presence of unknown correlations", Proc. American Control Conference, 1997), in its
  form for a partial (here scalar) observation of the state, as Carrillo-Arce et al. use
  it for cooperative localization ("Decentralized multi-robot cooperative localization
  using covariance intersection", IROS 2013)::

      P_new^-1 = w P^-1 + (1 - w) H^T s^-1 H,   s = R + u^T P_j u
      x_new    = x + (1 - w) P_new H^T s^-1 nu

  ``u`` the unit vector from the neighbour to us, ``P_j`` the neighbour's position
  covariance, ``w`` in ``[w_min, 1]`` minimizing ``trace(P_new[:2, :2])`` (closed form,
  :func:`ci_weight`). The result is consistent whatever the cross-covariance between our
  estimate and the neighbour's: ``P_new`` bounds the true error covariance (tested).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = ["ci_range_update", "ci_weight", "propagate", "range_update"]

FloatArray = NDArray[np.float64]


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def propagate(
    x: FloatArray, P: FloatArray, twist: FloatArray | None, dt: float, qv: float, qw: float,
    q_still: float,
) -> tuple[FloatArray, FloatArray]:
    """Dead-reckon ``(x, P)`` over ``dt`` with the body twist held.

    Parameters
    ----------
    x : (3,) float
        ``x, y, yaw``.
    P : (3, 3) float
    twist : (3,) float or None
        Body-frame ``vx, vy, wz``; ``None``: no motion input (position random walk
        ``q_still``, m/√s, yaw unchanged).
    dt : float
        Step (s), >= 0.
    qv, qw : float
        Noise densities of the velocity (m/s/√Hz) and yaw rate (rad/s/√Hz).
    q_still : float
        Position random walk (m/√s) without motion input.

    Returns
    -------
    x_new : (3,) float
        Heading wrapped to ``[-pi, pi)``.
    P_new : (3, 3) float
    """
    if dt <= 0.0:
        return x, P
    if twist is None:
        Q = np.diag([q_still**2 * dt, q_still**2 * dt, 0.0])
        return x.copy(), P + Q
    vx, vy, wz = float(twist[0]), float(twist[1]), float(twist[2])
    th = float(x[2]) + 0.5 * wz * dt  # midpoint heading
    c, s = math.cos(th), math.sin(th)
    dx, dy = (c * vx - s * vy) * dt, (s * vx + c * vy) * dt
    xn = np.array([x[0] + dx, x[1] + dy, _wrap(float(x[2]) + wz * dt)])
    # P_new = F P F^T + Q with F = I + [[0, 0, -dy], [0, 0, dx], [0, 0, 0]], written out
    # (a 3x3 product in numpy costs more than the arithmetic); the velocity noise is
    # isotropic in the body frame, so rotating it leaves qv^2 dt I
    a, b = -dy, dx
    p00, p01, p02 = float(P[0, 0]), float(P[0, 1]), float(P[0, 2])
    p11, p12, p22 = float(P[1, 1]), float(P[1, 2]), float(P[2, 2])
    r00, r01, r02 = p00 + a * p02, p01 + a * p12, p02 + a * p22
    r11, r12 = p11 + b * p12, p12 + b * p22
    qv2 = qv * qv * dt
    n01 = r01 + b * r02
    Pn = np.array([[r00 + a * r02 + qv2, n01, r02],
                   [n01, r11 + b * r12 + qv2, r12],
                   [r02, r12, p22 + qw * qw * dt]])
    return xn, Pn


def range_update(
    x: FloatArray, P: FloatArray, anchor: FloatArray, z: float, R: float, gate: float,
    huber_k: float | None,
) -> tuple[FloatArray, FloatArray, float, bool]:
    """EKF update with a range ``z`` (variance ``R``) to a fixed point ``anchor`` (2,).

    Parameters
    ----------
    x, P : the estimate
    anchor : (2,) float
    z, R : float
        Measured range (m) and its variance (m²).
    gate : float
        Reject when the NIS ``nu^2 / S`` exceeds this (a χ²(1) quantile).
    huber_k : float or None
        Huber threshold on ``nu / sqrt(S)`` (``R / w`` with ``w = min(1, k / |e|)``),
        ``None`` for none.

    Returns
    -------
    x_new, P_new
        Unchanged when rejected.
    nis : float
        ``nu^2 / S`` before the update.
    accepted : bool
    """
    d = x[:2] - anchor
    h = math.hypot(float(d[0]), float(d[1]))
    if h < 1e-9:
        return x, P, math.inf, False
    H = np.array([d[0] / h, d[1] / h, 0.0])
    PH = P @ H
    c = float(H @ PH)
    nu = z - h
    S = c + R
    nis = nu * nu / S
    if nis > gate:
        return x, P, nis, False
    if huber_k is not None:
        e = abs(nu) / math.sqrt(S)
        if e > huber_k:
            R = R * e / huber_k
            S = c + R
    # the Kalman update with gain K = P H^T / S: (I - K H) P (I - K H)^T + K R K^T
    # = P - P H^T H P / S exactly (S = H P H^T + R, with the weighted R)
    xn = x + PH * (nu / S)
    xn[2] = _wrap(float(xn[2]))
    Pn = P - np.outer(PH, PH) / S
    return xn, Pn, nis, True


def ci_weight(trace_p: float, q: float, c: float, s: float, w_min: float) -> float:
    """The CI weight ``w`` in ``[w_min, 1]`` minimizing ``trace(P_new[:2, :2])``.

    With ``P_new = (P - (1 - w) / (w s + (1 - w) c) * P H^T H P) / w`` (Sherman-Morrison),
    ``trace_p = trace(P[:2, :2])``, ``q = ||(P H^T)[:2]||^2``, ``c = H P H^T``, the
    stationary points solve ``(T D^2 + q D) w^2 + 2 D (T c - q) w + c (T c - q) = 0``,
    ``D = s - c``, ``T = trace_p``; the minimum over the interval is at one of them or at
    an end.

    Returns
    -------
    float
    """
    def f(w: float) -> float:
        return (trace_p - q * (1.0 - w) / (w * s + (1.0 - w) * c)) / w

    cands = [w_min, 1.0]
    D = s - c
    a, b, k = trace_p * D * D + q * D, 2.0 * D * (trace_p * c - q), c * (trace_p * c - q)
    if abs(a) > 1e-300:
        disc = b * b - 4.0 * a * k
        if disc >= 0.0:
            r = math.sqrt(disc)
            cands += [(-b + r) / (2.0 * a), (-b - r) / (2.0 * a)]
    elif abs(b) > 1e-300:
        cands.append(-k / b)
    best, fbest = 1.0, f(1.0)
    for w in cands:
        if w_min <= w <= 1.0:
            fw = f(w)
            if fw < fbest:
                best, fbest = w, fw
    return best


def ci_range_update(
    x: FloatArray, P: FloatArray, other: FloatArray, P_other: FloatArray, z: float, R: float,
    gate: float, w_min: float,
) -> tuple[FloatArray, FloatArray, float, bool, float]:
    """Covariance-intersection update with a range to a neighbour (module docstring).

    Parameters
    ----------
    x, P : our estimate
    other : (2,) float
        The neighbour's position (its shared estimate, extrapolated to the range's time).
    P_other : (2, 2) float
        Its covariance.
    z, R : float
        Measured range (m), its variance (m²).
    gate : float
        Reject when ``nu^2 / (H P H^T + s)`` exceeds it.
    w_min : float
        Smallest weight of our own estimate.

    Returns
    -------
    x_new, P_new, nis, accepted, omega
    """
    # scalar arithmetic on Python floats (3x3 numpy products cost more than the sums)
    x0, x1, x2 = x.tolist()
    o0, o1 = float(other[0]), float(other[1])
    d0, d1 = x0 - o0, x1 - o1
    h = math.hypot(d0, d1)
    if h < 1e-9:
        return x, P, math.inf, False, 1.0
    u0, u1 = d0 / h, d1 / h
    (p00, p01, p02), (p10, p11, p12), (p20, p21, p22) = P.tolist()
    ph0, ph1, ph2 = p00 * u0 + p01 * u1, p10 * u0 + p11 * u1, p20 * u0 + p21 * u1
    c = u0 * ph0 + u1 * ph1
    (q00, q01), (q10, q11) = np.asarray(P_other, dtype=np.float64).tolist()
    s = R + (u0 * (q00 * u0 + q01 * u1) + u1 * (q10 * u0 + q11 * u1))
    nu = z - h
    nis = nu * nu / (c + s)
    if nis > gate:
        return x, P, nis, False, 1.0
    w = ci_weight(p00 + p11, ph0 * ph0 + ph1 * ph1, c, s, w_min)
    g = (1.0 - w) / (w * s + (1.0 - w) * c)
    Pn = np.array([[(p00 - g * ph0 * ph0) / w, (p01 - g * ph0 * ph1) / w,
                    (p02 - g * ph0 * ph2) / w],
                   [(p10 - g * ph1 * ph0) / w, (p11 - g * ph1 * ph1) / w,
                    (p12 - g * ph1 * ph2) / w],
                   [(p20 - g * ph2 * ph0) / w, (p21 - g * ph2 * ph1) / w,
                    (p22 - g * ph2 * ph2) / w]])
    # P_new H^T = P H^T (1 - g c) / w
    k = (1.0 - g * c) / w * (1.0 - w) * nu / s
    xn = np.array([x0 + ph0 * k, x1 + ph1 * k, _wrap(x2 + ph2 * k)])
    return xn, Pn, nis, True, w
