"""Diagnose a recorded team: fused poses + commands -> UIO/FAFE -> residuals -> FDI.

:func:`diagnose_log` takes a :class:`~coopdiag.fusion.records.TeamLog`, its
:class:`~coopdiag.logs.team.TeamConfig` and the estimator's
:class:`~coopdiag.fusion.result.FusionResult` (or a ``fuse(log, team)`` callable, default
``coopdiag.fusion.fuse``) and runs, as simulation does:

1. per robot with a command stream, its model from the team file
   (:func:`~coopdiag.logs.signals.model_for`) and the UIO + FAFE of
   :func:`~coopdiag.observers.robot.design_robot_observer` with ``C = model.C_full``; one
   design per model, its robots stepped together
   (:func:`~coopdiag.observers.online.step_rk4`, vectorized over them);
2. the outputs ``y`` from the fused causal pose (heading unwrapped), the gyro / the
   estimator's velocity (:func:`~coopdiag.logs.signals.observer_outputs_for`), the inputs
   held from the latest command (:func:`~coopdiag.logs.signals.hold_commands`); the
   measurement over a step is held at its midpoint ``(y_k + y_{k+1}) / 2`` (offline, the
   next sample exists), which removes the O(dt) lag a held sample gives a moving robot;
3. a robot's diagnosis is *valid* where it is localized, its outputs are finite and its
   command is fresh (``[diagnosis] command_timeout``); its observer restarts
   (:func:`~coopdiag.observers.online.initial_state`) at the start of every valid stretch
   and is *armed* ``[diagnosis] startup`` seconds later;
4. the residual ``r = lowpass(||e_y||)`` (:func:`~coopdiag.diagnosis.filter_residual`), a
   threshold per robot, fixed or ``"nominal"``: set by
   :func:`~coopdiag.diagnosis.threshold_from_nominal` from the robot's own armed residual
   over ``[t0 + startup, t0 + startup + nominal_duration]`` (``t0`` its first valid
   sample), assumed fault-free; alarms by :func:`~coopdiag.diagnosis.persistent_alarm`;
5. per-actuator alarms as in simulation: each channel ``|f_hat_j|`` against its own
   threshold (``[diagnosis] fault_threshold``: a number, one per actuator, or
   ``"nominal"``, from the robot's own ``|f_hat_j|`` over the same fault-free stretch)
   for ``fault_persistence`` s; with ``isolation = "channels"`` (the default) every
   actuator alarm episode is one :class:`~coopdiag.logs.result.ActuatorFinding`
   (several actuators, several faults over a log), identified by the mean of its channel
   from its onset + ``isolation_window`` to its end
   (:func:`~coopdiag.diagnosis.identify`) and the loss-of-effectiveness factor
   (:func:`~coopdiag.models.kinematic.effectiveness`). ``"mean_abs"``/``"peak_abs"``
   keep the argmax rule (:func:`~coopdiag.diagnosis.isolate` at the first residual
   alarm, a persistent fault assumed to the end of that valid stretch).

A robot without a command stream is localized (its poses are in the result) and not
diagnosed; its :class:`~coopdiag.logs.result.RobotFinding` says so.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from coopdiag.diagnosis.detection import alarm_episodes, identify, isolate
from coopdiag.diagnosis.residuals import filter_residual, persistent_alarm
from coopdiag.diagnosis.thresholds import threshold_from_nominal
from coopdiag.errors import DimensionError
from coopdiag.fusion.records import TeamLog
from coopdiag.fusion.result import FusionResult
from coopdiag.logs._observer_kernel import run_observers
from coopdiag.logs.result import ActuatorFinding, LogDiagnosis, RobotFinding
from coopdiag.logs.signals import (
    hold_commands,
    interpolate,
    model_for,
    observer_outputs_for,
    unwrap_finite,
)
from coopdiag.logs.team import TeamConfig
from coopdiag.models.kinematic import KinematicRobot, effectiveness
from coopdiag.models.robot import RobotModel, model_key
from coopdiag.observers import online
from coopdiag.observers.robot import RobotObserverDesign, design_robot_observer
from coopdiag.simulation.engine import learning_rate

__all__ = ["Fuse", "design_for", "diagnose_log"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
Fuse = Callable[[TeamLog, TeamConfig], FusionResult]

#: relative spread of the grid steps accepted as uniform
_UNIFORM_RTOL = 1e-3
#: designs by (model class, model parameters, [observer] table): a design is a pure
#: function of these, and an LMI solve is the slow part of a short log
_DESIGNS: dict[tuple[str, str, str], tuple[RobotObserverDesign, FloatArray]] = {}


def _default_fuse() -> Fuse:
    try:
        from coopdiag.fusion import fuse  # type: ignore[attr-defined,unused-ignore]
    except ImportError:
        raise RuntimeError(
            "coopdiag.fusion.fuse is not available in this build: pass fusion= or fuse= to "
            "diagnose_log"
        ) from None
    f: Fuse = fuse
    return f


def design_for(model: RobotModel, team: TeamConfig) -> tuple[RobotObserverDesign, FloatArray]:
    """The UIO + FAFE design of a model with ``C = C_full`` and its learning rate.

    Parameters
    ----------
    model : RobotModel
    team : TeamConfig
        Its ``[observer]`` table.

    Returns
    -------
    design : RobotObserverDesign
    Psi : ndarray, shape (r, r)
        Cached per model and ``[observer]`` table.
    """
    o = team.observer
    key = (*model_key(model), o.model_dump_json())
    if key in _DESIGNS:
        return _DESIGNS[key]
    # A1 = 0 (the kinematic models, the Unicycle): M, P_y and Xi do not depend on phi_dot,
    # so the a-posteriori check needs no phi_dot grid
    flat = not np.any(model.A_parts()[1])
    design = design_robot_observer(
        model, model.C_full, sigma=o.sigma, mu=o.mu, decay=o.decay,
        poles=None if o.poles is None else np.asarray(o.poles, dtype=np.float64),
        n_phi=o.n_phi, phidot_max=o.phidot_max, verify_n_phidot=1 if flat else 11,
    )
    _DESIGNS[key] = (design, learning_rate(design, o))
    return _DESIGNS[key]


def _check_names(log: TeamLog, team: TeamConfig, fusion: FusionResult) -> None:
    names = tuple(r.name for r in team.robots)
    for what, got in (("the log", log.robots), ("the fusion result", fusion.robots)):
        if tuple(got) != names:
            raise DimensionError(
                f"robots: the team file lists {list(names)}, {what} has {list(got)}; read the "
                "log with the same team file"
            )
    if fusion.time.size < 2:
        raise DimensionError(
            f"fusion: expected at least 2 output times, received {fusion.time.size}; the log "
            "is too short to diagnose"
        )


def _uniform(fusion: FusionResult) -> tuple[FusionResult, list[str]]:
    """The fusion result on a uniform grid (resampled linearly if its steps vary)."""
    t = fusion.time
    d = np.diff(t)
    dt = float(np.median(d))
    if not dt > 0:
        raise DimensionError("fusion.time: expected increasing output times")
    if np.max(np.abs(d - dt)) <= _UNIFORM_RTOL * dt:
        return fusion, []
    grid = t[0] + dt * np.arange(int(np.floor((t[-1] - t[0]) / dt + 1e-9)) + 1)

    def lin(a: FloatArray, angle: bool = False) -> FloatArray:
        out = np.empty((grid.size, *a.shape[1:]))
        for i in range(a.shape[1]):
            v = a[:, i].copy()
            if angle:
                v[:, 2] = unwrap_finite(v[:, 2])
            out[:, i] = interpolate(t, v, grid)
            if angle:
                out[:, i, 2] = np.angle(np.exp(1j * out[:, i, 2]))  # wrapped, as given
        return out

    idx = np.searchsorted(t, grid, side="right") - 1
    from dataclasses import replace

    res = replace(
        fusion, time=grid, pose=lin(fusion.pose, True), pose_causal=lin(fusion.pose_causal, True),
        pose_std=lin(fusion.pose_std), velocity=lin(fusion.velocity),
        localized=fusion.localized[idx],
    )
    return res, [f"the fusion grid was not uniform (steps {d.min():.4g} .. {d.max():.4g} s); "
                 f"resampled linearly onto a {dt:.4g} s grid"]


def _truth(log: TeamLog, grid: FloatArray) -> FloatArray | None:
    if all(s.truth is None for s in log.streams):
        return None
    out = np.full((grid.size, log.n_robots, 3), np.nan)
    for i, s in enumerate(log.streams):
        if s.truth is not None and s.truth.t.size > 1:
            pose = s.truth.pose.copy()
            pose[:, 2] = np.unwrap(pose[:, 2])
            v = interpolate(s.truth.t, pose, grid)
            v[:, 2] = np.angle(np.exp(1j * v[:, 2]))
            out[:, i] = v
    return out


def _run_group(
    design: RobotObserverDesign, Psi: FloatArray, Y: FloatArray, U: FloatArray,
    valid: BoolArray, dt: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Step the observers of one model's robots over the grid.

    Returns x_hat (T, Rg, n), e_y (T, Rg, p), f_hat (T, Rg, r), NaN where not valid.
    """
    T, Rg, p = Y.shape
    # invalid samples: hold the last valid value (discarded; the observer restarts after)
    Uf = np.where(np.isfinite(U), U, 0.0)
    # index of the last valid sample at or before k (0 with a zero output before any)
    last = np.maximum.accumulate(np.where(valid, np.arange(T)[:, None], -1), axis=0)
    Yf = np.where((last >= 0)[..., None],
                  np.take_along_axis(Y, np.maximum(last, 0)[..., None], axis=0), 0.0)
    Yf = np.where(np.isfinite(Yf), Yf, 0.0)
    start = valid & ~np.vstack([np.zeros((1, Rg), dtype=bool), valid[:-1]])
    start[0] = True  # (the first sample starts every robot, valid or not: as before)
    n, r = design.n_states, design.n_faults
    # measurement held over the step from k: the midpoint where both ends are valid
    both = valid[:-1] & valid[1:]
    Ystep = Yf.copy()
    Ystep[:-1] = np.where(both[..., None], 0.5 * (Yf[:-1] + Yf[1:]), Yf[:-1])
    Z0 = np.zeros((T, Rg, n))
    XI0 = np.zeros((T, Rg, r))
    ks, is_ = np.nonzero(start)
    if ks.size:  # the restart states, all at once
        z0, xi0 = online.initial_state(design, Yf[ks, is_])
        Z0[ks, is_], XI0[ks, is_] = z0, xi0
    xh = np.empty((T, Rg, n))
    ey = np.empty((T, Rg, p))
    fh = np.empty((T, Rg, r))
    d = design
    run_observers(
        np.ascontiguousarray(Yf), Ystep, np.ascontiguousarray(Uf, dtype=np.float64), start,
        Z0, XI0, float(dt), d.M, d.Ly, d.C, d.Py0, d.Py1, d.EB0, d.EBc, d.EBs, d.F0, d.F1,
        d.F2, np.ascontiguousarray(Psi, dtype=np.float64), float(d.sigma),
        int(d.phi_output), int(d.phidot_output), xh, ey, fh)
    for arr in (xh, ey, fh):
        arr[~valid] = np.nan
    return xh, ey, fh


