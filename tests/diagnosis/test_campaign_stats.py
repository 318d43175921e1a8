"""Campaign statistics against hand-derived values and scipy."""

import math

import numpy as np
import pytest
from scipy import stats

from coopdiag.diagnosis.campaign_stats import (
    mean_interval,
    roc_curve,
    summarize_campaign,
    wilson_interval,
)
from coopdiag.errors import DimensionError

Z = 1.959963984540054


@pytest.mark.parametrize("n", [1, 10, 100])
def test_wilson_extremes_hand_values(n: int) -> None:
    # For 0 successes the Wilson interval is [0, z^2/(n+z^2)]; for n successes [n/(n+z^2), 1].
    zero = wilson_interval(0, n)
    assert zero.value == 0.0
    assert zero.low == 0.0
    assert zero.high == pytest.approx(Z**2 / (n + Z**2), rel=1e-12)
    full = wilson_interval(n, n)
    assert full.value == 1.0
    assert full.high == 1.0
    assert full.low == pytest.approx(n / (n + Z**2), rel=1e-12)


def test_wilson_midpoint_hand_value() -> None:
    # 5/10: centre 0.5, half-width z*sqrt(0.025 + z^2/400)/(1 + z^2/10).
    e = wilson_interval(5, 10)
    half = Z * math.sqrt(0.025 + Z**2 / 400) / (1 + Z**2 / 10)
    assert (e.low, e.high) == pytest.approx((0.5 - half, 0.5 + half), rel=1e-12)


@pytest.mark.parametrize(("s", "n"), [(-1, 3), (4, 3), (1, -1)])
def test_wilson_rejects_bad_counts(s: int, n: int) -> None:
    with pytest.raises(DimensionError):
        wilson_interval(s, n)


def test_wilson_empty_is_nan() -> None:
    assert math.isnan(wilson_interval(0, 0).value)


def test_mean_interval_matches_scipy() -> None:
    v = np.random.default_rng(3).normal(2.0, 0.5, size=40)
    e = mean_interval(v)
    lo, hi = stats.t.interval(0.95, len(v) - 1, loc=v.mean(), scale=stats.sem(v))
    assert (e.low, e.high) == pytest.approx((lo, hi), rel=1e-12)
    assert e.n == 40


def test_mean_interval_ignores_nan_rejects_inf() -> None:
    assert mean_interval([1.0, np.nan, 3.0]).value == 2.0
    with pytest.raises(DimensionError):
        mean_interval([1.0, np.inf])


def test_roc_hand_example() -> None:
    th, fa, dr = roc_curve([0.1, 0.2, 0.3, 0.4], [0.35, 0.5], thresholds=[0.0, 0.25, 0.45, 1.0])
    np.testing.assert_allclose(th, [0.0, 0.25, 0.45, 1.0])
    np.testing.assert_allclose(fa, [1.0, 0.5, 0.0, 0.0])
    np.testing.assert_allclose(dr, [1.0, 1.0, 0.5, 0.0])
    _, fa, dr = roc_curve([0.1, 0.2], [0.35])
    assert fa[0] == 1.0 and dr[0] == 1.0 and fa[-1] == 0.0 and dr[-1] == 0.0
    assert np.all(np.diff(fa) <= 0) and np.all(np.diff(dr) <= 0)


def _row(**kw: object) -> dict[str, object]:
    base: dict[str, object] = {
        "error": None,
        "faulty": True,
        "fault_detected": True,
        "false_alarms": 0,
        "fault_detection_delay_s": 0.2,
        "actuator": 0,
        "isolated_actuator": 0,
        "fault_magnitude": 5.0,
        "identified_magnitude": 5.0,
    }
    base.update(kw)
    return base


def test_summary_counts() -> None:
    rows = [
        _row(),
        _row(isolated_actuator=1, fault_detection_delay_s=0.4, identified_magnitude=4.0),
        _row(fault_detected=False, fault_detection_delay_s=None, isolated_actuator=None),
        _row(
            faulty=False,
            fault_detected=False,
            actuator=None,
            false_alarms=2,
            fault_detection_delay_s=None,
            isolated_actuator=None,
            fault_magnitude=0.0,
            identified_magnitude=None,
        ),
        _row(error="boom"),
    ]
    s = summarize_campaign(rows)
    assert (s.n_runs, s.n_failed, s.n_faulty, s.n_fault_free) == (5, 1, 3, 1)
    assert s.detection_rate.value == pytest.approx(2 / 3)
    assert s.isolation_rate.value == pytest.approx(1 / 2)
    assert s.false_alarm_rate.value == pytest.approx(1 / 4)
    assert s.detection_delay_s.value == pytest.approx(0.3)
    assert s.estimation_error.value == pytest.approx(0.1)
    d = s.as_dict()
    assert d["detection_rate"]["n"] == 3


def test_summary_rejects_incomplete_rows() -> None:
    with pytest.raises(DimensionError, match="missing keys"):
        summarize_campaign([{"error": None}])


def test_campaign_roc_from_rows() -> None:
    from coopdiag.diagnosis.campaign_stats import campaign_roc

    rows = [
        {"residual_peak_fault_free": 0.1, "residual_peak_fault": None, "faulty": False,
         "threshold": 0.3, "error": None},
        {"residual_peak_fault_free": 0.2, "residual_peak_fault": 0.5, "faulty": True,
         "threshold": 0.5, "error": None},
        {"residual_peak_fault_free": 9.0, "residual_peak_fault": 9.0, "faulty": True,
         "threshold": 0.4, "error": "crashed"},  # an errored run's peaks are left out
    ]
    roc = campaign_roc(rows)
    assert roc is not None
    th, fa, dr = roc_curve([0.1, 0.2], [0.5])  # the rows' peaks, by hand
    np.testing.assert_array_equal(roc.threshold, th)
    np.testing.assert_array_equal(roc.false_alarm_rate, fa)
    np.testing.assert_array_equal(roc.detection_rate, dr)
    assert roc.threshold_in_use == 0.4  # median of 0.3, 0.5, 0.4 (every reported threshold)
    assert set(roc.as_dict()) == {"threshold", "false_alarm_rate", "detection_rate",
                                  "threshold_in_use"}
    none = [{"residual_peak_fault_free": None, "faulty": False, "error": None}]
    assert campaign_roc(none) is None
