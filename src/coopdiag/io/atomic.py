"""Atomic file writes and all-or-nothing output directories.

A run of ``coopdiag demo`` or ``coopdiag run`` writes a *set* of files (``results.nc``,
``metrics.json``, figures, ``report.html``). A crash half-way must not leave a half-written
set behind, so:

* :func:`atomic_write_bytes` / :func:`atomic_write_text` / :func:`atomic_path` write one
  file under a temporary name in the destination's own directory and ``os.replace`` it over
  the destination (atomic on POSIX when both are on one file system, which they are).
* :class:`OutputTransaction` stages a whole output set in a hidden directory created beside
  the target directory. On success (:meth:`~OutputTransaction.commit`) a target that did not
  exist is created by renaming the staging directory (one atomic step); into an existing
  target the staged files are moved one by one with ``os.replace`` (each file atomic; files
  already in the target that the run does not produce are left alone). On failure
  (:meth:`~OutputTransaction.abort`, or an exception in the ``with`` block) the staging
  directory and any parent directories the transaction created are removed: nothing is
  written.

Temporary files and directories are created with modes ``0o666`` / ``0o777`` filtered by
the process umask, so the committed outputs have ordinary permissions.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType

__all__ = [
    "OutputTransaction",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_text",
]

_TMP_TAG = ".coopdiag-tmp-"


def _unique_name(directory: Path, stem: str) -> Path:
    return directory / f".{stem}{_TMP_TAG}{secrets.token_hex(6)}"


def _create_temp_file(directory: Path, stem: str) -> Path:
    """Create an empty, exclusive temporary file in ``directory`` and return its path."""
    for _ in range(100):
        candidate = _unique_name(directory, stem)
        try:
            fd = os.open(candidate, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666)
        except FileExistsError:
            continue
        os.close(fd)
        return candidate
    raise FileExistsError(f"could not create a unique temporary file in {directory}")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success move it over ``path``.

    Use this for writers that need a file name (e.g. netCDF libraries)::

        with atomic_path("results.nc") as tmp:
            dataset.to_netcdf(tmp)

    Parameters
    ----------
    path : path-like
        Final destination. Its parent directory must exist.

    Yields
    ------
    pathlib.Path
        An empty file in the same directory, to be overwritten by the caller.

    Raises
    ------
    FileNotFoundError
        If the parent directory of ``path`` does not exist.
    IsADirectoryError
        If ``path`` is an existing directory.
    """
    dest = Path(path)
    if dest.is_dir():
        raise IsADirectoryError(f"{dest}: expected a file path, received an existing directory")
    parent = dest.parent
    if not parent.is_dir():
        raise FileNotFoundError(
            f"{dest}: the directory {parent} does not exist; create it first"
        )
    tmp = _create_temp_file(parent, dest.name)
    try:
        yield tmp
        os.replace(tmp, dest)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file + ``os.replace``).

    Parameters
    ----------
    path : path-like
        Destination file; its parent directory must exist.
    data : bytes
        Content.

    Returns
    -------
    pathlib.Path
        The destination path.

    Raises
    ------
    TypeError
        If ``data`` is not bytes-like.
    FileNotFoundError
        If the parent directory does not exist.
    """
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(f"data: expected bytes, received {type(data).__name__}")
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    return Path(path)


def atomic_write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically.

    Parameters
    ----------
    path : path-like
        Destination file; its parent directory must exist.
    text : str
        Content.
    encoding : str
        Text encoding (default UTF-8).

    Returns
    -------
    pathlib.Path
        The destination path.

    Raises
    ------
    TypeError
        If ``text`` is not a string.
    FileNotFoundError
        If the parent directory does not exist.
    """
    if not isinstance(text, str):
        raise TypeError(f"text: expected str, received {type(text).__name__}")
    return atomic_write_bytes(path, text.encode(encoding))


