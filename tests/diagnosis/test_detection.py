"""Detection, isolation, identification and false alarms on hand-made series."""

import numpy as np
import pytest

from coopdiag.diagnosis.detection import (
    alarm_episodes,
    count_false_alarms,
    detection_time,
    identify,
    isolate,
    isolate_channels,
    rising_edges,
    settle_time,
)
from coopdiag.errors import ArgumentError, DimensionError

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


def test_alarm_at_fault_onset_is_not_a_false_alarm():
    # the episode starts exactly at the onset (s <= t0, not s < t0) ...
    al = _alarm(5.0, 5.5)
    assert count_false_alarms(T, al, [(5.0, 6.0)]) == 0
    # ... and exactly at end + recovery (t0 <= e + recovery)
    assert count_false_alarms(T, _alarm(7.0), [(5.0, 6.0)], recovery=1.0) == 0
    # one sample earlier or later is outside
    assert count_false_alarms(T, _alarm(4.5), [(5.0, 6.0)]) == 1
    assert count_false_alarms(T, _alarm(7.5), [(5.0, 6.0)], recovery=1.0) == 1


def test_count_false_alarms_rejects_bad_recovery_and_windows():
    al = _alarm(1.0)
    with pytest.raises(ArgumentError, match="recovery: expected a finite number >= 0"):
        count_false_alarms(T, al, [(5.0, 6.0)], recovery=-1.0)
    with pytest.raises(ArgumentError, match="recovery"):
        count_false_alarms(T, al, [(5.0, 6.0)], recovery=float("nan"))
    with pytest.raises(ArgumentError, match="start: expected a finite number"):
        count_false_alarms(T, al, [(float("nan"), 6.0)])
    with pytest.raises(ArgumentError, match="end >= start"):
        count_false_alarms(T, al, [(6.0, 5.0)])
    with pytest.raises(DimensionError, match="leading time axis"):
        count_false_alarms(T, al[:-1], [(5.0, 6.0)])


def test_detection_time_rejects_bad_window():
    al = _alarm(6.0)
    with pytest.raises(ArgumentError, match="start: expected a finite number"):
        detection_time(T, al, float("nan"), 10.0)
    with pytest.raises(ArgumentError, match="end: expected a finite number"):
        detection_time(T, al, 5.0, float("inf"))
    with pytest.raises(ArgumentError, match="end >= start"):
        detection_time(T, al, 7.0, 5.0)
    with pytest.raises(ArgumentError, match="recovery: expected a finite number >= 0"):
        detection_time(T, al, 5.0, 10.0, recovery=-0.5)
    with pytest.raises(DimensionError, match="leading time axis"):
        detection_time(T, al[:3], 5.0, 10.0)
    t_bad = T.copy()
    t_bad[3] = np.nan
    with pytest.raises(DimensionError, match="time: expected finite values"):
        detection_time(t_bad, al, 5.0, 10.0)


def test_isolate_rejects_nan_estimate_and_bad_window():
    f = np.full((T.size, 3), np.nan)
    # all-NaN: argmax of NaN scores would be actuator 0
    with pytest.raises(DimensionError, match="fault_estimate in the isolation window"):
        isolate(T, f, 5.0, 1.0)
    g = np.zeros((T.size, 3))
    g[T >= 5, 2] = 1.0
    g[T == 5.5, 1] = np.nan  # one NaN inside the window is enough
    with pytest.raises(DimensionError, match="non-finite"):
        isolate(T, g, 5.0, 1.0, "peak_abs")
    g[T == 5.5, 1] = 0.0
    g[T == 9.0, 0] = np.nan  # outside the window: ignored
    assert isolate(T, g, 5.0, 1.0) == 2
    for w in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ArgumentError, match="window: expected a finite number > 0"):
            isolate(T, g, 5.0, w)
    with pytest.raises(ArgumentError, match="t_detect"):
        isolate(T, g, float("nan"), 1.0)
    with pytest.raises(ArgumentError, match="rule"):
        isolate(T, g, 5.0, 1.0, "median")  # type: ignore[arg-type]
    with pytest.raises(DimensionError, match=r"shape \(T, r\)"):
        isolate(T, g[:, 0], 5.0, 1.0)


