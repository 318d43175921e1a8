"""Large arrays in base pages (coopdiag.simulation._pages)."""

from __future__ import annotations

import mmap
import pickle

import numpy as np
import pytest

from coopdiag.simulation import _pages


@pytest.mark.parametrize("shape", [(3,), (10, 4), (_pages.MIN_BYTES // 8,), (600, 1000, 2)])
def test_empty_is_a_plain_writable_array(shape: tuple[int, ...]) -> None:
    a = _pages.empty(*shape)
    assert a.shape == shape and a.dtype == np.float64
    assert a.flags.c_contiguous and a.flags.writeable
    a.fill(np.nan)
    a[(0,) * len(shape)] = 2.5
    assert np.isnan(a).sum() == a.size - 1
    b = pickle.loads(pickle.dumps(a))  # by value, as any array
    assert np.array_equal(a, b, equal_nan=True) and b.shape == shape


def _root(a: np.ndarray) -> object:
    base: object = a
    while isinstance(base, np.ndarray) and base.base is not None:
        base = base.base
    return base.obj if isinstance(base, memoryview) else base


def test_large_arrays_are_memory_maps_small_ones_numpy() -> None:
    small = _pages.empty(100, 100)
    assert small.flags.owndata  # np.empty
    big = _pages.empty(2, _pages.MIN_BYTES // 16)
    if getattr(mmap, "MADV_NOHUGEPAGE", None) is not None:
        assert isinstance(_root(big), mmap.mmap)  # its own map, advised to base pages
    else:  # no such advice here: np.empty
        assert big.flags.owndata


def test_views_keep_the_map_alive() -> None:
    v = _pages.empty(_pages.MIN_BYTES // 8 + 8)[8:]
    v.fill(1.0)  # the parent array is gone; its map lives while the view does
    assert float(v.sum()) == v.size
