"""What an online agent takes and gives: options, shared estimates, statuses, outputs.

Frozen dataclasses, no behaviour beyond checking their own values; the transport layer
(``coopdiag.live``) turns :class:`SharedEstimate` and :class:`AgentStatus` into ROS 2
messages. See ``docs/live.md``, section "The agent".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from coopdiag.errors import ArgumentError, DimensionError

__all__ = ["AgentOptions", "AgentOutput", "AgentStatus", "Level", "SharedEstimate"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
Level = Literal["OK", "WARN", "ERROR"]


@dataclass(frozen=True)
class AgentOptions:
    """Settings of a :class:`~coopdiag.agents.RobotAgent` (the rest comes from the team file).

    Parameters
    ----------
    stale_after_s : float
        A neighbour whose latest shared estimate is older than this (s) is dropped from the
        neighbourhood (a warning in the status) and never used until it is heard again.
    publish_period_s : float
        :meth:`~coopdiag.agents.RobotAgent.step` returns an output this often (s).
    init_position_sigma, init_yaw_sigma : float
        Standard deviations (m, rad) of the initial pose, taken from the first odometry
        message (its frame assumed to be the beacons' frame; docs/live.md).
    neighbour_speed : float
        Bound (m/s) on a neighbour's speed, used to inflate the covariance of a shared
        estimate that carries no velocity, by ``(speed * age)^2`` per axis.
    nis_window : int
        Number of recent range innovations whose mean NIS is tested for consistency.
    nis_probability : float
        The mean NIS of the window must stay below the ``nis_probability`` quantile of
        ``chi2(nis_window) / nis_window``; above it the agent's estimate is not trusted.
    max_trusted_sigma : float
        Above this position standard deviation (m, sqrt of the largest eigenvalue of the
        position covariance) the agent's estimate is not trusted.
    fix_timeout_s : float
        Without an accepted range for this long (s) the status warns "no fix".
    ci_omega_min : float
        Smallest covariance-intersection weight ``omega`` searched (the own estimate's).
    late_tolerance_s : float
        A measurement up to this much (s) older than the filter's time is applied at the
        filter's time; older ones are counted as late and dropped.
    max_speed, max_yaw_rate : float
        Bounds (m/s, rad/s) on the robot's own motion, used to inflate a restored
        snapshot's covariance over the time it was down (docs/live.md, "Restart and lost
        lock").
    lost_after : int
        This many consecutive beacon ranges rejected by the gate declare the filter lost:
        it relocalizes from its beacon ranges, undiagnosed meanwhile.
    relocalize_sigma, relocalize_yaw_sigma : float
        A restored estimate whose inflated position sigma (m) or heading sigma (rad)
        exceeds these relocalizes instead of trusting the range updates to pull it back
        (a large heading error makes the EKF confidently wrong).
    max_jump_s : float
        A message stamped more than this (s) ahead of the agent's clock is held as
        implausible; it is adopted only when ``jump_confirm`` messages in a row agree
        with its clock (a real gap), else dropped (counted, warned).
    jump_confirm : int
        Messages in a row that confirm a clock jump.
    """

    stale_after_s: float = 1.0
    publish_period_s: float = 0.1
    init_position_sigma: float = 0.5
    init_yaw_sigma: float = 0.2
    neighbour_speed: float = 1.0
    nis_window: int = 50
    nis_probability: float = 0.9999
    max_trusted_sigma: float = 0.5
    fix_timeout_s: float = 2.0
    ci_omega_min: float = 1e-3
    late_tolerance_s: float = 0.05
    max_speed: float = 1.0
    max_yaw_rate: float = 3.0
    lost_after: int = 10
    relocalize_sigma: float = 1.0
    relocalize_yaw_sigma: float = 0.3
    max_jump_s: float = 2.0
    jump_confirm: int = 5

    def __post_init__(self) -> None:
        bad = []
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                bad.append(f"{f.name}={v!r} (a finite number)")
            elif v <= 0:
                bad.append(f"{f.name}={v!r} (> 0)")
        for name in ("nis_window", "lost_after", "jump_confirm"):
            n = getattr(self, name)
            if isinstance(n, float) or (isinstance(n, int) and n < 1):
                bad.append(f"{name}={n!r} (an integer >= 1)")
        if not 0.0 < float(self.nis_probability) < 1.0:
            bad.append(f"nis_probability={self.nis_probability!r} (in (0, 1))")
        if not 0.0 < float(self.ci_omega_min) < 1.0:
            bad.append(f"ci_omega_min={self.ci_omega_min!r} (in (0, 1))")
        if bad:
            raise ArgumentError("AgentOptions: invalid " + "; ".join(bad))


def _number(v: Any, name: str) -> float:
    """``v`` as a float; not a real number (a string, None, a bool) is an ArgumentError."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer,
                                                              np.floating)):
        raise ArgumentError(f"{name}: expected a number, received {v!r} "
                            f"({type(v).__name__})")
    return float(v)


