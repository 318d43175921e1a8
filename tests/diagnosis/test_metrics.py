"""docs/outputs.md metrics on synthetic series whose values are known by construction."""

import json

import numpy as np
import pytest

from coopdiag.diagnosis.metrics import (
    METRIC_KEYS,
    FaultWindow,
    compute_metrics,
    fault_free_mask,
)
from coopdiag.errors import ArgumentError, DimensionError

DT = 0.1


def _series():
    t = np.round(np.arange(0, 20.0 + 1e-9, DT), 10)
    T, R = t.size, 2
    x = np.zeros((T, R, 6))
    xh = np.zeros_like(x)
    ref = np.zeros_like(x)
    f = np.zeros((T, R, 3))
    fh = np.zeros_like(f)
    alarm = np.zeros((T, R), dtype=bool)
    # robot 0: estimate off by 0.03 m in x everywhere, 0.5 m during the fault (10..15 s)
    xh[:, 0, 0] = 0.03
    xh[(t >= 10) & (t <= 15), 0, 0] = 0.5
    # ... 0.3 m and a 0.2 fault-estimate blip in the recovery window (15, 17]: excluded
    xh[t == 16.0, 0, 0] = 0.3
    xh[t == 17.0, 0, 0] = 0.25  # the window's closed end
    # robot 1: estimate off by 0.02 m in y, one 0.2 m glitch during start-up (ignored)
    xh[:, 1, 1] = 0.02
    xh[t == 1.0, 1, 1] = 0.2
    # tracking: robot 1 drifts 0.4 m at t = 12 s
    x[t == 12.0, 1, 0] = 0.4
    xh[t == 12.0, 1, 0] = 0.4  # ... and its estimate follows it
    # fault on robot 0, actuator 2, magnitude 4 on [10, 15]
    win = (t >= 10) & (t < 15)
    f[win, 0, 2] = 4.0
    fh[win, 0, 2] = np.where(t[win] >= 11.0, 4.0, 1.0)  # settles at 11 s
    fh[win, 0, 0] = 0.5
    fh[:, 1, 1] = 0.01  # nominal estimate noise on robot 1
    fh[t == 16.5, 0, 1] = 0.2  # recovery window of robot 0: excluded from the nominal max
    alarm[(t >= 10.2) & (t <= 12.0), 0] = True
    alarm[(t >= 3.0) & (t <= 3.2), 1] = True  # a false alarm on robot 1
    fault_alarm = np.zeros(f.shape, dtype=bool)
    fault_alarm[(t >= 10.3) & (t < 15.0), 0, 2] = True  # actuator 2's own alarm
    K = 5
    fp = np.zeros((K, R, 2))
    ft = np.zeros((K, R, 2))
    fp[:, 0, 0] = [0.1, -0.1, 0.1, -0.1, 0.1]
    fp[:, 1, 1] = [0.3, 0.0, 0.0, 0.0, 0.0]
    fc = np.ones((K, R), dtype=bool)
    fc[0, 1] = False  # the 0.3 m fix did not converge: excluded
    fp[2, 1] = np.nan  # a fix flagged converged but NaN: excluded too
    return dict(time=t, state=x, estimate=xh, reference=ref, fault=f, fault_estimate=fh,
                alarm=alarm, fault_alarm=fault_alarm, fix_position=fp, fix_true=ft,
                fix_converged=fc)


def test_metrics_values():
    s = _series()
    w = FaultWindow(robot=0, actuator=2, start=10.0, end=15.0, magnitude=4.0)
    m = compute_metrics(**s, faults=[w], startup=5.0, recovery_time=2.0,
                        isolation_window=1.0, settle_tolerance=0.05)
    per = m["per_robot"]
    assert list(m) == [*METRIC_KEYS, "faults", "per_robot", "_fault_notes"]
    assert m["faults"] == [{
        "robot": 0, "actuator": 2, "kind": "abrupt", "start": 10.0, "detected": True,
        "detection_delay_s": pytest.approx(0.2), "isolated_actuators": [2],
        "isolated_correctly": True, "size_estimate": pytest.approx(4.0),
        "settle_5pct_s": pytest.approx(1.0),
    }]
    assert per["localization_rmse_m"] == pytest.approx([0.1, 0.0])
    assert per["localization_max_error_m"] == pytest.approx([0.1, 0.0])
    # fault window + recovery [10, 17] excluded for robot 0; start-up excluded for robot 1
    assert per["position_estimate_max_error_m"] == pytest.approx([0.03, 0.02])
    assert per["tracking_error_max_m"] == pytest.approx([0.0, 0.4])
    assert per["nominal_fault_estimate_max"] == pytest.approx([0.0, 0.01])
    assert per["false_alarms"] == [0, 1]
    assert m["false_alarms"] == 1
    assert m["fault_detected"] is True
    assert m["fault_detection_delay_s"] == pytest.approx(0.2)
    assert m["isolated_actuator"] == 2
    assert m["isolated_correctly"] is True
    assert m["fault_estimate_settle_5pct_s"] == pytest.approx(1.0)
    assert m["identified_fault_size"] == pytest.approx(4.0)
    assert m["localization_max_error_m"] == pytest.approx(0.1)
    assert m["tracking_error_max_m"] == pytest.approx(0.4)
    assert per["fault_detected"] == [True, False]
    json.dumps(m, allow_nan=False)  # JSON-ready: no NaN anywhere


