"""The metrics of docs/outputs.md, from the time series of a run.

Definitions (``||.||`` is the planar Euclidean norm; "fault-free time" of a robot is every
sample at or after ``startup`` that lies outside all of its fault windows
``[start, end + recovery]``):

- ``localization_rmse_m`` / ``localization_max_error_m``: RMS / maximum over the fixes of
  ``||fix_position - fix_true||`` (snapshot cooperative-localization solutions, converged
  fixes only);
- ``position_estimate_max_error_m``: maximum of ``||x_hat[:2] - x[:2]||`` (the observer's
  fused estimate) over the fault-free time;
- ``tracking_error_max_m``: maximum of ``||x[:2] - x_ref[:2]||`` over ``t >= startup``;
- ``nominal_fault_estimate_max``: maximum of ``|f_hat_j|`` over all channels and the
  fault-free time;
- ``false_alarms``: alarm episodes starting outside every fault window of the robot; the
  robot's alarm is its residual alarm or any of its per-actuator alarms (an episode that
  began before a fault's onset and runs into it is a false alarm, and is not that fault's
  detection);
- ``faults``: one entry per injected fault (in the scenario's order), see
  :data:`FAULT_ENTRY_KEYS`:

  Each fault's *window* runs from its onset to the first change of the injected level on
  its channel: its end, or the next onset or end of another fault of the same robot on
  the same actuator (faults on one actuator add), whichever is first (the run's end at
  the latest): the settling time and the size are computed in it. A later fault on
  another actuator does not end it; the settling is read before the robot's next onset
  when the estimate settled by then (that fault's coupling into this channel is not this
  estimator's settling), else in the whole window (docs/paper-notes.md S24). The size
  read on another isolated channel ``c`` also ends at a change on ``c``.

  * ``detected`` / ``detection_delay_s``: the first *rising edge*, at or after the onset and
    up to ``end + recovery``, of the robot's residual alarm or of any of its per-actuator
    alarms (:func:`~coopdiag.diagnosis.detection.detection_time`), minus the onset. A
    channel whose alarm is already on at the onset (an earlier fault on that actuator)
    cannot rise: for this fault it is replaced, from the onset, by a *step alarm*,
    ``|f_hat_j - b_j|`` above ``fault_threshold_j`` for ``fault_persistence``, ``b_j`` the
    mean of ``f_hat_j`` over the ``isolation_window`` before the onset, up to the first
    end of a fault of the robot after the onset (never on without ``fault_threshold``, or
    when ``f_hat_j`` moved by more than it around ``b_j`` in that window: the earlier
    fault's transient is not a step of this one);
  * ``isolated_actuators``: with ``isolation = "channels"`` the actuators whose own alarm
    (``|f_hat_j|`` above its threshold for its persistence, or the step alarm above) rises
    between the onset and ``isolation_window`` after detection, the window ending before
    the robot's next fault onset (at least one sample after detection)
    (:func:`~coopdiag.diagnosis.detection.isolate_channels`); with the older rules
    ``"mean_abs"`` / ``"peak_abs"`` the one argmax actuator; empty if undetected;
  * ``isolated_correctly``: the fault's actuator is isolated and every isolated actuator is
    that of a fault of the robot active during ``[detection, detection + window]``
    (simultaneous faults are isolated together, each correctly); None if undetected;
  * ``settle_5pct_s``: time after onset from which ``|f_hat_a - f_a| <= tol * |magnitude|``
    holds up to the robot's next fault onset if it does by then, else up to the window's
    end, on the fault's channel ``a`` (``f_a``: the injected
    fault on that channel, every fault on it summed, as the engine injects them), as the
    kind measures it (:attr:`~coopdiag.diagnosis.fault_kinds.FaultKind.settle`): for an
    intermittent fault the longest such time within one on-phase, each complete on-phase
    timed from its own switch-on (None if there is none, or one never settles);
  * ``size_estimate``: on the fault's channel if isolated (else on the isolated channel
    with the largest mean ``|f_hat|``), by kind
    (:attr:`~coopdiag.diagnosis.fault_kinds.FaultKind.size`): ``abrupt``: a number, the mean of
    ``f_hat`` from the settling instant (or detection + isolation window if it never
    settled) to the window's end; ``ramp``: ``{"slope": ..., "final": ...}``, the
    least-squares slope over the second half of the ramp
    (:func:`~coopdiag.diagnosis.identification.ramp_slope`) and the mean after the ramp as
    for ``abrupt``; ``intermittent``: a number, the mean over the second half of every
    on-phase (:func:`~coopdiag.diagnosis.identification.on_amplitude`); for a fault on a
    channel that carries an earlier, still active fault, the level ``b_j`` before the onset
    is subtracted (the change of level: faults on one actuator add); None if undetected or
    nothing to average;
- fault keys, for the robot's first fault (by start time), the values of its ``faults``
  entry: ``fault_detected``, ``fault_detection_delay_s``, ``isolated_actuator`` (0-based:
  the isolated actuator, or of several the one with the largest mean ``|f_hat|`` over the
  window), ``isolated_correctly``, ``fault_estimate_settle_5pct_s`` (the key keeps its
  documented name whatever ``tol`` is), ``identified_fault_size`` (the estimate of the fault's
  ``magnitude``: the level, a ramp's final value, an intermittent fault's on-amplitude).

Top level: errors are maxima over robots, ``false_alarms`` is the sum over robots, fault
keys refer to the faulty robot (the robot of the earliest fault). ``per_robot`` holds the
same keys as lists. Values are JSON-ready: float, int, bool, None, and in ``faults`` lists
and dicts.
"""


