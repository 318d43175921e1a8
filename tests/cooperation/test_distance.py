"""The compiled 2-D distance (cooperation/_distance.py) against math.hypot."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopdiag.cooperation._distance import dist2d

finite = st.floats(allow_nan=False, allow_infinity=False, allow_subnormal=True)


@settings(max_examples=400, deadline=None)  # the first call compiles dist2d
@given(finite, finite)
def test_equals_hypot_to_two_ulp_over_the_whole_float_range(dx: float, dy: float) -> None:
    h = math.hypot(dx, dy)
    got = dist2d(dx, dy)
    if math.isinf(h):  # the length itself beyond the float range
        assert got == h
    else:
        assert abs(got - h) <= 2 * math.ulp(h)


@pytest.mark.parametrize("dx, dy", [
    (3.0, 4.0), (1e-160, 1e-160), (5e-324, 0.0), (1e200, 1e200), (1.7e308, 1.7e308),
    (0.0, 0.0), (-3.0, -4.0), (math.inf, 1.0), (1.0, -math.inf), (math.nan, 1.0),
    (math.inf, math.nan),
])
def test_extremes_and_non_finite_as_hypot(dx: float, dy: float) -> None:
    # squares that underflow or overflow (or are not finite) take hypot itself
    h = math.hypot(dx, dy)
    got = dist2d(dx, dy)
    if math.isnan(h):
        assert math.isnan(got)
    else:
        assert got == pytest.approx(h, rel=4e-16, abs=0.0)


def test_unit_invariance_of_a_tiny_and_a_huge_scale() -> None:
    rng = np.random.default_rng(3)
    v = rng.standard_normal((200, 2))
    for scale in (1e-200, 1e-150, 1.0, 1e150, 1e200):
        got = np.array([dist2d(scale * x, scale * y) for x, y in v])
        np.testing.assert_allclose(got / scale, np.hypot(v[:, 0], v[:, 1]), rtol=5e-16)