def test_recovery_window_is_what_excludes_the_blips():
    s = _series()
    w = FaultWindow(robot=0, actuator=2, start=10.0, end=15.0, magnitude=4.0)
    # recovery 0.9 s: the 0.3 m error at 16 s and the 0.2 blip at 16.5 s are fault-free
    m = compute_metrics(**s, faults=[w], startup=5.0, recovery_time=0.9)
    assert m["per_robot"]["position_estimate_max_error_m"][0] == pytest.approx(0.3)
    assert m["per_robot"]["nominal_fault_estimate_max"][0] == pytest.approx(0.2)
    # recovery 1.6 s: only the 0.25 m error at 17 s is back in
    m = compute_metrics(**s, faults=[w], startup=5.0, recovery_time=1.6)
    assert m["per_robot"]["position_estimate_max_error_m"][0] == pytest.approx(0.25)
    assert m["per_robot"]["nominal_fault_estimate_max"][0] == pytest.approx(0.0)


def test_fault_free_mask_against_hand_mask():
    t = np.round(np.arange(0, 10.001, 0.5), 10)  # 0, 0.5, ..., 10
    wins = [FaultWindow(0, 0, 3.0, 4.0, 1.0), FaultWindow(0, 1, 7.0, 7.5, 1.0)]
    got = fault_free_mask(t, wins, startup=1.0, recovery=1.5)
    # excluded: t < 1 (start-up), [3, 4 + 1.5] and [7, 7.5 + 1.5], both ends closed
    free = [1.0, 1.5, 2.0, 2.5, 6.0, 6.5, 9.5, 10.0]
    np.testing.assert_array_equal(got, np.isin(t, free))
    no_rec = fault_free_mask(t, wins, startup=1.0, recovery=0.0)
    free0 = [1.0, 1.5, 2.0, 2.5, 4.5, 5.0, 5.5, 6.0, 6.5, 8.0, 8.5, 9.0, 9.5, 10.0]
    np.testing.assert_array_equal(no_rec, np.isin(t, free0))
    np.testing.assert_array_equal(fault_free_mask(t, [], 0.0, 2.0), np.ones(t.size, bool))
    with pytest.raises(ArgumentError, match="recovery: expected a finite number >= 0"):
        fault_free_mask(t, wins, 1.0, -1.0)
    with pytest.raises(ArgumentError, match="startup"):
        fault_free_mask(t, wins, float("nan"), 1.0)
    with pytest.raises(DimensionError, match=r"time: expected shape \(T,\)"):
        fault_free_mask(t[:, None], wins, 1.0, 1.0)


def test_nan_fault_estimate_raises_instead_of_a_silent_metric():
    s = _series()
    w = FaultWindow(robot=0, actuator=2, start=10.0, end=15.0, magnitude=4.0)
    t = s["time"]
    # NaN on another channel, only in the isolation window [10.2, 11.2] s: isolation raises
    # (the settling time on channel 2 is computable, so this is isolate's error, not hidden)
    s["fault_estimate"][(t >= 10.2) & (t <= 11.2), 0, 0] = np.nan
    with pytest.raises(DimensionError, match="fault_estimate in the isolation window"):
        compute_metrics(**s, faults=[w], isolation="mean_abs")
    s["fault_estimate"][:, 0, :] = np.nan
    with pytest.raises(DimensionError, match="estimate in the fault window"):
        compute_metrics(**s, faults=[w])


def test_no_fault_gives_null_fault_keys():
    s = _series()
    m = compute_metrics(**s, faults=[])
    assert m["fault_detected"] is False
    assert m["fault_detection_delay_s"] is None
    assert m["isolated_actuator"] is None
    assert m["false_alarms"] == 2


def test_undetected_fault():
    s = _series()
    s["alarm"][:] = False
    s["fault_alarm"][:] = False
    w = FaultWindow(robot=0, actuator=2, start=10.0, end=15.0, magnitude=4.0)
    m = compute_metrics(**s, faults=[w])
    assert m["fault_detected"] is False
    assert m["isolated_actuator"] is None
    assert m["fault_estimate_settle_5pct_s"] == pytest.approx(1.0)


def test_bad_shapes_and_indices():
    s = _series()
    with pytest.raises(DimensionError, match="robot 5"):
        compute_metrics(**s, faults=[FaultWindow(5, 0, 1.0, 2.0, 1.0)])
    s["alarm"] = s["alarm"][:, :1]
    with pytest.raises(DimensionError, match="alarm"):
        compute_metrics(**s, faults=[])
