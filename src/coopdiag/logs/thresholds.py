"""The alarm thresholds of a recorded team: per robot on its residual, per actuator on
``|f_hat_j|``, fixed or set from the robot's own fault-free stretch (used by
``pipeline.py``)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from coopdiag.diagnosis.thresholds import threshold_from_nominal
from coopdiag.errors import DimensionError
from coopdiag.logs.team import TeamConfig

__all__ = ["fault_thresholds", "robot_thresholds"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def fault_thresholds(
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


def robot_thresholds(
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
            fth[i, :n_inputs[i]] = fault_thresholds(team, fault_abs, n_inputs, None, time, i)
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
        fth[i, :n_inputs[i]] = fault_thresholds(team, fault_abs, n_inputs, sel, time, i)
    if failed and not np.any(np.isfinite(th)):
        raise DimensionError(failed[0])
    warnings.extend(failed)
    return th, fth