from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag.diagnosis.detection import count_false_alarms
from coopdiag.diagnosis.fault_metrics import (
    FAULT_ENTRY_KEYS,
    FAULT_KEYS,
    FaultContext,
    Isolation,
    fault_entry,
    fault_keys,
)
from coopdiag.diagnosis.fault_windows import FaultWindow, fault_free_mask
from coopdiag.errors import ArgumentError, DimensionError

__all__ = [
    "FAULT_ENTRY_KEYS",
    "METRIC_KEYS",
    "FaultWindow",
    "compute_metrics",
    "fault_free_mask",
    "merge_robot_metrics",
]

FloatArray = NDArray[np.float64]

#: Keys of the metrics dictionary (besides ``per_robot``), in order.
METRIC_KEYS: tuple[str, ...] = (
    "localization_rmse_m",
    "localization_max_error_m",
    "position_estimate_max_error_m",
    "tracking_error_max_m",
    *FAULT_KEYS,  # fault_detected ... identified_fault_size (coopdiag.diagnosis.fault_metrics)
    "nominal_fault_estimate_max",
    "false_alarms",
)

_ERROR_KEYS = (
    "localization_rmse_m",
    "localization_max_error_m",
    "position_estimate_max_error_m",
    "tracking_error_max_m",
    "nominal_fault_estimate_max",
)


