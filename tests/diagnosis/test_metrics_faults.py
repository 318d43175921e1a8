"""Per-fault metrics (``faults``) on synthetic series: several faults, false alarms, kinds."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopdiag.diagnosis.metrics import FAULT_ENTRY_KEYS, FaultWindow, compute_metrics
from coopdiag.errors import ArgumentError, DimensionError

from .conftest import settle_by_hand

DT = 0.1
T = np.round(np.arange(0, 30.0 + 1e-9, DT), 10)
R, NI = 2, 3


def _run(faults, *, lag=0.0, threshold=0.5, residual_on=()):
    """Series in which f_hat follows f (first order, time constant ``lag``) and each
    actuator alarms when |f_hat| > threshold; the residual alarm on the given spans."""
    f = np.zeros((T.size, R, NI))
    for w in faults:
        sel = (w.start <= T) & (w.end > T)
        s = T[sel] - w.start
        if w.kind == "ramp":
            f[sel, w.robot, w.actuator] += w.magnitude * np.minimum(s / w.ramp_time, 1.0)
        elif w.kind == "intermittent":
            f[sel, w.robot, w.actuator] += np.where(
                np.mod(s, w.period) < w.duty * w.period, w.magnitude, 0.0)
        else:
            f[sel, w.robot, w.actuator] += w.magnitude
    fh = f.copy()
    if lag > 0:
        a = 1 - np.exp(-DT / lag)
        for k in range(1, T.size):
            fh[k] = fh[k - 1] + a * (f[k] - fh[k - 1])
    alarm = np.zeros((T.size, R), dtype=bool)
    for robot, t0, t1 in residual_on:
        alarm[(t0 <= T) & (t1 >= T), robot] = True
    x = np.zeros((T.size, R, 6))
    K = 3
    return dict(time=T, state=x, estimate=x, reference=x, fault=f, fault_estimate=fh,
                alarm=alarm, fault_alarm=np.abs(fh) > threshold,
                fix_position=np.zeros((K, R, 2)), fix_true=np.zeros((K, R, 2)),
                fix_converged=np.ones((K, R), dtype=bool), faults=faults, startup=1.0,
                recovery_time=1.0, isolation_window=1.0)


def test_second_fault_on_a_robot_is_isolated_to_its_own_actuator():
    a = FaultWindow(0, 0, start=5.0, end=30.0, magnitude=5.0)
    b = FaultWindow(0, 1, start=12.0, end=30.0, magnitude=2.0)
    m = compute_metrics(**_run([a, b]))
    fa, fb = m["faults"]
    assert list(fa) == list(FAULT_ENTRY_KEYS)
    assert (fa["detected"], fa["isolated_actuators"], fa["isolated_correctly"]) == (True, [0], True)
    assert (fb["detected"], fb["isolated_actuators"], fb["isolated_correctly"]) == (True, [1], True)
    assert fb["detection_delay_s"] == pytest.approx(0.0)
    assert fa["size_estimate"] == pytest.approx(5.0) and fb["size_estimate"] == pytest.approx(2.0)
    # top level: the first fault
    assert (m["isolated_actuator"], m["identified_fault_size"]) == (0, pytest.approx(5.0))
    assert m["false_alarms"] == 0
    # the older argmax rule blames the second fault on the first one's (larger) actuator
    old = compute_metrics(**_run([a, b]), isolation="mean_abs")
    assert old["faults"][1]["isolated_actuators"] == [0]
    assert old["faults"][1]["isolated_correctly"] is False


def test_simultaneous_faults_on_one_robot_and_faults_on_two_robots():
    a = FaultWindow(0, 0, start=5.0, end=30.0, magnitude=5.0)
    b = FaultWindow(0, 2, start=5.0, end=30.0, magnitude=-3.0)
    c = FaultWindow(1, 1, start=8.0, end=20.0, magnitude=4.0)
    m = compute_metrics(**_run([a, b, c], lag=0.2))
    fa, fb, fc = m["faults"]
    assert fa["isolated_actuators"] == fb["isolated_actuators"] == [0, 2]
    assert fa["isolated_correctly"] is fb["isolated_correctly"] is True
    assert fa["size_estimate"] == pytest.approx(5.0, rel=1e-3)
    assert fb["size_estimate"] == pytest.approx(-3.0, rel=1e-3)
    assert (fc["robot"], fc["isolated_actuators"], fc["isolated_correctly"]) == (1, [1], True)
    assert m["per_robot"]["isolated_actuator"] == [0, 1]
    assert m["per_robot"]["fault_detected"] == [True, True]
    # delay: the lag's first sample at the onset is 5 (1 - e^{-0.1/0.2}) = 1.97 > 0.5 for a,
    # 4 (1 - e^{-0.5}) = 1.57 for c: both alarm at their onset sample
    assert fa["detection_delay_s"] == pytest.approx(0.0)
    assert fc["detection_delay_s"] == pytest.approx(0.0)
    # an alarm from a channel that no fault explains makes the isolation wrong
    s = _run([a], lag=0.2)
    s["fault_alarm"][(T >= 5.3) & (T <= 5.6), 0, 1] = True
    bad = compute_metrics(**s)["faults"][0]
    assert bad["isolated_actuators"] == [0, 1] and bad["isolated_correctly"] is False


def test_an_alarm_on_before_the_onset_is_a_false_alarm_not_a_detection():
    w = FaultWindow(0, 0, start=10.0, end=30.0, magnitude=5.0)
    s = _run([w], residual_on=[(0, 9.5, 10.5)])
    s["fault_alarm"][:] = False  # only the residual alarm, which began before the onset
    m = compute_metrics(**s)
    assert m["fault_detected"] is False and m["faults"][0]["detected"] is False
    assert m["fault_detection_delay_s"] is None and m["faults"][0]["isolated_actuators"] == []
    assert m["false_alarms"] == 1
    # with the actuator's own alarm rising at 10.3 s the fault is detected then, not at 10.0
    s["fault_alarm"][T >= 10.3, 0, 0] = True
    m = compute_metrics(**s)
    assert m["fault_detection_delay_s"] == pytest.approx(0.3)
    assert m["false_alarms"] == 1  # the episode from 9.5 s is still a false alarm


def test_the_grading_says_why_a_fault_was_not_credited_or_not_isolated():
    # review 11a findings 7, 8: graded by the documented rules but without a word
    w = FaultWindow(0, 0, start=10.0, end=30.0, magnitude=5.0)
    s = _run([w], residual_on=[(0, 9.5, 10.5)])
    s["fault_alarm"][:] = False
    m = compute_metrics(**s)
    (note,) = m["_fault_notes"]
    assert note is not None and "already on at the onset, since t = 9.50 s" in note
    # a slow fault: its actuator's own alarm rises 3 s after the residual's detection
    s = _run([w], residual_on=[(0, 10.2, 30.0)])
    s["fault_alarm"][:] = False
    s["fault_alarm"][T >= 13.2, 0, 0] = True
    m = compute_metrics(**s)
    e, (note,) = m["faults"][0], m["_fault_notes"]
    assert e["detected"] and e["isolated_actuators"] == []
    assert note is not None and "no actuator's alarm came on within the isolation window" in note
    assert "actuator 0's own alarm came on 3.20 s after the onset" in note
    # a fault detected and isolated has nothing to say
    m = compute_metrics(**_run([w]))
    assert m["_fault_notes"] == [None] and m["faults"][0]["isolated_correctly"]


@pytest.mark.parametrize("lag", [0.0, 0.1])
def test_size_estimates_follow_the_kind(lag):
    ramp = FaultWindow(0, 1, start=5.0, end=30.0, magnitude=4.0, kind="ramp", ramp_time=4.0)
    inter = FaultWindow(1, 2, start=6.0, end=30.0, magnitude=-3.0, kind="intermittent",
                        period=4.0, duty=0.5)
    m = compute_metrics(**_run([ramp, inter], lag=lag))
    fr, fi = m["faults"]
    # a first-order lag tau tracks a ramp with the same slope (after ~3 tau) and final value
    assert fr["size_estimate"]["slope"] == pytest.approx(1.0, rel=1e-3)
    assert fr["size_estimate"]["final"] == pytest.approx(4.0, rel=1e-3)
    assert fi["size_estimate"] == pytest.approx(-3.0, rel=1e-3)
    assert m["identified_fault_size"] == fr["size_estimate"]["final"]
    assert m["per_robot"]["identified_fault_size"][1] == fi["size_estimate"]


def test_channels_isolation_needs_the_channel_alarms():
    s = _run([])
    del s["fault_alarm"]
    with pytest.raises(DimensionError, match="fault_alarm: isolation = 'channels'"):
        compute_metrics(**s)
    s["fault_alarm"] = np.zeros((T.size, R), dtype=bool)
    with pytest.raises(DimensionError, match="fault_alarm: expected shape"):
        compute_metrics(**s)


# the discrete lag (tau = 0.2 s) of _run leaves e^{-(n + 1) DT / tau} of a step n samples
# after its onset: within 5 % from n = ceil(ln(20) tau / DT) - 1 = 5, i.e. 0.5 s
LAG_SETTLE = (np.ceil(np.log(20.0) * 0.2 / DT) - 1) * DT


def test_a_second_fault_on_the_same_actuator_is_isolated_by_its_step_and_sized_by_it():
    # 4 N m from 5 s, then 3 more on the same actuator from 15 s: the channel's alarm is
    # already on at 15 s, so only a step of f_hat from its pre-onset level can isolate it
    a = FaultWindow(0, 0, start=5.0, end=30.0, magnitude=4.0)
    b = FaultWindow(0, 0, start=15.0, end=30.0, magnitude=3.0)
    s = _run([a, b], lag=0.2)
    blind = compute_metrics(**s)["faults"][1]  # no thresholds: the step cannot be tested
    assert (blind["detected"], blind["isolated_actuators"]) == (False, [])
    fa, fb = compute_metrics(**s, fault_threshold=0.5, fault_persistence=0.0)["faults"]
    assert fa["settle_5pct_s"] == pytest.approx(LAG_SETTLE)
    assert fb["settle_5pct_s"] == pytest.approx(LAG_SETTLE)
    # each level is averaged up to the next onset (the lag's tail after settling biases the
    # mean by 0.005); the second is the change of level (7 without the window's cut)
    assert fa["size_estimate"] == pytest.approx(4.0, abs=0.01)
    assert fb["size_estimate"] == pytest.approx(3.0, rel=1e-3)
    assert (fb["detected"], fb["detection_delay_s"]) == (True, pytest.approx(0.0))
    assert (fb["isolated_actuators"], fb["isolated_correctly"]) == ([0], True)
    # a step below the threshold is not credited (no alarm without a real change)
    small = FaultWindow(0, 0, start=15.0, end=30.0, magnitude=0.3)
    m = compute_metrics(**_run([a, small], lag=0.2), fault_threshold=0.5)["faults"][1]
    assert m["isolated_actuators"] == []


@pytest.mark.parametrize("coupling", [0.4, 0.1])
def test_a_later_fault_on_another_actuator_does_not_cut_the_window(coupling):
    a = FaultWindow(0, 0, start=5.0, end=30.0, magnitude=4.0)
    b = FaultWindow(0, 2, start=15.0, end=30.0, magnitude=-3.0)
    s = _run([a, b], lag=0.2)
    # the second onset couples into channel 0: 0.4 N m (outside the first fault's 5 % band
    # of 0.2) or 0.1 N m (inside) for 0.5 s. The first fault settled before that onset:
    # its settling is that time (the coupling is not its estimator's settling), 0.5 s
    s["fault_estimate"][(T >= 15.0) & (T < 15.5), 0, 0] += coupling
    fa, fb = compute_metrics(**s)["faults"]
    fh, f = s["fault_estimate"][:, 0, 0], s["fault"][:, 0, 0]
    assert fa["settle_5pct_s"] == pytest.approx(LAG_SETTLE)
    assert fa["settle_5pct_s"] == settle_by_hand(T, fh, f, 5.0, 15.0, 0.2)
    assert fb["settle_5pct_s"] == pytest.approx(LAG_SETTLE)
    # the level is the mean from the settling instant to the fault's end, not to 15 s
    sel = (5.0 + LAG_SETTLE <= T) & (T < 30.0)
    assert fa["size_estimate"] == pytest.approx(float(np.mean(fh[sel])), rel=1e-12)
    assert fa["size_estimate"] == pytest.approx(4.0, rel=5e-3)


def test_a_short_fault_on_another_actuator_after_the_onset_leaves_the_first_sized():
    # review 10d F6: 5 N m on actuator 0 from 15 s, 3 N m on actuator 1 over 15.3-15.7 s;
    # with the window cut at 15.3 s (before the estimate settles, 0.5 s) the first fault's
    # size and settling were None although it stays on to the end of the run
    a = FaultWindow(0, 0, start=15.0, end=30.0, magnitude=5.0)
    b = FaultWindow(0, 1, start=15.3, end=15.7, magnitude=3.0)
    s = _run([a, b], lag=0.2)
    s["fault_estimate"][(T >= 15.3) & (T < 15.9), 0, 0] += 0.4  # coupling, band 0.25
    m = compute_metrics(**s, fault_threshold=0.5, fault_persistence=0.0)
    fa = m["faults"][0]
    fh, f = s["fault_estimate"][:, 0, 0], s["fault"][:, 0, 0]
    assert fa["settle_5pct_s"] == pytest.approx(0.9)  # back in the band for good at 15.9 s
    assert fa["settle_5pct_s"] == settle_by_hand(T, fh, f, 15.0, 30.0, 0.25)
    assert fa["size_estimate"] == pytest.approx(5.0, rel=5e-3)
    assert m["identified_fault_size"] == fa["size_estimate"]
    assert m["fault_estimate_settle_5pct_s"] == fa["settle_5pct_s"]


def test_the_level_is_not_the_mean_of_the_samples_before_a_fault_on_another_actuator():
    # review 10d F7: 8 N m on actuator 1 from 15 s, -0.8 N m on actuator 2 from 16 s; the
    # lag (0.3 s) settles at 0.8 s, and the mean over the 0.2 s left before 16 s was 7.66
    a = FaultWindow(0, 1, start=15.0, end=30.0, magnitude=8.0)
    b = FaultWindow(0, 2, start=16.0, end=30.0, magnitude=-0.8)
    s = _run([a, b], lag=0.3)
    s["fault_estimate"][(T >= 16.0) & (T < 16.5), 0, 1] += 0.1  # coupling inside the band
    fa, fb = compute_metrics(**s, fault_threshold=0.5, fault_persistence=0.0)["faults"]
    fh, f = s["fault_estimate"][:, 0, 1], s["fault"][:, 0, 1]
    # (n + 1) DT / 0.3 >= ln 20 from n = 8: 0.8 s
    assert fa["settle_5pct_s"] == pytest.approx(0.8)
    assert fa["settle_5pct_s"] == settle_by_hand(T, fh, f, 15.0, 30.0, 0.4)
    assert fa["size_estimate"] == pytest.approx(8.0, rel=5e-3)
    assert fb["size_estimate"] == pytest.approx(-0.8, rel=5e-3)


def test_the_end_of_an_earlier_fault_on_the_same_actuator_ends_the_window():
    # 4 N m on actuator 0 over 5-20 s, 3 N m more on it from 10 s: the second fault's
    # level (the change from 4) holds on [10, 20); from 20 s the channel carries 3, not 7
    a = FaultWindow(0, 0, start=5.0, end=20.0, magnitude=4.0)
    b = FaultWindow(0, 0, start=10.0, end=30.0, magnitude=3.0)
    s = _run([a, b], lag=0.2)
    fa, fb = compute_metrics(**s, fault_threshold=0.5, fault_persistence=0.0)["faults"]
    fh, f = s["fault_estimate"][:, 0, 0], s["fault"][:, 0, 0]
    assert fb["detected"] and fb["isolated_actuators"] == [0]
    assert fb["settle_5pct_s"] == pytest.approx(LAG_SETTLE)  # not the transient at 20 s
    assert fb["settle_5pct_s"] == settle_by_hand(T, fh, f, 10.0, 20.0, 0.15)
    assert fb["size_estimate"] == pytest.approx(3.0, rel=5e-3)
    # the first fault's window ends at the second's onset (a stacked fault), as before
    assert fa["settle_5pct_s"] == pytest.approx(LAG_SETTLE)
    assert fa["size_estimate"] == pytest.approx(4.0, rel=5e-3)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 2), st.integers(20, 250), st.integers(5, 200),
                          st.sampled_from([-6.0, -2.5, 1.5, 4.0])), min_size=1, max_size=4))
def test_settling_is_read_on_the_channel_up_to_its_next_change(spec):
    # random faults on one robot (actuator, onset and duration in samples, magnitude), each
    # onset coupling 0.3 N m into the other channels for 0.4 s; a fault's settling is read
    # up to the robot's next onset when it settles before it, else up to the next change
    # of its own channel's level
    faults = [FaultWindow(0, j, start=round(k0 * DT, 10), end=round(min(k0 + n, 300) * DT, 10),
                          magnitude=m) for j, k0, n, m in spec]
    s = _run(faults, lag=0.2)
    for w in faults:
        near = (w.start <= T) & (w.start + 0.4 > T)
        for j in {0, 1, 2} - {w.actuator}:
            s["fault_estimate"][near, 0, j] += 0.3
    got = compute_metrics(**s, fault_threshold=0.5, fault_persistence=0.0)["faults"]
    for w, g in zip(faults, got, strict=True):
        # the channel's injected level changes at another fault's onset or end on it
        end = min([w.end] + [e for v in faults if v.actuator == w.actuator
                             for e in (v.start, v.end) if w.start < e < w.end])
        # settled before the robot's next onset: that time; else up to that change
        nxt = min([v.start for v in faults if v.start > w.start] + [np.inf])
        fh, f = s["fault_estimate"][:, 0, w.actuator], s["fault"][:, 0, w.actuator]
        band = 0.05 * abs(w.magnitude)
        want = settle_by_hand(T, fh, f, w.start, nxt, band) if nxt < end else None
        if want is None:
            want = settle_by_hand(T, fh, f, w.start, end, band)
        assert g["settle_5pct_s"] == (None if want is None else pytest.approx(want))


@pytest.mark.parametrize("end", [27.0, 29.0, 30.0])  # in an on-phase, in an off-phase
def test_intermittent_settling_is_the_longest_within_one_on_phase(end):
    w = FaultWindow(1, 2, start=6.0, end=end, magnitude=-3.0, kind="intermittent",
                    period=4.0, duty=0.5)
    f = compute_metrics(**_run([w], lag=0.2))["faults"][0]
    # each on-phase starts from ~0 after a 2 s off-phase (10 time constants): 0.5 s each
    assert f["settle_5pct_s"] == pytest.approx(LAG_SETTLE)
    # too slow to settle within a 2 s on-phase: None
    slow = compute_metrics(**_run([w], lag=1.0))["faults"][0]
    assert slow["settle_5pct_s"] is None


def test_an_unknown_kind_raises_instead_of_being_graded_as_another():
    # (the fault-kind registry: no fall-through to the intermittent or abrupt rules)
    w = FaultWindow(0, 0, start=5.0, end=30.0, magnitude=5.0, kind="sine")
    with pytest.raises(ArgumentError, match=r"fault kind: expected one of.*'sine'"):
        compute_metrics(**_run([w]))


def test_a_fault_during_an_earlier_faults_transient_is_not_detected_by_that_transient():
    # 3 N m on actuator 0 from 12 s with a slow estimate (time constant 1 s), then -3 N m on
    # actuator 1 at 12.5 s: channel 0 is on but still rising at the second onset, so its
    # "step" from the pre-onset mean is the first fault's transient, not the second fault
    a = FaultWindow(0, 0, start=12.0, end=30.0, magnitude=3.0)
    b = FaultWindow(0, 1, start=12.5, end=30.0, magnitude=-3.0)
    s = _run([a, b], lag=1.0)
    fb = compute_metrics(**s, fault_threshold=0.5, fault_persistence=0.0)["faults"][1]
    assert fb["isolated_actuators"] == [1]
    # channel 1's own alarm: |f_hat_1| = 3 (1 - e^-0.1) = 0.29 at the onset's sample,
    # 0.54 > 0.5 one sample (0.1 s) later (before: the transient's step alarm at 0 s)
    assert fb["detection_delay_s"] == pytest.approx(0.1, abs=1e-9)


def test_the_first_faults_isolation_ends_at_the_next_onset_on_the_robot():
    # actuator 0 at 12 s, actuator 1 at 12.3 s (inside the first fault's 1 s isolation
    # window): the first fault is isolated to its own actuator only
    a = FaultWindow(0, 0, start=12.0, end=30.0, magnitude=3.0)
    b = FaultWindow(0, 1, start=12.3, end=30.0, magnitude=-3.0)
    fa, fb = compute_metrics(**_run([a, b], lag=0.2), fault_threshold=0.5,
                             fault_persistence=0.0)["faults"]
    assert (fa["isolated_actuators"], fa["isolated_correctly"]) == ([0], True)
    assert (fb["isolated_actuators"], fb["isolated_correctly"]) == ([1], True)
