"""Defects found by the issue-12 audit (devices as input, never-injected faults, the
unicycle advice, campaign folders, messages). In-process through ``cli.main``."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest

from coopdiag import cli
from coopdiag._validation import read_config_text
from coopdiag.errors import ScenarioError
from coopdiag.io.scenario_file import scenario_to_toml
from coopdiag.io.team_file import load_team
from coopdiag.simulation.scenario import Scenario
from coopdiag.workflows import run as workflows_run


def _no_simulation(monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(*a: Any, **k: Any) -> None:
        pytest.fail("the command simulated although its input was refused")

    monkeypatch.setattr(workflows_run, "_simulate", boom)


@pytest.fixture
def fifo(tmp_path: Path) -> Path:
    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs on this platform")
    p = tmp_path / "pipe.toml"
    os.mkfifo(p)
    return p


@pytest.mark.parametrize("command", [["run"], ["analyze"], ["campaign", "--runs", "2"]])
@pytest.mark.parametrize("source", ["/dev/zero", "fifo"])
def test_a_device_or_pipe_is_refused_unread(command: list[str], source: str, fifo: Path,
                                            tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    _no_simulation(monkeypatch)
    path = str(fifo) if source == "fifo" else source
    if not Path(path).exists():
        pytest.skip(f"no {path} here")
    args = [command[0], path, *command[1:]]
    if command[0] != "analyze":
        args += ["--out", str(tmp_path / "o")]
    assert cli.main(args) == 2  # a FIFO without a writer must not block, /dev/zero not fill
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a regular file" in err, err
    assert ("a pipe" if source == "fifo" else "a character device") in err
    assert not (tmp_path / "o").exists()


def test_the_team_reader_is_the_same_guarded_reader(fifo: Path) -> None:
    with pytest.raises(ScenarioError, match="is a pipe, not a regular file; give the team"):
        load_team(fifo)


@pytest.mark.parametrize("where", ["log", "in_folder", "config"])
def test_diagnose_refuses_a_pipe_as_log_or_team_file(where: str, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs on this platform")
    from coopdiag.io.logs.bag_writer import recording_team, team_to_toml

    team = tmp_path / "team.toml"
    team.write_text(team_to_toml(recording_team(Scenario.paper())))
    log = tmp_path / "f.mcap"
    if where == "in_folder":
        folder = tmp_path / "rec"
        folder.mkdir()
        os.mkfifo(folder / "x.mcap")
        args = ["diagnose", str(folder), "--config", str(team)]
    elif where == "log":
        os.mkfifo(log)
        args = ["diagnose", str(log), "--config", str(team)]
    else:
        log.write_bytes(b"")
        os.mkfifo(tmp_path / "pipe.toml")
        args = ["diagnose", str(log), "--config", str(tmp_path / "pipe.toml")]
    assert cli.main([*args, "--out", str(tmp_path / "o")]) == 2  # no hang on the pipe
    err = capsys.readouterr().err
    assert "is a pipe, not a regular file" in err and "no such" not in err, err
    assert not (tmp_path / "o").exists()


def test_the_reader_never_reads_past_the_limit(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    p = tmp_path / "s.toml"
    p.write_text("x = 1\n" + "# pad\n" * 100)
    reads: list[int] = []
    real = os.fdopen

    def spy(*a: Any, **k: Any) -> Any:
        fh = real(*a, **k)
        orig = fh.read

        def read(n: int = -1) -> bytes:
            reads.append(n)
            return orig(n)

        fh.read = read
        return fh

    monkeypatch.setattr(os, "fdopen", spy)
    with pytest.raises(ScenarioError, match="more than 50 bytes; a scenario file is at most"):
        read_config_text(p, "scenario", 50)
    assert reads == [51]
    assert read_config_text(p, "scenario").startswith("x = 1")


@pytest.fixture(scope="module")
def short(tmp_path_factory: pytest.TempPathFactory) -> Path:
    sc = Scenario.paper().with_overrides({"simulation.duration": 12.0})
    p = tmp_path_factory.mktemp("audit") / "short.toml"
    p.write_text(scenario_to_toml(sc))
    return p


def _executor() -> Any:
    """An in-process run_campaign writing rows of a detected fault."""
    from coopdiag.simulation import montecarlo

    def row(spec: Any) -> dict[str, Any]:
        return {"faulty": spec.faulty, "fault_detected": spec.faulty,
                "isolated_actuator": spec.actuator, "false_alarms": 0,
                "fault_detection_delay_s": 0.2 if spec.faulty else None,
                "identified_magnitude": spec.magnitude, "fault_magnitude": spec.magnitude,
                "residual_peak_fault_free": 0.1, "residual_peak_fault":
                2.0 if spec.faulty else None, "threshold": 1.0}

    def run(fn: Any, specs: Any, *, done: Any = (), on_row: Any, progress: Any = None,
            status: Any = None, **kw: Any) -> int:
        todo = [s for s in specs if s.run_id not in set(done)]
        for k, s in enumerate(todo, start=1):
            on_row(montecarlo._safe_call(row, s))
            if progress is not None:
                progress(k, len(todo))
        return len(todo)
    return run


@pytest.mark.parametrize(("files", "shown"), [
    (["manifest.json", "metrics.json", "report.html"],
     "another command's output set (manifest.json, metrics.json, report.html)"),
    (["holiday.png", "runs/"], "files of its own (holiday.png, runs/)"),
])
def test_campaign_refuses_a_folder_that_is_not_a_campaign(short: Path, tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch,
                                                          capsys: pytest.CaptureFixture[str],
                                                          files: list[str], shown: str) -> None:
    from coopdiag.simulation import montecarlo

    monkeypatch.setattr(montecarlo, "run_campaign", _executor())
    out = tmp_path / "o"
    out.mkdir()
    for f in files:
        (out / f).mkdir() if f.endswith("/") else (out / f).write_text("x")
    before = sorted(p.name for p in out.iterdir())
    assert cli.main(["campaign", str(short), "--runs", "2", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"holds {shown} and no campaign.json" in err, err
    assert "Choose a new or empty output directory" in err
    assert sorted(p.name for p in out.iterdir()) == before  # nothing written
    # an empty folder, a folder with only a lock left by a crash, and a campaign resume
    for d in (tmp_path / "empty", tmp_path / "locked"):
        d.mkdir()
    import json
    import socket

    from coopdiag.io.lock import LOCK_NAME

    (tmp_path / "locked" / LOCK_NAME).write_text(json.dumps(
        {"pid": 2**22 + 12345, "host": socket.gethostname(), "since": "2026-12-16"}))
    for d in (tmp_path / "empty", tmp_path / "locked", tmp_path / "locked"):
        assert cli.main(["campaign", str(short), "--runs", "2", "--out", str(d)]) == 0


def test_a_quarantined_campaign_json_is_not_called_a_redone_run(
        short: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    from coopdiag.simulation import montecarlo

    monkeypatch.setattr(montecarlo, "run_campaign", _executor())
    out = tmp_path / "c"
    args = ["campaign", str(short), "--runs", "2", "--out", str(out)]
    assert cli.main(args) == 0
    (out / "campaign.json").write_text("")
    capsys.readouterr()
    assert cli.main(args) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "quarantine/ (campaign.json written again): campaign.json: empty" in text, text
    assert "redoing" not in text


def test_small_messages(tmp_path: Path) -> None:
    from coopdiag.analysis.localizability import check_anchor_geometry
    from coopdiag.errors import DegenerateGeometryError
    from coopdiag.simulation.montecarlo import check_scheduler

    with pytest.raises(Exception, match=r"port out of range \(0–65535\)"):
        check_scheduler("tcp://127.0.0.1:99999")
    import numpy as np

    with pytest.raises(DegenerateGeometryError, match="they coincide") as info:
        check_anchor_geometry(np.zeros((3, 2)))
    assert "their line" not in str(info.value)
    p = tmp_path / "s.toml"
    text = scenario_to_toml(Scenario.paper()).replace("robot = 0", "robot = true", 1)
    p.write_text(text)
    with pytest.raises(ScenarioError, match=r"faults\.0\.robot: true — ") as e:
        Scenario.from_toml(p)
    assert "True" not in str(e.value)


def test_anchor_errors_name_the_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    _no_simulation(monkeypatch)
    p = tmp_path / "b.toml"
    sc = Scenario.paper().with_overrides({"beacons": [{"position": [0.0, 0.0]},
                                                      {"position": [5.0, 0.0]},
                                                      {"position": [10.0, 0.0]}]})
    p.write_text(scenario_to_toml(sc))
    assert cli.main(["run", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"coopdiag: error: {p}: beacons: expected 3 non-collinear"), err
    assert "collinear anchors" in err and err.count("\n") == 1