def _max_or_none(values: Sequence[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return float(max(vals)) if vals else None


def compute_metrics(
    *,
    time: ArrayLike,
    state: ArrayLike,
    estimate: ArrayLike,
    reference: ArrayLike,
    fault: ArrayLike,
    fault_estimate: ArrayLike,
    alarm: ArrayLike,
    fix_position: ArrayLike,
    fix_true: ArrayLike,
    fix_converged: ArrayLike,
    faults: Sequence[FaultWindow],
    fault_alarm: ArrayLike | None = None,
    startup: float = 5.0,
    recovery_time: float = 2.0,
    isolation_window: float = 1.0,
    isolation: Isolation = "channels",
    settle_tolerance: float = 0.05,
    fault_threshold: ArrayLike | None = None,
    fault_persistence: float = 0.0,
) -> dict[str, Any]:
    """Compute the metrics of docs/outputs.md (definitions in the module docstring).

    Parameters
    ----------
    time : array_like, shape (T,)
    state, estimate, reference : array_like, shape (T, R, n)
        True state, observer estimate, reference (positions in columns 0, 1).
    fault, fault_estimate : array_like, shape (T, R, r)
        Injected fault and its estimate.
    alarm : array_like of bool, shape (T, R)
        Residual alarm of each robot.
    fix_position, fix_true : array_like, shape (K, R, 2)
        Snapshot localization solutions and the true positions at those instants.
    fix_converged : array_like of bool, shape (K, R)
    faults : sequence of FaultWindow
    fault_alarm : array_like of bool, shape (T, R, r), optional
        Per-actuator alarms (``|f_hat_j|`` above its threshold for its persistence);
        required with ``isolation = "channels"``; default: none (no channel ever alarms).
    startup, recovery_time, isolation_window : float
        Seconds (see the module docstring).
    isolation : {"channels", "mean_abs", "peak_abs"}
        Per-actuator alarms, or the argmax rule of
        :func:`coopdiag.diagnosis.detection.isolate`.
    settle_tolerance : float
        Relative band of the settling time.
    fault_threshold : array_like, shape (R, r), optional
        The per-actuator thresholds behind ``fault_alarm``; with them a channel whose alarm
        is already on at a fault's onset is tested for a *step* (``|f_hat_j - b_j|``
        against its threshold, ``b_j`` its pre-onset level; module docstring). Default:
        none (such a channel is never credited to the later fault).
    fault_persistence : float
        Persistence (s) of that step test, as of ``fault_alarm``.

    Returns
    -------
    dict
        The keys of :data:`METRIC_KEYS`, ``faults`` (a list of dicts with the keys of
        :data:`FAULT_ENTRY_KEYS`), ``per_robot`` (a dict of lists) and ``_fault_notes``
        (one entry per fault: why the grading could not credit it, e.g. its alarm was
        already on at the onset, or no actuator's alarm came on within the isolation
        window; else None). :meth:`~coopdiag.simulation.SimulationResult.metrics` turns
        the notes into ``warnings`` (metrics.json has no ``_fault_notes``).

    Raises
    ------
    DimensionError
        On inconsistent shapes, a fault naming a robot or actuator that does not exist,
        ``isolation = "channels"`` without ``fault_alarm``, or non-finite data the fault
        keys are computed from (a NaN fault estimate in the isolation, settling or
        identification window; non-finite times or parameters); see
        :mod:`coopdiag.diagnosis.detection`. Non-finite fixes are not an error: they are
        excluded like unconverged ones.
    ArgumentError
        An unknown ``isolation``.
    """
    t = np.asarray(time, dtype=np.float64)
    x = np.asarray(state, dtype=np.float64)
    xh = np.asarray(estimate, dtype=np.float64)
    xr = np.asarray(reference, dtype=np.float64)
    f = np.asarray(fault, dtype=np.float64)
    fh = np.asarray(fault_estimate, dtype=np.float64)
    al = np.asarray(alarm, dtype=bool)
    fp = np.asarray(fix_position, dtype=np.float64)
    ft = np.asarray(fix_true, dtype=np.float64)
    fc = np.asarray(fix_converged, dtype=bool)
    if x.ndim != 3 or t.shape != x.shape[:1]:
        raise DimensionError(f"state: expected shape (T, R, n) with T = {t.size}, got {x.shape}")
    T, R = x.shape[:2]
    for name, arr in (("estimate", xh), ("reference", xr)):
        if arr.shape != x.shape:
            raise DimensionError(f"{name}: expected shape {x.shape}, received {arr.shape}")
    if f.shape != fh.shape or f.shape[:2] != (T, R):
        raise DimensionError(
            f"fault, fault_estimate: expected (T, R, r) = ({T}, {R}, r), received "
            f"{f.shape} and {fh.shape}"
        )
    if al.shape != (T, R):
        raise DimensionError(f"alarm: expected shape ({T}, {R}), received {al.shape}")
    if fault_alarm is None:
        if isolation == "channels":
            raise DimensionError(
                "fault_alarm: isolation = 'channels' needs the per-actuator alarms (T, R, r); "
                "pass fault_alarm, or isolation = 'mean_abs' for the argmax rule"
            )
        fal = np.zeros(f.shape, dtype=bool)
    else:
        fal = np.asarray(fault_alarm, dtype=bool)
        if fal.shape != f.shape:
            raise DimensionError(
                f"fault_alarm: expected shape {f.shape}, received {fal.shape}"
            )
    if isolation not in ("channels", "mean_abs", "peak_abs"):
        raise ArgumentError(
            f"isolation: expected 'channels', 'mean_abs' or 'peak_abs', received {isolation!r}"
        )
    if fp.shape != ft.shape or fp.shape[1:] != (R, 2) or fc.shape != fp.shape[:2]:
        raise DimensionError(
            f"fix_position, fix_true (K, {R}, 2), fix_converged (K, {R}): received "
            f"{fp.shape}, {ft.shape}, {fc.shape}"
        )
    n_in = f.shape[2]
    for w in faults:
        if not (0 <= w.robot < R and 0 <= w.actuator < n_in):
            raise DimensionError(
                f"faults: robot {w.robot} / actuator {w.actuator} outside 0..{R - 1} / "
                f"0..{n_in - 1}"
            )

    if fault_threshold is None:
        fth = None
    else:
        fth = np.broadcast_to(np.asarray(fault_threshold, dtype=np.float64), (R, n_in))
    ctx = FaultContext(recovery_time, isolation_window, isolation, settle_tolerance,
                        float(fault_persistence))
    entries = [
        fault_entry(t, f[:, w.robot], fh[:, w.robot], al[:, w.robot], fal[:, w.robot], w,
                     [v for v in faults if v.robot == w.robot], ctx,
                     None if fth is None else fth[w.robot])
        for w in faults
    ]
    per: dict[str, list[Any]] = {k: [] for k in METRIC_KEYS}
    any_alarm = al | fal.any(axis=2)
    for i in range(R):
        wins = sorted((w for w in faults if w.robot == i), key=lambda w: w.start)
        # localization (snapshot fixes)
        ok = fc[:, i] & np.all(np.isfinite(fp[:, i]), axis=1)
        if np.any(ok):
            err = np.linalg.norm(fp[ok, i] - ft[ok, i], axis=1)
            per["localization_rmse_m"].append(float(np.sqrt(np.mean(err**2))))
            per["localization_max_error_m"].append(float(err.max()))
        else:
            per["localization_rmse_m"].append(None)
            per["localization_max_error_m"].append(None)
        free = fault_free_mask(t, wins, startup, recovery_time)
        if np.any(free):
            pe = np.linalg.norm(xh[free, i, :2] - x[free, i, :2], axis=1)
            per["position_estimate_max_error_m"].append(float(pe.max()))
            per["nominal_fault_estimate_max"].append(float(np.abs(fh[free, i]).max()))
        else:
            per["position_estimate_max_error_m"].append(None)
            per["nominal_fault_estimate_max"].append(None)
        after = t >= startup
        if np.any(after):
            te = np.linalg.norm(x[after, i, :2] - xr[after, i, :2], axis=1)
            per["tracking_error_max_m"].append(float(te.max()))
        else:
            per["tracking_error_max_m"].append(None)
        per["false_alarms"].append(
            count_false_alarms(t, any_alarm[:, i], [(w.start, w.end) for w in wins],
                               recovery_time)
        )
        fk = fault_keys(entries[faults.index(wins[0])] if wins else None)
        for k in FAULT_KEYS:
            per[k].append(fk[k])

    out = _team_metrics(per, faults, [{k: e[k] for k in FAULT_ENTRY_KEYS} for e in entries])
    # why the grading could not credit each fault (None: nothing to say), in the order of
    # ``faults``; SimulationResult.metrics turns them into warnings
    out["_fault_notes"] = [e["_note"] for e in entries]
    return out


def _team_metrics(
    per: dict[str, list[Any]], faults: Sequence[FaultWindow], entries: list[dict[str, Any]]
) -> dict[str, Any]:
    """The team's keys from the per-robot lists: the error keys' maximum, the false alarms'
    sum, the first fault's robot's fault keys; then ``faults`` and ``per_robot``."""
    out: dict[str, Any] = {}
    for k in _ERROR_KEYS:
        out[k] = _max_or_none(per[k])
    out["false_alarms"] = int(sum(per["false_alarms"]))
    first = min(faults, key=lambda w: w.start) if faults else None
    for k in FAULT_KEYS:
        out[k] = per[k][first.robot] if first is not None else (False if k == "fault_detected"
                                                                 else None)
    ordered: dict[str, Any] = {k: out[k] for k in METRIC_KEYS}
    ordered["faults"] = entries
    ordered["per_robot"] = per
    return ordered


def merge_robot_metrics(
    parts: Sequence[tuple[int, dict[str, Any]]], faults: Sequence[FaultWindow]
) -> dict[str, Any]:
    """The metrics of a team from :func:`compute_metrics` of consecutive chunks of robots.

    Every metric is per robot (the fault entries: per faulty robot), so the team's are the
    chunks' put together: ``per_robot`` lists concatenated, the error keys their maximum,
    ``false_alarms`` the sum, the fault keys the first fault's robot's, ``faults`` in the
    order of ``faults``. Equal to :func:`compute_metrics` on the whole team.

    Parameters
    ----------
    parts : sequence of (int, dict)
        ``(first robot, metrics)`` of each chunk, in robot order, covering the team; each
        computed with the faults of its robots, their ``robot`` counted from the chunk's
        first robot (``dataclasses.replace(w, robot=w.robot - first)``).
    faults : sequence of FaultWindow
        The team's faults (team robot indices).

    Returns
    -------
    dict
        As :func:`compute_metrics`.
    """
    per: dict[str, list[Any]] = {k: [] for k in METRIC_KEYS}
    starts: list[int] = []
    entries: dict[int, list[dict[str, Any]]] = {}
    for first, m in parts:
        starts.append(first)
        for k in METRIC_KEYS:
            per[k].extend(m["per_robot"][k])
        entries[first] = [{**e, "robot": int(e["robot"]) + first} for e in m["faults"]]
    notes = {first: m.get("_fault_notes", [None] * len(m["faults"])) for first, m in parts}
    taken = {s: 0 for s in starts}
    fault_list, note_list = [], []
    for w in faults:
        s = max(x for x in starts if x <= w.robot)
        fault_list.append(entries[s][taken[s]])
        note_list.append(notes[s][taken[s]])
        taken[s] += 1
    out = _team_metrics(per, faults, fault_list)
    out["_fault_notes"] = note_list
    return out
