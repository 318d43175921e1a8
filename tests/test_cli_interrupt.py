"""A real Ctrl-C while a campaign's local Dask workers start: the command line in a child
process, SIGINT to its whole process group (what a terminal sends) as soon as it says the
workers are starting. One line, exit status 130, no traceback, no process left."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
from pathlib import Path

import psutil
import pytest

from coopdiag.io.scenario_file import scenario_to_toml
from coopdiag.simulation.scenario import Scenario

_SIGINT_BIT = 1 << (signal.SIGINT - 1)


def _ignores_sigint(pid: int) -> bool | None:
    try:
        with open(f"/proc/{pid}/status") as f:
            fields = dict(line.split(":", 1) for line in f if ":" in line)
    except OSError:  # already gone
        return None
    return bool(int(fields["SigIgn"], 16) & _SIGINT_BIT)


def _forked_by_the_fork_server(proc: psutil.Process) -> bool:
    """The fork server or a worker it forked (they share its command line: no exec).

    Other descendants (a helper the campaign process runs, caught between its fork and
    its exec) take their own signal dispositions and are not workers.
    """
    try:
        return any("forkserver" in part for part in proc.cmdline())
    except psutil.Error:  # already gone
        return False


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs /proc")
def test_ctrl_c_while_workers_start(tmp_path: Path) -> None:
    scenario = tmp_path / "short.toml"
    scenario.write_text(scenario_to_toml(
        Scenario.paper().with_overrides({"simulation.duration": 2.0})))
    out = tmp_path / "camp"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    p = subprocess.Popen(
        [sys.executable, "-c", "import sys; from coopdiag_entry import main; sys.exit(main())",
         "campaign", str(scenario), "--runs", "2", "--workers", "1", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        start_new_session=True)
    try:
        assert p.stdout is not None
        lines = []
        for line in p.stdout:
            lines.append(line)
            if line.startswith("starting 1 local worker process"):
                break
        assert lines and lines[-1].startswith("starting"), lines
        os.killpg(p.pid, signal.SIGINT)  # the parent, the fork server and any worker
        seen: dict[int, psutil.Process] = {}
        ignoring: dict[int, bool | None] = {}
        parent = psutil.Process(p.pid)
        while p.poll() is None:  # every process the campaign starts, until it exits
            try:
                for c in parent.children(recursive=True):
                    seen.setdefault(c.pid, c)
                    if c.pid not in ignoring and _forked_by_the_fork_server(c):
                        ignoring[c.pid] = _ignores_sigint(c.pid)
            except psutil.NoSuchProcess:
                break
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.wait(timeout=0.05)
        rest_out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert p.returncode == 130, (rest_out, err)
    assert err.splitlines() == [f"coopdiag: interrupted; 0 of 2 runs saved in {out}; run the "
                                "same command to resume"]
    assert "runs done" not in rest_out  # no run was started after the Ctrl-C
    assert seen  # the fork server at least was up when the signal came
    assert ignoring  # the fork server (and any worker) was seen
    assert all(v is not False for v in ignoring.values()), ignoring  # no worker traceback
    _, alive = psutil.wait_procs(list(seen.values()), timeout=30)
    assert not alive, [a.pid for a in alive]
