"""Statistics of a Monte-Carlo fault campaign: rates and means with confidence intervals, ROC.

Pure functions of the per-run rows (plain dicts, one per run) that a campaign produces.
Intervals are two-sided at level ``1 - alpha`` (default 95 %):

* rates (detection, false alarm, isolation): Wilson score interval, which stays inside
  [0, 1] and is sensible for 0 or n successes;
* means (detection delay, estimation error): Student-t interval on the sample mean.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats

from coopdiag._validation.arrays import as_vector
from coopdiag.errors import ArgumentError, DimensionError

__all__ = [
    "ROW_SCHEMA",
    "CampaignROC",
    "CampaignSummary",
    "Estimate",
    "campaign_roc",
    "mean_interval",
    "roc_curve",
    "row_problem",
    "summarize_campaign",
    "wilson_interval",
]


@dataclass(frozen=True)
class Estimate:
    """A point estimate with its confidence interval.

    Attributes
    ----------
    value : float
        Point estimate (NaN when there is no data).
    low, high : float
        Interval bounds (NaN when undefined).
    n : int
        Number of observations it rests on.
    """

    value: float
    low: float
    high: float
    n: int

    def as_dict(self) -> dict[str, float | int | None]:
        """Return a JSON-ready dict (NaN becomes None)."""

        def clean(v: float) -> float | None:
            return None if math.isnan(v) else float(v)

        return {
            "value": clean(self.value),
            "low": clean(self.low),
            "high": clean(self.high),
            "n": self.n,
        }


def _check_alpha(alpha: float) -> None:
    if not (0.0 < alpha < 1.0):
        raise ArgumentError(f"alpha: expected a number in (0, 1), received {alpha!r}")


def wilson_interval(successes: int, n: int, alpha: float = 0.05) -> Estimate:
    """Rate ``successes / n`` with its Wilson score interval.

    Parameters
    ----------
    successes : int
        Number of successes, ``0 <= successes <= n``.
    n : int
        Number of trials (0 gives NaN estimates).
    alpha : float
        One minus the confidence level.

    Returns
    -------
    Estimate

    Raises
    ------
    DimensionError
        If the counts are negative or ``successes > n``, or ``alpha`` is outside (0, 1).
    ArgumentError
        ``alpha`` outside (0, 1).
    """
    _check_alpha(alpha)
    if n < 0 or successes < 0 or successes > n:
        raise DimensionError(f"expected 0 <= successes <= n, received successes={successes}, n={n}")
    if n == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    z = float(stats.norm.ppf(1.0 - alpha / 2.0))
    p = successes / n
    denom = 1.0 + z**2 / n
    centre = (p + z**2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / denom
    # At 0 or n successes the bound is exactly 0 or 1 (centre - half cancels analytically).
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return Estimate(p, low, high, n)


def mean_interval(values: ArrayLike, alpha: float = 0.05) -> Estimate:
    """Sample mean with its Student-t confidence interval; NaN entries are ignored.

    Parameters
    ----------
    values : array_like, shape (n,)
        Observations.
    alpha : float
        One minus the confidence level.

    Returns
    -------
    Estimate
        NaN value for no data; NaN bounds for a single observation.

    Raises
    ------
    DimensionError
        If ``values`` is not 1-D or contains inf, or ``alpha`` is outside (0, 1).
    ArgumentError
        ``alpha`` outside (0, 1).
    """
    _check_alpha(alpha)
    v = as_vector(values, "values", finite=False)
    if np.any(np.isinf(v)):
        raise DimensionError("values: expected finite numbers or NaN, received inf")
    v = v[~np.isnan(v)]
    n = int(v.size)
    if n == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    m = float(v.mean())
    if n == 1:
        return Estimate(m, math.nan, math.nan, 1)
    se = float(v.std(ddof=1)) / math.sqrt(n)
    t = float(stats.t.ppf(1.0 - alpha / 2.0, n - 1))
    return Estimate(m, m - t * se, m + t * se, n)


@dataclass(frozen=True)
class CampaignSummary:
    """Summary of a campaign's rows.

    Attributes
    ----------
    n_runs, n_failed, n_faulty, n_fault_free : int
        Counts of runs: all, failed with an error, with a fault, without.
    detection_rate : Estimate
        Share of faulty runs whose fault was detected.
    false_alarm_rate : Estimate
        Share of successful runs with at least one alarm outside a fault window.
    isolation_rate : Estimate
        Share of detected faults isolated to the right actuator.
    detection_delay_s : Estimate
        Mean detection delay over detected faults (s).
    estimation_error : Estimate
        Mean relative error ``|identified - true| / |true|`` of the fault size.
    """

    n_runs: int
    n_failed: int
    n_faulty: int
    n_fault_free: int
    detection_rate: Estimate
    false_alarm_rate: Estimate
    isolation_rate: Estimate
    detection_delay_s: Estimate
    estimation_error: Estimate

    def as_dict(self) -> dict[str, Any]:
        """Return a JSON-ready dict."""
        out: dict[str, Any] = {
            "n_runs": self.n_runs,
            "n_failed": self.n_failed,
            "n_faulty": self.n_faulty,
            "n_fault_free": self.n_fault_free,
        }
        for name in (
            "detection_rate",
            "false_alarm_rate",
            "isolation_rate",
            "detection_delay_s",
            "estimation_error",
        ):
            out[name] = getattr(self, name).as_dict()
        return out


def _num(row: Mapping[str, Any], key: str) -> float:
    v = row.get(key)
    if v is None:
        return math.nan
    return float(v)


#: Keys of a finished run's row and the JSON types each may hold (None: not applicable).
ROW_SCHEMA: dict[str, tuple[type, ...]] = {
    "faulty": (bool,),
    "fault_detected": (bool, type(None)),
    "false_alarms": (int, type(None)),
    "fault_detection_delay_s": (int, float, type(None)),
    "actuator": (int, type(None)),
    "isolated_actuator": (int, type(None)),
    "fault_magnitude": (int, float, type(None)),
    "identified_magnitude": (int, float, type(None)),
}


def row_problem(row: Any) -> str | None:
    """What is wrong with one campaign row (None if it is a valid row).

    A row is a dict with an integer ``run_id`` and an ``error`` that is None (a finished
    run: every key of :data:`ROW_SCHEMA` present with one of its types; booleans are not
    counted as integers) or a string (a failed run: nothing more needed).
    """
    if not isinstance(row, Mapping):
        return f"not a row (a {type(row).__name__})"
    if "run_id" in row and (isinstance(row["run_id"], bool) or not isinstance(row["run_id"],
                                                                              int)):
        return f"run_id {row['run_id']!r}: expected an integer"
    if "error" not in row:
        return "missing keys ['error']"
    if isinstance(row["error"], str):
        return None
    if row["error"] is not None:
        return f"error {row['error']!r}: expected null or a message"
    missing = [k for k in ROW_SCHEMA if k not in row]
    if missing:
        return f"missing keys {missing}"
    for k, types in ROW_SCHEMA.items():
        v = row[k]
        if (isinstance(v, bool) and bool not in types) or not isinstance(v, types):
            names = "/".join("null" if t is type(None) else t.__name__ for t in types)
            return f"{k} {v!r}: expected {names}"
    return None


def summarize_campaign(rows: Sequence[Mapping[str, Any]], alpha: float = 0.05) -> CampaignSummary:
    """Summarize per-run rows into rates and means with confidence intervals.

    Parameters
    ----------
    rows : sequence of mapping
        One mapping per run with the keys ``error`` (None or a message), ``faulty``
        (bool), ``fault_detected`` (bool), ``false_alarms`` (int),
        ``fault_detection_delay_s``, ``actuator`` (true actuator or None),
        ``isolated_actuator``, ``fault_magnitude`` and ``identified_magnitude``.
    alpha : float
        One minus the confidence level.

    Returns
    -------
    CampaignSummary

    Raises
    ------
    DimensionError
        If a row lacks one of the keys above.
    """
    for i, row in enumerate(rows):
        problem = row_problem(row)
        if problem:
            raise DimensionError(f"rows[{i}]: {problem}")
    ok = [r for r in rows if not r["error"]]
    faulty = [r for r in ok if r["faulty"]]
    detected = [r for r in faulty if r["fault_detected"]]
    isolated = [r for r in detected if r["isolated_actuator"] == r["actuator"]]
    with_false_alarm = [r for r in ok if int(r["false_alarms"] or 0) > 0]
    rel_err = [
        abs(_num(r, "identified_magnitude") - _num(r, "fault_magnitude"))
        / abs(_num(r, "fault_magnitude"))
        for r in detected
        if _num(r, "fault_magnitude") != 0.0
    ]
    return CampaignSummary(
        n_runs=len(rows),
        n_failed=len(rows) - len(ok),
        n_faulty=len(faulty),
        n_fault_free=len(ok) - len(faulty),
        detection_rate=wilson_interval(len(detected), len(faulty), alpha),
        false_alarm_rate=wilson_interval(len(with_false_alarm), len(ok), alpha),
        isolation_rate=wilson_interval(len(isolated), len(detected), alpha),
        detection_delay_s=mean_interval(
            [_num(r, "fault_detection_delay_s") for r in detected], alpha
        ),
        estimation_error=mean_interval(rel_err, alpha),
    )


def roc_curve(
    fault_free_peaks: ArrayLike, faulty_peaks: ArrayLike, thresholds: ArrayLike | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """ROC-style curve of a residual test over thresholds.

    A run raises an alarm at threshold ``J`` if its residual peak exceeds ``J``. The
    false-alarm rate at ``J`` is the share of fault-free peaks (residual maxima over
    fault-free time) above ``J``; the detection rate the share of faulty peaks (maxima
    over a fault window) above ``J``.

    Parameters
    ----------
    fault_free_peaks : array_like, shape (a,)
        Residual maxima over fault-free time, one per run (NaN ignored).
    faulty_peaks : array_like, shape (b,)
        Residual maxima over fault windows, one per faulty run (NaN ignored).
    thresholds : array_like, optional
        Thresholds to evaluate; default: every distinct peak, plus 0 and above the max.

    Returns
    -------
    thresholds, false_alarm_rate, detection_rate : ndarray
        Thresholds ascending and the two rates at each (both non-increasing).

    Raises
    ------
    DimensionError
        If no finite peak is given or the inputs are not 1-D.
    """
    a = as_vector(fault_free_peaks, "fault_free_peaks", finite=False)
    b = as_vector(faulty_peaks, "faulty_peaks", finite=False)
    a = a[np.isfinite(a)]
    b = b[np.isfinite(b)]
    if a.size == 0 and b.size == 0:
        raise DimensionError("roc_curve: expected at least one finite residual peak, received none")
    if thresholds is None:
        allp = np.concatenate([a, b])
        th = np.unique(np.concatenate([[0.0], allp, [allp.max() * 1.01 + 1e-12]]))
    else:
        th = np.sort(as_vector(thresholds, "thresholds"))
    fa = (a[None, :] > th[:, None]).mean(axis=1) if a.size else np.full(th.shape, np.nan)
    dr = (b[None, :] > th[:, None]).mean(axis=1) if b.size else np.full(th.shape, np.nan)
    return th, fa, dr


@dataclass(frozen=True)
class CampaignROC:
    """The ROC of a campaign's residual test and the threshold the runs used.

    Attributes
    ----------
    threshold, false_alarm_rate, detection_rate : ndarray
        As :func:`roc_curve` returns them.
    threshold_in_use : float or None
        Median of the runs' ``threshold`` (None when no run reports one).
    """

    threshold: NDArray[np.float64]
    false_alarm_rate: NDArray[np.float64]
    detection_rate: NDArray[np.float64]
    threshold_in_use: float | None

    def as_dict(self) -> dict[str, Any]:
        """The ``roc`` record of a campaign store (arrays as they are)."""
        return {"threshold": self.threshold, "false_alarm_rate": self.false_alarm_rate,
                "detection_rate": self.detection_rate, "threshold_in_use": self.threshold_in_use}


def campaign_roc(rows: Sequence[Mapping[str, Any]]) -> CampaignROC | None:
    """The ROC of the campaign's rows (:data:`ROW_SCHEMA`), or None without a finite peak.

    Rows with an ``error`` are left out; the fault-free peaks are every run's
    ``residual_peak_fault_free``, the faulty peaks the faulty runs' ``residual_peak_fault``
    (None = not measured).

    Parameters
    ----------
    rows : sequence of mapping

    Returns
    -------
    CampaignROC or None
    """
    ok = [r for r in rows if not r.get("error")]
    free = [r.get("residual_peak_fault_free") for r in ok]
    fault = [r.get("residual_peak_fault") for r in ok if r.get("faulty")]
    a = np.array([np.nan if v is None else float(v) for v in free], dtype=np.float64)
    b = np.array([np.nan if v is None else float(v) for v in fault], dtype=np.float64)
    if not (np.any(np.isfinite(a)) or np.any(np.isfinite(b))):
        return None
    th, fa, dr = roc_curve(a, b)
    used = [float(r["threshold"]) for r in rows if r.get("threshold") is not None]
    return CampaignROC(th, fa, dr, float(np.median(used)) if used else None)
