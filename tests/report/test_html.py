"""report.html: self-contained, shows figures, metrics, targets, scenario, seed, version."""

from __future__ import annotations

import base64
import re

from coopdiag.io.metrics import demo_metrics
from coopdiag.report.html import format_value, render_report
from coopdiag.report.targets import PAPER_TARGETS, evaluate_targets

PNG = b"\x89PNG\r\n\x1a\n" + b"fake-png-bytes"


def _metrics(**over):
    m = {
        "localization_rmse_m": 0.061, "localization_max_error_m": 0.2,
        "position_estimate_max_error_m": 0.05, "tracking_error_max_m": 0.8,
        "fault_detected": True, "fault_detection_delay_s": 0.12, "isolated_actuator": 0,
        "fault_estimate_settle_5pct_s": 3.1, "nominal_fault_estimate_max": 0.04,
        "false_alarms": 0,
    }
    m.update(over)
    m["per_robot"] = {k: [v, None, v] for k, v in m.items() if k != "per_robot"}
    return m


def test_targets_pass_fail_and_na() -> None:
    checks = {c.target.key: c for c in evaluate_targets(_metrics(
        fault_detection_delay_s=0.7, fault_estimate_settle_5pct_s=None))}
    assert checks["fault_detection_delay_s"].passed is False
    assert checks["fault_estimate_settle_5pct_s"].passed is None
    assert checks["isolated_actuator"].passed is True
    assert checks["fault_detected"].passed is True
    assert checks["localization_rmse_m"].passed is None  # informative
    assert evaluate_targets({"isolated_actuator": 2})[2].passed is False
    assert len(checks) == len(PAPER_TARGETS)


def test_report_is_self_contained_and_complete() -> None:
    m = demo_metrics(_metrics(false_alarms=3), _metrics(), _metrics(tracking_error_max_m=0.5))
    figs = [("distances", "Distances", "Ranges (paper Fig. 5).", PNG),
            ("residuals", "Residuals", "Residuals <and> alarms.", PNG)]
    toml = '[simulation]\ndt = 0.01\nnote = "a <b> & c"\n'
    page = render_report(title="coopdiag demo", metrics=m, figures=figs, scenario_toml=toml,
                         seed=1234, version="9.9.9", wall_times={"nominal": 1.25})
    assert page.startswith("<!DOCTYPE html>")
    # figures embedded, not linked
    b64 = base64.b64encode(PNG).decode()
    assert page.count(f'src="data:image/png;base64,{b64}"') == 2
    # no external reference of any kind
    assert not re.search(r"(https?:|//[a-z]|src=\"(?!data:)|<link|<script|@import|url\()", page)
    # identity, scenario (escaped), metrics, targets
    assert "coopdiag 9.9.9" in page and "seed 1234" in page and "nominal 1.25 s" in page
    assert "note = &quot;a &lt;b&gt; &amp; c&quot;" in page
    assert "Residuals &lt;and&gt; alarms." in page
    for key in ("fault_detection_delay_s", "tracking_error_max_m", "false_alarms"):
        assert f"<code>{key}</code>" in page
    assert "FAIL" in page and "PASS" in page  # 3 false alarms fail, the rest pass
    assert "7 of 8 targets met" in page
    assert "Per robot, faulty_ftc run" in page


def test_single_run_report_lists_metrics() -> None:
    page = render_report(title="run", metrics=_metrics(), figures=[], scenario_toml="",
                         seed=0, version="0")
    assert "this run" in page and "8 of 8 targets met" in page
    assert "<th>r2</th>" in page


def test_format_value() -> None:
    assert format_value(None) == "null"
    assert format_value(True) == "true"
    assert format_value(3) == "3"
    assert format_value(0.123456) == "0.1235"


def test_null_metrics_are_counted_as_not_checkable() -> None:
    page = render_report(title="run", metrics=_metrics(fault_detection_delay_s=None),
                         figures=[], scenario_toml="", seed=0, version="0")
    assert "7 of 8 targets met; 1 not checkable (metric null)" in page


def test_faults_table_lists_each_fault_and_lists_stay_out_of_the_metric_rows() -> None:
    m = _metrics()
    m["faults"] = [
        {"robot": 0, "actuator": 1, "kind": "ramp", "start": 6.0, "detected": True,
         "detection_delay_s": 0.14, "isolated_actuators": [0, 2], "isolated_correctly": False,
         "size_estimate": {"slope": 2.047, "final": 3.987}, "settle_5pct_s": None},
    ]
    m["warnings"] = ["robot 0: lost fixes"]
    page = render_report(title="run", metrics=m, figures=[], scenario_toml="", seed=0,
                         version="0", notes=["run: robot 0: lost fixes"])
    assert "<h3>Faults</h3>" in page
    assert "[0, 2]" in page and "slope 2.047, final 3.987" in page
    assert "<code>faults</code>" not in page and "<code>warnings</code>" not in page
    assert "run: robot 0: lost fixes" in page