def _armed(valid: BoolArray, time: FloatArray, startup: float) -> BoolArray:
    """Valid and at least ``startup`` seconds after the start of its valid stretch."""
    T, _ = valid.shape
    prev = np.vstack([np.zeros((1, valid.shape[1]), dtype=bool), valid[:-1]])
    # index of the start of the stretch holding k (a running max of the start indices)
    first = np.maximum.accumulate(np.where(valid & ~prev, np.arange(T)[:, None], 0), axis=0)
    since = time[:, None] - time[first]
    out: BoolArray = valid & (since >= startup - 1e-9)
    return out


def _finding(
    time: FloatArray, fh: FloatArray, u: FloatArray, alarm: BoolArray,
    team: TeamConfig, status: str,
) -> RobotFinding:
    d = team.diagnosis
    eps = alarm_episodes(time, alarm)
    if not eps:
        return RobotFinding(True, status)
    t0 = eps[0][0]
    ok = np.all(np.isfinite(fh), axis=1)
    rule: Literal["mean_abs", "peak_abs"] = (
        "peak_abs" if d.isolation == "peak_abs" else "mean_abs")
    act = isolate(time[ok], fh[ok], t0, d.isolation_window, rule)
    # identification: from t0 + isolation_window to the end of the valid stretch holding
    # t0 (a persistent fault assumed, as the simulated metrics average to the fault's end)
    k0 = int(np.searchsorted(time, t0))
    gap = np.flatnonzero(~ok[k0:])
    t_end = float(time[k0 + gap[0] - 1]) if gap.size else float(time[-1])
    t1 = t0 + d.isolation_window
    if t1 > t_end:
        t1 = t0
    size = identify(time[ok], fh[ok, act], t1, t_end + 1e-9)
    sel = ok & (time >= t1) & (time <= t_end) & np.all(np.isfinite(u), axis=1)
    k = effectiveness(fh[sel], u[sel])[act] if np.any(sel) else np.nan
    return RobotFinding(True, status, True, float(t0), tuple(eps), int(act), size,
                        float(k) if np.isfinite(k) else None)


