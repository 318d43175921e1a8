"""Stopping the live commands: SIGINT/SIGTERM end them cleanly, bad input is one line.

Review of issue 11, findings 2 (SIGTERM to ``live`` orphaned its tree), 3 (the monitor
could deadlock in its signal handler), 6 (half-written output), 10 (tracebacks).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path
from typing import IO

import psutil
import pytest

from coopdiag.cli import main
from coopdiag.io.scenario_file import dumps_toml
from coopdiag.live.transport import free_port, loopback_endpoint

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper.toml"


def _wait_line(stream: IO[str], needle: str, timeout: float) -> str:
    """Lines of ``stream`` until one holds ``needle`` (the child's readiness line)."""
    deadline = time.monotonic() + timeout
    seen = []
    while time.monotonic() < deadline:
        line = stream.readline()
        if not line:
            break
        seen.append(line)
        if needle in line:
            return line
    raise AssertionError(f"no {needle!r} within {timeout} s; got {seen!r}")


def _cli(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "coopdiag", *args], text=True,
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, env={**os.environ, "PYTHONUNBUFFERED": "1"})


def test_router_and_monitor_stop_on_bursts_of_signals(tmp_path: Path) -> None:
    ep = loopback_endpoint(free_port())
    router = _cli("router", "--listen", ep)
    mon = None
    try:
        assert router.stderr is not None
        _wait_line(router.stderr, "router: listening", 60.0)
        mon = _cli("monitor", "--connect", ep, "--robots", "r0,r1", "--quiet", "--record",
                   str(tmp_path / "rec"))
        assert mon.stderr is not None
        _wait_line(mon.stderr, "monitor: watching", 60.0)
        for k in range(30):  # the handler runs while the main loop sleeps or works
            mon.send_signal(signal.SIGTERM if k % 2 else signal.SIGINT)
        assert mon.wait(30.0) == 0
        assert (tmp_path / "rec" / "diagnostics.mcap").is_file()
        for _ in range(5):
            router.send_signal(signal.SIGTERM)
        assert router.wait(30.0) == 0
    finally:
        for p in (mon, router):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait(10.0)


@pytest.mark.parametrize("duration", ["0", "-5", "nan", "inf"])
def test_live_refuses_a_bad_duration_in_one_line(tmp_path: Path, duration: str,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert main(["live", str(PAPER), "--out", str(out), "--duration", duration]) == 2
    err = capsys.readouterr().err
    assert "--duration" in err and "Traceback" not in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_live_checks_limits_and_out_before_simulating(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    t0 = time.monotonic()
    assert main(["live", str(PAPER), "--out", str(tmp_path / "o"), "--duration", "1e7"]) == 2
    assert "memory" in capsys.readouterr().err
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["live", str(PAPER), "--out", str(f), "--duration", "5"]) == 2
    assert "not a directory" in capsys.readouterr().err
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    assert main(["live", str(PAPER), "--out", str(foreign), "--duration", "5"]) == 2
    assert "did not write" in capsys.readouterr().err
    assert time.monotonic() - t0 < 30.0  # refused before any simulation


def test_agent_connection_problems_are_one_line(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    from coopdiag.io.logs.bag_writer import recording_team, team_to_toml
    from coopdiag.simulation.scenario import Scenario

    team = tmp_path / "team.toml"
    team.write_text(team_to_toml(recording_team(Scenario.paper())))
    assert main(["agent", "--config", str(team), "--robot", "r9"]) == 2
    assert "--robot r9: not in" in capsys.readouterr().err
    a_file = tmp_path / "afile"
    a_file.write_text("")
    assert main(["agent", "--config", str(team), "--robot", "r0", "--state-dir",
                 str(a_file)]) == 2  # refused before connecting (no router here)
    assert "--state-dir" in capsys.readouterr().err
    closed = loopback_endpoint(free_port())
    for ep in (closed, "foo://bar"):
        assert main(["agent", "--config", str(team), "--robot", "r0", "--connect", ep]) == 2
        err = capsys.readouterr().err
        assert f"--connect {ep}: cannot open a Zenoh session" in err
        assert "Traceback" not in err and "coopdiag router" in err


@pytest.mark.slow
def test_sigterm_to_live_stops_the_whole_tree_and_writes_nothing(tmp_path: Path) -> None:
    d = tomllib.loads(PAPER.read_text())
    d["robots"] = d["robots"][:2]
    scenario = tmp_path / "two.toml"
    scenario.write_text(dumps_toml(d))
    out = tmp_path / "out"
    live = _cli("live", str(scenario), "--out", str(out), "--duration", "30")
    try:
        assert live.stderr is not None
        _wait_line(live.stderr, "agents ready", 240.0)
        tree = psutil.Process(live.pid).children(recursive=True)
        assert len(tree) >= 3  # the monitor and two agents
        live.send_signal(signal.SIGTERM)
        assert live.wait(60.0) == 130  # as Ctrl-C (docs/live.md)
        _, alive = psutil.wait_procs(tree, timeout=30.0)
        assert alive == []
    finally:
        if live.poll() is None:
            live.kill()
            live.wait(10.0)
    assert not out.exists()  # the staged set is discarded, nothing half-written
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".out")] == []
