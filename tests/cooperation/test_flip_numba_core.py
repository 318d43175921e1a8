"""The flip tests' joint refinement (cooperation/_flip_numba_core.py) against numpy."""

import numpy as np
import pytest

from coopdiag.cooperation._flip_numba_core import _evaluate, _jacobi, _own, _touched
from coopdiag.cooperation.localization import LocalizationProblem


def network(seed: int):
    """Anchors, robots, every pair within 7 m, weights with some equations unmeasured."""
    rng = np.random.default_rng(seed)
    a, k = int(rng.integers(3, 6)), int(rng.integers(2, 8))
    A, X = rng.uniform(0, 10, (a, 2)), rng.uniform(0, 10, (k, 2))
    nodes = np.vstack([A, X])
    P = np.array([(i, a + r) for r in range(k) for i in range(a + r)], dtype=np.int64)
    d = np.hypot(*(nodes[P[:, 0]] - nodes[P[:, 1]]).T) + 0.1 * rng.standard_normal(len(P))
    wn = rng.uniform(0.5, 2.0, len(P)) * (rng.random(len(P)) > 0.2)
    move = rng.random(k) < 0.6
    move[int(rng.integers(k))] = True
    N0 = nodes.copy()
    N0[a:] += rng.normal(0, 1.0, (k, 2))  # the start: the robots off their true positions
    return A, X, P, np.abs(d), wn, move, N0, a, k


def reference_jacobi(N0, move, a, P, d, wn, iters, tiny):
    """Every moving robot's own Gauss-Newton step at once (the others held), numpy.

    A step that raises the cost is taken back and the next one halved (a descent
    method); a success doubles the scale again, up to the full step.
    """
    N = N0.copy()

    def cost(N):
        r = np.hypot(*(N[P[:, 0]] - N[P[:, 1]]).T) - d
        return float(np.sum(wn * r * r))

    c = cost(N)
    best = N[a:].copy()
    scale = 1.0
    for _ in range(iters):
        steps = np.zeros_like(N)
        for r in np.nonzero(move)[0]:
            node = a + r
            sel = (P[:, 0] == node) | (P[:, 1] == node)
            other = np.where(P[sel, 0] == node, P[sel, 1], P[sel, 0])
            v = N[node] - N[other]
            dist = np.hypot(*v.T)
            u = v / np.maximum(dist, tiny)[:, None]
            w, res = wn[sel], dist - d[sel]
            H = (u * w[:, None]).T @ u
            g = u.T @ (w * res)
            det = np.linalg.det(H)
            if det > 1e-12 * np.trace(H) ** 2 + 1e-300:
                steps[node] = -np.linalg.solve(H, g)
        trial = N + scale * steps
        cn = cost(trial)
        if cn < c:
            done = c - cn <= 1e-4 * c
            c, best, N = cn, trial[a:].copy(), trial
            if done and scale == 1.0:
                break
            scale = min(1.0, 2.0 * scale)
        else:
            scale *= 0.5
    return c, best


