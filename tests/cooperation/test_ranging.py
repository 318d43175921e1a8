"""Range measurement model and pair helpers."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from coopdiag.cooperation.ranging import (
    RangingConfig,
    measure_ranges,
    paper_pairs,
    range_pairs_from_adjacency,
)
from coopdiag.errors import ArgumentError, DimensionError

NODES = np.array([[0.0, 0.0], [5.0, 8.0], [10.0, 0.0], [4.0, 1.0], [6.5, 3.0], [2.0, 5.0]])


def test_paper_pairs_order_and_count() -> None:
    p = paper_pairs()
    assert p.shape == (12, 2)
    assert p[:3].tolist() == [[3, 4], [3, 5], [4, 5]]
    assert p[3:].tolist() == [[b, r] for b in range(3) for r in (3, 4, 5)]
    assert [0, 5] in p.tolist()  # d_b1r3, missing in the paper's list
    assert paper_pairs(2, 4).shape == (6 + 8, 2)


def test_noise_free_is_exact_and_seeded() -> None:
    rng = np.random.default_rng(0)
    d = measure_ranges(NODES, paper_pairs(), RangingConfig(sigma=0.0), rng)
    p = paper_pairs()
    np.testing.assert_allclose(d, np.linalg.norm(NODES[p[:, 0]] - NODES[p[:, 1]], axis=1))
    a = measure_ranges(NODES, p, RangingConfig(), np.random.default_rng(5), n_anchors=3)
    b = measure_ranges(NODES, p, RangingConfig(), np.random.default_rng(5), n_anchors=3)
    np.testing.assert_array_equal(a, b)


def test_statistics_bias_and_two_way_averaging() -> None:
    rng = np.random.default_rng(1)
    batch = np.broadcast_to(NODES, (20000, 6, 2))
    p = paper_pairs()
    cfg = RangingConfig(sigma=0.05, bias=0.1)
    d = measure_ranges(batch, p, cfg, rng, n_anchors=3)
    assert d.shape == (20000, 12)
    err = d - np.linalg.norm(NODES[p[:, 0]] - NODES[p[:, 1]], axis=1)
    np.testing.assert_allclose(err.mean(axis=0), 0.1, atol=0.003)
    std = err.std(axis=0)
    # robot-robot pairs are averaged over two directions: sigma / sqrt(2)
    np.testing.assert_allclose(std[:3], 0.05 / np.sqrt(2), rtol=0.04)
    np.testing.assert_allclose(std[3:], 0.05, rtol=0.04)
    np.testing.assert_allclose(cfg.pair_sigma(p, 3), np.r_[[0.05 / np.sqrt(2)] * 3, [0.05] * 9])
    one_way = measure_ranges(batch, p, RangingConfig(two_way=False), rng, n_anchors=3)
    np.testing.assert_allclose((one_way - d + 0.1).std(axis=0)[:3], 0.05 * np.sqrt(1.5), rtol=0.05)


def test_nlos_tail_and_dropouts() -> None:
    rng = np.random.default_rng(2)
    batch = np.broadcast_to(NODES, (20000, 6, 2))
    p = paper_pairs()
    cfg = RangingConfig(sigma=0.0, nlos_probability=0.2, nlos_scale=0.5, dropout=0.1,
                        two_way=False)
    d = measure_ranges(batch, p, cfg, rng)
    assert np.isnan(d).mean() == pytest.approx(0.1, abs=0.01)
    excess = d - np.linalg.norm(NODES[p[:, 0]] - NODES[p[:, 1]], axis=1)
    ex = excess[np.isfinite(excess)]
    assert np.all(ex >= -1e-12)
    assert (ex > 1e-12).mean() == pytest.approx(0.2, abs=0.01)
    assert ex[ex > 1e-12].mean() == pytest.approx(0.5, rel=0.05)
    # two-way: a pair is lost only when both directions are (0.1^2)
    d2 = measure_ranges(batch, p, RangingConfig(dropout=0.1), rng)
    assert np.isnan(d2).mean() == pytest.approx(0.01, abs=0.003)


def test_two_way_with_one_direction_lost_keeps_the_value() -> None:
    """Noise-free two-way ranging with dropouts: a pair that lost one direction reports the
    other one, so every finite range is the true range plus the bias (not half of it)."""
    rng = np.random.default_rng(6)
    batch = np.broadcast_to(NODES, (4000, 6, 2))
    p = paper_pairs()
    cfg = RangingConfig(sigma=0.0, bias=0.1, dropout=0.3, two_way_anchors=True)
    d = measure_ranges(batch, p, cfg, rng, n_anchors=3)
    truth = np.linalg.norm(NODES[p[:, 0]] - NODES[p[:, 1]], axis=1) + 0.1
    ok = np.isfinite(d)
    # lost only when both directions are (0.09); one direction lost in 2 * 0.3 * 0.7 = 42 %
    assert (~ok).mean() == pytest.approx(0.09, abs=0.01)
    np.testing.assert_allclose(d[ok], np.broadcast_to(truth, d.shape)[ok], rtol=0, atol=1e-12)
    # the same with beacons passive: only robot-robot pairs are two-way
    d1 = measure_ranges(batch, p, RangingConfig(sigma=0.0, dropout=0.3), rng, n_anchors=3)
    ok1 = np.isfinite(d1)
    assert (~ok1[:, :3]).mean() == pytest.approx(0.09, abs=0.01)
    assert (~ok1[:, 3:]).mean() == pytest.approx(0.3, abs=0.02)
    np.testing.assert_allclose(d1[ok1], np.broadcast_to(truth - 0.1, d1.shape)[ok1], atol=1e-12)


def test_generator_as_third_argument_and_overrides() -> None:
    d = measure_ranges(NODES, paper_pairs(), np.random.default_rng(3), sigma=0.0)
    assert np.all(np.isfinite(d))
    with pytest.raises(ArgumentError, match="unknown parameters"):
        measure_ranges(NODES, paper_pairs(), np.random.default_rng(3), colour=1)
    with pytest.raises(ArgumentError, match="Generator"):
        measure_ranges(NODES, paper_pairs(), RangingConfig())


def test_negative_ranges_are_clipped() -> None:
    nodes = np.array([[0.0, 0.0], [0.0, 0.01]])
    d = measure_ranges(np.broadcast_to(nodes, (500, 2, 2)), np.array([[0, 1]]),
                       RangingConfig(sigma=1.0), np.random.default_rng(4))
    assert d.min() >= 0.0


BAD_CONFIG = [
    ("sigma", -1.0), ("dropout", 1.0), ("nlos_probability", 2.0), ("nlos_scale", 0.0),
    ("bias", np.inf),
    # the reviewer's: a raw ValueError, a string accepted as a bool
    ("sigma", "a"), ("two_way", "yes"),
    # more
    ("sigma", "0.05"), ("sigma", None), ("sigma", True), ("scale", 0.0), ("bias", np.nan),
    ("bias", "0"), ("dropout", -0.1), ("nlos_scale", [0.5]), ("two_way", 1),
    ("two_way_anchors", "no"), ("two_way_anchors", None),
]


@pytest.mark.parametrize(("field", "value"), BAD_CONFIG,
                         ids=[f"{f}={v!r}" for f, v in BAD_CONFIG])
def test_config_validation(field: str, value: object) -> None:
    with pytest.raises(ArgumentError, match=rf"^{field}: expected .*received"):
        RangingConfig(**{field: value})  # type: ignore[arg-type]


def test_an_infinite_bias_is_refused_in_plain_words() -> None:
    # not "expected a finite number >= -inf"
    with pytest.raises(ArgumentError, match=r"^bias: expected a finite number, received inf$"):
        RangingConfig(bias=np.inf)
    with pytest.raises(ArgumentError, match=r"^sigma: expected a finite number >= 0, received "
                                            r"'0\.05' \(a str\); pass the number itself"):
        RangingConfig(sigma="0.05")  # type: ignore[arg-type]


def test_measure_ranges_refuses_positions_that_are_not_numbers() -> None:
    with pytest.raises(ArgumentError, match=r"^positions: expected a numeric array"):
        measure_ranges("abc", paper_pairs(), RangingConfig(),  # type: ignore[arg-type]
                       np.random.default_rng(0))


def test_pairs_from_adjacency() -> None:
    adj = np.ones((5, 5), dtype=bool)
    np.fill_diagonal(adj, False)
    p = range_pairs_from_adjacency(adj, 2)
    assert [0, 1] not in p.tolist()  # anchor-anchor pair dropped
    assert p.tolist() == [[0, 2], [0, 3], [0, 4], [1, 2], [1, 3], [1, 4], [2, 3], [2, 4], [3, 4]]
    np.testing.assert_array_equal(range_pairs_from_adjacency(sp.csr_matrix(adj), 2), p)
    with pytest.raises(DimensionError):
        range_pairs_from_adjacency(np.ones((2, 3)), 0)


def _numpy_model(X, pr, cfg, rng, n_anchors):
    """The range model as numpy array operations (the formulation before issue 13)."""
    diff = X[..., pr[:, 0], :] - X[..., pr[:, 1], :]
    true = np.sqrt(np.sum(diff**2, axis=-1))
    shape = (*true.shape, 2)
    noise = rng.standard_normal(shape)
    nlos_hit = rng.random(shape) < cfg.nlos_probability
    excess = rng.exponential(cfg.nlos_scale, shape)
    lost = rng.random(shape) < cfg.dropout
    one = (cfg.scale * true[..., None] + cfg.bias + cfg.sigma * noise
           + np.where(nlos_hit, excess, 0.0))
    one = np.where(lost, np.nan, np.maximum(one, 0.0))
    two = cfg.two_way_mask(pr, n_anchors)
    n_ok = np.sum(~lost, axis=-1)
    both = np.where(np.isnan(one), 0.0, one).sum(axis=-1) / np.maximum(n_ok, 1)
    return np.where(two, np.where(n_ok > 0, both, np.nan), one[..., 0])


@pytest.mark.parametrize("cfg", [
    RangingConfig(),
    RangingConfig(sigma=0.3, bias=-0.5, scale=1.01, nlos_probability=0.3, nlos_scale=2.0,
                  dropout=0.4, two_way=True, two_way_anchors=False),
    RangingConfig(sigma=0.0, two_way=False, dropout=0.2),
    RangingConfig(sigma=2.0, bias=-3.0, two_way=True, two_way_anchors=True, dropout=0.5),
])
def test_compiled_range_model_equals_the_numpy_formulation_and_stream(cfg):
    rng_pos = np.random.default_rng(3)
    batch = rng_pos.uniform(0.0, 10.0, (4, 3, 6, 2))
    p = paper_pairs()
    got_rng, ref_rng = np.random.default_rng(9), np.random.default_rng(9)
    got = measure_ranges(batch, p, cfg, got_rng, n_anchors=3)
    ref = _numpy_model(batch, p, cfg, ref_rng, 3)
    np.testing.assert_array_equal(got, ref)  # NaN where lost, bit for bit elsewhere
    assert got_rng.random() == ref_rng.random()  # the same draws, the stream continues alike
    if cfg.dropout > 0.3:
        assert np.isnan(got).any() and np.isfinite(got).any()


def test_directions_count_the_received_directions_and_set_the_noise() -> None:
    from coopdiag.cooperation.ranging import RangingConfig, measure_ranges

    rng = np.random.default_rng(4)
    X = np.array([[0.0, 0.0], [3.0, 4.0], [6.0, 0.0]])
    P = np.array([[0, 1], [1, 2], [0, 2]])
    cfg = RangingConfig(sigma=0.1, dropout=0.5, two_way=True, two_way_anchors=False)
    pos = np.broadcast_to(X, (20000, 3, 2))
    dirs = np.empty((20000, 3), dtype=np.int8)
    D = measure_ranges(pos, P, cfg, rng, n_anchors=1, directions=dirs)
    assert set(np.unique(dirs[:, 1])) == {0, 1, 2}  # robot-robot: two-way
    assert set(np.unique(dirs[:, 0])) == {0, 1}  # anchor-robot: one-way
    np.testing.assert_array_equal(np.isnan(D), dirs == 0)
    for n, want in ((1, 0.1), (2, 0.1 / np.sqrt(2))):
        sel = dirs[:, 1] == n
        assert np.std(D[sel, 1] - 5.0) == pytest.approx(want, rel=0.05)
    with pytest.raises(ArgumentError, match="directions"):
        measure_ranges(X, P, cfg, rng, n_anchors=1, directions=np.empty(3, dtype=np.int64))
