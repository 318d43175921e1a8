"""A live run's diagnosis as time series, and its ``metrics.json``.

The monitor records every received :class:`~coopdiag.live.wire.Diagnosis`; a run's series
is these on one grid: the sorted distinct diagnosis times of all robots, each robot's
last diagnosis at or before every grid instant (zero-order hold; before its first one:
pose NaN, ``f_hat`` 0, no alarm, level STALE). The monitor's STALE decisions
(:class:`~coopdiag.live.monitor.LevelEvent`) set a robot's level to STALE from the
decision's team time until it is back (its pose and ``f_hat`` stay held). With the
simulation that was replayed (``coopdiag live``) the metrics are ``coopdiag run``'s
(:func:`coopdiag.diagnosis.metrics.compute_metrics`, same keys): the truth, reference and
injected fault taken at the grid instants, the agents' poses as the estimate and as the
"fixes" (accepted where the agent trusted its pose; ``fixes_rejected_inconsistent`` counts
the instants it did not, ``fixes_rejected_unlocalizable`` those before its first pose), the agents'
ERROR level as the residual alarm and their per-actuator alarms. Without a simulation
(``coopdiag monitor`` alone) only the keys that need no truth are written. Both add
``live_diagnoses``, ``live_final_<level>`` (robots in each level at the last grid instant,
STALE included) and ``live_stale_events`` (the monitor's STALE decisions; per robot in
``per_robot.stale_events``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from coopdiag.live.wire import Diagnosis

if TYPE_CHECKING:
    from coopdiag.simulation.result import SimulationResult

__all__ = ["LiveSeries", "live_metrics", "series_of"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LiveSeries:
    """Per-robot diagnosis on a common grid (module docstring).

    Attributes
    ----------
    robots : tuple of str
    time : (T,) float
    pose : (T, R, 3) float
    sigma : (T, R) float
    fault_estimate : (T, R, F) float
    fault_alarm : (T, R, F) bool
    error : (T, R) bool
        Level ERROR.
    levels : (T, R) str
    trusted : (T, R) bool
        The agent's pose passed its own checks.
    stale_events : (R,) int
        The monitor's STALE decisions per robot.
    """

    robots: tuple[str, ...]
    time: FloatArray
    pose: FloatArray
    sigma: FloatArray
    fault_estimate: FloatArray
    fault_alarm: NDArray[np.bool_]
    error: NDArray[np.bool_]
    levels: NDArray[np.str_]
    trusted: NDArray[np.bool_]
    stale_events: NDArray[np.int64]


def series_of(diags: Sequence[Diagnosis], robots: Sequence[str],
              events: Sequence[Any] = ()) -> LiveSeries:
    """Put the received diagnoses of ``robots`` on one grid (module docstring); ``events``
    the monitor's level decisions, in the order it made them."""
    robots = tuple(robots)
    idx = {r: i for i, r in enumerate(robots)}
    ds = sorted((d for d in diags if d.robot in idx), key=lambda d: d.t)
    time = np.unique(np.round([d.t for d in ds], 9)) if ds else np.zeros(0)
    T, R = time.size, len(robots)
    F = max((d.fault_estimate.size for d in ds), default=0)
    pose = np.full((T, R, 3), np.nan)
    sigma = np.full((T, R), np.nan)
    fh = np.zeros((T, R, F))
    fa = np.zeros((T, R, F), dtype=bool)
    err = np.zeros((T, R), dtype=bool)
    lv = np.full((T, R), "STALE", dtype="<U5")
    tr = np.zeros((T, R), dtype=bool)
    for d in ds:  # each sample holds from its instant to the robot's next one
        k = int(np.searchsorted(time, round(d.t, 9)))
        i, m = idx[d.robot], d.fault_estimate.size
        pose[k:, i], sigma[k:, i] = d.pose, d.position_sigma
        fh[k:, i, :m], fa[k:, i, :m] = d.fault_estimate, d.alarms
        err[k:, i], lv[k:, i], tr[k:, i] = d.level == "ERROR", d.level, d.trusted
    since: dict[str, float] = {}
    for e in [*events, *(_Back(r) for r in robots)]:  # a final sentinel closes each
        if e.robot not in idx:
            continue
        if e.level == "STALE":
            since.setdefault(e.robot, e.t)
        elif e.robot in since:
            t0, t1 = since.pop(e.robot), e.t
            lv[(time >= t0 - 1e-9) & (time < t1 - 1e-9), idx[e.robot]] = "STALE"
    stale = np.array([sum(1 for e in events if e.robot == r and e.level == "STALE")
                      for r in robots], dtype=np.int64)
    return LiveSeries(robots, time, pose, sigma, fh, fa, err, lv, tr, stale)


