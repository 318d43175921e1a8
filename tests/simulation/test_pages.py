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


def _vm_flags(a: np.ndarray) -> str | None:
    """The ``VmFlags`` of the mapping holding ``a`` (/proc/self/smaps), None if unknown."""
    try:
        with open("/proc/self/smaps") as f:
            text = f.read()
    except OSError:
        return None
    addr = a.__array_interface__["data"][0]
    inside = False
    for line in text.splitlines():
        head = line.split()[0]
        if "-" in head and ":" not in head:
            lo, hi = (int(v, 16) for v in head.split("-"))
            inside = lo <= addr < hi
        elif inside and line.startswith("VmFlags:"):
            return line
    return None


def test_the_large_arrays_advice_takes_effect() -> None:
    a = _pages.empty(2, _pages.MIN_BYTES // 16)
    flags = _vm_flags(a)
    if getattr(mmap, "MADV_NOHUGEPAGE", None) is None or flags is None:
        pytest.skip("no madvise(MADV_NOHUGEPAGE) or no /proc/self/smaps here")
    assert " nh" in flags  # the kernel marked the map "no huge pages"


@pytest.mark.parametrize("fails", ["mmap", "madvise"])
def test_a_refused_map_or_advice_falls_back(monkeypatch: pytest.MonkeyPatch,
                                            fails: str) -> None:
    # a kernel without transparent huge pages refuses the advice (EINVAL); a map can fail
    # (review 11b F1): the run goes on with a plain array
    class Refusing(mmap.mmap):
        def __new__(cls, *args: object, **kwargs: object) -> Refusing:
            if fails == "mmap":
                raise OSError(12, "Cannot allocate memory")
            return super().__new__(cls, *args, **kwargs)  # type: ignore[misc]

        def madvise(self, *args: object) -> None:
            raise OSError(22, "Invalid argument")

    monkeypatch.setattr(_pages.mmap, "mmap", Refusing)
    a = _pages.empty(2, _pages.MIN_BYTES // 16)
    a.fill(3.0)
    assert a.shape == (2, _pages.MIN_BYTES // 16) and float(a[1, -1]) == 3.0
