"""A diagnosed robot's finding from its alarms: per-actuator episodes (``isolation =
"channels"``) or the argmax rule at the first residual alarm (used by ``pipeline.py``,
whose module docstring states the rules)."""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray

from coopdiag.diagnosis.detection import alarm_episodes, identify, isolate
from coopdiag.logs.result import ActuatorFinding, RobotFinding
from coopdiag.logs.team import TeamConfig
from coopdiag.models.kinematic import effectiveness

__all__ = ["argmax_finding", "channel_finding"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def argmax_finding(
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


def channel_finding(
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
