"""Size estimates by fault kind on hand-made series: a ramp's slope, an on-amplitude."""

import numpy as np
import pytest

from coopdiag.diagnosis.identification import on_amplitude, ramp_slope
from coopdiag.errors import ArgumentError, DimensionError

T = np.round(np.arange(0, 20.0 + 1e-9, 0.01), 10)


@pytest.mark.parametrize("slope", [2.0, -0.7])
def test_ramp_slope_recovers_a_line_and_ignores_noise_on_average(slope):
    line = 1.5 + slope * T
    assert ramp_slope(T, line, 3.0, 5.0) == pytest.approx(slope, rel=1e-12)
    # least squares: zero-mean noise symmetric about the window's centre does not bias it
    wiggle = line + 0.3 * np.cos(2 * np.pi * (T - 4.0))  # even about t = 4, window [3, 5]
    assert ramp_slope(T, wiggle, 3.0, 5.0) == pytest.approx(slope, abs=1e-9)
    assert ramp_slope(T, line, 3.0, 3.005) is None  # a single sample


def test_on_amplitude_averages_the_second_half_of_each_on_phase():
    start, period, duty, amp = 2.0, 4.0, 0.5, 3.0
    phase = np.mod(T - start, period)
    on = (start <= T) & (phase < duty * period)
    # the estimate rises with a lag after every switch-on and decays when off
    est = np.where(on, amp * (1 - np.exp(-5.0 * phase)), 0.0)
    got = on_amplitude(T, est, start, 20.0, period, duty)
    # hand value: mean of amp (1 - e^{-5 s}) over s in [1, 2): amp (1 - (e^-5 - e^-10) / 5)
    assert got == pytest.approx(amp * (1 - (np.exp(-5) - np.exp(-10)) / 5), rel=2e-3)
    assert on_amplitude(T, np.where(on, amp, 0.0), start, 20.0, period, duty) == amp
    assert on_amplitude(T, est, 30.0, 40.0, period, duty) is None


def test_identification_rejects_bad_input():
    with pytest.raises(ArgumentError, match="duty"):
        on_amplitude(T, T, 0.0, 1.0, 1.0, 1.5)
    with pytest.raises(ArgumentError, match="period: expected a finite positive"):
        on_amplitude(T, T, 0.0, 1.0, 0.0, 0.5)
    with pytest.raises(DimensionError, match="estimate"):
        ramp_slope(T, T[:-1], 0.0, 1.0)
    bad = T.copy()
    bad[150] = np.nan
    with pytest.raises(DimensionError, match="estimate in the ramp window"):
        ramp_slope(T, bad, 1.0, 2.0)