def _channel_finding(
    time: FloatArray, fh: FloatArray, u: FloatArray, alarm: BoolArray,
    fault_alarm: BoolArray, team: TeamConfig, status: str,
) -> RobotFinding:
    """Per-actuator findings: one per alarm episode of each channel (module docstring)."""
    d = team.diagnosis
    eps = alarm_episodes(time, alarm)
    ok_u = np.all(np.isfinite(u), axis=1)
    faults = []
    for j in range(fh.shape[1]):  # per actuator, once (not per step)
        ok = np.isfinite(fh[:, j])
        for t_on, t_off in alarm_episodes(time, fault_alarm[:, j]):
            t1 = t_on + d.isolation_window
            if t1 > t_off:
                t1 = t_on
            size = identify(time[ok], fh[ok, j], t1, t_off + 1e-9)
            sel = ok_u & np.all(np.isfinite(fh), axis=1) & (time >= t1) & (time <= t_off + 1e-9)
            k = effectiveness(fh[sel], u[sel])[j] if np.any(sel) else np.nan
            faults.append(ActuatorFinding(j, t_on, t_off, size,
                                          float(k) if np.isfinite(k) else None))
    faults.sort(key=lambda f: (f.start, f.actuator))
    rises = [e[0] for e in eps] + [f.start for f in faults]
    if not rises:
        return RobotFinding(True, status)
    first = faults[0] if faults else None
    return RobotFinding(
        True, status, True, float(min(rises)), tuple(eps),
        None if first is None else first.actuator, None if first is None else first.size,
        None if first is None else first.effectiveness, tuple(faults))


