"""``coopdiag live`` end to end: simulator, 3 agent processes and the monitor on loopback.

The paper scenario shortened to 10 s with its fault (5 N m, robot 0, actuator 0) at 5 s,
replayed at 2x with 20 % loss and 100 ms delay on the agents' neighbour links: the fault
must be detected and isolated to actuator 0 with no false alarm, metrics.json must hold
``coopdiag run``'s keys, and no process of the run may be left. Slow (each process imports
coopdiag and designs its observer): run with COOPDIAG_LIVE_SLOW=1.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import psutil
import pytest

from coopdiag.diagnosis.metrics import METRIC_KEYS
from coopdiag.io.scenario_file import dumps_toml

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_live_detects_and_isolates_under_network_faults(tmp_path: Path) -> None:
    d = tomllib.loads((ROOT / "scenarios" / "paper.toml").read_text())
    d["faults"][0]["start"] = 5.0
    d["diagnosis"]["startup"] = 2.0
    scenario = tmp_path / "small.toml"
    scenario.write_text(dumps_toml(d))
    out = tmp_path / "out"
    before = {p.pid for p in psutil.process_iter()}
    run = subprocess.run([sys.executable, "-m", "coopdiag", "live", str(scenario), "--out",
                          str(out), "--speed", "2", "--duration", "10", "--loss", "0.2",
                          "--delay", "0.1"], capture_output=True, text=True, timeout=240)
    assert run.returncode == 0, run.stderr
    # the children run in a staging folder beside out (published at the end)
    left = [p for p in psutil.process_iter(["pid", "cmdline"])
            if p.info["pid"] not in before and str(tmp_path) in
            " ".join(p.info["cmdline"] or [])]
    assert left == []
    assert (out / "manifest.json").is_file()
    m = json.loads((out / "metrics.json").read_text())
    assert set(METRIC_KEYS) <= set(m)
    assert m["fault_detected"] is True
    assert m["isolated_actuator"] == 0 and m["isolated_correctly"] is True
    assert m["false_alarms"] == 0
    assert m["fault_detection_delay_s"] <= 0.1 + 1e-9  # within one ranging period
    for name in ("diagnostics.mcap", "report.html", "team.toml"):
        assert (out / name).is_file()
    # the monitor stops before the agents: their shutdown is not STALE
    assert m["live_stale_events"] == 0 and m["live_final_stale"] == 0
    assert m["per_robot"]["malformed_skipped"] == [0, 0, 0]  # every agent's summary read
    assert "malformed" in run.stderr and "No targets" not in (out / "report.html").read_text()
    for k in range(3):
        tail = (out / "logs" / f"agent_r{k}.log").read_text()
        assert "outputs published" in tail  # each agent exited cleanly on SIGTERM
