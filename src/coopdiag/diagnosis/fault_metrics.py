"""One injected fault's entry of ``metrics["faults"]``: detection, isolation, settling and
size (the definitions are in the docstring of :mod:`coopdiag.diagnosis.metrics`).

:func:`fault_entry` computes the entry of one fault from its robot's series,
:func:`fault_keys` the top-level fault keys of a robot from its first fault's entry.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from coopdiag._validation.arrays import check_finite
from coopdiag.diagnosis.detection import (
    detection_time,
    isolate,
    isolate_channels,
)
from coopdiag.diagnosis.fault_kinds import fault_kind
from coopdiag.diagnosis.fault_windows import FaultWindow
from coopdiag.diagnosis.residuals import persistent_alarm

__all__ = [
    "FAULT_ENTRY_KEYS", "FAULT_KEYS", "FaultContext", "Isolation", "fault_entry", "fault_keys",
]

#: Keys of each entry of ``metrics["faults"]``, in order.
FAULT_ENTRY_KEYS: tuple[str, ...] = (
    "robot",
    "actuator",
    "kind",
    "start",
    "detected",
    "detection_delay_s",
    "isolated_actuators",
    "isolated_correctly",
    "size_estimate",
    "settle_5pct_s",
)

Isolation = Literal["channels", "mean_abs", "peak_abs"]

FloatArray = NDArray[np.float64]

#: The top-level fault keys (:func:`fault_keys`), in order.
FAULT_KEYS = (
    "fault_detected",
    "fault_detection_delay_s",
    "isolated_actuator",
    "isolated_correctly",
    "fault_estimate_settle_5pct_s",
    "identified_fault_size",
)


@dataclass(frozen=True)
class FaultContext:
    """The settings of the fault entries: recovery time, isolation window and rule, settling
    tolerance, the per-actuator alarms' persistence (s)."""

    recovery: float
    window: float
    rule: Isolation
    tol: float
    persistence: float = 0.0


def _active(w: FaultWindow, t0: float, t1: float, recovery: float) -> bool:
    """Whether fault ``w`` is on (or recovering) somewhere in ``[t0, t1]``."""
    return w.start <= t1 and w.end + recovery >= t0


def _cut(w: FaultWindow, same_robot: Sequence[FaultWindow], channels: set[int]) -> float:
    """End of ``w``'s settling/identification window on ``channels``: its end, or the first
    onset or end, after ``w``'s onset, of another fault of the robot on one of ``channels``
    (that channel's injected level changes there). A fault on another actuator does not
    cut it: its coupling into these channels is part of ``w``'s settling."""
    events = [e for v in same_robot if v.actuator in channels
              for e in (v.start, v.end) if w.start < e < w.end]
    return min([w.end, *events])


def _step_alarms(
    t: FloatArray,
    fh: FloatArray,
    channel_alarm: NDArray[np.bool_],
    start: float,
    stop: float,
    ctx: FaultContext,
    threshold: FloatArray | None,
) -> tuple[NDArray[np.bool_], FloatArray]:
    """The channel alarms as seen by the fault starting at ``start``, and the baselines.

    A channel whose alarm is off just before the onset keeps its alarm. A channel whose
    alarm is already on (an earlier fault on that actuator, or a false alarm) is replaced,
    from the onset on, by a step alarm: ``|f_hat_j - b_j|`` above its threshold for the
    persistence, ``b_j`` the mean of ``f_hat_j`` over ``[start - isolation_window, start)``
    (before the onset the replaced column is off, so only a new step rises), up to
    ``stop``, the first end of a fault of the robot after the onset (a fault switching off
    is a step too, not this fault's). A channel that moved by more than its threshold
    around ``b_j`` in that window (still in the earlier fault's transient) and, without
    thresholds, every replaced channel are off (never credited to this fault). ``b_j`` is
    0 for a channel not replaced.
    """
    base = np.zeros(fh.shape[1])
    before = np.flatnonzero(t < start)
    if before.size == 0:
        return channel_alarm, base
    on = np.flatnonzero(channel_alarm[before[-1]])
    if on.size == 0:
        return channel_alarm, base
    eff = channel_alarm.copy()
    eff[:, on] = False
    pre = (t >= start - ctx.window) & (t < start)
    after = np.flatnonzero((t >= start) & (t < stop))
    for j in on.tolist():
        vals = fh[pre, j]
        check_finite(vals, "fault estimate before the onset")
        base[j] = float(np.mean(vals))
    if threshold is not None and after.size:
        # a channel still moving by more than its threshold before the onset (the earlier
        # fault's transient) has no level to step from: it stays off for this fault
        settled = np.array([
            float(np.max(np.abs(fh[pre, j] - base[j]), initial=0.0)) <= threshold[j]
            for j in on.tolist()], dtype=bool)
        dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
        step = np.abs(fh[after][:, on] - base[on])
        check_finite(step, "fault estimate after the onset")
        eff[after[:, None], on[None, :]] = persistent_alarm(
            step, threshold[on], dt, ctx.persistence) & settled[None, :]
    return eff, base