def _fault_thresholds(
    team: TeamConfig, fault_abs: FloatArray, n_inputs: list[int], sel: BoolArray | None,
    time: FloatArray, i: int,
) -> FloatArray:
    """One robot's per-actuator thresholds (n_i,): fixed or from its nominal stretch."""
    d = team.diagnosis
    n = n_inputs[i]
    if d.fault_threshold == "nominal":
        assert sel is not None
        out: FloatArray = threshold_from_nominal(
            fault_abs[sel, i, :n], time[sel], rule=d.threshold_rule, k=d.threshold_k,
            quantile=d.threshold_quantile, margin=d.threshold_margin, startup=-np.inf)
        return out
    v = np.asarray(d.fault_threshold, dtype=np.float64).reshape(-1)
    if v.size not in (1, n):
        raise DimensionError(
            f"[diagnosis] fault_threshold: robot {team.robots[i].name} ({team.robots[i].model})"
            f" has {n} actuators, the list has {v.size} values; give one number or {n}")
    return np.broadcast_to(v, (n,)).copy()


def _units(model: RobotModel) -> tuple[str, ...]:
    names = tuple(getattr(model, "input_names", ()))
    # (the registry's kinematic kinds are exactly the KinematicRobot classes)
    if isinstance(model, KinematicRobot):
        return tuple("rad/s" if n == "omega" else "m/s" for n in names)
    return tuple("N m" for _ in names)


