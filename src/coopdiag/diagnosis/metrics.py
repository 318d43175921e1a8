"""The metrics of SPEC §6, from the time series of a run.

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
- ``false_alarms``: alarm episodes starting outside every fault window of the robot;
- fault keys, for the robot's first fault (by start time): ``fault_detected``,
  ``fault_detection_delay_s`` (detection instant minus onset), ``isolated_actuator``
  (0-based), ``isolated_correctly``, ``fault_estimate_settle_5pct_s`` (time after onset from
  which ``|f_hat_a - f_a| <= tol * |magnitude|`` holds up to the fault's end, on the faulty
  channel ``a``; the key keeps its SPEC name whatever ``tol`` is), ``identified_fault_size``
  (mean of ``f_hat_a`` from the settling instant to the end, or from detection + isolation
  window if it never settled).

Top level: errors are maxima over robots, ``false_alarms`` is the sum over robots, fault
keys refer to the faulty robot (the robot of the earliest fault). ``per_robot`` holds the
same keys as lists. Values are JSON-ready: float, int, bool or None.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation import check_finite
from coopdiag.diagnosis.detection import (
    count_false_alarms,
    detection_time,
    identify,
    isolate,
    settle_time,
)
from coopdiag.errors import DimensionError

__all__ = ["METRIC_KEYS", "FaultWindow", "compute_metrics", "fault_free_mask"]

FloatArray = NDArray[np.float64]

#: Keys of the metrics dictionary (besides ``per_robot``), in order.
METRIC_KEYS: tuple[str, ...] = (
    "localization_rmse_m",
    "localization_max_error_m",
    "position_estimate_max_error_m",
    "tracking_error_max_m",
    "fault_detected",
    "fault_detection_delay_s",
    "isolated_actuator",
    "isolated_correctly",
    "fault_estimate_settle_5pct_s",
    "identified_fault_size",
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
_FAULT_KEYS = (
    "fault_detected",
    "fault_detection_delay_s",
    "isolated_actuator",
    "isolated_correctly",
    "fault_estimate_settle_5pct_s",
    "identified_fault_size",
)


@dataclass(frozen=True)
class FaultWindow:
    """One injected fault, as the metrics see it.

    Parameters
    ----------
    robot, actuator : int
        0-based indices.
    start, end : float
        Onset and end (s).
    magnitude : float
        Size of the fault.
    kind : str
        ``"abrupt"``, ``"ramp"`` or ``"intermittent"``.
    """

    robot: int
    actuator: int
    start: float
    end: float
    magnitude: float
    kind: str = "abrupt"


def _max_or_none(values: Sequence[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return float(max(vals)) if vals else None


def fault_free_mask(
    time: FloatArray, windows: Sequence[FaultWindow], startup: float, recovery: float
) -> NDArray[np.bool_]:
    """Samples that are fault-free: after ``startup`` and outside every fault window.

    Parameters
    ----------
    time : ndarray, shape (T,)
        Sample times (s).
    windows : sequence of FaultWindow
        Injected faults; a window ``[start, end + recovery]`` is excluded.
    startup : float
        Start-up time excluded at the beginning (s).
    recovery : float
        Time after a fault's end still excluded (s).

    Returns
    -------
    ndarray of bool, shape (T,)

    Raises
    ------
    DimensionError
        If ``time`` is not a finite 1-D array, ``startup`` is not finite, or ``recovery``
        is negative or not finite.
    """
    time = np.asarray(time, dtype=np.float64)
    if time.ndim != 1:
        raise DimensionError(f"time: expected shape (T,), received {time.shape}")
    check_finite(time, "time")
    if not np.isfinite(startup):
        raise DimensionError(f"startup: expected a finite number, received {startup!r}")
    if not (np.isfinite(recovery) and recovery >= 0):
        raise DimensionError(f"recovery: expected a finite number >= 0, received {recovery!r}")
    keep = time >= startup
    for w in windows:
        keep &= ~((time >= w.start) & (time <= w.end + recovery))
    return keep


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
    startup: float = 5.0,
    recovery_time: float = 2.0,
    isolation_window: float = 1.0,
    isolation: Literal["mean_abs", "peak_abs"] = "mean_abs",
    settle_tolerance: float = 0.05,
) -> dict[str, Any]:
    """Compute the metrics of SPEC §6 (definitions in the module docstring).

    Parameters
    ----------
    time : array_like, shape (T,)
    state, estimate, reference : array_like, shape (T, R, n)
        True state, observer estimate, reference (positions in columns 0, 1).
    fault, fault_estimate : array_like, shape (T, R, r)
        Injected fault and its estimate.
    alarm : array_like of bool, shape (T, R)
    fix_position, fix_true : array_like, shape (K, R, 2)
        Snapshot localization solutions and the true positions at those instants.
    fix_converged : array_like of bool, shape (K, R)
    faults : sequence of FaultWindow
    startup, recovery_time, isolation_window : float
        Seconds (see the module docstring).
    isolation : {"mean_abs", "peak_abs"}
        Isolation rule of :func:`coopdiag.diagnosis.detection.isolate`.
    settle_tolerance : float
        Relative band of the settling time.

    Returns
    -------
    dict
        The keys of :data:`METRIC_KEYS` plus ``per_robot`` (a dict of lists).

    Raises
    ------
    DimensionError
        On inconsistent shapes, a fault naming a robot or actuator that does not exist, or
        non-finite data the fault keys are computed from (a NaN fault estimate in the
        isolation, settling or identification window; non-finite times or parameters);
        see :mod:`coopdiag.diagnosis.detection`. Non-finite fixes are not an error: they
        are excluded like unconverged ones.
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

    per: dict[str, list[Any]] = {k: [] for k in METRIC_KEYS}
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
            count_false_alarms(t, al[:, i], [(w.start, w.end) for w in wins], recovery_time)
        )
        fk = _fault_keys(
            t, f[:, i], fh[:, i], al[:, i], wins[0] if wins else None,
            recovery_time, isolation_window, isolation, settle_tolerance,
        )
        for k in _FAULT_KEYS:
            per[k].append(fk[k])

    out: dict[str, Any] = {}
    for k in _ERROR_KEYS:
        out[k] = _max_or_none(per[k])
    out["false_alarms"] = int(sum(per["false_alarms"]))
    first = min(faults, key=lambda w: w.start) if faults else None
    for k in _FAULT_KEYS:
        out[k] = per[k][first.robot] if first is not None else (False if k == "fault_detected"
                                                                 else None)
    ordered: dict[str, Any] = {k: out[k] for k in METRIC_KEYS}
    ordered["per_robot"] = per
    return ordered


