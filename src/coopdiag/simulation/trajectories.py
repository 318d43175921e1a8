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
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag.errors import DimensionError
from coopdiag.simulation.scenario_robots import CircleReference, WaypointReference

__all__ = ["TeamReferences", "circle_reference", "path_heading", "reference_arrays",
           "waypoint_reference"]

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


@dataclass(frozen=True)
class TeamReferences:
    """A team's reference paths, gathered once per run, evaluated block after block.

    The circles are held as arrays over their robots and evaluated for all of them at
    once (the same floating-point operations, in the same order, as
    :func:`circle_reference` per robot: the same numbers bit for bit; ``numpy``'s
    ``sin``/``cos`` are element-wise); the polylines, and the path heading, robot by
    robot.

    Attributes
    ----------
    refs : tuple of CircleReference or WaypointReference
        One per robot.
    heading : {"reference", "path"}
        See :func:`reference_arrays`.
    circles : ndarray of intp, shape (c,)
        The robots following a circle.
    omega, phase, radius, heading_offset : ndarray, shape (c,)
        Their ``2 pi / period`` and parameters; ``center`` has shape ``(c, 2)``.
    """

    refs: tuple[CircleReference | WaypointReference, ...]
    heading: str
    circles: NDArray[np.intp]
    omega: FloatArray
    phase: FloatArray
    radius: FloatArray
    heading_offset: FloatArray
    center: FloatArray

    @classmethod
    def of(
        cls, refs: Sequence[CircleReference | WaypointReference], heading: str = "reference"
    ) -> TeamReferences:
        """Gather ``refs`` (one per robot; set-up, once per run)."""
        circ = [i for i, ref in enumerate(refs) if isinstance(ref, CircleReference)]
        cr = [ref for ref in refs if isinstance(ref, CircleReference)]
        return cls(
            refs=tuple(refs), heading=heading, circles=np.asarray(circ, dtype=np.intp),
            omega=np.array([2.0 * math.pi / c.period for c in cr], dtype=np.float64),
            phase=np.array([c.phase for c in cr], dtype=np.float64),
            radius=np.array([c.radius for c in cr], dtype=np.float64),
            heading_offset=np.array([c.heading_offset for c in cr], dtype=np.float64),
            center=np.array([c.center for c in cr], dtype=np.float64).reshape(-1, 2))

    def at(self, t: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Reference states ``(T, R, 6)`` and accelerations ``(T, R, 3)`` at the times ``t``."""
        ta = _times(t)
        R = len(self.refs)
        xs = np.empty((ta.size, R, 6))
        acc = np.empty((ta.size, R, 3))
        c_idx = self.circles
        if c_idx.size:
            cols: slice | NDArray[np.intp] = slice(None) if c_idx.size == R else c_idx
            w, rad = self.omega, self.radius
            wt = ta[:, None] * w  # (T, c): w * t, as circle_reference
            th = wt + self.phase
            c, s = np.cos(th), np.sin(th)
            xs[:, cols, 0] = self.center[:, 0] + rad * c
            xs[:, cols, 1] = self.center[:, 1] + rad * s
            xs[:, cols, 2] = wt + self.heading_offset
            neg = -rad * w  # the scalars -R w, R w, -R w w of circle_reference
            xs[:, cols, 3] = neg * s
            xs[:, cols, 4] = (rad * w) * c
            xs[:, cols, 5] = w
            neg2 = neg * w
            acc[:, cols, 0] = neg2 * c
            acc[:, cols, 1] = neg2 * s
            acc[:, cols, 2] = 0.0
        for i, ref in enumerate(self.refs):  # polylines only (set-up-sized teams)
            if not isinstance(ref, CircleReference):
                xs[:, i], acc[:, i] = waypoint_reference(ref, ta)
        if self.heading == "path":
            for i in range(R):
                xs[:, i] = path_heading(xs[:, i], ta)
            acc[:, :, 2] = 0.0
        return xs, acc


def reference_arrays(
    refs: Sequence[CircleReference | WaypointReference],
    t: ArrayLike,
    *,
    heading: str = "reference",
) -> tuple[FloatArray, FloatArray]:
    """Reference states and accelerations of a team, stacked over robots.

    Parameters
    ----------
    refs : sequence of CircleReference or WaypointReference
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
        The same numbers as :func:`circle_reference` / :func:`waypoint_reference` robot by
        robot (:class:`TeamReferences`; build one to evaluate a team's paths repeatedly).
    """
    return TeamReferences.of(refs, heading).at(t)
