"""Detection thresholds: fixed, or set from a nominal (fault-free) run's statistics.

Two documented rules, applied per robot to the filtered residual of a nominal run after the
start-up time:

- ``"mean_std"``: ``threshold = mean + k * std`` (``k = 6`` by default: for a Gaussian
  residual one exceedance in ~10^9 samples; the residual is not Gaussian, so the margin is
  deliberately wide);
- ``"quantile"``: ``threshold = margin * quantile(q)`` (``q = 0.999``, ``margin = 2``).

A threshold set from one nominal run is only as good as that run: for the "no false alarm
in 100 nominal runs" target the threshold is checked on other seeds than the one it was
set from.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation.arrays import check_finite
from coopdiag.errors import ArgumentError, DimensionError

__all__ = ["threshold_from_nominal"]

FloatArray = NDArray[np.float64]


def threshold_from_nominal(
    residual: ArrayLike,
    time: ArrayLike,
    *,
    rule: Literal["mean_std", "quantile"] = "mean_std",
    k: float = 6.0,
    quantile: float = 0.999,
    margin: float = 2.0,
    startup: float = 5.0,
) -> FloatArray:
    """Per-robot thresholds from a nominal run's residual statistics.

    Parameters
    ----------
    residual : array_like, shape (T, R)
        Filtered residual of a fault-free run.
    time : array_like, shape (T,)
        Sample times (s).
    rule : {"mean_std", "quantile"}
        See the module docstring.
    k : float
        Number of standard deviations (``"mean_std"``).
    quantile : float
        Quantile in (0, 1) (``"quantile"``).
    margin : float
        Factor applied to the quantile (``"quantile"``).
    startup : float
        Samples before this time (s) are ignored.

    Returns
    -------
    ndarray, shape (R,)
        Strictly positive thresholds.

    Raises
    ------
    DimensionError
        On inconsistent shapes, non-finite values, bad parameters, or no sample after the
        start-up.
    ArgumentError
        A bad ``rule``, ``k``, ``quantile`` or ``margin``.
    """
    r = np.asarray(residual, dtype=np.float64)
    t = np.asarray(time, dtype=np.float64)
    if r.ndim != 2 or t.ndim != 1 or r.shape[0] != t.shape[0]:
        raise DimensionError(
            f"residual (T, R) and time (T,): received shapes {r.shape} and {t.shape}"
        )
    check_finite(r, "residual")
    check_finite(t, "time")
    keep = t >= startup
    if not np.any(keep):
        raise DimensionError(
            f"startup: {startup} s leaves no sample (the run ends at {t[-1] if t.size else 0} s);"
            " use a longer nominal run or a shorter start-up"
        )
    rr = r[keep]
    if rule == "mean_std":
        if not (math.isfinite(k) and k > 0):
            raise ArgumentError(f"k: expected a finite positive number, received {k!r}")
        th = rr.mean(axis=0) + k * rr.std(axis=0)
    elif rule == "quantile":
        if not (0.0 < quantile < 1.0):
            raise ArgumentError(f"quantile: expected a number in (0, 1), received {quantile!r}")
        if not (math.isfinite(margin) and margin > 0):
            raise ArgumentError(f"margin: expected a finite positive number, received {margin!r}")
        th = margin * np.quantile(rr, quantile, axis=0)
    else:
        raise ArgumentError(f"rule: expected 'mean_std' or 'quantile', received {rule!r}")
    tiny = np.finfo(np.float64).tiny
    return np.asarray(np.maximum(th, tiny), dtype=np.float64)
