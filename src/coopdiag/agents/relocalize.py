"""Recovering an agent whose own position estimate cannot be trusted any more.

Two situations make an agent's filter confidently wrong (docs/live.md, "Restart and lost
lock"):

* **Restart from an old snapshot.** The snapshot holds the pose at ``t_s``; the first
  message after the restart is at ``t > t_s``. Over the gap ``g = t - t_s`` the robot
  moved by at most ``v_max g`` per axis (``v_max`` a bound on its speed,
  :attr:`coopdiag.agents.AgentOptions.max_speed`) and turned by at most ``w_max g``.
  Whatever the correlation between the old error ``e`` and the displacement ``d``,
  Minkowski's inequality gives ``sqrt(E (e + d)_i^2) <= sigma + v_max g`` per axis
  (``sigma`` the old position standard deviation, the square root of the largest
  eigenvalue), so :func:`inflate_for_gap` sets the position covariance to
  ``P_pos + (2 sigma r + r^2) I``, ``r = v_max g``, a bound on the error's second moment;
  the heading variance becomes ``min(P_yaw + (w_max g)^2 + ..., pi^2 / 3)`` (``pi^2 / 3``:
  a heading uniform on the circle).
* **Lost lock.** Once the filter is far off, the χ² gate rejects the correct ranges and
  nothing pulls it back. :attr:`coopdiag.agents.AgentOptions.lost_after` consecutive
  rejected beacon ranges declare it lost: the measured range ``z`` to beacon ``b`` puts
  the robot on a circle of radius ``z`` about ``b``, so its error from the estimate
  ``x`` is at most ``|x - b| + z + 3 sqrt(R)``; :func:`inflate_lost` makes that the
  position standard deviation.

In both cases the agent is *relocalizing*: it dead-reckons, buffers its beacon ranges and
its motion input and, once it has ``[fusion] init_window`` s of them, solves the same
batch problem as the centralized filter's initialization
(:func:`coopdiag.fusion.init.initialize_robot`: pose from the ranges and the
dead-reckoned displacement, 36 heading hypotheses, robust weights) over the buffer, ending
at the current range, and restarts its filter from that pose and covariance. Meanwhile
its estimate is untrusted and its diagnosis is suspended ("not diagnosed"): a pose being
reset must not raise fault alarms.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coopdiag.fusion.init import InitResult, MotionInput, initialize_robot
from coopdiag.fusion.options import FusionOptions

__all__ = ["Relocalizer", "inflate_for_gap", "inflate_lost"]

FloatArray = NDArray[np.float64]
_YAW_UNIFORM = math.pi**2 / 3.0


def _sigma(P: FloatArray) -> float:
    a, b, c = float(P[0, 0]), float(P[0, 1]), float(P[1, 1])
    return math.sqrt(max(0.5 * (a + c) + math.hypot(0.5 * (a - c), b), 0.0))


def inflate_for_gap(P: FloatArray, gap: float, max_speed: float,
                    max_yaw_rate: float) -> FloatArray:
    """The covariance after ``gap`` s with no information (module docstring)."""
    Pn = np.array(P, dtype=np.float64, copy=True)
    s = _sigma(Pn)
    r = max_speed * max(gap, 0.0)
    Pn[0, 0] += 2.0 * s * r + r * r
    Pn[1, 1] += 2.0 * s * r + r * r
    sy = math.sqrt(max(float(Pn[2, 2]), 0.0))
    ry = max_yaw_rate * max(gap, 0.0)
    Pn[2, 2] = min(float(Pn[2, 2]) + 2.0 * sy * ry + ry * ry, _YAW_UNIFORM)
    return Pn


def inflate_lost(P: FloatArray, x: FloatArray, anchor: FloatArray, z: float,
                 R: float) -> FloatArray:
    """The covariance of a filter declared lost at a range ``z`` (variance ``R``) to the
    beacon ``anchor`` (module docstring): position sigma at least ``|x - b| + z + 3 sqrt(R)``
    per axis, correlations with the heading dropped."""
    r = math.hypot(float(x[0] - anchor[0]), float(x[1] - anchor[1])) + abs(z) + 3.0 * math.sqrt(R)
    Pn = np.array(P, dtype=np.float64, copy=True)
    var = max(_sigma(Pn) ** 2, r * r)
    Pn[:2, :] = 0.0
    Pn[:, :2] = 0.0
    Pn[0, 0] = Pn[1, 1] = var
    Pn[2, 2] = _YAW_UNIFORM
    return Pn


class Relocalizer:
    """The buffers and the solve of an agent's relocalization (module docstring).

    Parameters
    ----------
    fusion : FusionOptions
        ``init_window``, ``init_max_window``, ``init_min_travel``, ``input_timeout``,
        ``sigma`` of the team file.
    retry_s : float
        Time between two solve attempts (s).
    """

    def __init__(self, fusion: FusionOptions, retry_s: float = 0.5) -> None:
        self.fusion = fusion
        self.retry_s = float(retry_s)
        self.clear()
        self.active = False

    def clear(self) -> None:
        """Forget the buffers and leave relocalization."""
        self.active = False
        self.since = math.nan
        self.reason = ""
        self.t_attempt = -math.inf
        self.ranges: list[list[float]] = []  # t, bx, by, d
        self.twists: list[list[float]] = []  # t, vx, vy, wz
        self.gyros: list[list[float]] = []  # t, gz

    def start(self, t: float, reason: str, twist: FloatArray | None) -> None:
        """Enter relocalization at ``t`` (the current twist, if any, starts the buffer)."""
        self.clear()
        self.active, self.since, self.reason = True, float(t), reason
        if twist is not None:
            self.twists.append([float(t), *[float(v) for v in twist]])

    def add_twist(self, t: float, v: FloatArray) -> None:
        if self.active:
            self.twists.append([float(t), float(v[0]), float(v[1]), float(v[2])])

    def add_gyro(self, t: float, g: float) -> None:
        if self.active:
            self.gyros.append([float(t), float(g)])

    def add_range(self, t: float, anchor: FloatArray, d: float) -> None:
        if self.active:
            self.ranges.append([float(t), float(anchor[0]), float(anchor[1]), float(d)])

    def solve(self, t: float, qv: float, qw: float) -> InitResult | None:
        """The pose at ``t`` (the latest buffered range's time) from the buffer, or None
        (too early, too few beacons, heading not yet observable)."""
        fo = self.fusion
        if not self.active or t - self.since < fo.init_window or \
                t - self.t_attempt < self.retry_s:
            return None
        self.t_attempt = t
        t0 = max(self.since, t - fo.init_max_window)
        self._trim(t0)
        rg = np.asarray(self.ranges, dtype=np.float64).reshape(-1, 4)
        tw = np.asarray(self.twists, dtype=np.float64).reshape(-1, 4)
        gy = np.asarray(self.gyros, dtype=np.float64).reshape(-1, 2)
        motion = None if tw.shape[0] == 0 else MotionInput(
            tw[:, 0], tw[:, 1:], gy[:, 0] if gy.shape[0] else None,
            gy[:, 1] if gy.shape[0] else None)
        span = t - t0 + 1e-6
        opt = dataclasses.replace(fo, init_window=span, init_max_window=span)
        res = initialize_robot(rg[:, 0], rg[:, 1:3], rg[:, 3], np.full(rg.shape[0], -1.0), 0,
                               motion, t0, opt, qv, qw)
        if res is None or abs(res.t_init - t) > 1e-9:
            return None
        if not res.heading_known and t - self.since < fo.init_max_window:
            return None
        if not (np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.P))):
            return None
        return res

    def _trim(self, t0: float) -> None:
        # keep one twist/gyro before t0 (the input held at t0)
        for buf in (self.twists, self.gyros):
            i = 0
            while i + 1 < len(buf) and buf[i + 1][0] <= t0:
                i += 1
            del buf[:i]
        self.ranges = [r for r in self.ranges if r[0] >= t0]
        self.since = max(self.since, t0) if self.ranges else self.since

    # -- snapshot ------------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        """JSON-serializable state."""
        def num(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None
        return {"active": self.active, "since": num(self.since), "reason": self.reason,
                "t_attempt": num(self.t_attempt), "ranges": self.ranges,
                "twists": self.twists, "gyros": self.gyros}

    def load(self, s: dict[str, Any]) -> None:
        """Restore a :meth:`state`."""
        self.active = bool(s["active"])
        self.since = math.nan if s["since"] is None else float(s["since"])
        self.reason = str(s["reason"])
        self.t_attempt = -math.inf if s["t_attempt"] is None else float(s["t_attempt"])
        self.ranges = [[float(v) for v in r] for r in s["ranges"]]
        self.twists = [[float(v) for v in r] for r in s["twists"]]
        self.gyros = [[float(v) for v in r] for r in s["gyros"]]
