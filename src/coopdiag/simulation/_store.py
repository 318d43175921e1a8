"""Engine stage: the stored series, in memory or streamed to disk in chunks of time.

:class:`Store` holds the chunk buffer the kernel writes into: a :class:`Series` of
``rows`` samples, the stored samples ``[row0, row0 + rows)`` of the run. In memory
(no stream) it is one chunk of all ``T`` samples, never flushed: the series of
:func:`~coopdiag.simulation.engine.simulate` as before. Streamed
(:mod:`coopdiag.simulation.stream`), a full chunk is appended to the ``.npy`` files, reset
to NaN and reused for the next samples; the fixes recorded meanwhile
(:class:`~coopdiag.simulation._ranging.FixLog`) go to their files too.

The kernel indexes the buffer with its step ``k`` (sample ``k // store_every``). A chunk
starts at step ``c = row0 * store_every``, a multiple of the store, sensor and control
periods (:func:`chunk_rows`), and the kernel runs on the shifted steps ``k - c`` with the
block's and the timing's indices shifted alike (:meth:`Store.shifted`): every ``k %
period`` and every index ``k - kb`` is unchanged, so the numbers are the same bit for bit
and the kernel is unchanged.

A parallel run's in-memory series are hundreds of MB for a large team (1000 robots x
100 s: about 330 MB), and their first touch, the page faults of setting them to NaN,
costs seconds on a virtual machine whose memory the host backs lazily (less in base pages,
:mod:`~coopdiag.simulation._pages`, as they are now allocated): a background
thread (:class:`_Filler`) fills them in order of samples while the run goes on (numpy
releases the GIL), and the kernel waits only for the rows it is about to write
(:meth:`Store.ready`); :meth:`Store.finish` waits for the rest.
"""

from __future__ import annotations

import math
import threading
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coopdiag.simulation._ranging import FixLog
from coopdiag.simulation._state import Block, Series, Timing
from coopdiag.simulation.stream import SERIES_FILES, NpyRows

__all__ = ["FixArrays", "Store", "chunk_rows"]

FloatArray = NDArray[np.float64]


