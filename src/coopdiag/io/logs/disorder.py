"""The disorder of real logs: late messages, unsorted and duplicated stamps, gaps.

All functions are vectorized over the messages of one stream and return masks or index
arrays, never modified data.

* **Late** (:func:`late_mask`): messages are taken in arrival (log) order; one whose stamp
  lies more than ``buffer`` seconds behind the newest stamp seen so far is *late*: a
  bounded reorder buffer of ``buffer`` seconds could not have put it in order, so it is
  dropped (a live estimator could not have used it either). A clock that jumps back by
  more than the buffer makes the following messages late until it has caught up; such
  logs should be read with ``[time] source = "log"``.
* **Sorting and duplicates** (:func:`sort_dedup`): the kept messages are sorted by stamp
  (stably: equal stamps keep their arrival order); of several messages with the same stamp
  (and, for ranges, the same ordered pair of nodes) the first is kept, the others are
  *duplicates*.
* **Gaps** (:func:`gaps`) are kept (the estimator predicts across them) but reported.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["GAP_FACTOR", "GAP_MIN", "gaps", "late_mask", "sort_dedup"]

FloatArray = NDArray[np.float64]

#: A gap is an interval longer than ``max(GAP_MIN, GAP_FACTOR * median interval)`` (s).
GAP_MIN = 1.0
GAP_FACTOR = 20.0


def late_mask(t: FloatArray, arrival: FloatArray, buffer: float) -> NDArray[np.bool_]:
    """Which messages are later than the reorder buffer allows.

    Parameters
    ----------
    t : (n,) float
        Message stamps (s).
    arrival : (n,) float
        Arrival (log) times (s); ties keep the given order.
    buffer : float
        Reorder buffer (s), >= 0.

    Returns
    -------
    (n,) bool
        True for late messages (``t < max(earlier-arrived stamps) - buffer``).
    """
    n = t.shape[0]
    if n == 0:
        return np.zeros(0, dtype=bool)
    order = np.argsort(arrival, kind="stable")
    ts = t[order]
    newest = np.maximum.accumulate(ts)
    before = np.concatenate([[-np.inf], newest[:-1]])
    late = np.empty(n, dtype=bool)
    late[order] = ts < before - buffer
    return late


def sort_dedup(t: FloatArray, *keys: NDArray[np.integer]) -> tuple[NDArray[np.intp], int]:
    """Sort by stamp and drop repeated ``(t, *keys)``.

    Parameters
    ----------
    t : (n,) float
        Stamps, in arrival order.
    *keys : (n,) int
        Further columns that make a message distinct (e.g. the two node indices).

    Returns
    -------
    keep : (m,) intp
        Indices of the kept messages, sorted by ``t`` (ties: arrival order).
    n_duplicates : int
    """
    n = t.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.intp), 0
    order = np.lexsort((np.arange(n), *reversed(keys), t)) if keys else \
        np.argsort(t, kind="stable")
    ts = t[order]
    dup = np.zeros(n, dtype=bool)
    same = ts[1:] == ts[:-1]
    for k in keys:
        ks = k[order]
        same &= ks[1:] == ks[:-1]
    dup[1:] = same
    keep = order[~dup]
    # lexsort put equal (t, keys) together; restore the order by t, ties by arrival
    keep = keep[np.lexsort((keep, t[keep]))]
    return keep.astype(np.intp), int(dup.sum())


def gaps(t: FloatArray) -> tuple[int, float, float]:
    """Gaps in a sorted stream.

    Parameters
    ----------
    t : (n,) float
        Sorted stamps.

    Returns
    -------
    count : int
        Intervals longer than ``max(GAP_MIN, GAP_FACTOR * median interval)``.
    longest : float
        The longest such interval (s), 0 without gaps.
    at : float
        Where it starts (s).
    """
    if t.shape[0] < 3:
        return 0, 0.0, 0.0
    d = np.diff(t)
    positive = d[d > 0]
    med = float(np.median(positive)) if positive.size else 0.0
    big = d > max(GAP_MIN, GAP_FACTOR * med)
    if not big.any():
        return 0, 0.0, 0.0
    k = int(np.argmax(np.where(big, d, -np.inf)))
    return int(big.sum()), float(d[k]), float(t[k])