def _fault_keys(
    t: FloatArray,
    f: FloatArray,
    fh: FloatArray,
    alarm: NDArray[np.bool_],
    w: FaultWindow | None,
    recovery: float,
    window: float,
    rule: Literal["mean_abs", "peak_abs"],
    tol: float,
) -> dict[str, Any]:
    res: dict[str, Any] = {
        "fault_detected": False,
        "fault_detection_delay_s": None,
        "isolated_actuator": None,
        "isolated_correctly": None,
        "fault_estimate_settle_5pct_s": None,
        "identified_fault_size": None,
    }
    if w is None:
        return res
    td = detection_time(t, alarm, w.start, w.end, recovery)
    settle = settle_time(t, fh[:, w.actuator], f[:, w.actuator], w.start, w.end, tol, w.magnitude)
    res["fault_estimate_settle_5pct_s"] = settle
    if td is None:
        return res
    res["fault_detected"] = True
    res["fault_detection_delay_s"] = float(td - w.start)
    if not np.any((t >= td) & (t <= td + window)):
        return res  # no sample to isolate from (isolate would raise)
    a = isolate(t, fh, td, window, rule)
    res["isolated_actuator"] = a
    res["isolated_correctly"] = bool(a == w.actuator)
    t_from = w.start + settle if settle is not None else td + window
    res["identified_fault_size"] = identify(t, fh[:, a], t_from, w.end)
    return res
