"""The synthetic TDMA log generator: seeded, one pair per slot, the stated range model."""

from __future__ import annotations

import numpy as np

from coopdiag.fusion import synthetic_team_log, truth_on_grid


def test_seeded_and_shapes() -> None:
    a, _ = synthetic_team_log(3, 10.0, seed=4, imu_rate=100.0)
    b, _ = synthetic_team_log(3, 10.0, seed=4, imu_rate=100.0)
    c, _ = synthetic_team_log(3, 10.0, seed=5, imu_rate=100.0)
    assert np.array_equal(a.ranges.range, b.ranges.range)
    assert not np.array_equal(a.ranges.range, c.ranges.range)
    assert len(a.ranges) == 300  # 30 slots/s, one pair per slot
    assert np.all(np.diff(a.ranges.t) > 0)
    s = a.streams[0]
    assert s.odometry is not None and s.imu is not None and s.truth is not None
    assert s.imu.t.size == 1000


def test_range_model_scale_offset() -> None:
    log, tr = synthetic_team_log(2, 60.0, seed=1, scale=[1.05, 0.98], offset=[0.2, -0.1])
    nb = log.n_beacons
    r = log.ranges
    pos = truth_on_grid(log, r.t)
    nodes = np.concatenate([np.broadcast_to(log.beacons, (r.t.size, nb, 2)), pos[..., :2]], 1)
    k = np.arange(r.t.size)
    d = np.linalg.norm(nodes[k, r.src] - nodes[k, r.dst], axis=1)
    dev = np.where(r.src >= nb, r.src - nb, r.dst - nb)
    dev[~np.isfinite(d)] = -1  # before the first truth sample
    for i, (s, o) in enumerate([(1.05, 0.2), (0.98, -0.1)]):
        A = np.column_stack([d[dev == i], np.ones(np.sum(dev == i))])
        fit = np.linalg.lstsq(A, r.range[dev == i], rcond=None)[0]
        assert abs(fit[0] - s) < 0.01 and abs(fit[1] - o) < 0.05
    ok = dev >= 0
    resid = r.range[ok] - (tr.scale[dev[ok]] * d[ok] + tr.offset[dev[ok]])
    assert 0.09 < np.std(resid) < 0.11
