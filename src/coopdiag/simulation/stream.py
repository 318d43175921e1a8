"""Streaming a run's stored series to disk in chunks of time (bounded resident memory).

``simulate(scenario, stream=target)`` (:func:`coopdiag.simulation.engine.simulate`) writes
the stored series, the fixes and the alarms of the run as ``.npy`` files (numpy's format,
read with ``numpy.load(path, mmap_mode="r")``) into ``target.open()``, a directory the
caller owns, and returns a :class:`~coopdiag.simulation.result.SimulationResult` whose
arrays are read-only memory maps of those files. The engine keeps one chunk of
``EngineOptions.chunk_values`` values per series in memory (a :class:`Series` of
``T_chunk`` rows, the layout the kernel writes), writes it when full and reuses it, so the
resident memory is bounded by the chunk size and the team, not by the run's length.

Atomicity is the target's: :class:`coopdiag.io.atomic.OutputTransaction` satisfies
:class:`StreamTarget` (``open()`` returns its hidden staging directory; its ``commit()``
publishes the folder as a whole with a manifest; an exception in its ``with`` block
removes it), so a run that fails or is interrupted leaves nothing under the final name::

    with OutputTransaction("runs/big", command=["my-script"]) as tx:
        result = simulate(scenario, stream=tx)
        metrics = result.metrics()        # in chunks of robots (bounded memory)

The memory maps stay valid after the commit renames the folder (a mapping holds the file,
not its name). The folder's ``series.json`` (:data:`SERIES_MANIFEST`) lists the files,
their shapes and dtypes, the number of valid samples (``samples``: a run that diverged
stores NaN beyond) and of fixes (``fixes``).

Files (the :class:`SimulationResult` field of the same name, ``T`` = ``N / store_every +
1`` rows, ``K`` ranging instants): ``state``, ``estimate``, ``reference``, ``output``,
``input``, ``fault``, ``fault_estimate``, ``residual``, ``alarm``, ``fault_alarm``,
``fix_time``, ``fix_position``, ``fix_true``, ``fix_converged``, ``fix_status``.

This module is numpy-only (no :mod:`coopdiag.io`, docs/architecture.md).
"""

from __future__ import annotations

import json
import mmap
import os
from pathlib import Path
from typing import IO, Any, Protocol, runtime_checkable

import numpy as np
from numpy.lib import format as npformat
from numpy.typing import NDArray

__all__ = ["SERIES_FILES", "SERIES_MANIFEST", "STREAMED_FILES", "StreamTarget", "release_pages"]

#: The manifest of a streamed folder (files, shapes, dtypes, valid samples).
SERIES_MANIFEST = "series.json"
#: Series field (:class:`~coopdiag.simulation._state.Series`) -> file stem (the
#: :class:`SimulationResult` field).
SERIES_FILES: dict[str, str] = {
    "x": "state", "xh": "estimate", "y": "output", "u": "input", "fh": "fault_estimate",
    "res": "residual", "ref": "reference", "f": "fault",
}

#: Every file of a streamed folder (the series, the alarms, the fixes, the manifest).
STREAMED_FILES: tuple[str, ...] = (
    *(f"{stem}.npy" for stem in SERIES_FILES.values()), "alarm.npy", "fault_alarm.npy",
    *(f"fix_{k}.npy" for k in ("time", "position", "true", "converged", "status")),
    SERIES_MANIFEST)


@runtime_checkable
class StreamTarget(Protocol):
    """Where a streamed run writes: ``open()`` returns an existing, empty, writable
    directory (e.g. :class:`coopdiag.io.atomic.OutputTransaction`'s staging directory)."""

    def open(self) -> Path:
        """The directory to write the run's files into."""
        ...


