"""Fault identification by kind: the slope of a ramp, the on-amplitude of an intermittent fault.

The level of a constant (abrupt) fault is the mean of the estimate over a settled window
(:func:`coopdiag.diagnosis.detection.identify`). The other kinds of
:class:`~coopdiag.simulation.scenario_faults.FaultConfig` need other numbers:

- **ramp** (incipient, ``f = magnitude (t - start) / ramp_time`` up to ``ramp_time``): its
  slope, the least-squares slope of the estimate over the second half of the ramp
  (:func:`ramp_slope`; the first half holds the estimator's transient from the onset), and
  its final value (a level, as above, after the ramp);
- **intermittent** (``magnitude`` during the first ``duty * period`` of every ``period``):
  its on-amplitude, the mean of the estimate over the second half of every on-phase
  (:func:`on_amplitude`; the first half of a phase holds the estimator's rise after each
  switch-on).

All return None (JSON null) when their window holds too few samples, never NaN.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation.arrays import check_finite
from coopdiag.errors import ArgumentError, DimensionError

__all__ = ["on_amplitude", "ramp_slope"]

FloatArray = NDArray[np.float64]


def _pair(time: ArrayLike, estimate: ArrayLike) -> tuple[FloatArray, FloatArray]:
    t = np.asarray(time, dtype=np.float64)
    e = np.asarray(estimate, dtype=np.float64)
    if t.ndim != 1 or e.shape != t.shape:
        raise DimensionError(
            f"time (T,) and estimate (T,): received shapes {t.shape} and {e.shape}"
        )
    check_finite(t, "time")
    return t, e


def _finite(name: str, v: float, positive: bool = False) -> float:
    x = float(v)
    if not np.isfinite(x) or (positive and x <= 0):
        kind = "finite positive" if positive else "finite"
        raise ArgumentError(f"{name}: expected a {kind} number, received {v!r}")
    return x


def ramp_slope(time: ArrayLike, estimate: ArrayLike, t_from: float, t_to: float) -> float | None:
    """Least-squares slope of one estimate channel over ``[t_from, t_to]``.

    Parameters
    ----------
    time : array_like, shape (T,)
    estimate : array_like, shape (T,)
    t_from, t_to : float
        The fitting window (s).

    Returns
    -------
    float or None
        Slope (units of the estimate per second); None with fewer than 2 samples.

    Raises
    ------
    DimensionError
        On inconsistent shapes, non-finite times or bounds, or a non-finite estimate
        sample in the window.
    """
    t, e = _pair(time, estimate)
    a, b = _finite("t_from", t_from), _finite("t_to", t_to)
    sel = (t >= a) & (t <= b)
    if np.count_nonzero(sel) < 2:
        return None
    ts, es = t[sel], e[sel]
    check_finite(es, "estimate in the ramp window")
    tc = ts - ts.mean()
    return float(np.dot(tc, es - es.mean()) / np.dot(tc, tc))


def on_amplitude(
    time: ArrayLike,
    estimate: ArrayLike,
    start: float,
    end: float,
    period: float,
    duty: float,
) -> float | None:
    """Mean of one estimate channel over the second half of every on-phase.

    The fault is on during ``[start + k period, start + (k + duty) period)``; the samples
    with a phase ``(t - start) mod period`` in ``[duty period / 2, duty period)`` and
    ``t < end`` are averaged.

    Parameters
    ----------
    time : array_like, shape (T,)
    estimate : array_like, shape (T,)
    start, end : float
        Fault window (s).
    period : float
        Period (s), > 0.
    duty : float
        On-fraction of the period, in (0, 1].

    Returns
    -------
    float or None
        None when no sample lies in the second half of an on-phase.

    Raises
    ------
    DimensionError
        On inconsistent shapes, non-finite times or parameters, a period that is not
        positive, a duty outside (0, 1], or a non-finite estimate sample averaged.
    ArgumentError
        A period that is not positive or a duty outside (0, 1].
    """
    t, e = _pair(time, estimate)
    s, en = _finite("start", start), _finite("end", end)
    p = _finite("period", period, positive=True)
    d = _finite("duty", duty, positive=True)
    if d > 1.0:
        raise ArgumentError(f"duty: expected a number in (0, 1], received {duty!r}")
    phase = np.mod(t - s, p)
    sel = (t >= s) & (t < en) & (phase >= 0.5 * d * p) & (phase < d * p)
    if not np.any(sel):
        return None
    vals = e[sel]
    check_finite(vals, "estimate in the on-phases")
    return float(np.mean(vals))