def chunk_rows(T: int, R: int, width: int, timing: Timing, values: int) -> int:
    """Stored samples per chunk: about ``values / (R width)``, a whole number of periods.

    A chunk's first step must be a multiple of the store, sensor and control periods (the
    kernel's shifted steps keep every ``k % period``); at most ``T`` (one chunk).
    """
    every = timing.store_every
    period = math.lcm(every, timing.sensor_every, timing.control_every)
    unit = period // every  # samples per common period
    want = max(1, values // max(R * width, 1))
    return min(T, max(unit, want // unit * unit))


class _Filler:
    """Sets a :class:`Series` to NaN on a background thread, :data:`ROWS` samples at a time."""

    #: Samples per step of the fill (then the waiting run may go on).
    ROWS = 8

    def __init__(self, buf: Series, rows: int) -> None:
        self.buf, self.rows, self.done = buf, rows, 0
        self._cond = threading.Condition()
        self._stop = False
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="coopdiag-fill", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            for r0 in range(0, self.rows, self.ROWS):
                if self._stop:
                    return
                r1 = min(self.rows, r0 + self.ROWS)
                for a in self.buf:
                    a[r0:r1].fill(np.nan)
                with self._cond:
                    self.done = r1
                    self._cond.notify_all()
        except BaseException as exc:  # e.g. MemoryError: handed to the waiting run
            with self._cond:
                self._error = exc
                self.done = self.rows
                self._cond.notify_all()

    def wait(self, rows: int) -> None:
        """Block until the first ``rows`` samples are filled."""
        with self._cond:
            while self.done < rows:
                self._cond.wait()
        if self._error is not None:
            raise self._error

    def stop(self) -> None:
        """Stop filling (a failed run) and join the thread."""
        self._stop = True
        self._thread.join()


class FixArrays:
    """The fixes as (K, R, ...) arrays (in memory, or memory maps of the streamed files)."""

    def __init__(self, time: FloatArray, position: FloatArray, true: FloatArray,
                 ok: NDArray[np.bool_], status: NDArray[np.int64]) -> None:
        self.time, self.position, self.true, self.ok, self.status = (
            time, position, true, ok, status)


def _status(s: NDArray[np.int8] | None, R: int) -> NDArray[np.int64]:
    return np.full(R, -1, dtype=np.int64) if s is None else np.asarray(s, dtype=np.int64)


class Store:
    """The chunk buffer of the stored series and, when streamed, its files.

    Parameters
    ----------
    T, R, n, p, r : int
        Samples, robots, states, outputs, inputs.
    timing : Timing
    rows : int
        Samples per chunk (``T``: in memory, one chunk).
    directory : Path, optional
        Where the files go (streamed); None: in memory.
    K : int
        Ranging instants (rows of the fix files).
    parallel : bool
        A parallel run: in memory, the series are filled on a background thread (module
        notes).
    """

    def __init__(self, T: int, R: int, n: int, p: int, r: int, timing: Timing, rows: int,
                 directory: Path | None, K: int, parallel: bool = False) -> None:
        self.T, self.R, self.rows, self.timing = T, R, rows, timing
        self.directory = directory
        background = parallel and directory is None
        self.buf = Series.empty(rows, R, n, p, r, fill=not background)
        self._filler = _Filler(self.buf, rows) if background else None
        self.row0 = 0
        self.files: dict[str, NpyRows] = {}
        self.fix_files: dict[str, NpyRows] = {}
        if directory is not None:
            for field, stem in SERIES_FILES.items():
                a = getattr(self.buf, field)
                self.files[field] = NpyRows(directory / f"{stem}.npy", (T, *a.shape[1:]),
                                            np.float64, np.nan)
            for stem, shape, dtype, fill in (
                    ("fix_time", (K,), np.float64, np.nan),
                    ("fix_position", (K, R, 2), np.float64, np.nan),
                    ("fix_true", (K, R, 2), np.float64, np.nan),
                    ("fix_converged", (K, R), np.bool_, False),
                    ("fix_status", (K, R), np.int64, -1)):
                self.fix_files[stem] = NpyRows(directory / f"{stem}.npy", shape, dtype, fill)
        self.fixes_written = 0

    @property
    def streamed(self) -> bool:
        """Whether the series go to files."""
        return self.directory is not None

    @property
    def step0(self) -> int:
        """First step of the current chunk."""
        return self.row0 * self.timing.store_every

    @property
    def step_end(self) -> int:
        """First step after the current chunk."""
        return (self.row0 + self.rows) * self.timing.store_every

    def shifted(self, blk: Block) -> tuple[Timing, Block]:
        """The timing and block in the chunk's steps (``k - step0``; module notes)."""
        c = self.step0
        if c == 0:
            return self.timing, blk
        tm = self.timing
        return (tm._replace(n_steps=tm.n_steps - c),
                blk._replace(kb=blk.kb - c, ke=blk.ke - c, j0=blk.j0 - c // tm.sensor_every))

    def ready(self, k1: int) -> None:
        """Wait until the buffer's samples of the steps before ``k1`` are set to NaN."""
        if self._filler is not None:
            every = self.timing.store_every
            self._filler.wait(min(self.rows, (k1 - 1) // every + 1 - self.row0))

    def store_inputs(self, blk: Block, k0: int, k1: int) -> None:
        """The reference and the fault of the stored steps of ``[k0, k1)`` (from ``blk``)."""
        every = self.timing.store_every
        ks = np.arange(-(-k0 // every), (k1 - 1) // every + 1)
        if ks.size == 0:
            return
        loc = ks * every - blk.kb
        self.buf.ref[ks - self.row0] = blk.ref_x[loc]
        self.buf.f[ks - self.row0] = blk.fault_half[2 * loc]

    def flush(self, fixes: FixLog) -> None:
        """Streamed: write the full chunk and the fixes so far, start the next chunk."""
        if not self.streamed:
            return
        n = min(self.rows, self.T - self.row0)
        for field, f in self.files.items():
            f.write(getattr(self.buf, field)[:n])
            getattr(self.buf, field).fill(np.nan)
        self.row0 += self.rows
        self.flush_fixes(fixes)

    def flush_fixes(self, fixes: FixLog) -> None:
        """Streamed: append the fixes recorded since the last flush; drop them from ``fixes``."""
        if not self.streamed:
            return
        k0, k1 = self.fixes_written, len(fixes.time)
        if k1 > k0:
            f = self.fix_files
            f["fix_time"].write(np.asarray(fixes.time[k0:k1], dtype=np.float64))
            f["fix_position"].write(np.stack(fixes.position))
            f["fix_true"].write(np.stack(fixes.true))
            f["fix_converged"].write(np.stack(fixes.ok))
            f["fix_status"].write(np.stack([_status(s, self.R) for s in fixes.status]))
        # the written entries leave the log (its times and ranges stay: the assembly's)
        fixes.position.clear()
        fixes.true.clear()
        fixes.ok.clear()
        fixes.status.clear()
        self.fixes_written = k1

    def finish(self, fixes: FixLog) -> tuple[Series, FixArrays]:
        """The whole run's series and fixes (streamed: the files, as read-only maps).

        Streamed, the current (partial) chunk and the fixes are written and the rows never
        reached (a run that stopped on a non-finite value) filled with NaN / False / -1.
        """
        if not self.streamed:
            if self._filler is not None:
                self._filler.wait(self.rows)
            R = self.R
            fx = FixArrays(
                np.asarray(fixes.time, dtype=np.float64),
                np.asarray(fixes.position, dtype=np.float64).reshape(-1, R, 2),
                np.asarray(fixes.true, dtype=np.float64).reshape(-1, R, 2),
                np.asarray(fixes.ok, dtype=bool).reshape(-1, R),
                np.asarray([_status(s, R) for s in fixes.status],
                           dtype=np.int64).reshape(-1, R))
            return self.buf, fx
        if self.row0 < self.T:
            self.flush(fixes)
        self.flush_fixes(fixes)
        maps: dict[str, Any] = {}
        for field, f in self.files.items():
            f.fill(self.rows)
            maps[field] = f.mapped()
        for stem, f in self.fix_files.items():
            f.fill(max(1, self.rows))
            maps[stem] = f.mapped()
        return Series(**{k: maps[k] for k in SERIES_FILES}), FixArrays(
            maps["fix_time"], maps["fix_position"], maps["fix_true"], maps["fix_converged"],
            maps["fix_status"])

    def close(self) -> None:
        """Close every open file (after a failure; the target discards the folder)."""
        if self._filler is not None:
            self._filler.stop()
        for f in (*self.files.values(), *self.fix_files.values()):
            f.close()
