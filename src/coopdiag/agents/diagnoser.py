"""One robot's online fault diagnosis: its UIO + FAFE and per-actuator decisions, sample by sample.

The same design (:func:`coopdiag.logs.pipeline.design_for`), online equations (16),
(21)-(22) and RK4 step (the compiled pieces of the pipeline's kernel,
:func:`coopdiag.logs._observer_kernel.observer_tick`, checked against
:func:`coopdiag.observers.online.step_rk4`), residual filter
(:func:`coopdiag.diagnosis.residuals.filter_gain`), thresholds
(:func:`coopdiag.diagnosis.threshold_from_nominal`, fixed or learned from the robot's own
nominal start) and persistence rule (:func:`coopdiag.diagnosis.persistent_alarm`) as the log
pipeline :func:`coopdiag.logs.pipeline.diagnose_log`, run causally: a sample is processed
when the next one exists (the measurement held over a step is the midpoint of its two
ends, as the pipeline does), so the diagnosis lags the measurement by one grid step.

Differences from the offline pipeline (docs/live.md, "The agent"): with ``"nominal"``
thresholds no alarm can be raised before the nominal stretch has been seen (offline the
thresholds apply to the whole log); the persistence counter starts when the thresholds
exist.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coopdiag.diagnosis.residuals import filter_gain
from coopdiag.diagnosis.thresholds import threshold_from_nominal
from coopdiag.errors import DimensionError
from coopdiag.logs._observer_kernel import observer_tick
from coopdiag.logs.pipeline import design_for
from coopdiag.logs.team import TeamConfig
from coopdiag.models.robot import RobotModel
from coopdiag.observers import online
from coopdiag.observers.form import OnlineForm
from coopdiag.observers.robot import RobotObserverDesign

__all__ = ["FormDesign", "OnlineDiagnoser"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FormDesign:
    """A design known by its online matrices only (an ``ObserverDesign``): what the
    diagnoser runs, e.g. from a cache of :func:`coopdiag.logs.pipeline.design_for`'s
    design (``coopdiag.live.design_cache``)."""

    form: OnlineForm

    def online_form(self) -> OnlineForm:
        """The matrices of the online equations."""
        return self.form


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _unnum(v: float | None, default: float = math.inf) -> float:
    return default if v is None else float(v)


class OnlineDiagnoser:
    """UIO + FAFE and FDI of one robot on a uniform grid of step ``dt`` (module docstring).

    Parameters
    ----------
    model : RobotModel
    team : TeamConfig
        ``[observer]`` and ``[diagnosis]`` tables.
    dt : float
        Grid step (s): ``[fusion] dt_out`` of the team file, as the pipeline.
    robot : str
        Name, for messages.
    design : (ObserverDesign, Psi), optional
        The observer design and learning rate to run (default:
        :func:`coopdiag.logs.pipeline.design_for` of ``model`` and ``team``); a cached copy
        must be that design (the caller checks it).

    Raises
    ------
    StepSizeError
        ``dt`` too coarse for the observer.
    DimensionError
        A fixed ``fault_threshold`` list whose length is not the number of actuators.
    """

    def __init__(self, model: RobotModel, team: TeamConfig, dt: float, robot: str,
                 design: tuple[RobotObserverDesign, FloatArray] | None = None) -> None:
        self.design, self.Psi = design if design is not None else design_for(model, team)
        self.form = online.online_form(self.design)
        online.check_step_size(self.design, dt, self.Psi)
        self.dt = float(dt)
        d = team.diagnosis
        self.cfg = d
        self.n_act = int(model.n_inputs)
        self.gain = filter_gain(self.dt, d.filter_time_constant)
        self.n_res = max(1, round(d.persistence / self.dt) + 1)
        self.n_fault = max(1, round(d.fault_persistence / self.dt) + 1)
        m = self.n_act
        self.fixed_th = None if d.threshold == "nominal" else float(d.threshold)
        if d.fault_threshold == "nominal":
            self.fixed_fth: FloatArray | None = None
        else:
            v = np.asarray(d.fault_threshold, dtype=np.float64).reshape(-1)
            if v.size not in (1, m):
                raise DimensionError(
                    f"[diagnosis] fault_threshold: robot {robot} has {m} actuators, the list "
                    f"has {v.size} values; give one number or {m}")
            self.fixed_fth = np.broadcast_to(v, (m,)).copy()
        f = self.form
        n, r = f.n, f.r
        if f.Py1 is None or f.Nc is None or f.Ns is None or f.F1 is None or f.F2 is None or \
                f.phi_output is None or f.phidot_output is None or f.kappa != 1.0 or \
                not (f.N0 is f.G0 or np.array_equal(f.N0, f.G0)):
            raise DimensionError(f"robot {robot}: the online diagnoser runs a scheduled FAFE "
                                 "(N = G, kappa = 1: design_for's design)")
        self._args = (f.M, f.Ly, f.C, f.Py0, f.Py1, f.N0, f.Nc, f.Ns, f.F0, f.F1, f.F2)
        self.Psi = np.ascontiguousarray(self.Psi, dtype=np.float64)
        self._xh, self._ey, self._fh = np.empty(n), np.empty(f.p), np.empty(r)
        self.z = np.zeros(n)
        self.xi = np.zeros(r)
        self.prev_y: FloatArray | None = None
        self.prev_u = np.zeros(m)
        self.prev_valid = False
        self.stretch_start = math.nan
        self.t0: float | None = None  # first valid sample
        self.rf = 0.0
        self.count_res = 0
        self.count_f = np.zeros(m, dtype=np.int64)
        self.th = self.fixed_th if self.fixed_th is not None else math.inf
        self.fth = self.fixed_fth.copy() if self.fixed_fth is not None else np.full(m, np.inf)
        self.learned = self.fixed_th is not None and self.fixed_fth is not None
        self.nom_res: list[float] = []
        self.nom_f: list[list[float]] = []
        self.nom_t: list[float] = []
        self.f_hat = np.full(m, np.nan)
        self.alarm = False
        self.fault_alarm = np.zeros(m, dtype=bool)
        self.armed = False
        self.valid = False
        self.onsets: list[tuple[float, int]] = []  # (t, actuator; -1 = the residual)
        self.warnings: list[str] = []

    # -- one grid sample ---------------------------------------------------------------
    def sample(self, t: float, y: FloatArray, u: FloatArray, valid: bool) -> None:
        """Process the grid sample at ``t`` (outputs ``y``, held input ``u``, validity)."""
        d = self.cfg
        if valid:
            if not self.prev_valid:  # a new valid stretch: the observer restarts
                z0, xi0 = online.initial_state(self.design, y[None, :])
                self.z, self.xi = z0[0].copy(), xi0[0].copy()
                self.stretch_start = t
                if self.t0 is None:
                    self.t0 = t
            step = self.prev_valid
            ystep = 0.5 * (self.prev_y + y) if step and self.prev_y is not None else y
            f = self.form
            observer_tick(self.z, self.xi, ystep, self.prev_u, y, step, self.dt, *self._args,
                          self.Psi, float(f.sigma), int(f.phi_output or 0),
                          int(f.phidot_output or 0), self._xh, self._ey, self._fh)
            raw = float(np.sqrt(self._ey @ self._ey))
            self.f_hat = self._fh[:self.n_act].copy()
            self.armed = t - self.stretch_start >= d.startup - 1e-9
        else:
            raw = 0.0
            self.f_hat = np.full(self.n_act, np.nan)
            self.armed = False
        self.valid = valid
        self.prev_valid, self.prev_y, self.prev_u = valid, y.copy(), u.copy()
        self.rf = (1.0 - self.gain) * self.rf + self.gain * raw
        fabs = np.abs(self.f_hat) if self.armed else np.zeros(self.n_act)
        self._learn(t, fabs)
        # persistence: consecutive samples strictly above the threshold
        self.count_res = self.count_res + 1 if self.rf > self.th else 0
        self.count_f = np.where(fabs > self.fth, self.count_f + 1, 0)
        alarm = self.armed and self.count_res >= self.n_res
        fault_alarm = self.armed & (self.count_f >= self.n_fault)
        if alarm and not self.alarm:
            self.onsets.append((t, -1))
        for j in np.flatnonzero(fault_alarm & ~self.fault_alarm):
            self.onsets.append((t, int(j)))
        self.alarm, self.fault_alarm = bool(alarm), fault_alarm

    def _learn(self, t: float, fabs: FloatArray) -> None:
        """Collect the nominal stretch ``[t0 + startup, + nominal_duration]``; set the
        thresholds at its end (``threshold_from_nominal``, as the pipeline)."""
        if self.learned or self.t0 is None:
            return
        d = self.cfg
        t_a = self.t0 + d.startup
        t_b = t_a + d.nominal_duration
        if self.armed and t_a <= t <= t_b:
            self.nom_res.append(self.rf)
            self.nom_f.append(fabs.tolist())
            self.nom_t.append(t)
        if t < t_b:
            return
        self.learned = True
        if len(self.nom_t) < 2:
            self.warnings.append(
                f"the fault-free stretch [{t_a:.4g}, {t_b:.4g}] s held no diagnosed sample: "
                "thresholds undetermined, no alarm can be raised; set fixed [diagnosis] "
                "thresholds")
            return
        tt = np.asarray(self.nom_t)
        kw: dict[str, Any] = {"rule": d.threshold_rule, "k": d.threshold_k,
                              "quantile": d.threshold_quantile, "margin": d.threshold_margin,
                              "startup": -np.inf}
        if self.fixed_th is None:
            self.th = float(threshold_from_nominal(np.asarray(self.nom_res)[:, None], tt,
                                                   **kw)[0])
        if self.fixed_fth is None:
            self.fth = threshold_from_nominal(np.asarray(self.nom_f), tt, **kw)
        covered = len(self.nom_t) * self.dt
        if covered < 0.9 * d.nominal_duration:
            self.warnings.append(
                f"thresholds from {covered:.3g} s of diagnosed samples, less than "
                f"nominal_duration = {d.nominal_duration:g} s")
        self.nom_res, self.nom_f, self.nom_t = [], [], []

    # -- state ---------------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        """JSON-serializable state (:meth:`load` restores it)."""
        return {
            "z": self.z.tolist(), "xi": self.xi.tolist(),
            "prev_y": None if self.prev_y is None else self.prev_y.tolist(),
            "prev_u": self.prev_u.tolist(), "prev_valid": self.prev_valid,
            "stretch_start": _num(self.stretch_start), "t0": self.t0, "rf": self.rf,
            "count_res": self.count_res, "count_f": self.count_f.tolist(),
            "th": _num(self.th), "fth": [_num(v) for v in self.fth],
            "learned": self.learned, "nom_res": list(self.nom_res),
            "nom_f": [list(v) for v in self.nom_f], "nom_t": list(self.nom_t),
            "f_hat": [_num(v) for v in self.f_hat], "alarm": self.alarm,
            "fault_alarm": self.fault_alarm.tolist(), "armed": self.armed,
            "valid": self.valid, "onsets": [list(o) for o in self.onsets],
            "warnings": list(self.warnings),
        }

    def load(self, s: dict[str, Any]) -> None:
        """Restore a :meth:`state`."""
        self.z = np.asarray(s["z"], dtype=np.float64)
        self.xi = np.asarray(s["xi"], dtype=np.float64)
        if self.z.shape != (self.form.n,) or self.xi.shape != (self.form.r,):
            raise DimensionError("snapshot: the observer state does not fit this robot's "
                                 "model; restore with the team file it was saved with")
        self.prev_y = None if s["prev_y"] is None else np.asarray(s["prev_y"], dtype=np.float64)
        self.prev_u = np.asarray(s["prev_u"], dtype=np.float64)
        self.prev_valid = bool(s["prev_valid"])
        self.stretch_start = _unnum(s["stretch_start"], math.nan)
        self.t0 = None if s["t0"] is None else float(s["t0"])
        self.rf = float(s["rf"])
        self.count_res = int(s["count_res"])
        self.count_f = np.asarray(s["count_f"], dtype=np.int64)
        self.th = _unnum(s["th"])
        self.fth = np.array([_unnum(v) for v in s["fth"]])
        self.learned = bool(s["learned"])
        self.nom_res = [float(v) for v in s["nom_res"]]
        self.nom_f = [[float(x) for x in v] for v in s["nom_f"]]
        self.nom_t = [float(v) for v in s["nom_t"]]
        self.f_hat = np.array([_unnum(v, math.nan) for v in s["f_hat"]])
        self.alarm = bool(s["alarm"])
        self.fault_alarm = np.asarray(s["fault_alarm"], dtype=bool)
        self.armed = bool(s["armed"])
        self.valid = bool(s["valid"])
        self.onsets = [(float(a), int(b)) for a, b in s["onsets"]]
        self.warnings = [str(w) for w in s["warnings"]]
