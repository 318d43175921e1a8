"""Detection, isolation and identification from the alarms and the fault estimate.

The three FDI steps of the paper's introduction, for one robot and one fault window
``[start, end]``:

- **detection**: the first *rising edge* of an alarm at or after the fault onset, up to
  ``end + recovery`` (:func:`detection_time`); the alarm already includes the persistence
  requirement. An alarm that is already on at the onset started before it: it is a false
  alarm and never this fault's detection (only a new rising edge is);
- **isolation**: per actuator (:func:`isolate_channels`): the actuators whose own
  fault-estimate alarm ``|f_hat_j| > threshold_j`` rises between the onset and
  ``isolation_window`` seconds after detection (several at once for simultaneous faults);
  or, by the older rule, the one actuator whose ``|f_hat_j|`` is largest (mean or peak)
  over the window (:func:`isolate`); 0-based (the paper's f1 is actuator 0);
- **identification**: the size, the mean of the isolated channel over the settled window
  (:func:`identify`), and the settling time into a relative band around the injected
  fault (:func:`settle_time`).

Alarms outside every fault window (extended by ``recovery``) are false alarms
(:func:`count_false_alarms`), counted as episodes (runs of consecutive alarm samples).

Bad input raises :class:`~coopdiag.errors.DimensionError` instead of giving a quiet answer:
non-finite times, window bounds or estimate samples, a negative recovery or tolerance, a
non-positive isolation window.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation.arrays import check_finite
from coopdiag.errors import ArgumentError, DimensionError

__all__ = [
    "alarm_episodes",
    "count_false_alarms",
    "detection_time",
    "identify",
    "isolate",
    "isolate_channels",
    "rising_edges",
    "settle_time",
]

FloatArray = NDArray[np.float64]


def _series(time: ArrayLike, x: ArrayLike, name: str) -> tuple[FloatArray, NDArray[np.generic]]:
    t = np.asarray(time, dtype=np.float64)
    a = np.asarray(x)
    if t.ndim != 1 or a.shape[:1] != t.shape:
        raise DimensionError(
            f"{name}: expected a leading time axis of length {t.shape}, received {a.shape}"
        )
    check_finite(t, "time")
    return t, a


def _number(name: str, value: float, *, low: float | None = None, strict: bool = False) -> float:
    """``value`` as a float; raise unless it is finite (and ``> low`` / ``>= low``)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ArgumentError(f"{name}: expected a finite number, received {value!r}") from None
    if not np.isfinite(v) or (low is not None and (v <= low if strict else v < low)):
        bound = "" if low is None else f" {'>' if strict else '>='} {low:g}"
        raise ArgumentError(f"{name}: expected a finite number{bound}, received {value!r}")
    return v


def _window(start: float, end: float) -> tuple[float, float]:
    s = _number("start", start)
    e = _number("end", end)
    if e < s:
        raise ArgumentError(
            f"end: expected a fault window with end >= start, received [{start!r}, {end!r}]"
        )
    return s, e


