"""The deterministic start (coopdiag.cooperation.starts.multilateration)."""

from __future__ import annotations

import numpy as np
import pytest

from coopdiag.cooperation.localization import LocalizationProblem


def _layout(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    a, k = int(rng.integers(3, 5)), int(rng.integers(2, 6))
    A, X = rng.uniform(0, 20, (a, 2)), rng.uniform(0, 20, (k, 2))
    P = np.array([(i, j) for i in range(a + k) for j in range(i + 1, a + k) if j >= a])
    return A, X, P


@pytest.mark.parametrize("seed", range(6))
def test_a_problems_start_does_not_depend_on_its_batch(seed: int) -> None:
    # review 11a finding 1: with dropouts, the two-circle step of a problem waited for a
    # round where no problem of the batch placed a robot, so a problem's start (and its
    # fix: 77 m off, trusted) depended on the others
    A, X, P = _layout(seed)
    prob = LocalizationProblem(A, P, X.shape[0])
    N = np.vstack([A, X])
    d0 = np.hypot(*(N[P[:, 0]] - N[P[:, 1]]).T)
    rng = np.random.default_rng(100 + seed)
    D = d0 + 0.1 * rng.standard_normal((40, len(P)))
    D[rng.random(D.shape) < 0.3] = np.nan
    batch = prob.initial_guess(D)
    for b in range(D.shape[0]):
        np.testing.assert_allclose(prob.initial_guess(D[b:b + 1])[0], batch[b], rtol=0,
                                   atol=1e-9 * prob.scale)


def test_two_circle_placement_when_the_other_problem_places_by_three() -> None:
    # a hand case: robot 1 has 2 anchor ranges only (the two-circle step), problem 2 of
    # the batch has every range (three-range multilateration in the same round)
    A = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    X = np.array([[3.0, 4.0], [7.0, 6.0]])
    P = np.array([[0, 3], [1, 3], [2, 3], [0, 4], [1, 4], [2, 4], [3, 4]])
    N = np.vstack([A, X])
    d = np.hypot(*(N[P[:, 0]] - N[P[:, 1]]).T)
    one = d.copy()
    one[[0, 1, 2]] = np.nan  # robot 0: only its range to robot 1
    one[5] = np.nan  # robot 1: anchors 0 and 1 (two circles), then robot 0 by one range
    prob = LocalizationProblem(A, P, 2)
    alone = prob.initial_guess(one[None])[0]
    both = prob.initial_guess(np.vstack([one, d]))
    np.testing.assert_allclose(both[0], alone, atol=1e-12)
    np.testing.assert_allclose(both[1], X, atol=1e-9)  # every range: exact
    np.testing.assert_allclose(alone[1], X[1], atol=1e-9)  # the circles' better point
