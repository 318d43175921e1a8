"""Live series and metrics: zero-order hold on the grid, run's keys from the simulation,
and the monitor's recording read back."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from coopdiag.live import wire
from coopdiag.live.monitor import Monitor, read_recording, write_recording
from coopdiag.live.series import live_metrics, series_of


def _diag(robot: str, t: float, level: str = "OK", f: tuple[float, ...] = (0.0, 0.0),
          alarms: tuple[bool, ...] = (False, False), pose: Any = (0.0, 0.0, 0.0)
          ) -> wire.Diagnosis:
    return wire.Diagnosis(robot, t, level, "m", np.array(pose, dtype=float), 0.1,
                          np.array(f), np.array(alarms), (), (), (), ())


def test_series_holds_each_robot_last_value() -> None:
    ds = [_diag("a", 0.0, f=(1.0, 0.0)), _diag("b", 0.05), _diag("a", 0.1, "ERROR", (2.0, 0.0),
                                                                  (True, False))]
    s = series_of(ds, ["a", "b", "c"])
    np.testing.assert_allclose(s.time, [0.0, 0.05, 0.1])
    np.testing.assert_array_equal(s.fault_estimate[:, 0, 0], [1.0, 1.0, 2.0])
    np.testing.assert_array_equal(s.error[:, 0], [False, False, True])
    assert np.isnan(s.pose[0, 1, 0]) and s.pose[1, 1, 0] == 0.0  # b unknown before 0.05
    assert list(s.levels[:, 2]) == ["STALE"] * 3  # c never heard of


class FakeSession:
    def subscribe(self, key: str, cb: Any, msgtype: str | None = None) -> None:
        self.cb = cb


def test_monitor_records_and_reads_back(tmp_path: Path) -> None:
    fs = FakeSession()
    mon = Monitor(fs, ["a", "b"], stale_after_s=1e9)  # type: ignore[arg-type]
    sent = [_diag("a", 0.1 * k, "ERROR" if k > 5 else "OK", (0.1 * k, 0.0), (k > 5, False))
            for k in range(10)]
    for d in sent:
        fs.cb(wire.DIAGNOSTICS_KEY, wire.encode_diagnostics([(d, d.pose)]))
    fs.cb(wire.DIAGNOSTICS_KEY, b"not cdr")
    assert mon.errors == 1
    state = mon.state()
    assert state["a"][0] == "ERROR" and state["b"] == ("STALE", None)
    files = write_recording(mon, tmp_path)
    assert sorted(files) == ["diagnostics.mcap", "metrics.json", "report.html"]
    back = read_recording(tmp_path / "diagnostics.mcap")
    assert [d.t for d in back] == [d.t for d in sent]
    np.testing.assert_array_equal([d.fault_estimate for d in back],
                                  [d.fault_estimate for d in sent])
    m = live_metrics(series_of(back, ["a", "b"]))
    assert m["per_robot"]["fault_detected"] == [True, False]
    assert m["per_robot"]["isolated_actuator"] == [0, None]


@pytest.fixture(scope="module")
def paper_run() -> Any:
    from coopdiag.simulation.engine import simulate
    from coopdiag.simulation.scenario import Scenario

    sc = Scenario.paper().with_overrides({"simulation.duration": 8.0, "faults": [
        {"robot": 0, "actuator": 0, "kind": "abrupt", "magnitude": 5.0, "start": 4.0}],
        "diagnosis.startup": 2.0})
    return simulate(sc, seed=0)


def test_metrics_of_the_runs_own_diagnosis_match_run(paper_run: Any) -> None:
    """Fed the simulation's own estimates every 0.1 s, the live metrics are run's."""
    r = paper_run
    keep = np.flatnonzero(np.isclose(np.mod(r.time + 1e-9, 0.1), 0.0, atol=1e-6))
    ds = []
    for k in keep:
        for i in range(r.n_robots):
            lv = "ERROR" if r.alarm[k, i] else "OK"
            ds.append(_diag(f"r{i}", float(r.time[k]), lv, tuple(r.fault_estimate[k, i]),
                            tuple(r.fault_alarm[k, i]), r.estimate[k, i, :3]))
    m = live_metrics(series_of(ds, ["r0", "r1", "r2"]), r)
    ref = r.metrics()
    assert set(ref) <= set(m)
    for key in ("fault_detected", "isolated_actuator", "isolated_correctly", "false_alarms"):
        assert m[key] == ref[key], key
    assert m["fault_detection_delay_s"] == pytest.approx(ref["fault_detection_delay_s"],
                                                         abs=0.1 + 1e-9)
    assert m["position_estimate_max_error_m"] == pytest.approx(
        ref["position_estimate_max_error_m"], rel=0.05)


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _send(fs: FakeSession, d: wire.Diagnosis) -> None:
    fs.cb(wire.DIAGNOSTICS_KEY, wire.encode_diagnostics([(d, d.pose)]))


def test_monitor_records_stale_and_back_and_metrics_agree(tmp_path: Path) -> None:
    """a silent 3 wall s (> 1.95) mid-run: one STALE decision, recorded, back at its next
    diagnosis; b silent at the end: STALE in the final counts; nothing after stop()."""
    from coopdiag.live.monitor import LEVEL_TOPIC, read_level_events

    fs, clock = FakeSession(), Clock()
    mon = Monitor(fs, ["a", "b"], stale_after_s=1.95, clock=clock)  # type: ignore[arg-type]
    mon.update()
    assert mon.events == []  # never heard of: STALE in the view, not a decision
    for k in range(40):  # wall = team time: 0.1 s per step
        clock.now = 0.1 * k
        if k < 10 or k == 39:  # a silent from 1.0 s, back at 3.9 s
            _send(fs, _diag("a", 0.1 * k))
        if k < 25:  # b silent from 2.5 s on
            _send(fs, _diag("b", 0.1 * k, "WARN"))
        mon.update()
    ev = mon.events
    assert [(e.robot, e.level) for e in ev] == [("a", "STALE"), ("a", "OK")]
    assert ev[0].t == pytest.approx(2.4)  # the team's clock then: b's last diagnosis
    assert ev[0].silent_s == pytest.approx(2.0)
    assert ev[1].t == pytest.approx(3.9)
    clock.now = 5.0
    mon.update()  # b silent 2.6 s at wall 5.0
    assert [(e.robot, e.level) for e in mon.events][-1] == ("b", "STALE")
    mon.stop()
    clock.now = 60.0  # the shutdown: no decision any more
    mon.update()
    assert len(mon.events) == 3
    write_recording(mon, tmp_path)
    back = read_level_events(tmp_path / "diagnostics.mcap")
    assert back == mon.events
    from mcap.reader import make_reader

    with open(tmp_path / "diagnostics.mcap", "rb") as fh:
        topics = {c.topic for c in make_reader(fh).get_summary().channels.values()}
    assert LEVEL_TOPIC.format(robot="a") in topics
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["live_stale_events"] == 2 and m["per_robot"]["stale_events"] == [1, 1]
    assert (m["live_final_stale"], m["live_final_ok"], m["live_final_warn"]) == (1, 1, 0)
    s = series_of(read_recording(tmp_path / "diagnostics.mcap"), ["a", "b"], back)
    t = s.time
    assert set(s.levels[(t >= 2.4 - 1e-9) & (t < 3.9 - 1e-9), 0]) == {"STALE"}
    assert set(s.levels[(t > 0.5) & (t < 2.35), 0]) == {"OK"} and s.levels[-1, 0] == "OK"
    assert set(s.levels[t < 2.35, 1]) == {"WARN"} and s.levels[-1, 1] == "STALE"
