"""live's final metrics and report (no processes): the monitor's recording and the agents'
end summaries read back, and `coopdiag run`'s targets for the same scenario."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from coopdiag.live import wire
from coopdiag.live.agent_proc import SUMMARY_PREFIX, read_summary
from coopdiag.live.monitor import Monitor, write_recording
from coopdiag.live.orchestrate import write_live_summary
from coopdiag.report.output import run_targets


class _Session:
    def subscribe(self, key: str, cb: Any, msgtype: str | None = None) -> None:
        self.cb = cb


@pytest.fixture(scope="module")
def short_paper() -> Any:
    """The paper scenario cut to 4 s: its fault at 40 s is never injected."""
    from coopdiag.simulation.engine import simulate
    from coopdiag.simulation.scenario import Scenario

    sc = Scenario.paper().with_overrides({"simulation.duration": 4.0,
                                          "diagnosis.startup": 2.0})
    assert sc.faults and sc.faults[0].start >= 4.0
    return simulate(sc, seed=0)


def _recorded(tmp_path: Path, result: Any, names: list[str]) -> None:
    fs = _Session()
    mon = Monitor(fs, names, stale_after_s=1e9)  # type: ignore[arg-type]
    for k in range(0, result.time.size, 10):
        for i, n in enumerate(names):
            d = wire.Diagnosis(n, float(result.time[k]), "OK", "m", result.estimate[k, i, :3],
                               0.05, np.zeros(result.fault.shape[2]),
                               np.zeros(result.fault.shape[2], dtype=bool), (), (), (), ())
            fs.cb(wire.DIAGNOSTICS_KEY, wire.encode_diagnostics([(d, d.pose)]))
    write_recording(mon, tmp_path)


def test_live_report_has_runs_targets_and_the_agents_counts(tmp_path: Path,
                                                            short_paper: Any) -> None:
    names = [f"r{i}" for i in range(short_paper.n_robots)]
    _recorded(tmp_path, short_paper, names)
    (tmp_path / "logs").mkdir()
    for i, n in enumerate(names[:-1]):  # the last agent wrote no summary (killed)
        summ = {"robot": n, "malformed": 20 + i, "refused": 3 * i, "counts": {}}
        (tmp_path / "logs" / f"agent_{n}.log").write_text(
            f"agent {n}: ...\n{SUMMARY_PREFIX}{json.dumps(summ)}\n")
    m = write_live_summary(tmp_path, names, short_paper, config_toml="", seed=0, note="x")
    assert m["per_robot"]["malformed_skipped"] == [20, 21, None]
    assert m["per_robot"]["inputs_refused"] == [0, 3, None]
    assert (m["live_malformed_skipped"], m["live_inputs_refused"]) == (41, 3)
    assert json.loads((tmp_path / "metrics.json").read_text())["live_malformed_skipped"] == 41
    html = (tmp_path / "report.html").read_text()
    assert "No targets" not in html
    targets = run_targets(short_paper, demo=False)
    assert any("not injected" in t.description for t in targets)
    for t in targets:  # run's rows, in live's report
        assert f"<code>{t.key}</code>" in html
    assert "<th>note</th>" in html and "no fault to grade" in html


def test_read_summary_takes_the_last_line_and_tolerates_none(tmp_path: Path) -> None:
    log = tmp_path / "a.log"
    assert read_summary(log) is None
    log.write_text(f"{SUMMARY_PREFIX}{{\"malformed\": 1}}\nnoise\n{SUMMARY_PREFIX}"
                   "{\"malformed\": 2}\n")
    assert read_summary(log) == {"malformed": 2}
    log.write_text(f"{SUMMARY_PREFIX}not json\n")
    assert read_summary(log) is None


def test_summary_of_counts_malformed_and_refused(tmp_path: Path) -> None:
    from types import SimpleNamespace

    from coopdiag.live.agent_proc import REFUSED_COUNTS, summary_of

    counts = {k: i + 1 for i, k in enumerate(REFUSED_COUNTS)}
    counts.update(ranges_rejected=50, relocalizations=0)  # not refused inputs
    node = SimpleNamespace(robot="r1", published=9, received=100, bad=22,
                           inbox=SimpleNamespace(received=5), agent=SimpleNamespace(
                               counts=counts))
    s = summary_of(node)  # type: ignore[arg-type]
    assert (s["malformed"], s["refused"], s["received"]) == (22, 15, 105)
    assert "relocalizations" not in s["counts"] and s["counts"]["ranges_rejected"] == 50
    log = tmp_path / "agent_r1.log"
    log.write_text("agent r1: ...\n" + SUMMARY_PREFIX + json.dumps(s) + "\n")
    assert read_summary(log) == s
