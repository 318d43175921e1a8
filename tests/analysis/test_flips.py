"""Mirror flips (coopdiag.analysis.flips): margins and reflections, by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coopdiag.analysis.flips import collinearity_margin, reflect, reflection_gap


@pytest.mark.parametrize(
    ("points", "margin"),
    [
        # (0,0), (10,0), (5,h): centred scatter diag(50, 2h^2/3) -> margin h / sqrt(75)
        ([[0, 0], [10, 0], [5, 1e-3]], 1e-3 / math.sqrt(75)),
        ([[0, 0], [10, 0], [5, 6.0]], 6.0 / math.sqrt(75)),
        ([[0, 0], [10, 0], [5, 0.0]], 0.0),  # collinear
        ([[0, 0], [3, 4]], 0.0),  # 2 points are always collinear
        ([[1, 1]], 0.0),
        ([[0, 0], [1, 0], [0, 1], [1, 1]], 1.0),  # a square: isotropic
        ([[0, 0], [4, 0], [0, 1], [4, 1]], 0.25),  # a 4 x 1 rectangle: width over length
    ],
)
def test_margin_hand_values(points, margin) -> None:
    assert collinearity_margin(np.asarray(points, dtype=float)) == pytest.approx(
        margin, rel=1e-12, abs=1e-15)


def test_reflection_across_collinear_points_preserves_their_distances() -> None:
    rng = np.random.default_rng(1)
    line = np.array([[0.0, 0.0], [2.0, 1.0], [6.0, 3.0]])  # on y = x / 2
    pts = rng.uniform(-5, 5, (7, 2))
    flipped = reflect(pts, line)
    d = np.linalg.norm(pts[:, None] - line[None], axis=2)
    df = np.linalg.norm(flipped[:, None] - line[None], axis=2)
    np.testing.assert_allclose(df, d, rtol=1e-12)
    # an involution that moves points off the line: (x, y) -> mirror across y = x / 2
    np.testing.assert_allclose(reflect(flipped, line), pts, atol=1e-12)
    np.testing.assert_allclose(reflect(np.array([[0.0, 5.0]]), line), [[4.0, -3.0]], atol=1e-12)


def test_reflection_gap_hand_value() -> None:
    # robot (node 3) at (5, 4) ranging to (0,0), (10,0), (5,h): it flips to (5, 2h/3 - 4)
    h, sigma = 1e-3, 0.1
    nodes = np.array([[0.0, 0.0], [10.0, 0.0], [5.0, h], [5.0, 4.0]])
    pairs = np.array([[0, 3], [1, 3], [2, 3]])
    hand = (2 * (math.hypot(5, 4 - 2 * h / 3) - math.hypot(5, 4)) ** 2
            + (4 * h / 3) ** 2) / sigma**2
    g = reflection_gap(nodes, pairs, np.array([3]), np.array([0, 1, 2]), sigma)
    assert g == pytest.approx(hand, rel=1e-9)
    assert g == pytest.approx(2.1246e-4, rel=1e-3)
