"""The folder lock: exclusive, names its holder, broken only when the holder is gone."""

from __future__ import annotations

import json
import os
import socket
from pathlib import Path

import pytest

from coopdiag.errors import FolderLockedError
from coopdiag.io.lock import LOCK_NAME, FolderLock, pid_alive

DEAD_PID = 2**31 - 2  # above any pid_max: no such process


def _plant(folder: Path, pid: int, host: str) -> None:
    folder.mkdir(exist_ok=True)
    (folder / LOCK_NAME).write_text(json.dumps({"pid": pid, "host": host,
                                                "since": "2026-12-16T01:00:00Z"}))


def test_a_second_holder_is_refused_with_pid_host_and_since(tmp_path: Path) -> None:
    with FolderLock(tmp_path / "c", "campaign") as lock:
        held = json.loads(lock.path.read_text())
        assert held["pid"] == os.getpid() and held["host"] == socket.gethostname()
        with pytest.raises(FolderLockedError) as info:
            FolderLock(tmp_path / "c", "campaign").acquire()
        msg = str(info.value)
        assert f"pid {os.getpid()} on {socket.gethostname()}, since {held['since']}" in msg
        assert "another campaign" in msg
    assert not (tmp_path / "c" / LOCK_NAME).exists()  # released on exit
    assert sorted(p.name for p in (tmp_path / "c").iterdir()) == []


def test_the_lock_is_released_when_the_block_raises(tmp_path: Path) -> None:
    with pytest.raises(RuntimeError), FolderLock(tmp_path):
        raise RuntimeError("crash inside")
    FolderLock(tmp_path).acquire().release()


@pytest.mark.parametrize("content", ["dead", "garbage"])
def test_a_stale_lock_is_broken(tmp_path: Path, content: str) -> None:
    if content == "dead":  # a crashed holder on this host
        _plant(tmp_path, DEAD_PID, socket.gethostname())
    else:
        (tmp_path / LOCK_NAME).write_text("{trunc")
    with FolderLock(tmp_path) as lock:
        assert json.loads(lock.path.read_text())["pid"] == os.getpid()
    assert not pid_alive(DEAD_PID) and pid_alive(os.getpid())


def test_a_lock_held_on_another_host_is_not_broken(tmp_path: Path) -> None:
    _plant(tmp_path, DEAD_PID, "other-machine.example")
    with pytest.raises(FolderLockedError, match=r"on other-machine.example.*delete .*lock"):
        FolderLock(tmp_path).acquire()
    assert json.loads((tmp_path / LOCK_NAME).read_text())["host"] == "other-machine.example"
