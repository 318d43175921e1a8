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
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coopdiag.diagnosis.residuals import filter_residual, persistent_alarm
from coopdiag.fusion.records import TeamLog
from coopdiag.fusion.result import FusionResult
from coopdiag.logs.findings import argmax_finding, channel_finding
from coopdiag.logs.grid import check_names, truth_poses, uniform_grid
from coopdiag.logs.observers import armed_mask, design_for, run_group
from coopdiag.logs.result import LogDiagnosis, RobotFinding
from coopdiag.logs.signals import hold_commands, model_for, observer_outputs_for
from coopdiag.logs.team import TeamConfig
from coopdiag.logs.thresholds import robot_thresholds
from coopdiag.models.kinematic import KinematicRobot
from coopdiag.models.robot import RobotModel
from coopdiag.observers import online

__all__ = ["Fuse", "design_for", "diagnose_log"]

FloatArray = NDArray[np.float64]
Fuse = Callable[[TeamLog, TeamConfig], FusionResult]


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


def _units(model: RobotModel) -> tuple[str, ...]:
    names = tuple(getattr(model, "input_names", ()))
    # (the registry's kinematic kinds are exactly the KinematicRobot classes)
    if isinstance(model, KinematicRobot):
        return tuple("rad/s" if n == "omega" else "m/s" for n in names)
    return tuple("N m" for _ in names)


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
    check_names(log, team, fusion)
    fusion, warnings = uniform_grid(fusion)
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
        xh, ey, fh = run_group(design, Psi, Y, U, valid[:, idx], dt)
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
    armed = armed_mask(valid, time, d.startup)
    n_inputs = [m.n_inputs for m in models]
    fault_abs = np.where(armed[..., None], np.abs(np.nan_to_num(fh_all)), 0.0)
    threshold, fault_threshold = robot_thresholds(team, residual, fault_abs, n_inputs, armed,
                                                  time, valid, diagnosed, status, warnings)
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
            findings.append(channel_finding(time, fh_all[:, i, :n], command[:, i, :n],
                                            alarm[:, i], fault_alarm[:, i, :n], team,
                                            status[i]))
        else:
            findings.append(argmax_finding(time, fh_all[:, i, :n], command[:, i, :n],
                                           alarm[:, i], team, status[i]))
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
        truth=truth_poses(log, time),
        findings=tuple(findings),
        warnings=tuple(warnings),
        source=log.source,
        dropped=dict(log.dropped),
        settings={"dt": dt, "diagnosis": d.model_dump(), "observer": team.observer.model_dump(),
                  "designs": designs, "sources": sources},
        fault_threshold=fault_threshold,
        fault_alarm=fault_alarm,
    )
