"""Atomic writes of one file: a temporary name in the destination's directory, then
``os.replace`` over the destination (the design: :mod:`coopdiag.io.atomic`).

Temporary files are created with mode ``0o666`` filtered by the process umask, so the
written files have ordinary permissions.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text", "create_temp_file"]

_TMP_TAG = ".coopdiag-tmp-"


def _unique_name(directory: Path, stem: str) -> Path:
    return directory / f".{stem}{_TMP_TAG}{secrets.token_hex(6)}"


def create_temp_file(directory: Path, stem: str) -> Path:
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
    tmp = create_temp_file(parent, dest.name)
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
