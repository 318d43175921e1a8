"""ProcessGroup: every child and grandchild is gone after stop(), SIGTERM-deaf ones too."""

from __future__ import annotations

import os
import sys
import threading
import time
from pathlib import Path

import psutil

from coopdiag.live.orchestrate import ProcessGroup, check_load

DEAF = ("import signal, sys, time\n"
        "signal.signal(signal.SIGTERM, signal.SIG_IGN)\n"
        "print('ready', flush=True)\n"
        "while True: time.sleep(1)\n")
SLEEPER = "import time\\nwhile True: time.sleep(1)"
PARENT = ("import subprocess, sys, time\n"
          f"c = subprocess.Popen([sys.executable, '-c', '{SLEEPER}'])\n"
          "print(c.pid, flush=True)\n"
          "while True: time.sleep(1)\n")


def _line(path: Path, timeout: float = 30.0) -> str:
    ev = threading.Event()
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        text = path.read_text() if path.exists() else ""
        if text.endswith("\n"):
            return text.strip()
        ev.wait(0.02)
    raise AssertionError(f"{path}: child did not start")


def _gone(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


def test_stop_leaves_nothing_running(tmp_path: Path) -> None:
    group = ProcessGroup()
    deaf = group.start([sys.executable, "-c", DEAF], tmp_path / "deaf.log")
    parent = group.start([sys.executable, "-c", PARENT], tmp_path / "parent.log")
    assert _line(tmp_path / "deaf.log") == "ready"
    grandchild = int(_line(tmp_path / "parent.log"))
    assert os.getpgid(deaf.pid) == os.getpgid(parent.pid) == os.getpgid(grandchild) \
        == group.pgid != os.getpgid(0)
    t0 = time.monotonic()
    group.stop(timeout=0.5)
    assert time.monotonic() - t0 < 10
    assert group.alive() == []
    assert deaf.returncode == -9  # ignored SIGTERM: killed
    assert all(_gone(p) for p in (deaf.pid, parent.pid, grandchild))


def test_load_check_scales_with_robots_and_speed() -> None:
    small = check_load(3, 1000.0, 1.0, neighbours=2)
    big = check_load(20, 20 * 1000.0, 10.0, neighbours=19)
    assert small.ok and not big.ok
    assert big.messages_per_s == (20 * 1000.0 + 20 * 19 * 10.0) * 10.0


def test_live_refuses_a_team_the_machine_cannot_run(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    import tomllib

    from coopdiag.cli import main
    from coopdiag.io.scenario_file import dumps_toml

    root = Path(__file__).resolve().parents[2]
    d = tomllib.loads((root / "scenarios" / "paper.toml").read_text())
    d["robots"] = [d["robots"][0]] * 20
    sc = tmp_path / "big.toml"
    sc.write_text(dumps_toml(d))
    out = tmp_path / "out"
    assert main(["live", str(sc), "--out", str(out), "--speed", "10"]) == 2
    err = capsys.readouterr().err
    assert "20 robots at speed 10" in err and "cores" in err
    assert not out.exists()  # refused before anything is written or started