@pytest.mark.parametrize("seed", range(24))
def test_jacobi_equals_a_numpy_jacobi_gauss_newton(seed: int) -> None:
    A, X, P, d, wn, move, N0, a, k = network(seed)
    prob = LocalizationProblem(A, P, k)
    fi = prob._flip_index
    m = len(P)
    term0 = np.zeros(m)
    Nsol = np.vstack([A, X])  # "the solution": the unmoved robots are there in N0 too
    N0[a:][~move] = X[~move]
    r0 = np.hypot(*(Nsol[P[:, 0]] - Nsol[P[:, 1]]).T) - d
    term0[:] = wn * r0 * r0
    best = np.empty((k, 2))
    H = np.empty((k, 5))
    eq = np.empty(m, dtype=np.int64)
    N = N0.copy()
    c = _jacobi(N, move, a, d, wn, fi["pi"], fi["pj"], 6, 1e-12, best, H, eq, np.empty(2),
                term0)
    c_ref, best_ref = reference_jacobi(N0, move, a, P, d, wn, 6, 1e-12)
    assert c == pytest.approx(c_ref, rel=1e-10)
    np.testing.assert_allclose(best, best_ref, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(best[~move], X[~move])  # the others held


@pytest.mark.parametrize("seed", range(6))
def test_evaluate_blocks_are_each_robots_own_sums(seed: int) -> None:
    A, _X, P, d, wn, move, N0, a, k = network(seed)
    fi = LocalizationProblem(A, P, k)._flip_index
    m = len(P)
    term0 = np.random.default_rng(seed).random(m)
    eq = np.empty(m, dtype=np.int64)
    n, rest = _touched(N0, a, move, fi["pi"], fi["pj"], wn, term0, eq)
    touched = (wn != 0) & (np.isin(P[:, 0] - a, np.nonzero(move)[0])
                           | np.isin(P[:, 1] - a, np.nonzero(move)[0]))
    assert sorted(eq[:n]) == list(np.nonzero(touched)[0])
    assert rest == pytest.approx(float(term0[(wn != 0) & ~touched].sum()), rel=1e-14)
    H = np.empty((k, 5))
    total = _evaluate(N0, a, move, fi["pi"], fi["pj"], d, wn, 1e-12, eq, n, H)
    res = np.hypot(*(N0[P[:, 0]] - N0[P[:, 1]]).T) - d
    assert total == pytest.approx(float(np.sum((wn * res * res)[touched])), rel=1e-12)
    acc = np.empty(6)
    for r in np.nonzero(move)[0]:
        _own(r, N0[a + r, 0], N0[a + r, 1], N0, fi["ptr"], fi["eqs"], fi["parts"], d, wn,
             1e-12, acc)
        np.testing.assert_allclose(H[r], acc[:5], rtol=1e-12, atol=1e-12)


def test_jacobi_backtracks_where_the_simultaneous_steps_overshoot() -> None:
    """Two robots tied by a heavily weighted range: their simultaneous own steps overshoot.

    Without the halving the iteration settles in a 2-cycle at 4.5x the joint minimum
    (scipy ``least_squares`` on both robots, the floor); the descent gets within 1.5x.
    """
    from scipy.optimize import least_squares

    A = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    X = np.array([[4.0, 4.0], [5.0, 5.0]])
    a, k = 3, 2
    nodes = np.vstack([A, X])
    P = np.array([[0, 3], [1, 3], [2, 3], [0, 4], [1, 4], [2, 4], [3, 4]], dtype=np.int64)
    d = np.hypot(*(nodes[P[:, 0]] - nodes[P[:, 1]]).T)
    d[-1] += 0.5
    wn = np.array([1.0, 1, 1, 1, 1, 1, 1e3])
    N0 = nodes.copy()
    N0[3] += [1.0, -0.5]
    N0[4] += [-0.7, 0.9]
    move = np.ones(k, dtype=bool)

    def res(z):
        N = N0.copy()
        N[a:] = z.reshape(k, 2)
        return np.sqrt(wn) * (np.hypot(*(N[P[:, 0]] - N[P[:, 1]]).T) - d)

    floor = 2 * least_squares(res, N0[a:].ravel(), xtol=1e-15, ftol=1e-15, gtol=1e-15).cost
    fi = LocalizationProblem(A, P, k)._flip_index
    best, H = np.empty((k, 2)), np.empty((k, 5))
    term0 = np.zeros(len(P))
    c = _jacobi(N0.copy(), move, a, d, wn, fi["pi"], fi["pj"], 60, 1e-12, best, H,
                np.empty(len(P), dtype=np.int64), np.empty(2), term0)
    c_ref, best_ref = reference_jacobi(N0, move, a, P, d, wn, 60, 1e-12)
    assert c == pytest.approx(c_ref, rel=1e-10)
    np.testing.assert_allclose(best, best_ref, rtol=0, atol=1e-9)
    assert floor - 1e-9 <= c < 1.5 * floor
    # the undamped iteration's 2-cycle, for the record of what the halving avoids
    N = N0.copy()
    for _ in range(30):
        step = np.zeros_like(N)
        for r in range(k):
            node = a + r
            sel = (P[:, 0] == node) | (P[:, 1] == node)
            other = np.where(P[sel, 0] == node, P[sel, 1], P[sel, 0])
            v = N[node] - N[other]
            dist = np.hypot(*v.T)
            u = v / dist[:, None]
            w = wn[sel]
            step[node] = -np.linalg.solve((u * w[:, None]).T @ u, u.T @ (w * (dist - d[sel])))
        N = N + step
    undamped = float(np.sum(wn * (np.hypot(*(N[P[:, 0]] - N[P[:, 1]]).T) - d) ** 2))
    assert undamped > 3 * floor
