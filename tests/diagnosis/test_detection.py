"""Detection, isolation, identification and false alarms on hand-made series."""

import numpy as np
import pytest

from coopdiag.diagnosis.detection import (
    alarm_episodes,
    count_false_alarms,
    detection_time,
    identify,
    isolate,
    settle_time,
)
from coopdiag.errors import DimensionError

T = np.round(np.arange(0, 10.001, 0.5), 10)  # 0, 0.5, ..., 10


def _alarm(*on_times):
    return np.isin(T, on_times)


def test_episodes_and_false_alarms():
    al = _alarm(1.0, 1.5, 4.0, 6.0, 6.5, 7.0)
    assert alarm_episodes(T, al) == [(1.0, 1.5), (4.0, 4.0), (6.0, 7.0)]
    # fault window [5, 6.5] with recovery 0: the episode starting at 6 belongs to it
    assert count_false_alarms(T, al, [(5.0, 6.5)]) == 2
    # window [2, 3]: three episodes outside; recovery 1.5 s extends it to 4.5 and takes 4.0
    assert count_false_alarms(T, al, [(2.0, 3.0)]) == 3
    assert count_false_alarms(T, al, [(2.0, 3.0)], recovery=1.5) == 2
    assert count_false_alarms(T, al, [(0.5, 1.0), (3.5, 6.0)]) == 0


def test_detection_time_window():
    al = _alarm(1.0, 6.0, 6.5)
    assert detection_time(T, al, 5.0, 10.0) == 6.0
    assert detection_time(T, al, 7.0, 10.0) is None
    assert detection_time(T, al, 2.0, 4.0, recovery=2.0) == 6.0


def test_isolate_mean_and_peak():
    f = np.zeros((T.size, 3))
    f[T >= 5, 2] = 1.0
    f[T == 5, 1] = 3.0  # a spike on channel 1
    assert isolate(T, f, 5.0, 2.0, "mean_abs") == 2
    assert isolate(T, f, 5.0, 2.0, "peak_abs") == 1
    with pytest.raises(DimensionError, match="window"):
        isolate(T, f, 20.0, 1.0)


def test_settle_time_and_identify():
    target = np.where(T >= 2, 5.0, 0.0)
    est = np.where(T >= 2, 5.0 * (1 - np.exp(-(T - 2))), 0.0)
    # |est - 5| = 5 exp(-(t-2)) <= 0.25  <=>  t - 2 >= ln 20 = 2.996 -> first sample 5.0
    assert settle_time(T, est, target, 2.0, 10.0, 0.05, 5.0) == pytest.approx(3.0)
    est2 = est.copy()
    est2[T == 9.5] = 0.0  # outside the band at the last sample before the end: never settled
    assert settle_time(T, est2, target, 2.0, 10.0, 0.05, 5.0) is None
    assert identify(T, np.where(T < 10, 4.0, 0.0), 5.0, 10.0) == pytest.approx(4.0)
    assert identify(T, np.ones(T.size), 20.0, 30.0) is None
