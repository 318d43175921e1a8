"""Diagnosis of several faults in simulated runs: per-actuator alarms, sizes by kind,
the observer settle check and the warnings of ``metrics()``.

Short runs of the paper scenario (the fault at 6 s, after the 5 s start-up); the values
asserted are the injected truth (robot, actuator, size), with tolerances for the
estimator's lag.
"""

import numpy as np
import pytest

from coopdiag.diagnosis.residuals import persistent_alarm
from coopdiag.diagnosis.thresholds import threshold_from_nominal
from coopdiag.errors import SlowObserverError
from coopdiag.simulation import Scenario, simulate

from ..diagnosis.conftest import settle_by_hand


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return Scenario.paper()


def _faults(paper: Scenario, duration: float, faults: list[dict], **kw) -> dict:
    s = paper.with_overrides({"simulation.duration": duration, "faults": faults, **kw})
    return simulate(s).metrics()


def test_two_faults_on_one_robot_at_different_times(paper):
    m = _faults(paper, 12.0, [dict(robot=0, actuator=0, magnitude=5.0, start=6.0),
                              dict(robot=0, actuator=1, magnitude=-4.0, start=9.0)])
    a, b = m["faults"]
    assert (a["isolated_actuators"], b["isolated_actuators"]) == ([0], [1])
    assert a["isolated_correctly"] and b["isolated_correctly"]
    assert 0.0 < a["detection_delay_s"] <= 0.5 and 0.0 < b["detection_delay_s"] <= 0.5
    assert a["size_estimate"] == pytest.approx(5.0, rel=0.05)
    assert b["size_estimate"] == pytest.approx(-4.0, rel=0.05)
    assert m["false_alarms"] == 0
    assert (m["isolated_actuator"], m["fault_detected"]) == (0, True)  # the first fault


def test_simultaneous_faults_on_one_robot_and_faults_on_two_robots(paper):
    m = _faults(paper, 9.0, [dict(robot=0, actuator=0, magnitude=5.0, start=6.0),
                             dict(robot=0, actuator=2, magnitude=3.0, start=6.0),
                             dict(robot=2, actuator=1, magnitude=-4.0, start=6.5)])
    a, b, c = m["faults"]
    assert a["isolated_actuators"] == b["isolated_actuators"] == [0, 2]
    assert a["isolated_correctly"] and b["isolated_correctly"]
    assert a["size_estimate"] == pytest.approx(5.0, rel=0.05)
    assert b["size_estimate"] == pytest.approx(3.0, rel=0.05)
    assert (c["robot"], c["isolated_actuators"], c["isolated_correctly"]) == (2, [1], True)
    assert c["size_estimate"] == pytest.approx(-4.0, rel=0.05)
    assert m["per_robot"]["fault_detected"] == [True, False, True]


def test_ramp_and_intermittent_sizes_against_the_injected_truth(paper):
    m = _faults(paper, 16.0, [
        dict(robot=1, actuator=0, kind="ramp", magnitude=4.0, ramp_time=2.0, start=6.0),
        dict(robot=2, actuator=2, kind="intermittent", magnitude=-3.0, period=4.0, duty=0.5,
             start=6.0),
    ])
    ramp, inter = m["faults"]
    assert ramp["isolated_actuators"] == [0] and inter["isolated_actuators"] == [2]
    assert ramp["size_estimate"]["slope"] == pytest.approx(4.0 / 2.0, rel=0.05)
    assert ramp["size_estimate"]["final"] == pytest.approx(4.0, rel=0.02)
    assert inter["size_estimate"] == pytest.approx(-3.0, rel=0.05)
    assert m["per_robot"]["identified_fault_size"][2] == inter["size_estimate"]