def _thresholds(
    team: TeamConfig, residual: FloatArray, fault_abs: FloatArray, n_inputs: list[int],
    armed: BoolArray, time: FloatArray, valid: BoolArray, diagnosed: list[bool],
    status: list[str], warnings: list[str],
) -> tuple[FloatArray, FloatArray]:
    """Per-robot residual thresholds (R,) and per-actuator thresholds (R, F); a robot whose
    nominal stretch is empty is not diagnosed (its ``diagnosed``/``status`` entries are
    updated), unless no robot has one: then raise."""
    d = team.diagnosis
    failed: list[str] = []
    R = residual.shape[1]
    th = np.full(R, np.inf)
    fth = np.full((R, fault_abs.shape[2]), np.inf)
    dt = float(np.median(np.diff(time)))
    nominal = d.threshold == "nominal" or d.fault_threshold == "nominal"
    for i in range(R):  # once per robot, at set-up (not per step)
        if not diagnosed[i]:
            continue
        if not nominal:
            th[i] = float(d.threshold)
            fth[i, :n_inputs[i]] = _fault_thresholds(team, fault_abs, n_inputs, None, time, i)
            continue
        first = np.flatnonzero(valid[:, i])
        t0 = float(time[first[0]]) + d.startup
        t1 = t0 + d.nominal_duration
        sel = armed[:, i] & (time >= t0) & (time <= t1)
        if np.sum(sel) < 2:
            failed.append(
                f"robot {team.robots[i].name}: the fault-free stretch [{t0:.4g}, {t1:.4g}] s "
                "the threshold is set from holds no diagnosed sample (the log covers "
                f"[{time[0]:.4g}, {time[-1]:.4g}] s); shorten [diagnosis] startup / "
                "nominal_duration or set a fixed [diagnosis] threshold"
            )
            diagnosed[i] = False
            status[i] = ("no diagnosed sample in its fault-free stretch (threshold "
                         "undetermined): localized, not diagnosed")
            continue
        covered = float(np.sum(sel)) * dt
        if covered < 0.9 * d.nominal_duration:
            warnings.append(
                f"robot {team.robots[i].name}: the threshold comes from {covered:.3g} s of "
                f"diagnosed samples, less than nominal_duration = {d.nominal_duration:g} s"
            )
        th[i] = float(d.threshold) if d.threshold != "nominal" else float(
            threshold_from_nominal(
                residual[sel, i:i + 1], time[sel], rule=d.threshold_rule, k=d.threshold_k,
                quantile=d.threshold_quantile, margin=d.threshold_margin, startup=-np.inf,
            )[0])
        fth[i, :n_inputs[i]] = _fault_thresholds(team, fault_abs, n_inputs, sel, time, i)
    if failed and not np.any(np.isfinite(th)):
        raise DimensionError(failed[0])
    warnings.extend(failed)
    return th, fth