def test_settle_time_rejects_bad_tolerance_and_nan():
    target = np.where(T >= 2, 5.0, 0.0)
    est = target.copy()
    with pytest.raises(ArgumentError, match="tolerance: expected a finite number >= 0"):
        settle_time(T, est, target, 2.0, 10.0, -0.05, 5.0)
    with pytest.raises(ArgumentError, match="tolerance"):
        settle_time(T, est, target, 2.0, 10.0, float("nan"), 5.0)
    with pytest.raises(ArgumentError, match="scale"):
        settle_time(T, est, target, 2.0, 10.0, 0.05, float("nan"))
    with pytest.raises(ArgumentError, match="end >= start"):
        settle_time(T, est, target, 10.0, 2.0, 0.05, 5.0)
    est[T == 4.0] = np.nan  # a NaN is not "outside the band": it is bad data
    with pytest.raises(DimensionError, match="estimate in the fault window"):
        settle_time(T, est, target, 2.0, 10.0, 0.05, 5.0)
    with pytest.raises(DimensionError, match="target"):
        settle_time(T, target, est, 2.0, 10.0, 0.05, 5.0)
    # a zero tolerance is legitimate: exact tracking settles at once
    assert settle_time(T, target, target, 2.0, 10.0, 0.0, 5.0) == 0.0


def test_identify_rejects_nan_instead_of_returning_nan():
    e = np.where(T < 10, 4.0, 0.0)
    e[T == 6.0] = np.nan
    with pytest.raises(DimensionError, match="estimate in the identification window"):
        identify(T, e, 5.0, 10.0)
    assert identify(T, e, 7.0, 10.0) == pytest.approx(4.0)  # NaN outside the window
    with pytest.raises(ArgumentError, match="t_from"):
        identify(T, e, float("nan"), 10.0)
    with pytest.raises(DimensionError, match="leading time axis"):
        identify(T, e[:-2], 5.0, 10.0)


def test_rising_edges_and_detection_needs_a_rise_after_onset():
    al = _alarm(0.0, 0.5, 4.5, 5.0, 5.5, 8.0)
    assert rising_edges(T, al) == [0.0, 4.5, 8.0]  # on at the first sample rises there
    # the episode that began at 4.5 is already on at the onset 5: not a detection ...
    assert detection_time(T, al, 5.0, 7.0) is None
    # ... the next rise (8.0) is, once the window reaches it
    assert detection_time(T, al, 5.0, 7.0, recovery=1.0) == 8.0
    # several alarms side by side: the first rise of any column
    other = _alarm(6.0, 6.5)
    assert detection_time(T, np.column_stack([al, other]), 5.0, 7.0) == 6.0
    with pytest.raises(DimensionError, match=r"alarm: expected shape \(T,\) or \(T, k\)"):
        detection_time(T, np.zeros((T.size, 2, 2), bool), 5.0, 7.0)
    with pytest.raises(DimensionError, match="alarm: expected shape"):
        rising_edges(T, np.zeros((T.size, 2), bool))


def test_isolate_channels_credits_only_channels_rising_after_onset():
    al = np.zeros((T.size, 3), dtype=bool)
    al[T >= 2.0, 0] = True   # an earlier fault's actuator, still on
    al[T >= 5.5, 1] = True   # rises after the onset 5
    al[T >= 8.0, 2] = True   # rises after the isolation window
    assert isolate_channels(T, al, 5.0, 5.5, 1.0) == [1]
    assert isolate_channels(T, al, 5.0, 5.5, 3.0) == [1, 2]
    assert isolate_channels(T, al, 1.0, 2.0, 1.0) == [0]
    assert isolate_channels(T, al, 9.0, 9.0, 1.0) == []
    with pytest.raises(DimensionError, match="t_detect: expected a detection at or after"):
        isolate_channels(T, al, 5.0, 4.0, 1.0)
    with pytest.raises(ArgumentError, match="window"):
        isolate_channels(T, al, 5.0, 5.5, 0.0)


def test_isolate_restricted_to_candidate_channels():
    f = np.zeros((T.size, 3))
    f[T >= 5, 0] = 4.0
    f[T >= 5, 2] = 1.0
    assert isolate(T, f, 5.0, 2.0) == 0
    assert isolate(T, f, 5.0, 2.0, channels=[1, 2]) == 2
    with pytest.raises(DimensionError, match="channels: expected a non-empty list"):
        isolate(T, f, 5.0, 2.0, channels=[3])
