"""Residual filter and persistent alarms against hand-computed values."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopdiag.diagnosis.residuals import (
    filter_gain,
    filter_residual,
    output_error_norm,
    persistent_alarm,
)
from coopdiag.errors import ArgumentError, DimensionError


def test_filter_gain_is_exact_discretization():
    assert filter_gain(0.01, 0.1) == pytest.approx(1 - math.exp(-0.1))
    with pytest.raises(ArgumentError, match="time_constant"):
        filter_gain(0.01, 0.0)
    with pytest.raises(ArgumentError, match="dt"):
        filter_gain(float("nan"), 1.0)


def test_step_response_matches_closed_form():
    a = filter_gain(0.01, 0.1)
    r = filter_residual(np.ones(50), 0.01, 0.1)
    k = np.arange(50)
    np.testing.assert_allclose(r, 1 - (1 - a) ** (k + 1), rtol=1e-12)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(0, 10), min_size=1, max_size=40), st.floats(0.05, 2.0))
def test_filter_equals_the_recursion(values, tau):
    raw = np.array(values)
    a = filter_gain(0.01, tau)
    expected, prev = [], 0.0
    for v in raw:
        prev = prev + a * (v - prev)
        expected.append(prev)
    np.testing.assert_allclose(filter_residual(raw, 0.01, tau), expected, rtol=1e-10, atol=1e-12)


def test_output_error_norm():
    C = np.eye(2)
    x = np.array([[3.0, 4.0], [1.0, 1.0]])
    y = np.zeros((2, 2))
    np.testing.assert_allclose(output_error_norm(x, y, C), [5.0, math.sqrt(2)])
    with pytest.raises(DimensionError):
        output_error_norm(x, np.zeros((2, 3)), C)


def test_persistence_requires_consecutive_samples():
    r = np.array([0, 2, 0, 2, 2, 2, 2, 0, 2], dtype=float)
    # persistence 0.02 s at dt 0.01 -> 3 consecutive samples above
    al = persistent_alarm(r, 1.0, 0.01, 0.02)
    np.testing.assert_array_equal(al, [0, 0, 0, 0, 0, 1, 1, 0, 0])
    # no persistence: plain threshold
    np.testing.assert_array_equal(persistent_alarm(r, 1.0, 0.01, 0.0), r > 1.0)


def test_persistence_per_robot_threshold():
    r = np.array([[2.0, 0.5], [2.0, 0.7], [2.0, 0.9]])
    al = persistent_alarm(r, np.array([1.0, 0.6]), 0.01, 0.01)
    np.testing.assert_array_equal(al, [[0, 0], [1, 0], [1, 1]])
    with pytest.raises(DimensionError, match="broadcast"):
        persistent_alarm(r, np.ones(3), 0.01, 0.0)


def test_filter_residual_rejects_non_finite_input():
    raw = np.ones(10)
    raw[4] = np.nan
    with pytest.raises(DimensionError, match=r"raw: expected finite values.*index \(4,\)"):
        filter_residual(raw, 0.01, 0.1)
    raw[4] = np.inf
    with pytest.raises(DimensionError, match="raw: expected finite values"):
        filter_residual(raw, 0.01, 0.1)
    with pytest.raises(DimensionError, match="scalar"):
        filter_residual(1.0, 0.01, 0.1)
    with pytest.raises(ArgumentError, match="time_constant"):
        filter_residual(np.ones(3), 0.01, -1.0)


def test_residual_exactly_at_threshold_does_not_alarm():
    # the alarm condition is strict, r > threshold: a tie is not an exceedance
    r = np.array([1.0, 1.0, 1.0, np.nextafter(1.0, 2.0)])
    np.testing.assert_array_equal(persistent_alarm(r, 1.0, 0.01, 0.0), [0, 0, 0, 1])
    np.testing.assert_array_equal(persistent_alarm(r, 1.0, 0.01, 0.01), [0, 0, 0, 0])
    np.testing.assert_array_equal(
        persistent_alarm(np.full((3, 2), 0.5), np.array([0.5, 0.4]), 0.01, 0.0),
        [[0, 1], [0, 1], [0, 1]],
    )


def test_persistent_alarm_rejects_nan_residual_and_threshold():
    r = np.array([0.0, 2.0, 2.0, 2.0])
    with pytest.raises(DimensionError, match=r"threshold: expected numbers.*NaN"):
        persistent_alarm(r, float("nan"), 0.01, 0.0)
    with pytest.raises(DimensionError, match="threshold"):
        persistent_alarm(r[:, None] * np.ones(2), np.array([1.0, np.nan]), 0.01, 0.0)
    r_nan = r.copy()
    r_nan[2] = np.nan
    with pytest.raises(DimensionError, match="residual: expected finite values"):
        persistent_alarm(r_nan, 1.0, 0.01, 0.01)
    with pytest.raises(ArgumentError, match="persistence"):
        persistent_alarm(r, 1.0, 0.01, -0.1)
    with pytest.raises(ArgumentError, match="dt"):
        persistent_alarm(r, 1.0, 0.0, 0.1)
    # +inf disables the alarm (documented), it is not an error
    assert not persistent_alarm(r, np.inf, 0.01, 0.0).any()
