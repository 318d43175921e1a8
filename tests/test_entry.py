"""The console entry point handles Ctrl-C before importing coopdiag."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import coopdiag_entry

SRC = Path(coopdiag_entry.__file__).parents[1]


def test_ctrl_c_while_importing_prints_one_line_and_exits_130() -> None:
    # The handler is installed before `coopdiag` is imported: SIGINT the process as soon
    # as it says so (the import of coopdiag is held back until stdin closes).
    code = ("import sys, signal, coopdiag_entry as e\n"
            "signal.signal(signal.SIGINT, e._interrupted_while_starting)\n"
            "assert 'coopdiag' not in sys.modules\n"
            "print('ready', flush=True); sys.stdin.read()\n"
            "import coopdiag.cli\n")
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    p = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True)
    assert p.stdout is not None and p.stdout.readline() == "ready\n"
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130
    assert err == coopdiag_entry.INTERRUPTED + "\n"


def test_main_restores_the_handler_and_runs_the_cli(monkeypatch) -> None:
    monkeypatch.setattr(sys, "argv", ["coopdiag", "--version"])
    before = signal.getsignal(signal.SIGINT)
    assert coopdiag_entry.main() == 0
    assert signal.getsignal(signal.SIGINT) is before
