"""Large arrays in base pages: the engine's stored series and input blocks.

numpy asks Linux for transparent huge pages on every array of 4 MiB or more
(``madvise(MADV_HUGEPAGE)``, when the kernel's ``transparent_hugepage`` mode is
``madvise``). The first touch of a fresh 2 MiB huge page is one page fault, but on a
virtual machine whose memory the host backs lazily it also faults in the host's pages
behind it, and a huge page needs 2 MiB of contiguous guest memory, which the guest
seldom has already backed (measured in docs/architecture.md, "The stored series' first
touch": ``python benchmarks/bench_pages.py``; a 1000-robot, 100 s run's stored series are
about 330 MB). The engine allocates its large arrays here, in base pages
(``madvise(MADV_NOHUGEPAGE)`` on an anonymous memory map). The kernel writes the series
sparsely (one sample every ``store_every`` steps), so the larger TLB reach of huge pages
buys little there. Where the advice is missing (not Linux) or refused (a kernel without
transparent huge pages), or the map cannot be made, this is ``np.empty``.

The maps are not numpy allocations: ``tracemalloc`` does not count them (the process's
resident memory does).
"""

from __future__ import annotations

import contextlib
import math
import mmap

import numpy as np
from numpy.typing import NDArray

__all__ = ["MIN_BYTES", "empty"]

FloatArray = NDArray[np.float64]

#: numpy's own threshold of huge pages (4 MiB): smaller arrays are plain ``np.empty``.
MIN_BYTES = 4 << 20

_FLAGS = getattr(mmap, "MAP_PRIVATE", 0) | getattr(mmap, "MAP_ANONYMOUS", 0)
_ADVICE = getattr(mmap, "MADV_NOHUGEPAGE", None)


def empty(*shape: int) -> FloatArray:
    """An uninitialized float64 array of ``shape``, in base pages when it is large.

    The array owns its memory map (released with the array); it is writable, C-ordered
    and pickles as any array (by value).
    """
    nbytes = 8 * math.prod(shape)
    if nbytes < MIN_BYTES or _ADVICE is None or not _FLAGS:
        return np.empty(shape)
    try:
        buf = mmap.mmap(-1, nbytes, flags=_FLAGS)
    except OSError:  # no map (e.g. a map count limit): numpy's allocation, or its MemoryError
        return np.empty(shape)
    with contextlib.suppress(OSError):  # refused (EINVAL: no transparent huge pages)
        buf.madvise(_ADVICE)  # (then base pages anyway)
    return np.frombuffer(buf, dtype=np.float64).reshape(shape)
