"""An exclusive lock on a folder, held by one process, noticed stale after a crash.

The lock is the file ``.coopdiag.lock`` in the folder. It is created complete in one step
(written under a temporary name, then hard-linked to its name, which fails if the name
exists), and holds the holder's pid, host, start time and command. A second process finds
it and raises :class:`~coopdiag.errors.FolderLockedError` naming the holder, unless the
lock is stale: its holder ran on this host and that pid is no longer alive (a crashed or
killed process), or the file cannot be read; then the lock is broken (renamed away, so two
processes breaking it at once cannot both win) and taken.

A lock held on another host cannot be checked; it is reported, with the file to delete if
that process is known to be gone.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import sys
import time
from pathlib import Path
from types import TracebackType
from typing import Any

from coopdiag.errors import FolderLockedError
from coopdiag.io.atomic_files import create_temp_file

__all__ = ["LOCK_NAME", "FolderLock", "pid_alive"]

#: File name of the lock inside the locked folder.
LOCK_NAME = ".coopdiag.lock"


def pid_alive(pid: int) -> bool:
    """Whether a process with this pid exists on this host."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, another user's
        return True
    except OSError:
        return False
    return True


def _read(path: Path) -> dict[str, Any] | None:
    """The lock record; ``{}`` if there is no lock, None if it cannot be read."""
    try:
        data = json.loads(path.read_text("utf-8"))
    except FileNotFoundError:
        return {}
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data else None


class FolderLock:
    """An exclusive lock on ``folder`` (created if missing), as a context manager.

    Parameters
    ----------
    folder : path-like
        The folder to lock.
    what : str
        What holds it, for the message (e.g. ``"campaign"``).

    Raises
    ------
    FolderLockedError
        On entering, if another live process holds the lock.
    """

    def __init__(self, folder: str | os.PathLike[str], what: str = "coopdiag process") -> None:
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self.what = what
        self._held = False

    def _holder(self) -> dict[str, Any] | None:
        return _read(self.path)

    def _stale(self, holder: dict[str, Any] | None) -> bool:
        if holder is None:
            return True
        return holder.get("host") == socket.gethostname() and not pid_alive(
            int(holder.get("pid", -1)))

    def acquire(self) -> FolderLock:
        """Take the lock (see the class); return self."""
        if self.folder.exists() and not self.folder.is_dir():
            raise FolderLockedError(f"{self.folder}: is a file, expected a folder; choose "
                                    "another folder")
        self.folder.mkdir(parents=True, exist_ok=True)
        if self.path.is_symlink() or (self.path.exists() and not self.path.is_file()):
            raise FolderLockedError(f"{self.path}: the lock path is not a lock file (a "
                                    "folder or another kind of entry); remove it if no "
                                    "coopdiag process uses this folder")
        record = {"pid": os.getpid(), "host": socket.gethostname(),
                  "since": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                  "command": sys.argv}
        tmp = create_temp_file(self.folder, LOCK_NAME.lstrip("."))
        try:
            tmp.write_text(json.dumps(record) + "\n", "utf-8")
            for _ in range(20):
                try:
                    os.link(tmp, self.path)
                    self._held = True
                    return self
                except FileExistsError:
                    pass
                holder = self._holder()
                if holder == {}:  # released in between: try again
                    continue
                if not self._stale(holder):
                    assert holder is not None
                    raise FolderLockedError(
                        f"{self.folder}: in use by another {self.what} (pid "
                        f"{holder.get('pid')} on {holder.get('host')}, since "
                        f"{holder.get('since')}); wait for it to end, or delete {self.path} "
                        "if that process is gone"
                    )
                broken = create_temp_file(self.folder, "stale-lock")
                try:
                    os.replace(self.path, broken)  # only one of several breakers wins
                    moved = _read(broken)
                    if moved != holder:  # another process took it meanwhile: give it back
                        with contextlib.suppress(FileExistsError):
                            os.link(broken, self.path)
                except FileNotFoundError:
                    pass
                finally:
                    broken.unlink(missing_ok=True)
            raise FolderLockedError(f"{self.folder}: could not take the lock {self.path}")
        finally:
            tmp.unlink(missing_ok=True)

    def release(self) -> None:
        """Drop the lock if this object holds it."""
        if self._held:
            holder = self._holder()
            if holder and holder.get("pid") == os.getpid():
                self.path.unlink(missing_ok=True)
            self._held = False

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.release()