def _vector(a: Any, n: int, name: str) -> FloatArray:
    v = np.asarray(a, dtype=np.float64)
    if v.shape != (n,) or not np.isfinite(v).all():
        raise DimensionError(f"{name}: expected {n} finite numbers, received {v.tolist()!r}")
    return v


@dataclass(frozen=True)
class SharedEstimate:
    """What a robot shares with its neighbours: its pose estimate at ``t``.

    Parameters
    ----------
    robot : str
        The sender.
    t : float
        Time (s, the team's clock) the estimate holds at.
    seq : int
        Sender's message counter (increasing); a receiver ignores older or repeated ones.
    pose : (3,) float
        ``x, y, yaw`` in the beacons' frame (m, m, rad).
    cov : (3, 3) float
        Covariance of ``pose`` (symmetric, positive semi-definite).
    trusted : bool
        The sender's own consistency checks passed; an untrusted estimate is never used.
    velocity : (3,) float, optional
        World-frame ``x_dot, y_dot, yaw_rate`` at ``t``: a receiver extrapolates the pose
        to its own measurement time with it (else it inflates the covariance by
        ``AgentOptions.neighbour_speed``).
    """

    robot: str
    t: float
    seq: int
    pose: FloatArray
    cov: FloatArray
    trusted: bool
    velocity: FloatArray | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.robot, str) or not self.robot:
            raise ArgumentError(f"SharedEstimate.robot: expected a name, received {self.robot!r}")
        if not math.isfinite(_number(self.t, "SharedEstimate.t")):
            raise DimensionError(f"SharedEstimate.t: expected a finite time, received {self.t!r}")
        object.__setattr__(self, "pose", _vector(self.pose, 3, "SharedEstimate.pose"))
        c = np.asarray(self.cov, dtype=np.float64)
        if c.shape != (3, 3) or not np.isfinite(c).all():
            raise DimensionError(
                f"SharedEstimate.cov: expected a finite 3x3 matrix, received shape {c.shape}")
        # on Python floats: a neighbour's estimate arrives 10 times a second per neighbour
        (a, b, e), (f, g, h), (i, j, k) = c.tolist()
        asym = max(abs(b - f), abs(e - i), abs(h - j))
        big = max(abs(a), abs(b), abs(e), abs(f), abs(g), abs(h), abs(i), abs(j), abs(k))
        if asym > 1e-9 * big + 1e-12 or min(a, g, k) < 0:
            raise DimensionError("SharedEstimate.cov: expected a symmetric covariance with a "
                                 "non-negative diagonal")
        object.__setattr__(self, "cov", c)
        if self.velocity is not None:
            object.__setattr__(self, "velocity",
                               _vector(self.velocity, 3, "SharedEstimate.velocity"))


@dataclass(frozen=True)
class AgentStatus:
    """A robot's diagnosis at time ``t``.

    Parameters
    ----------
    robot : str
    t : float
    level : {"OK", "WARN", "ERROR"}
        OK nominal; WARN degraded (stale neighbours, no fix, untrusted estimate, thresholds
        still being learned, no fresh command); ERROR a fault alarm.
    message : str
        One line saying why.
    fault_estimate : (m,) float
        ``f_hat`` per actuator (units of the model's input), NaN while not diagnosed.
    alarms : (m,) bool
        Per-actuator alarm after persistence.
    isolated : tuple of int
        Actuators (0-based, the numbering of metrics.json) whose alarm is on.
    position_sigma : float
        ``sqrt`` of the largest eigenvalue of the position covariance (m).
    neighbours_used : tuple of str
        Neighbours whose shared estimate is fresh and trusted.
    neighbours_stale : tuple of str
        Neighbours heard before and silent for more than ``stale_after_s``.
    warnings : tuple of str
    """

    robot: str
    t: float
    level: Level
    message: str
    fault_estimate: FloatArray
    alarms: BoolArray
    isolated: tuple[int, ...]
    position_sigma: float
    neighbours_used: tuple[str, ...]
    neighbours_stale: tuple[str, ...]
    warnings: tuple[str, ...]


@dataclass(frozen=True)
class AgentOutput:
    """What :meth:`~coopdiag.agents.RobotAgent.step` returns each publish period."""

    estimate: SharedEstimate
    status: AgentStatus
