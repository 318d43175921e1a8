"""Fault and disturbance profiles against hand values."""

import math

import numpy as np
import pytest

from coopdiag.errors import DimensionError
from coopdiag.simulation.profiles import disturbance_signal, fault_profile, fault_signal
from coopdiag.simulation.scenario import DisturbanceConfig, FaultConfig, Sinusoid

T = np.array([0.0, 0.99, 1.0, 1.5, 2.0, 2.5, 3.0, 3.49, 3.5, 4.0, 6.0])


def test_abrupt():
    f = FaultConfig(kind="abrupt", magnitude=5.0, start=1.0, end=3.5)
    np.testing.assert_array_equal(fault_profile(f, T), [0, 0, 5, 5, 5, 5, 5, 5, 0, 0, 0])


def test_ramp_is_incipient():
    f = FaultConfig(kind="ramp", magnitude=4.0, start=1.0, ramp_time=2.0)
    np.testing.assert_allclose(fault_profile(f, T),
                               [0, 0, 0, 1, 2, 3, 4, 4, 4, 4, 4])


def test_intermittent():
    f = FaultConfig(kind="intermittent", magnitude=-2.0, start=1.0, period=2.0, duty=0.25,
                    end=5.0)
    # on during [1, 1.5), [3, 3.5), off from 5
    np.testing.assert_array_equal(fault_profile(f, T), [0, 0, -2, 0, 0, 0, -2, -2, 0, 0, 0])


def test_fault_signal_sums_and_places():
    faults = [FaultConfig(robot=1, actuator=2, magnitude=1.0, start=0.0),
              FaultConfig(robot=1, actuator=2, magnitude=0.5, start=2.0)]
    s = fault_signal(faults, 3, 3, T)
    assert s.shape == (T.size, 3, 3)
    np.testing.assert_allclose(s[:, 1, 2], np.where(T >= 2.0, 1.5, 1.0))
    assert np.count_nonzero(s[:, [0, 2]]) == 0
    with pytest.raises(DimensionError, match="robot 1"):
        fault_signal(faults, 1, 3, T)


def test_paper_disturbance_values():
    cfg = DisturbanceConfig(amplitude=0.2, sinusoids=[
        Sinusoid(channel=0, amplitude=1.0, frequency=0.5),
        Sinusoid(channel=0, amplitude=0.5, frequency=2.1),
        Sinusoid(channel=1, amplitude=1.0, frequency=0.3, phase=math.pi / 2),
    ])
    t = np.array([0.0, 1.0, 2.0])
    d = disturbance_signal(cfg, 2, 2, t, np.random.default_rng(0))
    np.testing.assert_allclose(d[:, 0, 0], 0.2 * (np.sin(0.5 * t) + 0.5 * np.sin(2.1 * t)))
    np.testing.assert_allclose(d[:, 1, 1], 0.2 * np.cos(0.3 * t), atol=1e-15)
    with pytest.raises(DimensionError, match="channel"):
        disturbance_signal(DisturbanceConfig(sinusoids=[Sinusoid(channel=2)]), 1, 2, t,
                           np.random.default_rng(0))


def test_band_limited_noise_statistics_and_seed():
    cfg = DisturbanceConfig(amplitude=1.0, noise_std=0.3, noise_bandwidth=2.0)
    t = np.arange(200_000) * 0.005
    d1 = disturbance_signal(cfg, 1, 2, t, np.random.default_rng(5))
    d2 = disturbance_signal(cfg, 1, 2, t, np.random.default_rng(5))
    np.testing.assert_array_equal(d1, d2)
    # stationary std 0.3 and lag-1 correlation exp(-2 pi fc h)
    assert d1.std() == pytest.approx(0.3, rel=0.05)
    x = d1[:, 0, 0]
    rho = np.corrcoef(x[:-1], x[1:])[0, 1]
    assert rho == pytest.approx(math.exp(-2 * math.pi * 2.0 * 0.005), abs=0.005)
