"""Thresholds from nominal statistics against hand values."""

import numpy as np
import pytest

from coopdiag.diagnosis.thresholds import threshold_from_nominal
from coopdiag.errors import ArgumentError, DimensionError


def test_mean_std_rule_ignores_startup():
    t = np.arange(6.0)
    r = np.array([[100.0, 100.0], [1, 2], [3, 2], [1, 2], [3, 2], [1, 2]])
    th = threshold_from_nominal(r, t, rule="mean_std", k=2.0, startup=1.0)
    # robot 0: samples 1,3,1,3,1 -> mean 1.8, std 0.9798 ; robot 1: constant 2 -> std 0
    np.testing.assert_allclose(th, [1.8 + 2 * np.std([1, 3, 1, 3, 1]), 2.0])


def test_quantile_rule():
    t = np.arange(101.0)
    r = np.arange(101.0)[:, None]
    th = threshold_from_nominal(r, t, rule="quantile", quantile=0.5, margin=2.0, startup=0.0)
    np.testing.assert_allclose(th, [100.0])


def test_bad_input():
    t = np.arange(3.0)
    with pytest.raises(DimensionError, match="startup"):
        threshold_from_nominal(np.ones((3, 1)), t, startup=10.0)
    with pytest.raises(DimensionError):
        threshold_from_nominal(np.ones((3,)), t)
    with pytest.raises(ArgumentError, match="rule"):
        threshold_from_nominal(np.ones((3, 1)), t, rule="max", startup=0.0)  # type: ignore[arg-type]
