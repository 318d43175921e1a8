"""Helpers shared by the diagnosis tests (and the simulated ones in tests/simulation)."""

import numpy as np


def settle_by_hand(t: np.ndarray, fh: np.ndarray, f: np.ndarray, start: float, end: float,
                   band: float) -> float | None:
    """Independent settling time: the first sample of ``[start, end)`` from which every
    later sample of that interval has ``|fh - f| <= band`` (brute force), minus ``start``;
    None if there is none."""
    idx = [k for k in range(t.size) if start <= t[k] < end]
    for k in idx:
        if all(abs(fh[j] - f[j]) <= band for j in idx if j >= k):
            return float(t[k] - start)
    return None
