"""Residual evaluation: the filtered norm of the output error, and alarms.

The residual of robot i is ``r_i(t)``, a first-order low-pass (time constant ``tau``) of
``||e_y,i(t)||`` with ``e_y = x_hat C^T - y`` the UIO output error of (16)-(17). It is
discretized exactly for a held input:

``r_k = r_{k-1} + a (||e_y,k|| - r_{k-1})``,  ``a = 1 - exp(-dt / tau)``,  ``r_{-1} = 0``.

The engine evaluates the same recursion online at every integration step (so the stored
residual does not depend on ``store_every``); :func:`filter_residual` is the offline twin.
An alarm needs the residual above its threshold for ``persistence`` seconds in a row
(:func:`persistent_alarm`), so that one noise spike does not count.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import lfilter

from coopdiag._validation.arrays import check_finite
from coopdiag.errors import ArgumentError, DimensionError

__all__ = ["filter_gain", "filter_residual", "output_error_norm", "persistent_alarm"]

FloatArray = NDArray[np.float64]


def filter_gain(dt: float, time_constant: float) -> float:
    """Gain ``a = 1 - exp(-dt / tau)`` of the exact first-order residual filter.

    Parameters
    ----------
    dt : float
        Sample interval (s), > 0.
    time_constant : float
        Filter time constant tau (s), > 0.

    Returns
    -------
    float
        The gain in (0, 1).

    Raises
    ------
    ArgumentError
        If either argument is not a finite positive number.
    """
    for name, v in (("dt", dt), ("time_constant", time_constant)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ArgumentError(f"{name}: expected a finite positive number, received {v!r}")
    return 1.0 - math.exp(-dt / time_constant)


def output_error_norm(estimate: ArrayLike, output: ArrayLike, C: ArrayLike) -> FloatArray:
    """Norm of the output error ``||x_hat C^T - y||`` over the last axis.

    Parameters
    ----------
    estimate : array_like, shape (..., n)
        State estimates.
    output : array_like, shape (..., p)
        Measurements.
    C : array_like, shape (p, n)
        Output matrix.

    Returns
    -------
    ndarray, shape (...)

    Raises
    ------
    DimensionError
        On inconsistent shapes or non-finite values.
    """
    x = np.asarray(estimate, dtype=np.float64)
    y = np.asarray(output, dtype=np.float64)
    Cm = np.asarray(C, dtype=np.float64)
    if Cm.ndim != 2 or x.shape[-1:] != (Cm.shape[1],) or y.shape[-1:] != (Cm.shape[0],):
        raise DimensionError(
            f"estimate (..., n), output (..., p), C (p, n): received {x.shape}, {y.shape}, "
            f"{Cm.shape}"
        )
    e = x @ Cm.T - y
    check_finite(e, "output error")
    return np.asarray(np.linalg.norm(e, axis=-1), dtype=np.float64)


def filter_residual(raw: ArrayLike, dt: float, time_constant: float) -> FloatArray:
    """First-order low-pass of a raw residual along axis 0 (the recursion above).

    Parameters
    ----------
    raw : array_like, shape (T, ...)
        Unfiltered residual, one row per sample.
    dt : float
        Sample interval (s).
    time_constant : float
        Filter time constant (s).

    Returns
    -------
    ndarray, shape (T, ...)

    Raises
    ------
    DimensionError
        On non-finite input or bad parameters.
    ArgumentError
        A bad parameter.
    """
    a = filter_gain(dt, time_constant)
    r = np.asarray(raw, dtype=np.float64)
    check_finite(r, "raw")
    if r.ndim == 0:
        raise DimensionError("raw: expected at least one axis (time), received a scalar")
    return np.asarray(lfilter([a], [1.0, -(1.0 - a)], r, axis=0), dtype=np.float64)


def persistent_alarm(
    residual: ArrayLike, threshold: ArrayLike, dt: float, persistence: float
) -> NDArray[np.bool_]:
    """Alarm when the residual has exceeded its threshold for ``persistence`` seconds.

    With ``n = max(1, round(persistence / dt) + 1)`` samples, the alarm at sample k is on
    when samples ``k - n + 1 .. k`` are all above the threshold (causal: the alarm is
    raised ``persistence`` after the first exceedance). "Above" is strict: a residual
    exactly equal to its threshold does not count.

    Parameters
    ----------
    residual : array_like, shape (T, ...)
        Filtered residual.
    threshold : array_like
        Broadcasts against one sample ``residual[k]`` (e.g. shape (R,)); not NaN
        (``+inf`` never alarms).
    dt : float
        Sample interval (s).
    persistence : float
        Required time above threshold (s), >= 0.

    Returns
    -------
    ndarray of bool, shape (T, ...)

    Raises
    ------
    DimensionError
        On bad parameters or shapes, a non-finite residual, or a NaN threshold (either
        would silently give "no alarm").
    ArgumentError
        A bad ``persistence``.
    """
    r = np.asarray(residual, dtype=np.float64)
    th = np.asarray(threshold, dtype=np.float64)
    if r.ndim == 0:
        raise DimensionError("residual: expected a time axis, received a scalar")
    check_finite(r, "residual")
    if np.any(np.isnan(th)):
        raise DimensionError(
            f"threshold: expected numbers (finite, or +inf to disable alarms), received NaN "
            f"in {th.tolist() if th.size <= 10 else f'an array of shape {th.shape}'}"
        )
    if not (math.isfinite(persistence) and persistence >= 0):
        raise ArgumentError(
            f"persistence: expected a finite non-negative number, received {persistence!r}"
        )
    filter_gain(dt, 1.0)  # validates dt
    try:
        above = r > th
    except ValueError:
        raise DimensionError(
            f"threshold: shape {th.shape} does not broadcast against samples {r.shape[1:]}"
        ) from None
    n = max(1, round(persistence / dt) + 1) if persistence > 0 else 1
    if n == 1:
        return np.asarray(above, dtype=bool)
    # length of the current run of True samples, vectorized over the trailing axes
    T = above.shape[0]
    idx = np.arange(T).reshape((T,) + (1,) * (above.ndim - 1))
    last_false = np.where(~above, idx, -1)
    last_false = np.maximum.accumulate(last_false, axis=0)
    run = idx - last_false
    return np.asarray(run >= n, dtype=bool)
