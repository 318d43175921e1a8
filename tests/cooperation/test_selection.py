"""Neighbour selection (Remark 4): budgets, localizability, CRLB better than nearest-q."""

from __future__ import annotations

import numpy as np
import pytest

from coopdiag.cooperation.localization import crlb
from coopdiag.cooperation.selection import select_neighbors
from coopdiag.errors import ArgumentError, NotLocalizableError


def test_beats_nearest_on_the_crlb() -> None:
    # the three nearest beacons are clustered on one side of the robot
    anchors = np.array(
        [[1.0, 0.0], [1.0, 0.2], [1.0, -0.2], [1.1, 0.1], [0.0, 9.0], [-9.0, 0.5]]
    )
    X = np.zeros((1, 2))
    cand = np.array([[i, 6] for i in range(6)])
    best = select_neighbors(anchors, X, cand, 3, sigma=0.05)
    near = select_neighbors(anchors, X, cand, 3, sigma=0.05, strategy="nearest")
    assert near.pairs.tolist() == [[0, 6], [1, 6], [2, 6]]
    assert best.partners.tolist() == [3] and best.pairs.shape == (3, 2)
    assert best.bound[0] < 0.5 * near.bound[0]
    # bound agrees with crlb() on the selected pairs
    np.testing.assert_allclose(best.bound, crlb(anchors, X, best.pairs, 0.05), rtol=1e-10)
    # exhaustive check: the greedy choice is optimal here (20 triples)
    from itertools import combinations

    opt = min(crlb(anchors, X, cand[list(c)], 0.05)[0] for c in combinations(range(6), 3))
    assert best.bound[0] == pytest.approx(opt, rel=0.02)


def test_team_budget_respected_and_localizable() -> None:
    rng = np.random.default_rng(0)
    anchors = np.array([[0.0, 0.0], [20.0, 0.0], [0.0, 20.0], [20.0, 20.0]])
    X = rng.uniform(2, 18, (15, 2))
    a = 4
    cand = np.array(
        [[i, a + r] for i in range(a) for r in range(15)]
        + [[a + r, a + s] for r in range(15) for s in range(r + 1, 15)]
    )
    q = 3
    sel = select_neighbors(anchors, X, cand, q, sigma=0.1)
    counts = np.zeros(15, dtype=int)
    for i, j in sel.pairs:
        for v in (i, j):
            if v >= a:
                counts[v - a] += 1
    assert counts.max() <= q
    np.testing.assert_array_equal(counts, sel.partners)
    assert np.all(np.isfinite(sel.bound))
    # nearest-q spends the budgets on robot-robot ranges: a floating, unanchored cluster
    with pytest.raises(NotLocalizableError, match="stay undetermined"):
        select_neighbors(anchors, X, cand, q, sigma=0.1, strategy="nearest")


def test_errors() -> None:
    anchors = np.array([[0.0, 0.0], [5.0, 8.0], [10.0, 0.0]])
    X = np.array([[4.0, 1.0]])
    with pytest.raises(ArgumentError, match="q_min"):
        select_neighbors(anchors, X, np.array([[0, 3], [1, 3]]), 1)
    with pytest.raises(NotLocalizableError, match="robot 0"):
        select_neighbors(anchors, X, np.array([[0, 3]]), 3)
