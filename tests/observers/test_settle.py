"""The observer settle check: slowest mode, time constant, warning and refusal."""

import math

import numpy as np
import pytest

from coopdiag.errors import ArgumentError, SlowObserverError
from coopdiag.observers import design_uio, settle_check

A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, -2.0, -3.0]])
DX = np.array([[0.0], [0.0], [1.0]])


@pytest.mark.parametrize("slow", [-0.2, -0.01, -1e-6])
def test_slowest_placed_pole_gives_the_time_constant(slow):
    uio = design_uio(A, np.eye(3), DX, poles=[slow, -3.0, -4.0])
    rep = settle_check(uio)
    # hand value: the slowest placed pole, tau = -1 / pole, 5 % settling ln(20) tau
    assert rep.slowest.real == pytest.approx(slow, rel=1e-6)
    assert rep.time_constant == pytest.approx(-1.0 / slow, rel=1e-6)
    assert rep.settle_5pct == pytest.approx(math.log(20.0) / -slow, rel=1e-6)
    assert rep.warning(rep.settle_5pct * 1.01) is None
    msg = rep.warning(rep.settle_5pct / 2)
    assert msg is not None and f"time constant {rep.time_constant:.4g} s" in msg


def test_refused_beyond_max_settle_with_the_time_constant_and_the_fix():
    uio = design_uio(A, np.eye(3), DX, poles=[-1e-6, -3.0, -4.0])
    with pytest.raises(SlowObserverError, match=r"time constant 1e\+06 s.*observer\.max_settle"):
        settle_check(uio, max_settle=1000.0)
    assert settle_check(uio, max_settle=1e7).time_constant == pytest.approx(1e6, rel=1e-6)
    with pytest.raises(ArgumentError, match="max_settle"):
        settle_check(uio, max_settle=0.0)