def diagnose_log(
    log: TeamLog,
    team: TeamConfig,
    fusion: FusionResult | None = None,
    *,
    fuse: Fuse | None = None,
) -> LogDiagnosis:
    """Diagnose a recorded team (module docstring).

    Parameters
    ----------
    log : TeamLog
        The recorded streams (from a reader).
    team : TeamConfig
        The team file: models, ``[observer]``, ``[diagnosis]``.
    fusion : FusionResult, optional
        The fused poses; default ``fuse(log, team)``.
    fuse : callable, optional
        ``fuse(log, team) -> FusionResult``; default ``coopdiag.fusion.fuse``.

    Returns
    -------
    LogDiagnosis

    Raises
    ------
    DimensionError
        Robot names differ between the log, the team file and the fusion result; a command
        kind or width that does not fit the model; a nominal stretch without samples.
    MissingMeasurementError
        A torque model without a velocity source.
    StepSizeError
        The fusion grid is too coarse for the observer.
    UIOConditionError, InfeasibleLMIError, SolverError
        From the observer design.
    """
    if fusion is None:
        fusion = (fuse or _default_fuse())(log, team)
    _check_names(log, team, fusion)
    fusion, warnings = _uniform(fusion)
    warnings = list(fusion.warnings) + warnings
    time = fusion.time
    T, R = time.size, log.n_robots
    dt = float(np.median(np.diff(time)))
    d = team.diagnosis
    models = [model_for(r.model) for r in team.robots]
    F = max(m.n_inputs for m in models)
    command = np.full((T, R, F), np.nan)
    fh_all = np.full((T, R, F), np.nan)
    xh_all = np.full((T, R, 6), np.nan)
    raw = np.zeros((T, R))
    valid = np.zeros((T, R), dtype=bool)
    status = ["diagnosed"] * R
    diagnosed = [False] * R
    groups: dict[str, list[int]] = {}
    outputs: dict[int, FloatArray] = {}
    sources: dict[str, list[str]] = {}
    for i, (entry, model, s) in enumerate(zip(team.robots, models, log.streams, strict=True)):
        if s.commands is None or s.commands.t.size == 0:
            status[i] = ("no command stream (topics.cmd): localized, not diagnosed"
                         if entry.topics.cmd is None else
                         f"no message on its command topic {entry.topics.cmd}: localized, "
                         "not diagnosed")
            continue
        held = hold_commands(s.commands, model, time, d.command_timeout, entry.name)
        y, sources[entry.name] = observer_outputs_for(model, s, fusion, i)
        v = held.fresh & fusion.localized[:, i] & np.all(np.isfinite(y), axis=1)
        if held.gaps:
            warnings.append(
                f"robot {entry.name}: {held.gaps} gap(s) between commands longer than "
                f"command_timeout = {d.command_timeout:g} s (longest {held.longest_gap:.3g} s); "
                "not diagnosed there, the observer restarts after each"
            )
        if not np.any(v):
            status[i] = ("commands never overlap a localized stretch with valid outputs: "
                         "not diagnosed")
            continue
        command[:, i, :model.n_inputs] = held.values
        valid[:, i] = v
        outputs[i] = y
        diagnosed[i] = True
        groups.setdefault(entry.model, []).append(i)
    designs: dict[str, dict[str, Any]] = {}
    for kind, idx in groups.items():  # one design per model, its robots stepped together
        model = models[idx[0]]
        design, Psi = design_for(model, team)
        online.check_step_size(design, dt, Psi)
        Y = np.stack([outputs[i] for i in idx], axis=1)
        U = command[:, idx, :model.n_inputs]
        xh, ey, fh = _run_group(design, Psi, Y, U, valid[:, idx], dt)
        fh_all[:, idx, :model.n_inputs] = fh
        xh_all[:, idx, :model.n_states] = xh
        raw[:, idx] = np.where(valid[:, idx], np.linalg.norm(np.nan_to_num(ey), axis=-1), 0.0)
        designs[kind] = {"margin": float(design.margin), "eta": float(design.eta),
                         "max_re_eig_M": float(design.checks["max_re_eig_M"]),
                         "robots": [team.robots[i].name for i in idx]}
        wmax = np.nanmax(np.abs(Y[..., model.phidot_index]), initial=0.0)
        if wmax > team.observer.phidot_max:
            warnings.append(f"{kind}: |yaw rate| reached {wmax:.3g} rad/s, outside the "
                            f"design range {team.observer.phidot_max:g}")
    residual = filter_residual(raw, dt, d.filter_time_constant)
    armed = _armed(valid, time, d.startup)
    n_inputs = [m.n_inputs for m in models]
    fault_abs = np.where(armed[..., None], np.abs(np.nan_to_num(fh_all)), 0.0)
    threshold, fault_threshold = _thresholds(team, residual, fault_abs, n_inputs, armed, time,
                                             valid, diagnosed, status, warnings)
    off = ~np.array(diagnosed)
    valid[:, off] = armed[:, off] = False
    fh_all[:, off] = np.nan
    fault_abs[:, off] = 0.0
    alarm = persistent_alarm(residual, threshold, dt, d.persistence) & armed
    fault_alarm = persistent_alarm(fault_abs, fault_threshold, dt, d.fault_persistence) & \
        armed[..., None]
    residual[~valid] = np.nan
    findings = []
    for i in range(R):
        if not diagnosed[i]:
            findings.append(RobotFinding(False, status[i]))
            continue
        n = n_inputs[i]
        if d.isolation == "channels":
            findings.append(_channel_finding(time, fh_all[:, i, :n], command[:, i, :n],
                                             alarm[:, i], fault_alarm[:, i, :n], team,
                                             status[i]))
        else:
            findings.append(_finding(time, fh_all[:, i, :n], command[:, i, :n], alarm[:, i],
                                     team, status[i]))
    return LogDiagnosis(
        robots=tuple(r.name for r in team.robots),
        models=tuple(r.model for r in team.robots),
        time=time,
        fusion=fusion,
        actuator_names=tuple(tuple(getattr(m, "input_names", ())) for m in models),
        actuator_units=tuple(_units(m) for m in models),
        command=command,
        fault_estimate=fh_all,
        state_estimate=xh_all,
        residual=residual,
        threshold=threshold,
        alarm=alarm,
        active=armed,
        truth=_truth(log, time),
        findings=tuple(findings),
        warnings=tuple(warnings),
        source=log.source,
        dropped=dict(log.dropped),
        settings={"dt": dt, "diagnosis": d.model_dump(), "observer": team.observer.model_dump(),
                  "designs": designs, "sources": sources},
        fault_threshold=fault_threshold,
        fault_alarm=fault_alarm,
    )
