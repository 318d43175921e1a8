"""The stored series' buffer (simulation/_store.py): the background fill of a parallel run."""

import threading

import numpy as np
import pytest

from coopdiag.simulation._ranging import FixLog
from coopdiag.simulation._state import Timing
from coopdiag.simulation._store import Store, _Filler

TIMING = Timing(n_steps=1000, dt=0.01, sensor_every=1, control_every=1, store_every=10,
                alpha=0.1)


def _fill_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name == "coopdiag-fill"]


@pytest.mark.parametrize("parallel", [False, True])
def test_every_sample_not_written_is_nan_when_the_run_finishes(parallel: bool) -> None:
    T, R, n, p, r = 101, 7, 6, 5, 3
    store = Store(T, R, n, p, r, TIMING, T, None, 0, parallel)
    assert (store._filler is not None) is parallel
    store.ready(251)  # the steps before 251: samples 0 .. 25
    store.buf.x[:26] = 1.0  # as the kernel would
    series, _ = store.finish(FixLog.empty(True, robot0=3))
    assert np.all(series.x[:26] == 1.0)
    for name, a in series._asdict().items():
        assert np.isnan(a[26:]).all(), name
        assert a.shape[:2] == (T, R)
    assert not _fill_threads()


def test_ready_waits_for_the_rows_the_kernel_writes() -> None:
    buf_rows = 3 * _Filler.ROWS + 1
    store = Store(buf_rows, 4, 6, 5, 3, TIMING, buf_rows, None, 0, True)
    for k1 in (1, 11, 95, 10 * buf_rows):
        store.ready(k1)
        need = min(buf_rows, (k1 - 1) // 10 + 1)
        assert store._filler is not None and store._filler.done >= need
        assert np.isnan(store.buf.xh[:need]).all()
    store.finish(FixLog.empty(True, robot0=3))


def test_a_failed_run_stops_the_fill_and_leaves_no_thread() -> None:
    store = Store(5001, 100, 6, 5, 3, TIMING, 5001, None, 0, True)
    store.close()
    assert not _fill_threads()
