"""Targets per run: only those that apply (no fault rows without a fault, no FTC row
without fault-tolerant control), one row set per fault, units."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from coopdiag.report.targets import evaluate_targets, metric_value, targets_for_run


def _fault(robot: int, actuator: int, kind: str = "abrupt", start: float = 8.0):
    return SimpleNamespace(robot=robot, actuator=actuator, kind=kind, start=start)


def _entry(detected=True, delay=0.06, correct=True, settle=1.0):
    return {"detected": detected, "detection_delay_s": delay, "isolated_correctly": correct,
            "settle_5pct_s": settle}


BASE = {"false_alarms": 0, "nominal_fault_estimate_max": 0.01,
        "position_estimate_max_error_m": 0.05, "localization_rmse_m": 0.04,
        "tracking_error_max_m": 0.3, "fault_detected": False}


@pytest.mark.parametrize("ftc", [False, True])
def test_a_fault_free_run_has_no_fault_or_tracking_target(ftc: bool) -> None:
    checks = evaluate_targets({**BASE, "faults": []}, targets_for_run([], ftc))
    keys = [c.target.key for c in checks]
    assert keys == ["false_alarms", "nominal_fault_estimate_max",
                    "position_estimate_max_error_m", "localization_rmse_m"]
    assert all(c.passed is not False for c in checks)
    assert [c.target.unit for c in checks] == ["", "N·m", "m", "m"]


def test_one_row_set_per_fault_and_the_ftc_row_only_with_ftc() -> None:
    faults = [_fault(0, 0), _fault(0, 2, start=15.0), _fault(1, 1, kind="ramp")]
    m = {**BASE, "faults": [_entry(), _entry(delay=0.8, correct=False, settle=None),
                            _entry(settle=6.0)]}
    checks = {c.target.key: c for c in evaluate_targets(m, targets_for_run(faults, True))}
    assert checks["faults[0].detection_delay_s"].passed is True
    assert checks["faults[1].detection_delay_s"].passed is False
    assert checks["faults[1].isolated_correctly"].passed is False
    assert checks["faults[1].settle_5pct_s"].passed is None  # never settled: n/a
    assert "faults[2].settle_5pct_s" not in checks  # a ramp's settling includes its ramp
    assert checks["faults[2].detected"].target.description.startswith(
        "fault 2 (robot 1, actuator 1, ramp, 8 s)")
    assert checks["tracking_error_max_m"].passed is True
    assert "tracking_error_max_m" not in [t.key for t in targets_for_run(faults, False)]
    assert checks["faults[0].detection_delay_s"].target.unit == "s"


def test_metric_value_reads_fault_entries() -> None:
    m = {"a": 1, "faults": [{"detected": True}]}
    assert metric_value(m, "a") == 1 and metric_value(m, "faults[0].detected") is True
    assert metric_value(m, "faults[3].detected") is None and metric_value(m, "b") is None


def test_the_papers_numeric_bounds_judge_the_paper_scenario_only() -> None:
    from coopdiag.report.output import is_paper_scenario
    from coopdiag.simulation.scenario import Scenario

    paper = Scenario.paper()
    assert is_paper_scenario(paper.with_overrides({"simulation.seed": 7, "faults": [],
                                                   "control.fault_tolerant": True}))
    assert not is_paper_scenario(paper.with_overrides({"communication.loss": 0.2}))
    # the bounds were set for the paper's 100 s run and its fault at 40 s
    assert not is_paper_scenario(paper.with_overrides({"simulation.duration": 12.0}))
    assert not is_paper_scenario(paper.with_overrides({"faults.0.start": 20.0}))
    assert not is_paper_scenario(paper.with_overrides({"faults.0.magnitude": 2.0}))
    faults = [_fault(0, 0)]
    m = {**BASE, "position_estimate_max_error_m": 0.2,
         "faults": [_entry(delay=0.8, correct=False)]}
    other = {c.target.key: c for c in evaluate_targets(
        m, targets_for_run(faults, True, paper_scenario=False))}
    for key in ("position_estimate_max_error_m", "nominal_fault_estimate_max",
                "faults[0].detection_delay_s", "faults[0].settle_5pct_s",
                "tracking_error_max_m"):
        assert other[key].target.op == "info" and other[key].passed is None
        assert other[key].target.description.endswith("(the paper scenario's bound)")
    assert other["false_alarms"].passed is True  # checks for any scenario keep a verdict
    assert other["faults[0].isolated_correctly"].passed is False
    paper_run = {c.target.key: c for c in evaluate_targets(m, targets_for_run(faults, True))}
    assert paper_run["position_estimate_max_error_m"].passed is False


def test_a_fault_that_never_starts_is_listed_not_graded() -> None:
    faults = [_fault(0, 0, start=50.0), _fault(1, 2, start=30.0)]
    m = {**BASE, "faults": [_entry(detected=False, delay=None, correct=None, settle=None),
                            _entry(detected=False, delay=None, correct=None, settle=None)]}
    for ftc in (False, True):
        checks = {c.target.key: c for c in evaluate_targets(
            m, targets_for_run(faults, ftc, duration=30.0))}
        # fault 1 starts at the end (30 s): not injected either; the run is fault-free
        assert sorted(checks) == ["false_alarms", "faults[0].start", "faults[1].start",
                                  "localization_rmse_m", "nominal_fault_estimate_max",
                                  "position_estimate_max_error_m"]
        assert all(c.passed is not False for c in checks.values())
        row = checks["faults[0].start"]
        assert row.passed is None and row.target.op == "info" and row.value is None
        assert "not injected" in row.target.description and row.target.bound == "end 30"
    injected = {c.target.key: c for c in evaluate_targets(
        m, targets_for_run(faults[1:], True, duration=30.5))}
    assert injected["faults[0].detected"].passed is False  # injected and missed: FAIL
    assert "tracking_error_max_m" in injected


@pytest.mark.parametrize("start, graded", [(29.97, False), (29.95, False), (29.9, True)])
def test_a_fault_too_close_to_the_end_to_alarm_is_not_graded(start: float,
                                                             graded: bool) -> None:
    faults = [_fault(0, 0, start=start)]
    m = {**BASE, "faults": [_entry(detected=False, delay=None, correct=None, settle=None)]}
    checks = {c.target.key: c for c in evaluate_targets(
        m, targets_for_run(faults, False, duration=30.0, persistence=0.05))}
    if graded:  # 0.1 s before the end: an alarm can rise, a miss is a FAIL
        assert checks["faults[0].detected"].passed is False
        assert "faults[0].start" not in checks
    else:  # 0.05 s or less: no alarm can rise (it needs 0.05 s above the threshold)
        row = checks["faults[0].start"]
        assert row.passed is None and row.target.op == "info"
        assert "persistence (0.05 s)" in row.target.description
        assert not any(k.startswith("faults[0].detect") for k in checks)


def test_the_report_says_why_a_fault_is_not_graded() -> None:
    from coopdiag.report.html import _faults_html

    faults = [_fault(0, 0, start=50.0), _fault(1, 2, start=10.0)]
    entries = [_entry(detected=False, delay=None, correct=None, settle=None), _entry()]
    page = _faults_html(entries, targets_for_run(faults, False, duration=30.0))
    assert "<th>note</th>" in page
    rows = page.split("<tr>")[2:]
    assert "not injected" in rows[0] and "not injected" not in rows[1]
    assert "<th>note</th>" not in _faults_html(entries[1:], targets_for_run(
        faults[1:], False, duration=30.0))