def test_nominal_fault_thresholds_come_from_the_nominal_run(paper):
    s = paper.with_overrides({"simulation.duration": 7.0, "diagnosis.fault_threshold":
                              "nominal", "faults.0.start": 6.0})
    r = simulate(s, seed=2)
    nom = simulate(s.with_overrides({"faults": []}), seed=3)
    expected = threshold_from_nominal(np.abs(nom.fault_estimate).reshape(nom.time.size, -1),
                                      nom.time, startup=s.diagnosis.startup)
    np.testing.assert_allclose(r.fault_threshold, expected.reshape(3, 3), rtol=1e-12)
    assert r.fault_alarm is not None
    np.testing.assert_array_equal(r.fault_alarm, persistent_alarm(
        np.abs(r.fault_estimate), expected.reshape(3, 3), 0.01, s.diagnosis.fault_persistence))
    assert not r.fault_alarm[r.time < 6.0, 0, 0].any() and r.fault_alarm[-1, 0, 0]


def test_slow_observer_warns_and_is_refused_beyond_max_settle(paper):
    # psi = 0.01 1/s: the fault estimate's mode has tau ~ 104 s, settling ~ 313 s
    s = paper.with_overrides({"simulation.duration": 1.0, "observer.psi": 0.01,
                              "faults": []})
    r = simulate(s)
    warn = [n for n in r.notes if n.startswith("observer: its slowest mode")]
    assert len(warn) == 1 and "time constant 104.5 s" in warn[0]
    assert warn in [[w] for w in r.metrics()["warnings"] if w == warn[0]]
    # the paper's psi = 3: settles in 1.71 s, warned in a 1 s run but not in a 2 s one
    fast = s.with_overrides({"observer.psi": 3.0})
    assert any("settles to 5 % in 1.706 s" in n for n in simulate(fast).notes)
    assert not any("slowest mode" in n for n in simulate(fast.with_overrides(
        {"simulation.duration": 2.0})).notes)
    with pytest.raises(SlowObserverError, match=r"time constant 1\.045e\+05 s.*max_settle"):
        simulate(s.with_overrides({"observer.psi": 1e-5}))
    # accepted when the user raises max_settle (then only warned)
    ok = s.with_overrides({"observer.psi": 1e-5, "observer.max_settle": 1e6,
                           "simulation.duration": 0.1})
    assert any("1.045e+05 s" in n for n in simulate(ok).notes)


@pytest.mark.parametrize("second", [
    # review 10d F6: a short fault on another actuator 0.3 s after the onset (the first
    # fault's size and settling were None); F7: a small one 1 s after (size 7.77 of 8)
    dict(robot=0, actuator=1, magnitude=3.0, start=6.3, end=6.7),
    dict(robot=0, actuator=2, magnitude=-0.8, start=7.0),
], ids=["F6", "F7"])
def test_a_later_fault_on_another_actuator_leaves_the_first_faults_size_and_settling(
        paper, second):
    first = dict(robot=0, actuator=0 if second["actuator"] == 1 else 1,
                 magnitude=5.0 if second["actuator"] == 1 else 8.0, start=6.0)
    r = simulate(paper.with_overrides({"simulation.duration": 12.0,
                                       "faults": [first, second]}))
    m = r.metrics()
    a = m["faults"][0]
    assert a["size_estimate"] == pytest.approx(first["magnitude"], rel=5e-3)
    assert m["identified_fault_size"] == a["size_estimate"]
    j = first["actuator"]
    t = np.asarray(r.time)
    want = settle_by_hand(t, np.asarray(r.fault_estimate)[:, 0, j],
                           np.asarray(r.fault)[:, 0, j], 6.0, 12.0,
                           0.05 * first["magnitude"])
    assert want is not None and a["settle_5pct_s"] == pytest.approx(want)
    # the mean from the settling instant to the fault's end (the run's end)
    sel = (t >= 6.0 + want) & (t < 12.0)
    assert a["size_estimate"] == pytest.approx(
        float(np.mean(np.asarray(r.fault_estimate)[sel, 0, j])), rel=1e-9)
