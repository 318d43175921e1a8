"""The compiled structure tests, geometry, link test and thresholds equal their formulations.

Each compiled kernel replaced a numpy/scipy formulation at every solve (issue 13); the
references here are those formulations (bincount sums, sparse incidence products,
``connected_components``, ``np.hypot``, the full ``chdtri`` tables), run on random
problems whose measured sets change from one batch row to the next (the engine's
situation: robots moving in and out of range). Equality is exact (bit for bit).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.special import chdtri

from coopdiag.cooperation import _ranging_numba, integrity
from coopdiag.cooperation._loc_structure import (
    NULL_RTOL,
    degrees,
    disconnected,
    flat_blocks,
    geometry,
    units,
)
from coopdiag.cooperation.localization import LocalizationProblem


def _problem(seed: int, k: int = 40) -> tuple[LocalizationProblem, np.ndarray]:
    from coopdiag.cooperation import neighbor_pairs
    from coopdiag.simulation.teams import team_layout

    centers, phases, beacons = team_layout(k)
    X = centers + 4.0 * np.column_stack([np.cos(phases), np.sin(phases)])
    X = X + np.random.default_rng(seed).normal(0.0, 0.3, X.shape)
    pairs = neighbor_pairs(np.vstack([beacons, X]), 12.0)
    pairs = pairs[pairs.max(axis=1) >= beacons.shape[0]]
    return LocalizationProblem(beacons, pairs, k, solver="iterative"), X


def _measured(prob: LocalizationProblem, seed: int, B: int = 6) -> np.ndarray:
    """A batch of measured masks, from almost all pairs to one in twenty."""
    rng = np.random.default_rng(seed)
    keep = np.linspace(0.95, 0.05, B)[:, None]
    return rng.random((B, prob.n_equations)) < keep


def _ref_degrees(prob: LocalizationProblem, measured: np.ndarray) -> np.ndarray:
    a, k = prob.n_anchors, prob.n_robots
    idx = prob._idx
    E = idx["edges"].shape[0]
    emap = sp.csr_matrix((np.ones(prob.n_equations), (np.arange(prob.n_equations),
                                                      idx["edge_of_pair"])),
                         shape=(prob.n_equations, E)).T.tocsr()
    rows, cols = [], []
    for e in (0, 1):
        isr = idx["edges"][:, e] >= a
        rows.append(np.flatnonzero(isr))
        cols.append(idx["edges"][isr, e] - a)
    inc = sp.csr_matrix((np.ones(sum(r.size for r in rows)),
                         (np.concatenate(rows), np.concatenate(cols))), shape=(E, k)).T.tocsr()
    edge_ok = (emap @ measured.T.astype(float)) > 0
    return np.rint((inc @ edge_ok.astype(float)).T).astype(np.int_)


def _ref_disconnected(prob: LocalizationProblem, measured: np.ndarray) -> np.ndarray:
    B = measured.shape[0]
    a, n = prob.n_anchors, prob.n_anchors + prob.n_robots
    b, s = np.nonzero(measured)
    rows = list(b * n + prob.pairs[s, 0]) + [bb * n for bb in range(B) for _ in range(1, a)]
    cols = list(b * n + prob.pairs[s, 1]) + [bb * n + q for bb in range(B) for q in range(1, a)]
    g = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(B * n, B * n))
    lab = connected_components(g, directed=False)[1].reshape(B, n)
    return np.asarray(lab[:, a:] != lab[:, :1])


def _ref_flat_blocks(prob: LocalizationProblem, u: np.ndarray, W: np.ndarray) -> np.ndarray:
    B, k = u.shape[0], prob.n_robots
    acc = np.zeros((3, B * k))
    boff = (np.arange(B) * k)[:, None]
    idx = prob._idx
    for rows, cols in ((idx["r0"], idx["c0"]), (idx["r1"], idx["c1"])):
        ux, uy, w = u[:, rows, 0], u[:, rows, 1], W[:, rows]
        flat = (boff + cols[None, :]).ravel()
        for e, val in enumerate((w * ux * ux, w * ux * uy, w * uy * uy)):
            acc[e] += np.bincount(flat, weights=val.ravel(), minlength=B * k)
    hxx, hxy, hyy = acc.reshape(3, B, k)
    lam_max = 0.5 * (hxx + hyy) + np.sqrt(0.25 * (hxx - hyy) ** 2 + hxy * hxy)
    return np.asarray(hxx * hyy - hxy * hxy <= NULL_RTOL * lam_max * lam_max)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_structure_tests_equal_the_sparse_formulation_on_changing_measured_sets(seed):
    prob, _ = _problem(seed)
    measured = _measured(prob, seed)
    np.testing.assert_array_equal(degrees(prob, measured), _ref_degrees(prob, measured))
    got = disconnected(prob, measured)
    np.testing.assert_array_equal(got, _ref_disconnected(prob, measured))
    assert got[-1].any() and not got[0].all()  # the sparsest row cuts robots off


@pytest.mark.parametrize("seed", [0, 3])
def test_gather_geometry_and_flat_blocks_equal_numpy_bit_for_bit(seed):
    prob, X = _problem(seed)
    rng = np.random.default_rng(seed)
    Xb = X[None] + rng.normal(0.0, 0.5, (4, *X.shape))
    Xb[2, 5] = Xb[2, 6]  # coincident robots: the fixed direction of units()
    diff, dist = geometry(prob, Xb)
    nodes = np.concatenate([np.broadcast_to(prob.anchors, (4, *prob.anchors.shape)), Xb], 1)
    ref = nodes[:, prob.pairs[:, 0]] - nodes[:, prob.pairs[:, 1]]
    np.testing.assert_array_equal(diff, ref)
    np.testing.assert_array_equal(dist, np.sqrt(ref[..., 0] ** 2 + ref[..., 1] ** 2))
    u = units(prob, diff, dist)
    W = _measured(prob, seed, 4).astype(np.float64)
    W[1, :] = 0.0  # nothing measured: every block singular
    got = flat_blocks(prob, u, W)
    np.testing.assert_array_equal(got, _ref_flat_blocks(prob, u, W))
    assert got[1].all()


def test_link_screen_equals_hypot_at_and_around_the_range():
    rng = np.random.default_rng(4)
    comm = 12.0
    ang = rng.uniform(0.0, 2 * np.pi, 4000)
    # distances within a few units in the last place of the range, and far from it
    r = np.concatenate([comm * (1.0 + rng.integers(-4, 5, 2000) * 2.0**-52),
                        rng.uniform(0.0, 3 * comm, 2000)])
    pts = np.column_stack([r * np.cos(ang), r * np.sin(ang)]) + rng.uniform(-50, 50, (4000, 2))
    base = pts - np.column_stack([r * np.cos(ang), r * np.sin(ang)])
    nodes = np.vstack([base, pts, [[0.0, 0.0], [comm, 0.0], [0.0, -comm]]])
    n = 4000
    p0 = np.concatenate([np.arange(n), [2 * n, 2 * n]]).astype(np.intp)
    p1 = np.concatenate([n + np.arange(n), [2 * n + 1, 2 * n + 2]]).astype(np.intp)
    linked = np.empty(p0.size, dtype=bool)
    count = _ranging_numba.link(nodes, p0, p1, comm, linked)
    gap = nodes[p0] - nodes[p1]
    ref = np.hypot(gap[:, 0], gap[:, 1]) <= comm
    np.testing.assert_array_equal(linked, ref)
    assert count == int(ref.sum()) and linked[-2:].all()
    assert 0 < ref[:2000].sum() < 2000  # the boundary cases fall on both sides


@pytest.mark.parametrize("k", [3, 300])
def test_lazy_threshold_tables_hold_the_chi_square_quantiles_they_serve(k):
    rng = np.random.default_rng(k)
    A = np.array([[0.0, 0.0], [100.0, 0.0], [0.0, 100.0], [100.0, 100.0]])
    pairs = np.array([(b, 4 + r) for r in range(k) for b in range(4)]
                     + [(4 + r, 4 + (r + 1) % k) for r in range(k) if k > 3])
    prob = LocalizationProblem(A, pairs, k, solver="auto" if k == 3 else "iterative")
    W = (rng.random((3, pairs.shape[0])) < 0.9).astype(np.float64)
    unloc = rng.random((3, k)) < 0.1
    fa = 1e-3
    tab, tab_r = integrity._thresholds(prob, fa, W, unloc)
    nloc = k - unloc.sum(axis=1)
    dof = (W > 0).sum(axis=1) - 2 * nloc
    for d in dof[dof > 0]:
        assert tab[d] == chdtri(d, fa)
    L = tab_r.shape[1] - 1
    for nl in np.maximum(nloc, 1):
        dr = np.arange(1, L + 1)
        np.testing.assert_array_equal(tab_r[nl, 1:], chdtri(dr, fa / nl))
        assert tab_r[nl, 0] == np.inf
