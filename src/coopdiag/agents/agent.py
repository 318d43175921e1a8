"""The per-robot online agent: its own pose filter, its own diagnosis, its neighbours' estimates.

A :class:`RobotAgent` is fed its robot's streams (odometry, commands, IMU, ranges it
measured) and its neighbours' :class:`~coopdiag.agents.SharedEstimate` s, in any
interleaving, and is advanced by :meth:`RobotAgent.step`. It never sees another robot's raw
data. Pure computation: no clock of its own (times come with the calls), no I/O, no
threads. See ``docs/live.md``, section "The agent".

* Localization (:mod:`coopdiag.agents.pose_filter`): EKF on ``(x, y, yaw)`` propagated by
  the odometry twist (the gyro's yaw rate where the robot has one); beacon ranges are
  ordinary updates; a range to a neighbour uses the neighbour's latest shared estimate
  (fresh and trusted only) through covariance intersection, so the information the two
  robots share is never counted twice. A χ² gate rejects outliers (counted).
* Trust: the estimate is shared as ``trusted`` only when the filter is initialized, its
  position standard deviation is below ``max_trusted_sigma`` and the mean NIS of its last
  ``nis_window`` range innovations passes the χ² test.
* Diagnosis (:class:`~coopdiag.agents.diagnoser.OnlineDiagnoser`): the pipeline's UIO +
  FAFE and decisions on the grid ``t_first + k [fusion] dt_out``, with the outputs taken
  from the filter at the grid times (heading unwrapped).
* Restart: :meth:`RobotAgent.snapshot` is a JSON-serializable dict of the whole state;
  :meth:`RobotAgent.restore` continues from it exactly when restarted at once; a snapshot
  older than the first message after the restart has its covariance inflated for the gap
  with a bound on the robot's motion and, when that leaves it too uncertain, the agent
  relocalizes (:mod:`coopdiag.agents.relocalize`).
* Lost lock: ``lost_after`` consecutive gated-out beacon ranges -> relocalization; the
  estimate is untrusted and the diagnosis suspended ("not diagnosed") until it is done.
* Clock: a message stamped more than ``max_jump_s`` ahead of the agent's clock is dropped
  (counted ``implausible_stamp``, warned) unless ``jump_confirm`` messages in a row agree
  with it; streams persistently more than ``max_jump_s`` behind a (restored) clock rewind it.

This module holds the agent, its inputs and its sampling grid; the health checks are in
:mod:`coopdiag.agents.agent_health`, what it publishes in
:mod:`coopdiag.agents.agent_status`, snapshot and restore in
:mod:`coopdiag.agents.agent_snapshot`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.stats import chi2

from coopdiag.agents import pose_filter as pf
from coopdiag.agents.agent_health import lose_lock, plausible, resume, rewind, try_relocalize
from coopdiag.agents.agent_snapshot import agent_snapshot, check_snapshot, load_snapshot
from coopdiag.agents.agent_status import agent_output, trust
from coopdiag.agents.diagnoser import OnlineDiagnoser
from coopdiag.agents.relocalize import Relocalizer
from coopdiag.agents.types import AgentOptions, AgentOutput, SharedEstimate, _number
from coopdiag.errors import ArgumentError, DimensionError
from coopdiag.fusion.options import FusionOptions
from coopdiag.logs.signals import model_for
from coopdiag.logs.team import TeamConfig
from coopdiag.models.kinematic import KinematicRobot
from coopdiag.models.registry import robot_kind

__all__ = ["RobotAgent"]

FloatArray = NDArray[np.float64]
_COMMAND_HISTORY = 8


def _vec(a: ArrayLike, n: int, name: str) -> FloatArray:
    v = np.asarray(a, dtype=np.float64).reshape(-1)
    if v.shape != (n,):
        raise DimensionError(f"{name}: expected {n} numbers, received shape {np.shape(a)}")
    return v


def _time(t: float, name: str) -> float:
    v = _number(t, name)
    if not math.isfinite(v):
        raise DimensionError(f"{name}: expected a finite time (s), received {t!r}")
    return v


class RobotAgent:
    """The online agent of one robot (module docstring).

    Parameters
    ----------
    team : TeamConfig
        The team file: the robot's model, the beacons, ``[ranging]``, ``[fusion]`` noise
        densities and grid step ``dt_out``, ``[observer]``, ``[diagnosis]``.
    robot : str
        This robot's name in the team file.
    options : AgentOptions, optional
    design : (ObserverDesign, Psi), optional
        The robot's observer design and learning rate, when the caller has them (a
        process's cached copy); default :func:`coopdiag.logs.pipeline.design_for`.

    Attributes
    ----------
    robot : str
    neighbours : tuple of str
        The other robots of the team (its range partners).

    Raises
    ------
    ArgumentError
        ``robot`` not in the team file.
    StepSizeError
        ``[fusion] dt_out`` too coarse for the robot's observer.
    """

    def __init__(self, team: TeamConfig, robot: str, options: AgentOptions | None = None,
                 *, design: tuple[Any, FloatArray] | None = None) -> None:
        names = [r.name for r in team.robots]
        if robot not in names:
            raise ArgumentError(f"robot: {robot!r} is not in the team file (robots: "
                                f"{', '.join(names)}); pass one of them")
        self.team = team
        self.options = options or AgentOptions()
        self.robot = robot
        self.neighbours = tuple(n for n in names if n != robot)
        self._entry = team.robots[names.index(robot)]
        self._model = model_for(self._entry.model)
        self._kinematic = robot_kind(self._entry.model).dynamics == "kinematic"
        fo = FusionOptions.from_team(team)
        self._fo = fo
        self._qv, self._qw = fo.odom_velocity_noise, fo.odom_yaw_rate_noise
        self._q_still = fo.no_input_velocity_noise
        self._input_timeout = fo.input_timeout
        self._max_step = fo.max_step
        self._gate = float(chi2.ppf(fo.gate_probability, 1))
        self._huber = fo.huber_threshold if fo.loss == "huber" else None
        self._sigma2 = float(team.ranging.sigma) ** 2
        o = self.options
        self._nis_bound = float(chi2.ppf(o.nis_probability, o.nis_window)) / o.nis_window
        # the names a range's far end may be given by: beacon ids, robot names and ids
        self._beacons: dict[str, FloatArray] = {
            str(b.id): np.array([b.x, b.y], dtype=np.float64) for b in team.beacons}
        self._robot_of: dict[str, str] = {}
        for r in team.robots:
            if r.name != robot:
                self._robot_of[r.name] = r.name
                self._robot_of[str(r.id)] = r.name
        self.dt = float(team.fusion.dt_out)
        self.diagnoser = OnlineDiagnoser(self._model, team, self.dt, robot, design)
        self._reset()

    def _reset(self) -> None:
        self.x = np.zeros(3)
        self.P = np.eye(3)
        self.t_filter = math.nan
        self.initialized = False
        self.t_grid0 = math.nan
        self.k_next = 0  # next grid sample index
        self.twist: FloatArray | None = None
        self.t_twist = -math.inf
        self.gyro = math.nan
        self.t_gyro = -math.inf
        self.commands: list[tuple[float, list[float]]] = []
        self.yaw_unwrapped = math.nan
        self.neighbour_estimates: dict[str, SharedEstimate] = {}
        self.stale: set[str] = set()
        self.nis_recent: list[float] = []
        self.t_last_fix = -math.inf
        self.counts: dict[str, int] = {"ranges_accepted": 0, "ranges_rejected": 0,
                                       "ranges_neighbour": 0, "ranges_no_neighbour": 0,
                                       "ranges_unknown": 0, "late": 0, "neighbour_old": 0,
                                       "neighbour_untrusted": 0, "neighbour_unknown": 0,
                                       "nonfinite": 0, "not_localized": 0}
        self.events: list[str] = []  # warnings raised since the last output
        self.seq = 0
        self.t_next_publish = math.nan
        self.reloc = Relocalizer(self._fo)
        self.rejected_run = 0  # consecutive beacon ranges rejected by the gate
        self.restored = False  # restored from a snapshot, no message since
        self.jump_run, self.jump_t = 0, math.nan  # messages ahead of the clock, in a row
        self.behind_run = 0  # messages far behind the clock, in a row
        for k in ("relocalizations", "ranges_relocalizing", "implausible_stamp",
                  "clock_rewound", "neighbour_future"):
            self.counts[k] = 0

    # -- inputs ----------------------------------------------------------------------------
    def on_odometry(self, t: float, pose: ArrayLike, twist: ArrayLike) -> None:
        """Odometry ``pose`` (3,) ``x, y, yaw`` and body ``twist`` (3,) ``vx, vy, wz`` at ``t``.

        The first message initializes the filter at its pose (docs/live.md); later poses
        are not used (their frame drifts), the twist drives the propagation.
        """
        t = _time(t, "odometry t")
        p, v = _vec(pose, 3, "odometry pose"), _vec(twist, 3, "odometry twist")
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
            self.counts["nonfinite"] += 1
            self._warn_once("nonfinite", f"non-finite odometry at t = {t:.6g} s dropped")
            return
        if not plausible(self, t, "odometry"):
            return
        if not self.initialized:
            o = self.options
            self.x = p.copy()
            self.x[2] = pf._wrap(float(p[2]))
            self.P = np.diag([o.init_position_sigma**2, o.init_position_sigma**2,
                              o.init_yaw_sigma**2])
            self.initialized = True
            self.yaw_unwrapped = float(self.x[2])
            if not math.isfinite(self.t_filter):
                self.t_filter = t
            self._start_grid(t)
            self._advance(t, inclusive=False)
        elif not self._advance(t, inclusive=False):
            return
        self.twist, self.t_twist = v, t
        self.reloc.add_twist(t, v)

    def on_command(self, t: float, u: ArrayLike) -> None:
        """A command at ``t``: a twist ``vx, vy, wz`` (kinematic models) or the wheel
        efforts (dynamic models), as the team file's robot kind takes."""
        t = _time(t, "command t")
        if not plausible(self, t, "command"):
            return
        if self._kinematic:
            assert isinstance(self._model, KinematicRobot)
            val = self._model.inputs_from_twist(_vec(u, 3, "command twist")[None, :])[0]
        else:
            val = _vec(u, self._model.n_inputs, "command efforts")
        self._start_grid(t)
        self.commands.append((t, [float(x) for x in val]))
        if len(self.commands) > _COMMAND_HISTORY:
            del self.commands[0]

    def on_imu(self, t: float, gyro_z: float, ax: float, ay: float) -> None:
        """IMU at ``t``: the gyro's yaw rate replaces the odometry's in the propagation and
        the observer's outputs (the accelerations are not used)."""
        t = _time(t, "imu t")
        g = float(gyro_z)
        if not math.isfinite(g):
            self.counts["nonfinite"] += 1
            self._warn_once("nonfinite", f"non-finite IMU at t = {t:.6g} s dropped")
            return
        if not plausible(self, t, "imu"):
            return
        if self.initialized and not self._advance(t, inclusive=False):
            return
        self._start_grid(t)
        self.gyro, self.t_gyro = g, t
        self.reloc.add_gyro(t, g)

    def on_range(self, t: float, other: str, distance: float, variance: float) -> None:
        """A range this robot measured at ``t`` to ``other`` (a beacon id or a robot's name
        or id, as text); ``variance`` NaN means the team file's ``[ranging] sigma``."""
        t = _time(t, "range t")
        z = float(distance)
        R = float(variance)
        R = self._sigma2 if not math.isfinite(R) or R <= 0 else R
        if not math.isfinite(z):
            self.counts["nonfinite"] += 1
            self._warn_once("nonfinite", f"non-finite range at t = {t:.6g} s dropped")
            return
        if not self.initialized:
            self.counts["not_localized"] += 1
            return
        if not plausible(self, t, "range") or not self._advance(t, inclusive=False):
            return
        key = str(other)
        if self.reloc.active:
            self.counts["ranges_relocalizing"] += 1
            if key in self._beacons:
                self.reloc.add_range(t, self._beacons[key], z)
                try_relocalize(self, t)
            return
        if key in self._beacons:
            self.x, self.P, nis, ok = pf.range_update(self.x, self.P, self._beacons[key], z, R,
                                                      self._gate, self._huber)
            self.rejected_run = 0 if ok else self.rejected_run + 1
            if self.rejected_run >= self.options.lost_after:
                lose_lock(self, t, f"{self.rejected_run} beacon ranges in a row rejected by the "
                              "gate", self._beacons[key], z, R)
                return
        elif key in self._robot_of:
            name = self._robot_of[key]
            est = self._usable(name, t)
            if est is None:
                self.counts["ranges_no_neighbour"] += 1
                return
            pos, cov = self._extrapolate(est, t)
            self.x, self.P, nis, ok, _ = pf.ci_range_update(
                self.x, self.P, pos, cov, z, R, self._gate, self.options.ci_omega_min)
            self.counts["ranges_neighbour"] += int(ok)
        else:
            self.counts["ranges_unknown"] += 1
            return
        self.counts["ranges_accepted" if ok else "ranges_rejected"] += 1
        if ok:
            self.t_last_fix = t
        self.nis_recent.append(min(nis, 1e6))
        if len(self.nis_recent) > self.options.nis_window:
            del self.nis_recent[0]

    def on_neighbour(self, estimate: SharedEstimate) -> None:
        """A neighbour's shared estimate, ordered by ``(t, seq)``: older or repeated ones are
        ignored, so a restarted neighbour (``seq`` from 0 again) is taken at its first newer
        estimate; one stamped more than ``max_jump_s`` ahead of this agent's clock is
        refused (counted ``neighbour_future``), so a forged stamp or ``seq`` cannot
        silence a neighbour for longer than ``max_jump_s``."""
        name = estimate.robot
        if name not in self.neighbours:
            self.counts["neighbour_unknown"] += 1
            return
        if self.initialized and math.isfinite(self.t_filter) and \
                estimate.t > self.t_filter + self.options.max_jump_s:
            self.counts["neighbour_future"] += 1
            if self.counts["neighbour_future"] == 1:
                self.events.append(f"estimate of {name} stamped {estimate.t:.6g} s, more than "
                                   f"max_jump_s = {self.options.max_jump_s:g} s ahead of the "
                                   "clock: refused")
            return
        old = self.neighbour_estimates.get(name)
        if old is not None and (estimate.t, estimate.seq) <= (old.t, old.seq):
            self.counts["neighbour_old"] += 1
            return
        self.neighbour_estimates[name] = estimate

    # -- neighbours ------------------------------------------------------------------------
    def _usable(self, name: str, t: float) -> SharedEstimate | None:
        est = self.neighbour_estimates.get(name)
        if est is None or t - est.t > self.options.stale_after_s:
            return None
        if not est.trusted:
            self.counts["neighbour_untrusted"] += 1
            return None
        return est

    def _extrapolate(self, est: SharedEstimate, t: float) -> tuple[FloatArray, FloatArray]:
        """The neighbour's position (2,) and covariance (2, 2) carried to ``t``."""
        age = max(t - est.t, 0.0)
        cov = est.cov[:2, :2] + (self._qv**2 * age) * np.eye(2)
        if est.velocity is not None:
            pos = est.pose[:2] + est.velocity[:2] * age
        else:
            pos = est.pose[:2].copy()
            cov = cov + (self.options.neighbour_speed * age) ** 2 * np.eye(2)
        return pos, cov


    # -- time ------------------------------------------------------------------------------
    def _start_grid(self, t: float) -> None:
        if not math.isfinite(self.t_grid0):
            self.t_grid0 = t
            self.t_next_publish = t

    def _motion(self, t: float) -> FloatArray | None:
        if self.twist is None or t - self.t_twist > self._input_timeout:
            return None
        if math.isfinite(self.gyro) and t - self.t_gyro <= self._input_timeout:
            return np.array([self.twist[0], self.twist[1], self.gyro])
        return self.twist

    def _propagate_to(self, t: float) -> None:
        while t - self.t_filter > 1e-12:
            h = min(t - self.t_filter, self._max_step)
            self.x, self.P = pf.propagate(self.x, self.P, self._motion(self.t_filter), h,
                                          self._qv, self._qw, self._q_still)
            self.t_filter = t if h == t - self.t_filter else self.t_filter + h

    def _advance(self, t: float, inclusive: bool) -> bool:
        """Propagate to ``t``, taking the grid samples passed; False for a late message."""
        if not self.initialized:
            return True
        if self.restored:
            self.restored = False
            resume(self, t)
        if t < self.t_filter - self.options.late_tolerance_s:
            self.counts["late"] += 1
            if t < self.t_filter - self.options.max_jump_s:
                self.behind_run += 1
                if self.behind_run >= self.options.jump_confirm:
                    rewind(self, t)
                    return self._advance(t, inclusive)
            return False
        self.behind_run = 0
        while True:
            tk = self.t_grid0 + self.k_next * self.dt
            if tk > t or (tk == t and not inclusive):
                break
            if tk >= self.t_filter:
                self._propagate_to(tk)
            self._sample(tk)
            self.k_next += 1
        if t > self.t_filter:
            self._propagate_to(t)
        return True

    def _sample(self, tk: float) -> None:
        """The observer's grid sample at ``tk`` from the filter and the held streams."""
        yaw = float(self.x[2])
        self.yaw_unwrapped += pf._wrap(yaw - self.yaw_unwrapped)
        u: list[float] | None = None
        fresh = False
        for tc, val in reversed(self.commands):
            if tc <= tk:
                u = val
                fresh = tk - tc <= self.team.diagnosis.command_timeout
                break
        if math.isfinite(self.gyro) and tk - self.t_gyro <= self._input_timeout:
            rate = self.gyro
        else:
            rate = float(self.twist[2]) if self.twist is not None else math.nan
        x0, x1 = float(self.x[0]), float(self.x[1])
        if self._kinematic:
            yl = [x0, x1, self.yaw_unwrapped, rate]
        else:
            if self.twist is None or tk - self.t_twist > self._input_timeout:
                vx = vy = math.nan
            else:
                c, s = math.cos(yaw), math.sin(yaw)
                bx, by = float(self.twist[0]), float(self.twist[1])
                vx, vy = c * bx - s * by, s * bx + c * by
            yl = [x0, x1, self.yaw_unwrapped, vx, vy, rate]
        ul = u if u is not None else [math.nan] * self._model.n_inputs
        valid = fresh and not self.reloc.active and all(math.isfinite(v) for v in yl) and all(
            math.isfinite(v) for v in ul)
        if not valid:
            yl = [v if math.isfinite(v) else 0.0 for v in yl]
            ul = [v if math.isfinite(v) else 0.0 for v in ul]
        y = np.array(yl)
        u_arr = np.array(ul)
        self.diagnoser.sample(tk, y, u_arr, valid)

    # -- health: restart gaps, lost lock, clock jumps (coopdiag.agents.agent_health) ----
    def _warn_once(self, kind: str, message: str) -> None:
        if self.counts.get(kind, 0) <= 1:
            self.events.append(message)

    def plausible_time(self, t: float) -> bool:
        """Whether a clock at ``t`` is plausible for this agent: not more than
        ``max_jump_s`` ahead of its filter (or it has no clock yet, or was just restored).
        A caller keeping its own clock (``coopdiag.live``) adopts only such times."""
        return not self.initialized or self.restored or not math.isfinite(self.t_filter) \
            or t <= self.t_filter + self.options.max_jump_s

    # -- outputs ---------------------------------------------------------------------------
    @property
    def position_sigma(self) -> float:
        """``sqrt`` of the largest eigenvalue of the position covariance (m)."""
        if not self.initialized:
            return math.inf
        a, b, c = float(self.P[0, 0]), float(self.P[0, 1]), float(self.P[1, 1])
        lam = 0.5 * (a + c) + math.hypot(0.5 * (a - c), b)  # largest eigenvalue, 2x2
        return math.sqrt(max(lam, 0.0))

    def _trusted(self) -> tuple[bool, str]:
        """Whether the estimate is shared as trusted, and why not (:func:`trust`)."""
        return trust(self)

    def step(self, now: float) -> AgentOutput | None:
        """Advance to ``now`` (s); return an output when a publish period has elapsed.

        Every grid sample up to and including ``now`` is processed (the measurements given
        with times ``<= now`` are in it).
        """
        now = _time(now, "now")
        self._start_grid(now)
        if self.initialized:
            self._advance(now, inclusive=True)
        if now < self.t_next_publish - 1e-9:
            return None
        p = self.options.publish_period_s
        k = math.floor((now - self.t_grid0) / p + 1e-9) + 1
        self.t_next_publish = self.t_grid0 + k * p
        return self._output(now)

    def _output(self, now: float) -> AgentOutput:
        return agent_output(self, now)

    # -- restart (coopdiag.agents.agent_snapshot) ------------------------------------------
    def snapshot(self) -> dict[str, Any]:
        """The whole state as a JSON-serializable dict (floats exact through ``json``;
        infinities and NaN as ``None``)."""
        return agent_snapshot(self)

    @classmethod
    def restore(cls, team: TeamConfig, robot: str, snapshot: Mapping[str, Any],
                options: AgentOptions | None = None, *,
                design: tuple[Any, FloatArray] | None = None) -> RobotAgent:
        """An agent continuing from :meth:`snapshot` (same team file and robot).

        Raises
        ------
        DimensionError
            A snapshot of another robot, of another version, or missing keys.
        """
        check_snapshot(snapshot, robot)
        a = cls(team, robot, options, design=design)
        load_snapshot(a, snapshot)
        return a