@dataclass(frozen=True)
class _Back:
    """End of every STALE interval still open (after the last grid instant)."""

    robot: str
    t: float = np.inf
    level: str = "END"


def _at(time: FloatArray, values: FloatArray, t: FloatArray) -> FloatArray:
    """Zero-order hold of ``values`` (time-major) at ``t``."""
    k = np.clip(np.searchsorted(time, t + 1e-9, side="right") - 1, 0, time.size - 1)
    out: FloatArray = values[k]
    return out


def live_metrics(series: LiveSeries, result: SimulationResult | None = None) -> dict[str, Any]:
    """``metrics.json`` of a live run (module docstring); ``result`` the replayed simulation."""
    s = series
    levels = {lv: int(np.sum(s.levels[-1:] == lv)) if s.time.size else 0
              for lv in ("OK", "WARN", "ERROR", "STALE")}
    extra: dict[str, Any] = {"live_diagnoses": int(s.time.size),
                             **{f"live_final_{k.lower()}": v for k, v in levels.items()},
                             "live_stale_events": int(s.stale_events.sum())}
    stale_per = [int(v) for v in s.stale_events]
    if result is None or s.time.size == 0:
        per: dict[str, list[Any]] = {
            "fault_detected": [bool(s.error[:, i].any()) for i in range(len(s.robots))],
            "isolated_actuator": [
                int(np.flatnonzero(s.fault_alarm[:, i].any(axis=0))[0])
                if s.fault_alarm[:, i].any() else None for i in range(len(s.robots))],
            "position_sigma_max_m": [
                float(np.nanmax(s.sigma[:, i])) if np.isfinite(s.sigma[:, i]).any() else None
                for i in range(len(s.robots))], "stale_events": stale_per}
        return {"robots": len(s.robots), **extra, "warnings": [], "per_robot": per}
    from dataclasses import replace

    t = s.time
    state = _at(result.time, result.state, t)
    est = state.copy()
    est[:, :, :3] = np.where(np.isfinite(s.pose), s.pose, state[:, :, :3])
    F = result.fault.shape[2]
    fh = np.zeros((t.size, s.pose.shape[1], F))
    fa = np.zeros(fh.shape, dtype=bool)
    m = min(F, s.fault_estimate.shape[2])
    fh[:, :, :m], fa[:, :, :m] = s.fault_estimate[:, :, :m], s.fault_alarm[:, :, :m]
    localized = np.isfinite(s.pose[:, :, 0])
    # integrity codes of coopdiag.cooperation.integrity: 0 ok, 2 inconsistent (the agent
    # did not trust its pose), 4 unlocalizable (no pose yet)
    status = np.where(localized, np.where(s.trusted, 0, 2), 4).astype(np.int64)
    live = replace(
        result, time=t, state=state, estimate=est,
        reference=_at(result.time, result.reference, t), fault=_at(result.time, result.fault, t),
        fault_estimate=fh, alarm=s.error, fault_alarm=fa, fix_time=t,
        fix_position=np.where(localized[:, :, None], s.pose[:, :, :2], np.nan),
        fix_true=state[:, :, :2], fix_converged=localized & s.trusted, fix_status=status,
        notes=tuple(result.notes))
    out: dict[str, Any] = live.metrics()
    per = out.pop("per_robot")
    out.update(extra)
    out["per_robot"] = {**per, "stale_events": stale_per}
    return out