class OutputTransaction:
    """Stage a set of output files and publish them all at once, or not at all.

    Parameters
    ----------
    target : path-like
        The output directory. It may exist (files are moved into it) or not (it is created,
        with its missing parents, at commit time).

    Attributes
    ----------
    target : pathlib.Path
        The output directory.
    staging : pathlib.Path
        The hidden staging directory (beside ``target``) that writers write into, valid
        between entering and committing.

    Raises
    ------
    NotADirectoryError
        If ``target`` exists and is not a directory (raised on entering).

    Examples
    --------
    >>> with OutputTransaction("out/demo") as tx:          # doctest: +SKIP
    ...     atomic_write_text(tx.staging / "metrics.json", "{}")
    ...     # an exception here leaves out/demo untouched
    """

    def __init__(self, target: str | os.PathLike[str]) -> None:
        self.target = Path(target)
        self._staging: Path | None = None
        self._created_parents: list[Path] = []
        self._done = False

    @property
    def staging(self) -> Path:
        """The staging directory (only while the transaction is open)."""
        if self._staging is None:
            raise RuntimeError("OutputTransaction: not open; use it in a `with` block")
        return self._staging

    def path(self, name: str) -> Path:
        """Return the staged path of output file ``name`` (relative, may contain '/').

        Parameters
        ----------
        name : str
            Relative file name inside the output directory.

        Returns
        -------
        pathlib.Path
            Where to write it now; it lands at ``target / name`` on commit.

        Raises
        ------
        ValueError
            If ``name`` is absolute or leaves the output directory.
        """
        rel = Path(name)
        if rel.is_absolute() or ".." in rel.parts or not rel.parts:
            raise ValueError(f"name: expected a relative path inside the output, got {name!r}")
        p = self.staging / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def open(self) -> Path:
        """Create the staging directory (and missing parents of the target).

        Returns
        -------
        pathlib.Path
            The staging directory.

        Raises
        ------
        NotADirectoryError
            If the target, or one of its parents, exists and is not a directory.
        """
        if self._staging is not None:
            return self._staging
        target = self.target
        if target.exists() and not target.is_dir():
            raise NotADirectoryError(
                f"{target}: expected an output directory, but a file of that name exists"
            )
        parent = target.absolute().parent
        missing: list[Path] = []
        p = parent
        while not p.exists():
            missing.append(p)
            p = p.parent
        if not p.is_dir():
            raise NotADirectoryError(f"{p}: expected a directory, but it is a file")
        for d in reversed(missing):
            d.mkdir(mode=0o777)
            self._created_parents.append(d)
        for _ in range(100):
            candidate = _unique_name(parent, target.name or "out")
            try:
                candidate.mkdir(mode=0o777)
            except FileExistsError:
                continue
            self._staging = candidate
            return candidate
        raise FileExistsError(f"could not create a staging directory in {parent}")

    def commit(self) -> Path:
        """Publish the staged files into the target directory.

        Returns
        -------
        pathlib.Path
            The target directory.

        Raises
        ------
        RuntimeError
            If the transaction is not open or already finished.
        """
        if self._done or self._staging is None:
            raise RuntimeError("OutputTransaction.commit: the transaction is not open")
        staging = self._staging
        if not self.target.exists():
            os.replace(staging, self.target)
        else:
            for src in sorted(staging.rglob("*")):
                if src.is_dir():
                    continue
                dest = self.target / src.relative_to(staging)
                dest.parent.mkdir(parents=True, exist_ok=True)
                os.replace(src, dest)
            shutil.rmtree(staging, ignore_errors=True)
        self._done = True
        self._staging = None
        self._created_parents.clear()
        return self.target

    def abort(self) -> None:
        """Discard the staged files and any parent directory this transaction created."""
        if self._staging is not None:
            shutil.rmtree(self._staging, ignore_errors=True)
        self._staging = None
        for d in reversed(self._created_parents):
            with contextlib.suppress(OSError):
                d.rmdir()
        self._created_parents.clear()
        self._done = True

    def __enter__(self) -> OutputTransaction:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            try:
                self.commit()
            except BaseException:
                self.abort()
                raise
        else:
            self.abort()