def _rises(on: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Rising edges along axis 0: on now and off at the previous sample (or the first)."""
    prev = np.zeros_like(on)
    prev[1:] = on[:-1]
    return np.asarray(on & ~prev, dtype=bool)


def _alarm_columns(time: ArrayLike, alarm: ArrayLike) -> tuple[FloatArray, NDArray[np.bool_]]:
    t, a = _series(time, alarm, "alarm")
    on = np.asarray(a, dtype=bool)
    if on.ndim == 1:
        on = on[:, None]
    if on.ndim != 2:
        raise DimensionError(f"alarm: expected shape (T,) or (T, k), received {a.shape}")
    return t, on


def rising_edges(time: ArrayLike, alarm: ArrayLike) -> list[float]:
    """Instants at which an alarm switches on (the first sample of each episode).

    Parameters
    ----------
    time : array_like, shape (T,)
    alarm : array_like of bool, shape (T,)

    Returns
    -------
    list of float
        In time order; an alarm on at the first sample rises there.

    Raises
    ------
    DimensionError
        On inconsistent shapes or non-finite times.
    """
    t, on = _alarm_columns(time, alarm)
    if on.shape[1] != 1:
        raise DimensionError(f"alarm: expected shape ({t.size},), received {on.shape}")
    return [float(v) for v in t[_rises(on[:, 0])]]


def alarm_episodes(time: ArrayLike, alarm: ArrayLike) -> list[tuple[float, float]]:
    """Start and end times of the runs of consecutive alarm samples.

    Parameters
    ----------
    time : array_like, shape (T,)
    alarm : array_like of bool, shape (T,)

    Returns
    -------
    list of (float, float)
        ``(t_first, t_last)`` of each run, in time order.

    Raises
    ------
    DimensionError
        On inconsistent shapes.
    """
    t, a = _series(time, alarm, "alarm")
    on = np.asarray(a, dtype=bool).reshape(-1)
    if on.size != t.size:
        raise DimensionError(f"alarm: expected shape {t.shape}, received {a.shape}")
    edges = np.diff(np.concatenate(([0], on.astype(np.int8), [0])))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return [(float(t[s]), float(t[e])) for s, e in zip(starts, ends, strict=True)]


def detection_time(
    time: ArrayLike, alarm: ArrayLike, start: float, end: float, recovery: float = 0.0
) -> float | None:
    """First rising edge of an alarm in ``[start, end + recovery]``, or None.

    An alarm already on at ``start`` (it rose before the onset) is not a detection: only
    an alarm that switches on at or after the onset is.

    Parameters
    ----------
    time : array_like, shape (T,)
    alarm : array_like of bool, shape (T,) or (T, k)
        One robot's alarm, or several of its alarms side by side (e.g. the residual alarm
        and one alarm per actuator): the first rising edge of any column counts.
    start, end : float
        Fault window (s).
    recovery : float
        Extension of the window after ``end`` (s).

    Returns
    -------
    float or None
        The detection instant (s); the delay is ``detection_time - start``. None when no
        alarm rises in the window.

    Raises
    ------
    DimensionError
        On inconsistent shapes, non-finite times, a non-finite ``start``/``end`` or
        ``end < start``, or a ``recovery`` that is negative or not finite.
    ArgumentError
        A non-finite ``start``/``end``, ``end < start``, or a bad ``recovery``.
    """
    t, on = _alarm_columns(time, alarm)
    start, end = _window(start, end)
    recovery = _number("recovery", recovery, low=0.0)
    rise = _rises(on).any(axis=1) & (t >= start) & (t <= end + recovery)
    idx = np.flatnonzero(rise)
    return float(t[idx[0]]) if idx.size else None


def isolate_channels(
    time: ArrayLike, channel_alarm: ArrayLike, start: float, t_detect: float, window: float
) -> list[int]:
    """The actuators whose own alarm rises in ``[start, t_detect + window]``.

    Per-actuator isolation: each channel of the fault estimate is tested against its own
    threshold (with its own persistence) upstream; a channel names its actuator when its
    alarm switches on after the fault's onset. A channel already on at the onset (an
    earlier fault on that actuator, or a false alarm) rose before it and is not credited.

    Parameters
    ----------
    time : array_like, shape (T,)
    channel_alarm : array_like of bool, shape (T, r)
        One robot's per-actuator alarms.
    start : float
        Fault onset (s).
    t_detect : float
        Detection instant (s), >= ``start``.
    window : float
        Isolation window after detection (s), > 0.

    Returns
    -------
    list of int
        0-based actuators, ascending; empty if no channel rose.

    Raises
    ------
    DimensionError
        On inconsistent shapes, non-finite times or parameters, a non-positive window or
        ``t_detect < start``.
    ArgumentError
        A non-finite parameter or a non-positive window.
    """
    t, on = _alarm_columns(time, channel_alarm)
    start = _number("start", start)
    t_detect = _number("t_detect", t_detect)
    window = _number("window", window, low=0.0, strict=True)
    if t_detect < start:
        raise DimensionError(
            f"t_detect: expected a detection at or after the onset {start!r}, received "
            f"{t_detect!r}"
        )
    sel = (t >= start) & (t <= t_detect + window)
    return [int(j) for j in np.flatnonzero((_rises(on) & sel[:, None]).any(axis=0))]


def isolate(
    time: ArrayLike,
    fault_estimate: ArrayLike,
    t_detect: float,
    window: float,
    rule: Literal["mean_abs", "peak_abs"] = "mean_abs",
    channels: Sequence[int] | None = None,
) -> int:
    """The actuator with the largest ``|f_hat_j|`` over ``[t_detect, t_detect + window]``.

    Parameters
    ----------
    time : array_like, shape (T,)
    fault_estimate : array_like, shape (T, r)
        One robot's fault estimate.
    t_detect : float
        Detection instant (s).
    window : float
        Window length (s), > 0.
    rule : {"mean_abs", "peak_abs"}
        Compare channel means or peaks of ``|f_hat_j|``.
    channels : sequence of int, optional
        Compare only these actuators (e.g. those whose own alarm rose); default all.

    Returns
    -------
    int
        0-based actuator index.

    Raises
    ------
    DimensionError
        On bad shapes, a bad rule, a non-finite ``t_detect``, a ``window`` that is not a
        finite positive number, a window with no sample, ``channels`` empty or naming an
        actuator that does not exist, or a non-finite fault estimate in the window (NaN
        would otherwise make ``argmax`` pick actuator 0).
    ArgumentError
        A bad rule, a non-finite ``t_detect`` or a bad ``window``.
    """
    t, f = _series(time, fault_estimate, "fault_estimate")
    fa = np.abs(np.asarray(f, dtype=np.float64))
    if fa.ndim != 2 or fa.shape[1] == 0:
        raise DimensionError(
            f"fault_estimate: expected shape (T, r) with r >= 1, received {fa.shape}"
        )
    t_detect = _number("t_detect", t_detect)
    window = _number("window", window, low=0.0, strict=True)
    if rule not in ("mean_abs", "peak_abs"):
        raise ArgumentError(f"rule: expected 'mean_abs' or 'peak_abs', received {rule!r}")
    sel = (t >= t_detect) & (t <= t_detect + window)
    if not np.any(sel):
        raise DimensionError(
            f"window: no sample in [{t_detect}, {t_detect + window}] s; the run covers "
            f"[{t[0] if t.size else 0}, {t[-1] if t.size else 0}] s"
        )
    check_finite(fa[sel], "fault_estimate in the isolation window")
    score = fa[sel].mean(axis=0) if rule == "mean_abs" else fa[sel].max(axis=0)
    if channels is not None:
        cand = [int(j) for j in channels]
        if not cand or not all(0 <= j < fa.shape[1] for j in cand):
            raise DimensionError(
                f"channels: expected a non-empty list of actuators in 0..{fa.shape[1] - 1}, "
                f"received {list(channels)}"
            )
        return cand[int(np.argmax(score[cand]))]
    return int(np.argmax(score))


def settle_time(
    time: ArrayLike,
    estimate: ArrayLike,
    target: ArrayLike,
    start: float,
    end: float,
    tolerance: float,
    scale: float,
) -> float | None:
    """Time after ``start`` from which ``|estimate - target| <= tolerance * |scale|`` holds.

    The band must hold at every sample of ``[settling instant, end)`` (the fault profile is
    zero from ``end`` on, like the fault).

    Parameters
    ----------
    time : array_like, shape (T,)
    estimate : array_like, shape (T,)
        One fault-estimate channel.
    target : array_like, shape (T,)
        The injected fault on that channel.
    start, end : float
        Fault window (s).
    tolerance : float
        Relative band (0.05 = 5 %).
    scale : float
        Fault magnitude the band is relative to.

    Returns
    -------
    float or None
        Seconds after ``start``; None if the estimate is outside the band at the last
        sample of the window (never settled) or the window holds no sample.

    Raises
    ------
    DimensionError
        On inconsistent shapes, non-finite times, a non-finite ``start``/``end`` or
        ``end < start``, a ``tolerance`` that is negative or not finite, a non-finite
        ``scale``, or non-finite estimate/target samples in the window.
    ArgumentError
        A bad ``start``/``end``, ``tolerance`` or ``t_from``.
    """
    t, e = _series(time, estimate, "estimate")
    _, g = _series(time, target, "target")
    start, end = _window(start, end)
    tolerance = _number("tolerance", tolerance, low=0.0)
    scale = _number("scale", scale)
    sel = (t >= start) & (t < end) if end > start else (t >= start) & (t <= end)
    idx = np.flatnonzero(sel)
    if idx.size == 0:
        return None
    ev = np.asarray(e, dtype=np.float64)[idx]
    gv = np.asarray(g, dtype=np.float64)[idx]
    check_finite(ev, "estimate in the fault window")
    check_finite(gv, "target in the fault window")
    err = np.abs(ev - gv)
    band = tolerance * abs(scale)
    outside = np.flatnonzero(~(err <= band))
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == idx.size - 1:
        return None
    return float(t[idx[last + 1]] - start)


def identify(
    time: ArrayLike, estimate: ArrayLike, t_from: float, t_to: float
) -> float | None:
    """Identified fault size: the mean of one estimate channel over ``[t_from, t_to)``.

    Parameters
    ----------
    time : array_like, shape (T,)
    estimate : array_like, shape (T,)
    t_from, t_to : float
        The settled window (s).

    Returns
    -------
    float or None
        None when the window holds no sample (the metrics store it as JSON null); never
        NaN.

    Raises
    ------
    DimensionError
        On inconsistent shapes, non-finite times or window bounds, or a non-finite estimate
        sample in the window (its mean would be NaN, which is not valid JSON).
    """
    t, e = _series(time, estimate, "estimate")
    t_from = _number("t_from", t_from)
    t_to = _number("t_to", t_to)
    sel = (t >= t_from) & (t < t_to)
    if not np.any(sel):
        return None
    vals = np.asarray(e, dtype=np.float64)[sel]
    check_finite(vals, "estimate in the identification window")
    return float(np.mean(vals))


def count_false_alarms(
    time: ArrayLike,
    alarm: ArrayLike,
    windows: Sequence[tuple[float, float]],
    recovery: float = 0.0,
) -> int:
    """Number of alarm episodes that start outside every fault window.

    Parameters
    ----------
    time : array_like, shape (T,)
    alarm : array_like of bool, shape (T,)
        One robot's alarm.
    windows : sequence of (start, end)
        This robot's fault windows (s).
    recovery : float
        Each window is extended by this much after its end (s).

    Returns
    -------
    int
        An episode starting exactly at a window's onset, or exactly at its end plus
        ``recovery``, belongs to that window (not a false alarm).

    Raises
    ------
    DimensionError
        On inconsistent shapes, non-finite times, a window with non-finite bounds or
        ``end < start``, or a ``recovery`` that is negative or not finite.
    ArgumentError
        A bad window or ``recovery``.
    """
    recovery = _number("recovery", recovery, low=0.0)
    windows = [_window(s, e) for s, e in windows]
    count = 0
    for t0, _ in alarm_episodes(time, alarm):
        if not any(s <= t0 <= e + recovery for s, e in windows):
            count += 1
    return count
