"""Reference trajectories: circles (the paper's, radius 4 m) and waypoint polylines.

A reference gives, at each time, the reference state
``x_ref = [x_d, y_d, phi_d, x_d', y_d', phi_d']`` and the reference acceleration
``a_ref = [x_d'', y_d'', phi_d'']`` used by the computed-torque controller.

Circle (``omega = 2 pi / period``, counter-clockwise):
``p_d = c + R [cos(omega t + phase), sin(omega t + phase)]``,
``phi_d = omega t + heading_offset`` (the heading turns with the lap, as in the paper's
check, so the robot always faces the same way relative to the centre).

Waypoints: the polyline through the points (closed when ``loop``) followed at constant
speed with constant heading; the velocity is piecewise constant (acceleration zero between
corners; the corners are velocity steps the PID absorbs). Without ``loop`` the reference
stops at the last point.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag.errors import DimensionError
from coopdiag.simulation.scenario_robots import CircleReference, WaypointReference

__all__ = ["circle_reference", "path_heading", "reference_arrays", "waypoint_reference"]

FloatArray = NDArray[np.float64]


def _times(t: ArrayLike) -> FloatArray:
    ta = np.asarray(t, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(ta)):
        raise DimensionError("t: expected finite times")
    return ta


def circle_reference(ref: CircleReference, t: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Reference state and acceleration of a circle at the times ``t``.

    Parameters
    ----------
    ref : CircleReference
    t : array_like, shape (T,)
        Times (s).

    Returns
    -------
    x_ref : ndarray, shape (T, 6)
    a_ref : ndarray, shape (T, 3)
    """
    ta = _times(t)
    w = 2.0 * math.pi / ref.period
    th = w * ta + ref.phase
    c, s = np.cos(th), np.sin(th)
    R = ref.radius
    x = np.empty((ta.size, 6))
    x[:, 0] = ref.center[0] + R * c
    x[:, 1] = ref.center[1] + R * s
    x[:, 2] = w * ta + ref.heading_offset
    x[:, 3] = -R * w * s
    x[:, 4] = R * w * c
    x[:, 5] = w
    a = np.empty((ta.size, 3))
    a[:, 0] = -R * w * w * c
    a[:, 1] = -R * w * w * s
    a[:, 2] = 0.0
    return x, a


def waypoint_reference(ref: WaypointReference, t: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Reference state and acceleration of a waypoint polyline at the times ``t``.

    Parameters
    ----------
    ref : WaypointReference
    t : array_like, shape (T,)
        Times (s).

    Returns
    -------
    x_ref : ndarray, shape (T, 6)
    a_ref : ndarray, shape (T, 3)
        The acceleration is zero (velocity steps at the corners).
    """
    ta = _times(t)
    pts = np.asarray(ref.points, dtype=np.float64)
    if ref.loop and not np.array_equal(pts[0], pts[-1]):
        pts = np.vstack([pts, pts[:1]])
    seg = np.diff(pts, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    cum = np.concatenate(([0.0], np.cumsum(lengths)))
    total = float(cum[-1])
    s = ref.speed * np.maximum(ta, 0.0)
    moving = np.ones(ta.size, dtype=bool)
    if ref.loop:
        s = np.mod(s, total)
    else:
        moving = s < total
        s = np.minimum(s, total)
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(lengths) - 1)
    frac = (s - cum[k]) / lengths[k]
    unit = seg / lengths[:, None]
    x = np.zeros((ta.size, 6))
    x[:, :2] = pts[k] + frac[:, None] * seg[k]
    x[:, 2] = ref.heading
    x[:, 3:5] = np.where(moving[:, None], ref.speed * unit[k], 0.0)
    x[:, 5] = 0.0
    return x, np.zeros((ta.size, 3))


def path_heading(x_ref: FloatArray, t: FloatArray) -> FloatArray:
    """Replace a reference's heading by the direction of its velocity (continuous angle).

    Where the reference stands still the last direction is kept. ``phi_dot`` is the
    derivative of the unwrapped direction (finite differences; zero at the steps of a
    polyline's corners, which the controller takes as heading steps).

    Parameters
    ----------
    x_ref : ndarray, shape (T, 6)
    t : ndarray, shape (T,)

    Returns
    -------
    ndarray, shape (T, 6)
        A copy with columns 2 and 5 replaced.
    """
    out = x_ref.copy()
    vx, vy = x_ref[:, 3], x_ref[:, 4]
    moving = np.hypot(vx, vy) > 1e-12
    ang = np.arctan2(vy, vx)
    if not np.any(moving):
        return out
    idx = np.where(moving, np.arange(t.size), 0)
    idx = np.maximum.accumulate(idx)
    first = int(np.flatnonzero(moving)[0])
    idx[:first] = first
    phi = np.unwrap(ang[idx])
    out[:, 2] = phi
    if t.size > 1:
        rate = np.gradient(phi, t)
        jump = np.abs(np.diff(phi, prepend=phi[0])) > 0.1  # corners
        jump |= np.roll(jump, -1)
        out[:, 5] = np.where(jump, 0.0, rate)
    else:
        out[:, 5] = 0.0
    return out


def reference_arrays(
    refs: list[CircleReference | WaypointReference],
    t: ArrayLike,
    *,
    heading: str = "reference",
) -> tuple[FloatArray, FloatArray]:
    """Reference states and accelerations of a team, stacked over robots.

    Parameters
    ----------
    refs : list of CircleReference or WaypointReference
        One per robot.
    t : array_like, shape (T,)
        Times (s).
    heading : {"reference", "path"}
        Keep each reference's own heading, or face along the path (:func:`path_heading`,
        for differential-drive robots).

    Returns
    -------
    x_ref : ndarray, shape (T, R, 6)
    a_ref : ndarray, shape (T, R, 3)
    """
    ta = _times(t)
    xs = np.empty((ta.size, len(refs), 6))
    acc = np.empty((ta.size, len(refs), 3))
    for i, ref in enumerate(refs):  # set-up only, once per run
        if isinstance(ref, CircleReference):
            xs[:, i], acc[:, i] = circle_reference(ref, ta)
        else:
            xs[:, i], acc[:, i] = waypoint_reference(ref, ta)
        if heading == "path":
            xs[:, i] = path_heading(xs[:, i], ta)
            acc[:, i, 2] = 0.0
    return xs, acc
