"""Round trip: a short faulty paper run, recorded as a bag, read, fused and diagnosed, gives
the in-memory run's detection (within one ranging period), its isolated actuator and a
fused position error within 10 % of the run's (issue 9; full-length figures in
docs/logs.md, "Round trip")."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from coopdiag.io.logs import read_log
from coopdiag.io.logs.bag_writer import write_recording
from coopdiag.io.team_file import load_team
from coopdiag.logs.pipeline import diagnose_log
from coopdiag.simulation import Scenario, simulate

FAULT_AT = 13.0


@pytest.mark.parametrize("schedule", ["snapshot", "tdma"])
def test_recorded_paper_run_diagnoses_like_the_run(tmp_path: Path, schedule: str) -> None:
    sc = Scenario.paper().with_overrides({
        "simulation.duration": 17.0, "diagnosis.startup": 2.0, "ranging.schedule": schedule,
        "faults": [{"robot": 0, "actuator": 0, "kind": "abrupt", "magnitude": 5.0,
                    "start": FAULT_AT}],
    })
    res = simulate(sc, seed=0)
    m = res.metrics()
    bag = write_recording(tmp_path / "bag", res)
    team = load_team(bag / "team.toml")
    t0 = time.perf_counter()
    d = diagnose_log(read_log(bag, team), team)
    print(f"read+fuse+diagnose {time.perf_counter() - t0:.2f} s")
    run_detect = FAULT_AT + m["fault_detection_delay_s"]
    r0 = d.findings[0]
    assert r0.first_alarm is not None
    assert abs(r0.first_alarm - run_detect) <= 1.0 / sc.ranging.rate
    assert [f.actuator for f in r0.faults] == [m["isolated_actuator"]] == [0]
    assert r0.faults[0].size == pytest.approx(5.0, rel=0.05)
    assert not d.findings[1].detected and not d.findings[2].detected
    # fused error over the run's fault-free window (t >= startup; robot 0 before onset)
    assert d.truth is not None
    e = np.linalg.norm(d.position - d.truth[..., :2], axis=-1)
    free = (d.time >= sc.diagnosis.startup)[:, None] & np.isfinite(e)
    free[:, 0] &= d.time < FAULT_AT
    assert np.max(e[free]) <= 1.1 * m["position_estimate_max_error_m"]