def fault_entry(
    t: FloatArray,
    f: FloatArray,
    fh: FloatArray,
    alarm: NDArray[np.bool_],
    channel_alarm: NDArray[np.bool_],
    w: FaultWindow,
    same_robot: Sequence[FaultWindow],
    ctx: FaultContext,
    threshold: FloatArray | None = None,
) -> dict[str, Any]:
    """One fault's entry (module docstring), plus ``_top`` (the top-level actuator)."""
    res: dict[str, Any] = {
        "robot": int(w.robot),
        "actuator": int(w.actuator),
        "kind": w.kind,
        "start": float(w.start),
        "detected": False,
        "detection_delay_s": None,
        "isolated_actuators": [],
        "isolated_correctly": None,
        "size_estimate": None,
        "settle_5pct_s": None,
        "_top": None,
        "_size": None,
        "_note": None,  # why the grading could not credit the fault (a warning: metrics())
    }
    a = w.actuator
    kind = fault_kind(w.kind)
    # settled before the robot's next fault (on any actuator): that time, the later
    # fault's coupling into this channel is not this estimator's settling; else up to the
    # next change of this channel's own level
    nxt = min([v.start for v in same_robot if v.start > w.start] + [math.inf])
    cut_own = _cut(w, same_robot, {a})
    settle = (kind.settle(t, fh[:, a], f[:, a], w, nxt, ctx.tol) if nxt < cut_own
              else None)
    if settle is None:
        settle = kind.settle(t, fh[:, a], f[:, a], w, cut_own, ctx.tol)
    res["settle_5pct_s"] = settle
    stop = min(v.end for v in same_robot if v.end > w.start) if w.end > w.start else w.end
    chan, base = _step_alarms(t, fh, channel_alarm, w.start, stop, ctx, threshold)
    td = detection_time(t, np.column_stack([alarm, chan]), w.start, w.end, ctx.recovery)
    if td is None:
        res["_note"] = _on_at_onset(t, alarm | channel_alarm[:, a], w.start)
        return res
    res["detected"] = True
    res["detection_delay_s"] = float(td - w.start)
    # the isolation window ends before the robot's next onset (that fault's channel is
    # not this fault's), at least one sample after the detection
    dt = float(np.median(np.diff(t))) if t.size > 1 else ctx.window
    win = max(min(ctx.window, nxt - td - 0.5 * dt), min(dt, ctx.window))
    if ctx.rule == "channels":
        iso = isolate_channels(t, chan, w.start, td, win)
    elif np.any((t >= td) & (t <= td + win)):
        iso = [isolate(t, fh, td, win, ctx.rule)]
    else:
        iso = []  # no sample to isolate from (isolate would raise)
    res["isolated_actuators"] = iso
    if not iso:  # a slow fault: no actuator's own alarm within the window
        own = np.flatnonzero((t >= td) & channel_alarm[:, a])
        later = f"; actuator {a}'s own alarm came on {t[own[0]] - w.start:.2f} s after the " \
                "onset" if own.size else ""
        res["_note"] = (f"detected {td - w.start:.2f} s after the onset, but no actuator's "
                        f"alarm came on within the isolation window ({win:.2f} s){later}: "
                        "not isolated (a longer diagnosis.isolation_window grades a slow "
                        "fault)")
    active = {v.actuator for v in same_robot if _active(v, td, td + win, ctx.recovery)}
    res["isolated_correctly"] = bool(iso) and a in iso and set(iso) <= active
    if not iso:
        return res
    has_window = bool(np.any((t >= td) & (t <= td + win)))
    top = iso[0] if len(iso) == 1 or not has_window else isolate(
        t, fh, td, win, "mean_abs", channels=iso)
    res["_top"] = top
    c = a if a in iso else top
    t_from = w.start + settle if settle is not None else td + ctx.window
    # a fault on a channel already carrying an earlier one adds to it: its size is the
    # change of the level from before its onset
    earlier = any(v.actuator == c and v.start < w.start < v.end for v in same_robot)
    size, scalar = kind.size(t, fh[:, c], w, t_from, _cut(w, same_robot, {a, c}),
                             base[c] if earlier else 0.0)
    res["size_estimate"] = size
    res["_size"] = scalar
    return res


def _on_at_onset(t: FloatArray, on: NDArray[np.bool_], start: float) -> str | None:
    """Why an undetected fault was not credited when its alarm was already on, or None."""
    k0 = int(np.searchsorted(t, start))
    if k0 >= t.size or not on[k0]:
        return None
    off = np.flatnonzero(~on[:k0])
    since = float(t[off[-1] + 1]) if off.size else float(t[0])
    return (f"not credited as detected: its robot's alarm (residual or actuator channel) "
            f"was already on at the onset, since t = {since:.2f} s (an earlier fault or a "
            "false alarm); a detection must rise after the onset (docs/outputs.md)")


def fault_keys(entry: dict[str, Any] | None) -> dict[str, Any]:
    """The top-level fault keys of a robot from its first fault's entry (None: no fault)."""
    if entry is None:
        return {
            "fault_detected": False,
            "fault_detection_delay_s": None,
            "isolated_actuator": None,
            "isolated_correctly": None,
            "fault_estimate_settle_5pct_s": None,
            "identified_fault_size": None,
        }
    return {
        "fault_detected": entry["detected"],
        "fault_detection_delay_s": entry["detection_delay_s"],
        "isolated_actuator": entry["_top"],
        "isolated_correctly": entry["isolated_correctly"],
        "fault_estimate_settle_5pct_s": entry["settle_5pct_s"],
        "identified_fault_size": entry["_size"],
    }
