"""Tracking control: computed torque + PID on each axis (not given by the paper).

The robot's acceleration rows (states 3..5: ``xQ'', yQ'', phi''``) are
``a = A_v(phi_dot) x + B_v(phi) u`` with ``A_v``, ``B_v`` the rows 3..5 of ``A(phi_dot)`` and
``B(phi)`` of model (11). The controller asks for

``a_cmd = a_ref + kd (v_ref - v_hat) + kp (p_ref - p_hat) + ki * integral(p_ref - p_hat)``

on the three axes ``p = [xQ, yQ, phi]`` (the heading error continuous by default, so
its integral can reject a torque fault; optionally wrapped, :func:`wrap_angle`) and
inverts the model at the *estimate* ``x_hat``:
``u = (B_v^T B_v)^{-1} B_v^T (a_cmd - A_v x_hat)`` (the exact inverse when ``B_v`` is square
and invertible, as for the Omni3; least squares otherwise). With perfect estimates the
error of every axis obeys ``e''' + kd e'' + kp e' + ki e = 0``, whose roots are the chosen
poles; ``(s + 2)^3`` by default (``kd = 6, kp = 12, ki = 8``).

Fault-tolerant mode (the paper's correction step): ``u <- u - f_hat``, which cancels an
additive actuator fault once it is estimated. An optional saturation clips each torque.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from coopdiag.errors import ArgumentError, DimensionError

__all__ = ["PIDGains", "computed_torque", "heading_error", "pid_gains", "tracking_error",
           "wrap_angle"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PIDGains:
    """Gains of ``e''' + kd e'' + kp e' + ki e = 0``.

    Parameters
    ----------
    kp, ki, kd : float
    poles : tuple of float
        The closed-loop poles they place.
    """

    kp: float
    ki: float
    kd: float
    poles: tuple[float, ...]


def pid_gains(poles: Sequence[float]) -> PIDGains:
    """PID gains placing the three error poles.

    ``(s - p1)(s - p2)(s - p3) = s^3 + kd s^2 + kp s + ki``.

    Parameters
    ----------
    poles : sequence of 3 floats
        Real, negative poles (rad/s).

    Returns
    -------
    PIDGains

    Raises
    ------
    DimensionError
        Unless exactly three finite negative poles are given.
    """
    p = [float(v) for v in poles]
    if len(p) != 3 or not all(math.isfinite(v) and v < 0 for v in p):
        raise ArgumentError(f"poles: expected three finite negative numbers, received {poles!r}")
    c = np.poly(p)  # [1, kd, kp, ki]
    return PIDGains(kp=float(c[2]), ki=float(c[3]), kd=float(c[1]), poles=tuple(p))


def wrap_angle(a: NDArray[np.float64]) -> FloatArray:
    """Wrap angles to ``[-pi, pi)``: ``(a + pi) mod 2 pi - pi``.

    Parameters
    ----------
    a : ndarray

    Returns
    -------
    ndarray
    """
    return np.asarray(np.mod(a + math.pi, 2.0 * math.pi) - math.pi, dtype=np.float64)


def heading_error(
    x_ref: FloatArray, x: FloatArray, wrap_heading: bool = False, lookahead: float = 0.0
) -> FloatArray:
    """Heading error of a team: ``phi_ref - phi`` (+ the path correction), maybe wrapped.

    Parameters
    ----------
    x_ref, x : ndarray, shape (R, 6)
        Reference and fed-back states.
    wrap_heading : bool
        Wrap to ``[-pi, pi)``.
    lookahead : float
        When > 0, add ``atan2(lateral error, lookahead)`` with the lateral error
        ``-sin(phi_ref) (x_ref - x) + cos(phi_ref) (y_ref - y)``.

    Returns
    -------
    ndarray, shape (R,)
    """
    e = x_ref[:, 2] - x[:, 2]
    if lookahead > 0:
        lat = -np.sin(x_ref[:, 2]) * (x_ref[:, 0] - x[:, 0]) + np.cos(x_ref[:, 2]) * (
            x_ref[:, 1] - x[:, 1]
        )
        e = e + np.arctan2(lat, lookahead)
    return wrap_angle(e) if wrap_heading else np.asarray(e, dtype=np.float64)


def _along(v: FloatArray, phi: FloatArray) -> FloatArray:
    """The part of the planar vectors ``v`` (R, 2) along the headings ``phi`` (R,)."""
    t = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    return np.asarray(np.sum(v * t, axis=1)[:, None] * t, dtype=np.float64)


def tracking_error(
    x_ref: FloatArray, x: FloatArray, wrap_heading: bool = False, lookahead: float = 0.0
) -> FloatArray:
    """The errors the PID regulates and integrates: position and heading.

    Parameters
    ----------
    x_ref, x : ndarray, shape (R, 6)
        Reference and fed-back states.
    wrap_heading : bool
        Wrap the heading error to ``[-pi, pi)``.
    lookahead : float
        When > 0 (path heading), the position error keeps only its component along the
        reference heading ``t = (cos phi_ref, sin phi_ref)``: a differential-drive robot
        cannot push sideways, its lateral error is corrected by steering
        (:func:`heading_error`), and a lateral error left in the position PID (and its
        integral) turns into a forward push as the path turns (docs/paper-notes.md, S20).

    Returns
    -------
    ndarray, shape (R, 3)
        ``[x_ref - x, y_ref - y, heading error]`` (the first two projected as above).
    """
    e = np.array(x_ref[:, :3] - x[:, :3], dtype=np.float64)
    e[:, 2] = heading_error(x_ref, x, wrap_heading, lookahead)
    if lookahead > 0:
        e[:, :2] = _along(e[:, :2], x_ref[:, 2])
    return e


def computed_torque(
    x_hat: FloatArray,
    x_ref: FloatArray,
    a_ref: FloatArray,
    integral: FloatArray,
    gains: PIDGains,
    A0: FloatArray,
    A1: FloatArray,
    B0: FloatArray,
    Bc: FloatArray,
    Bs: FloatArray,
    phi_index: int = 2,
    phidot_index: int = 5,
    lead: float = 0.0,
    wrap_heading: bool = False,
    lookahead: float = 0.0,
) -> FloatArray:
    """Computed-torque + PID command of a team (vectorized over robots).

    Parameters
    ----------
    x_hat : ndarray, shape (R, 6)
        State estimates.
    x_ref : ndarray, shape (R, 6)
        Reference states.
    a_ref : ndarray, shape (R, 3)
        Reference accelerations.
    integral : ndarray, shape (R, 3)
        Integral of the position/heading errors (of :func:`tracking_error`).
    gains : PIDGains
    A0, A1 : ndarray, shape (R, 6, 6)
        ``A(phi_dot) = A0 + phi_dot A1`` per robot.
    B0, Bc, Bs : ndarray, shape (R, 6, r)
        ``B(phi) = B0 + cos(phi) Bc + sin(phi) Bs`` per robot.
    phi_index, phidot_index : int
        Where phi and phi_dot sit in the state.
    lead : float
        Hold compensation (s): ``B_v`` is evaluated at ``phi + lead * phi_dot``. The engine
        uses half a step, the middle of the interval over which the torque is held, so that
        a fast-spinning robot (a large uncompensated fault) does not see its torques
        applied at a heading a whole step old.
    wrap_heading : bool
        Wrap the heading error to [-pi, pi) (default False: the heading reference is a
        continuous angle and the PID regulates it, integral action included, so a constant
        torque fault is rejected; a wrapped error's integral cannot build up while the
        robot spins).
    lookahead : float
        When > 0 (path-following heading, ``control.heading = "path"``), the heading
        reference is turned towards the path by ``atan(lateral error / lookahead)``, the
        lateral error measured across the reference heading: a differential-drive robot
        corrects a lateral error only by steering. The position PID then acts along the
        reference heading only (errors, velocity errors and the integral projected on it;
        :func:`tracking_error`).

    Returns
    -------
    ndarray, shape (R, r)
        Torques (before fault compensation and saturation).

    Raises
    ------
    DimensionError
        On inconsistent shapes.
    """
    R = x_hat.shape[0]
    if x_hat.shape != (R, 6) or x_ref.shape != (R, 6) or a_ref.shape != (R, 3):
        raise DimensionError(
            f"x_hat, x_ref (R, 6), a_ref (R, 3): received {x_hat.shape}, {x_ref.shape}, "
            f"{a_ref.shape}"
        )
    e_p = tracking_error(x_ref, x_hat, wrap_heading, lookahead)
    e_v = x_ref[:, 3:] - x_hat[:, 3:]
    integ = np.array(integral, dtype=np.float64)
    if lookahead > 0:  # the position PID acts along the reference heading only
        e_v[:, :2] = _along(e_v[:, :2], x_ref[:, 2])
        integ[:, :2] = _along(integ[:, :2], x_ref[:, 2])
    a_cmd = a_ref + gains.kd * e_v + gains.kp * e_p + gains.ki * integ
    w = x_hat[:, phidot_index]
    phi = x_hat[:, phi_index] + lead * w
    Av = A0[:, 3:6, :] + w[:, None, None] * A1[:, 3:6, :]
    Bv = (
        B0[:, 3:6, :]
        + np.cos(phi)[:, None, None] * Bc[:, 3:6, :]
        + np.sin(phi)[:, None, None] * Bs[:, 3:6, :]
    )
    rhs = a_cmd - np.einsum("rij,rj->ri", Av, x_hat)
    BtB = np.einsum("rki,rkj->rij", Bv, Bv)
    Btr = np.einsum("rki,rk->ri", Bv, rhs)
    return np.asarray(np.linalg.solve(BtB, Btr[..., None])[..., 0], dtype=np.float64)