class Folder:
    """A plain directory as a :class:`StreamTarget` (created on ``open``; not atomic)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)

    def open(self) -> Path:
        self.path.mkdir(parents=True, exist_ok=True)
        return self.path


def release_pages(a: Any) -> None:
    """Drop the resident pages of a memory-mapped array (no-op for an in-memory array).

    The data stays in the file (and the page cache); a later read maps it in again. This
    is what keeps a pass over a streamed result (in chunks of robots) at the chunk's
    memory instead of the file's size.
    """
    mm = getattr(a, "_mmap", None)
    if isinstance(mm, mmap.mmap) and hasattr(mm, "madvise"):
        if a.flags.writeable:
            a.flush()
        mm.madvise(mmap.MADV_DONTNEED)


class NpyRows:
    """One ``.npy`` file of shape ``(rows, ...)`` written in whole rows, in order.

    The file is created at its full size (sparse) with numpy's header; :meth:`write`
    appends rows at their offset (a C-ordered array's rows are contiguous on disk), and
    :meth:`fill` writes the rows never written with a fill value, in bounded pieces.
    """

    def __init__(self, path: Path, shape: tuple[int, ...], dtype: Any, fill: Any) -> None:
        self.path = path
        self.shape = shape
        self.dtype = np.dtype(dtype)
        self.fill_value = fill
        self.row_bytes = int(np.prod(shape[1:], dtype=np.int64)) * self.dtype.itemsize
        with open(path, "wb") as f:
            npformat.write_array_header_1_0(
                f, {"descr": npformat.dtype_to_descr(self.dtype), "fortran_order": False,
                    "shape": shape})
            self.offset = f.tell()
            f.truncate(self.offset + shape[0] * self.row_bytes)
        self._f: IO[bytes] | None = open(path, "r+b")  # noqa: SIM115 (closed in close())
        self.rows = 0

    def write(self, values: NDArray[Any]) -> None:
        """Append ``values`` (rows of the file's row shape) after the rows written."""
        assert self._f is not None
        a = np.ascontiguousarray(values, dtype=self.dtype)
        self._f.seek(self.offset + self.rows * self.row_bytes)
        self._f.write(a.tobytes())
        self.rows += a.shape[0]

    def fill(self, piece_rows: int) -> None:
        """Write the fill value into every row not written yet, ``piece_rows`` at a time."""
        while self.rows < self.shape[0]:
            k = min(piece_rows, self.shape[0] - self.rows)
            self.write(np.full((k, *self.shape[1:]), self.fill_value, dtype=self.dtype))

    def close(self) -> None:
        """Close the file (idempotent)."""
        if self._f is not None:
            self._f.close()
            self._f = None

    def mapped(self) -> NDArray[Any]:
        """Close the file; return it as a read-only memory map."""
        self.close()
        return np.load(self.path, mmap_mode="r")  # type: ignore[no-any-return]


def write_manifest(directory: Path, arrays: dict[str, NDArray[Any]], **info: Any) -> None:
    """Write :data:`SERIES_MANIFEST`: every file's shape and dtype, and ``info``."""
    record = {"format": "coopdiag-series-1", **info,
              "files": {f"{k}.npy": {"shape": list(v.shape), "dtype": str(v.dtype)}
                        for k, v in arrays.items()}}
    (directory / SERIES_MANIFEST).write_text(json.dumps(record, indent=2) + "\n")


def robot_slices(a: Any, values: int) -> list[slice]:
    """Chunks of robots (axis 1 of ``a``, a (T, R, ...) array) for one pass over ``a``.

    All robots at once for an array in memory; for a memory map, chunks of about
    ``values`` values, at least two robots: numpy reduces a single column along time in
    another order (pairwise) than several (row by row), and a chunk must give the same
    bits as the whole team (e.g. the mean and deviation of a nominal residual).
    """
    R = a.shape[1]
    if not isinstance(a, np.memmap):
        return [slice(0, R)]
    per_robot = max(1, int(np.prod(a.shape, dtype=np.int64)) // max(R, 1))
    step = max(2, values // per_robot)
    starts = list(range(0, R, step))
    if len(starts) > 1 and R - starts[-1] < 2:
        starts.pop()  # no last chunk of one robot: it joins the one before
    return [slice(a, starts[j + 1] if j + 1 < len(starts) else R)
            for j, a in enumerate(starts)]


def part(a: Any, sl: slice, rows: int | None = None) -> NDArray[Any]:
    """``a[:rows, sl]``: a view of an array in memory, a copy of a memory map's (whose
    pages are then released, :func:`release_pages`)."""
    v = a[:rows, sl]
    if not isinstance(a, np.memmap):
        return v  # type: ignore[no-any-return]
    out = np.array(v)
    release_pages(a)
    return out
