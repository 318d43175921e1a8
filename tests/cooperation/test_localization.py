"""Batched cooperative localization: recovery, batching, robustness, flags, errors, CRLB."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import least_squares

from coopdiag.cooperation.localization import LocalizationProblem, crlb, localize
from coopdiag.errors import (
    ArgumentError,
    DegenerateGeometryError,
    DimensionError,
    NotLocalizableError,
)

ANCHORS = np.array([[0.0, 0.0], [5.0, 8.0], [10.0, 0.0]])
# the paper's 12 equations: 3 robot pairs, then beacon b x robot r (nodes 3, 4, 5 = robots)
PAIRS = np.array(
    [[3, 4], [3, 5], [4, 5]] + [[b, 3 + r] for b in range(3) for r in range(3)], dtype=int
)
TRUTH = np.array([[4.0, 1.0], [6.5, 3.0], [2.0, 5.0]])


def true_ranges(anchors: np.ndarray, robots: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """Ranges for robots of shape (..., k, 2)."""
    robots = np.asarray(robots, dtype=float)
    lead = robots.shape[:-2]
    nodes = np.concatenate([np.broadcast_to(anchors, (*lead, *anchors.shape)), robots], axis=-2)
    diff = nodes[..., pairs[:, 0], :] - nodes[..., pairs[:, 1], :]
    return np.sqrt(np.sum(diff**2, axis=-1))


@pytest.mark.parametrize("method", ["gauss-newton", "levenberg-marquardt"])
def test_paper_geometry_from_ones_noise_free(method: str) -> None:
    d = true_ranges(ANCHORS, TRUTH, PAIRS)
    res = localize(ANCHORS, PAIRS, d, np.ones((3, 2)), method=method)
    assert np.all(np.isfinite(res.positions))
    np.testing.assert_allclose(res.positions, TRUTH, atol=1e-8)
    assert bool(res.converged)
    assert res.residual_rms < 1e-10
    assert not res.unlocalizable.any()
    assert not res.ambiguous.any()


def test_default_start_is_trilateration_and_exact() -> None:
    d = true_ranges(ANCHORS, TRUTH, PAIRS)
    prob = LocalizationProblem(ANCHORS, PAIRS)
    np.testing.assert_allclose(prob.initial_guess(d[None])[0], TRUTH, atol=1e-9)
    res = localize(ANCHORS, PAIRS, d)
    np.testing.assert_allclose(res.positions, TRUTH, atol=1e-10)


def test_coincident_start_without_two_phase_is_finite() -> None:
    # only the golden-angle fallback direction separates the coincident robots here
    d = true_ranges(ANCHORS, TRUTH, PAIRS)
    res = localize(ANCHORS, PAIRS, d, np.ones((3, 2)), two_phase=False, max_iter=200)
    assert np.all(np.isfinite(res.positions))
    assert np.all(np.isfinite(res.covariance))


robot_xy = st.tuples(st.floats(0.5, 9.5), st.floats(0.5, 7.5))


@settings(max_examples=40, deadline=None)
@given(st.lists(robot_xy, min_size=3, max_size=3))
def test_random_geometries_noise_free_from_ones(pts: list[tuple[float, float]]) -> None:
    X = np.array(pts)
    sep = np.linalg.norm(X[:, None] - X[None], axis=-1) + np.eye(3) * 10
    assume(sep.min() >= 0.2)  # coincident robots: ranges do not tell them apart
    d = true_ranges(ANCHORS, X, PAIRS)
    res = localize(ANCHORS, PAIRS, d, np.ones((3, 2)))
    np.testing.assert_allclose(res.positions, X, atol=1e-8)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(4, 12))
def test_random_teams_noise_free_default_start(seed: int, k: int) -> None:
    rng = np.random.default_rng(seed)
    anchors = rng.uniform(0, 20, (4, 2))
    X = rng.uniform(0, 20, (k, 2))
    # every robot ranges to every anchor, plus a ring of robot-robot ranges
    pairs = np.array(
        [[a, 4 + r] for a in range(4) for r in range(k)]
        + [[4 + r, 4 + (r + 1) % k] for r in range(k)]
    )
    d = true_ranges(anchors, X, pairs)
    res = localize(anchors, pairs, d)
    np.testing.assert_allclose(res.positions, X, atol=1e-8)


def test_batched_equals_looped() -> None:
    rng = np.random.default_rng(1)
    X = rng.uniform(0, 10, (2, 3, 3, 2))
    D = true_ranges(ANCHORS, X, PAIRS) + 0.05 * rng.standard_normal((2, 3, 12))
    D[0, 1, 4] = np.nan
    res = localize(ANCHORS, PAIRS, D, np.ones((3, 2)))
    assert res.positions.shape == (2, 3, 3, 2)
    assert res.covariance is not None and res.covariance.shape == (2, 3, 6, 6)
    assert res.converged.shape == res.residual_rms.shape == res.iterations.shape == (2, 3)
    for i in range(2):
        for j in range(3):
            one = localize(ANCHORS, PAIRS, D[i, j], np.ones((3, 2)))
            np.testing.assert_allclose(res.positions[i, j], one.positions, atol=1e-12)
            np.testing.assert_allclose(res.covariance[i, j], one.covariance, atol=1e-10)
            assert res.iterations[i, j] == one.iterations
            assert res.residual_rms[i, j] == pytest.approx(float(one.residual_rms), abs=1e-14)


def test_matches_scipy_least_squares_on_noisy_data() -> None:
    rng = np.random.default_rng(2)
    d = true_ranges(ANCHORS, TRUTH, PAIRS) + 0.05 * rng.standard_normal(12)

    def fun(x: np.ndarray) -> np.ndarray:
        return true_ranges(ANCHORS, x.reshape(3, 2), PAIRS) - d

    ref = least_squares(fun, TRUTH.ravel(), xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    res = localize(ANCHORS, PAIRS, d)
    np.testing.assert_allclose(res.positions.ravel(), ref, atol=1e-9)


def test_sparse_solver_equals_dense() -> None:
    rng = np.random.default_rng(3)
    X = rng.uniform(0, 10, (4, 3, 2))
    D = true_ranges(ANCHORS, X, PAIRS) + 0.02 * rng.standard_normal((4, 12))
    dense = localize(ANCHORS, PAIRS, D, solver="dense")
    sparse = localize(ANCHORS, PAIRS, D, solver="sparse", covariance=True)
    assert sparse.solver == "sparse"
    np.testing.assert_allclose(sparse.positions, dense.positions, atol=1e-10)
    assert sparse.covariance is not None and dense.covariance is not None
    np.testing.assert_allclose(sparse.covariance, dense.covariance, rtol=1e-8, atol=1e-12)


def test_large_team_uses_sparse_path() -> None:
    rng = np.random.default_rng(4)
    side = 8
    g = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2) * 3.0
    X = g + rng.uniform(-0.5, 0.5, g.shape)
    k = X.shape[0]
    anchors = np.array([[-3.0, -3.0], [25.0, -3.0], [-3.0, 25.0], [25.0, 25.0]])
    a = anchors.shape[0]
    nodes = np.vstack([anchors, X])
    dist = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)
    ii, jj = np.nonzero(np.triu(dist < 6.5, 1))
    keep = jj >= a
    pairs = np.column_stack([ii[keep], jj[keep]])
    d = dist[pairs[:, 0], pairs[:, 1]]
    res = localize(anchors, pairs, d, X + 0.3)
    assert res.solver == "sparse" and res.covariance is None
    np.testing.assert_allclose(res.positions, X, atol=1e-8)
    assert k > 32


def test_huber_beats_least_squares_with_outliers() -> None:
    rng = np.random.default_rng(5)
    n = 200
    D = true_ranges(ANCHORS, TRUTH, PAIRS) + 0.02 * rng.standard_normal((n, 12))
    hit = rng.integers(3, 12, n)  # one NLOS outlier per problem, on a beacon range
    D[np.arange(n), hit] += rng.exponential(2.0, n) + 1.0
    # add two extra beacons so that an outlier is detectable
    anchors = np.vstack([ANCHORS, [[0.0, 8.0], [10.0, 8.0]]])
    pairs = np.vstack([PAIRS, [[b, 5 + r] for b in (3, 4) for r in range(3)]])
    pairs = np.where(pairs >= 3, pairs + 2 * (pairs >= 3), pairs)  # renumber robots after 5
    pairs[12:] = [[b, 5 + r] for b in (3, 4) for r in range(3)]
    D2 = np.concatenate([D, true_ranges(anchors, TRUTH, pairs[12:]) * np.ones((n, 1))], axis=1)
    D2[:, 12:] += 0.02 * rng.standard_normal((n, 6))
    plain = localize(anchors, pairs, D2)
    robust = localize(anchors, pairs, D2, loss="huber")
    err_plain = np.sqrt(np.mean((plain.positions - TRUTH) ** 2))
    err_robust = np.sqrt(np.mean((robust.positions - TRUTH) ** 2))
    assert err_robust < 0.5 * err_plain
    assert robust.converged.all()


def test_dropout_flags_robot_in_batch() -> None:
    d = true_ranges(ANCHORS, TRUTH, PAIRS)
    D = np.tile(d, (3, 1))
    # problem 1: robot 2 (node 5) loses every range but one -> unlocalizable
    lost = [s for s in range(12) if 5 in PAIRS[s]][1:]
    D[1, lost] = np.nan
    # problem 2: robot 1 keeps exactly two ranges -> mirror ambiguity, still solved
    two = [s for s in range(12) if 4 in PAIRS[s]][2:]
    D[2, two] = np.nan
    res = localize(ANCHORS, PAIRS, D, np.ones((3, 2)))
    assert res.unlocalizable.tolist() == [[False] * 3, [False, False, True], [False] * 3]
    assert res.converged.tolist() == [True, False, True]
    assert np.all(np.isnan(res.positions[1, 2]))
    np.testing.assert_allclose(res.positions[1, :2], TRUTH[:2], atol=1e-8)
    assert res.covariance is not None
    assert np.all(np.isnan(res.covariance[1, 4:, :])) and np.all(np.isnan(res.covariance[1, :, 4:]))
    assert np.all(np.isfinite(res.covariance[1, :4, :4]))
    assert res.ambiguous[2].tolist() == [False, True, False]
    assert res.unlocalizable_robots() == [2]


def test_dropout_disconnects_cluster() -> None:
    # robot 2 ranges only to robot 1 and robot 0 ... and robot 0,1 lose every beacon range
    d = true_ranges(ANCHORS, TRUTH, PAIRS)
    D = d.copy()
    D[3:] = np.nan
    D[[5, 8, 11]] = d[[5, 8, 11]]  # robot 2 keeps its beacons
    res = localize(ANCHORS, PAIRS, D)
    assert res.unlocalizable.tolist() == [True, True, False]
    np.testing.assert_allclose(res.positions[2], TRUTH[2], atol=1e-8)


def test_static_mirror_flag() -> None:
    pairs = np.array([[0, 3], [1, 3], [2, 3], [0, 4], [2, 4]])
    X = np.array([[4.0, 2.0], [6.0, 5.0]])
    res = localize(ANCHORS, pairs, true_ranges(ANCHORS, X, pairs), X + 0.1)
    assert res.ambiguous.tolist() == [False, True]
    np.testing.assert_allclose(res.positions, X, atol=1e-8)


def test_problem_object_reuse_equals_localize() -> None:
    rng = np.random.default_rng(6)
    prob = LocalizationProblem(ANCHORS, PAIRS)
    d = true_ranges(ANCHORS, TRUTH, PAIRS) + 0.05 * rng.standard_normal(12)
    a = prob.solve(d, TRUTH, two_phase=False)
    b = localize(ANCHORS, PAIRS, d, TRUTH, two_phase=False)
    np.testing.assert_array_equal(a.positions, b.positions)


# ----------------------------------------------------------------- errors


def test_fewer_equations_than_unknowns() -> None:
    with pytest.raises(NotLocalizableError, match="at least 6 range equations"):
        localize(ANCHORS, PAIRS[:5], np.ones(5))


def test_a_wrong_large_index_is_named() -> None:
    """Review 11c F7: index 99 without n_robots made 96 robots; the error names the pair."""
    bad = np.vstack([PAIRS[:-1], [[0, 99]]])
    with pytest.raises(NotLocalizableError, match=r"largest node index is 99, in pair 11 = "
                       r"\[0, 99\].*pass n_robots"):
        localize(ANCHORS, bad, np.ones(12))


def test_collinear_anchors() -> None:
    line = np.array([[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]])
    with pytest.raises(DegenerateGeometryError, match="collinear"):
        localize(line, PAIRS, np.ones(12))
    with pytest.raises(DegenerateGeometryError, match="coincident"):
        localize(np.zeros((3, 2)), PAIRS, np.ones(12))


@pytest.mark.parametrize("spread, centre", [(1e-10, 0.0), (1e-10, 3.0), (1e-7, 1e3)])
def test_nearly_coincident_anchors_are_refused(spread: float, centre: float) -> None:
    # a triangle a nanometre wide (or 1e-10 of its distance from the origin) is one point
    tri = centre + spread * np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0]])
    with pytest.raises(DegenerateGeometryError, match="coincident"):
        localize(tri, PAIRS, np.ones(12))
    # a small but real triangle (1 mm) is not
    localize(centre + 1e-3 * np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0]]), PAIRS,
             np.ones(12))


def test_robot_without_path_to_anchor() -> None:
    pairs = np.array([[0, 3], [1, 3], [2, 3], [0, 4], [1, 4], [2, 4], [5, 6], [5, 6]])
    with pytest.raises(NotLocalizableError, match=r"robot 2 \(node 5\).*no path"):
        localize(ANCHORS, pairs, np.ones(8))


def test_rank_deficient_generic_jacobian_names_robot() -> None:
    # robots 1 and 2 range to each other and to anchor 0 only: they can rotate about it
    pairs = np.array([[0, 3], [1, 3], [2, 3], [0, 4], [0, 5], [4, 5]])
    with pytest.raises(NotLocalizableError, match=r"rank 5.*robot 1 \(node 4\), robot 2"):
        localize(ANCHORS, pairs, np.ones(6))


@pytest.mark.parametrize("bad", [-0.5, np.inf])
def test_negative_or_infinite_range(bad: float) -> None:
    d = true_ranges(ANCHORS, TRUTH, PAIRS)
    d[7] = bad
    with pytest.raises(DimensionError, match=r"pair 7 = \[1, 4\]"):
        localize(ANCHORS, PAIRS, d)


def test_pairs_that_index_no_node_and_anchor_pairs() -> None:
    with pytest.raises(DimensionError, match="pair 1"):
        localize(ANCHORS, np.array([[0, 3], [0, -1]]), np.ones(2))
    pairs = PAIRS.copy()
    pairs[0] = [0, 2]
    with pytest.raises(DimensionError, match="anchor-anchor"):
        localize(ANCHORS, pairs, np.ones(12))
    pairs[0] = [3, 3]
    with pytest.raises(DimensionError, match="two different nodes"):
        localize(ANCHORS, pairs, np.ones(12))
    # an x0 of 2 robots where the pairs name more: x0's error, naming both counts
    with pytest.raises(DimensionError, match=r"x0 has shape \(2, 2\): 2 robot rows, but"):
        localize(ANCHORS, PAIRS, np.ones(12), np.ones((2, 2)))


def test_bad_shapes_and_options() -> None:
    with pytest.raises(DimensionError, match=r"\(\.\.\., 12\)"):
        localize(ANCHORS, PAIRS, np.ones(11))
    with pytest.raises(DimensionError, match="x0"):
        localize(ANCHORS, PAIRS, np.ones(12), np.full((3, 2), np.nan))
    with pytest.raises(ArgumentError, match="method"):
        localize(ANCHORS, PAIRS, np.ones(12), method="newton")  # type: ignore[arg-type]
    # a non-integer index is the wrong type: ArgumentError (was DimensionError)
    with pytest.raises(ArgumentError, match=r"^pairs: expected integer node indices"):
        localize(ANCHORS, np.array([[0.5, 3]]), np.ones(1))
    with pytest.raises(ArgumentError, match=r"^pairs: expected integer node indices"):
        localize(ANCHORS, [["a", "b"]], np.ones(1))
    with pytest.raises(DimensionError, match=r"^pairs: expected a non-empty \(m, 2\)"):
        localize(ANCHORS, np.array([3, 4]), np.ones(1))


# ----------------------------------------------------------------- CRLB and covariance


def test_crlb_hand_case() -> None:
    # robot at the origin, anchors at angles 0, 90, 180 deg: F = diag(2, 1) / sigma^2
    anchors = np.array([[3.0, 0.0], [0.0, 2.0], [-5.0, 0.0]])
    pairs = np.array([[0, 3], [1, 3], [2, 3]])
    sigma = 0.1
    bound = crlb(anchors, np.zeros((1, 2)), pairs, sigma)
    assert bound.shape == (1,)
    assert bound[0] == pytest.approx(sigma * np.sqrt(0.5 + 1.0), rel=1e-12)
    # per-pair sigma: F = diag(1/s0^2 + 1/s2^2, 1/s1^2)
    s = np.array([0.1, 0.2, 0.3])
    expect = np.sqrt(1.0 / (1 / 0.01 + 1 / 0.09) + 0.04)
    assert crlb(anchors, np.zeros((1, 2)), pairs, s)[0] == pytest.approx(expect, rel=1e-12)


def test_crlb_errors() -> None:
    with pytest.raises(NotLocalizableError, match="robot 0"):
        crlb(ANCHORS, np.array([[5.0, 0.0]]), np.array([[0, 3], [2, 3]]), 0.1)
    with pytest.raises(ArgumentError, match="sigma"):
        crlb(ANCHORS, TRUTH, PAIRS, -1.0)


def test_rmse_and_covariance_match_crlb_by_monte_carlo() -> None:
    rng = np.random.default_rng(7)
    sigma, n = 0.01, 4000
    D = true_ranges(ANCHORS, TRUTH, PAIRS) + sigma * rng.standard_normal((n, 12))
    res = localize(ANCHORS, PAIRS, D, TRUTH)
    assert res.converged.all()
    err = res.positions - TRUTH
    rmse = np.sqrt(np.mean(np.sum(err**2, axis=-1), axis=0))
    bound = crlb(ANCHORS, TRUTH, PAIRS, sigma)
    np.testing.assert_allclose(rmse, bound, rtol=0.05)
    sample_cov = np.cov(err.reshape(n, 6).T)
    assert res.covariance is not None
    model_cov = sigma**2 * res.covariance.mean(axis=0)
    np.testing.assert_allclose(np.diag(sample_cov), np.diag(model_cov), rtol=0.08)
    assert np.abs(sample_cov - model_cov).max() < 0.1 * np.abs(model_cov).max()


def test_numba_and_numpy_backends_agree() -> None:
    rng = np.random.default_rng(8)
    X = rng.uniform(0, 10, (50, 3, 2))
    D = true_ranges(ANCHORS, X, PAIRS) + 0.05 * rng.standard_normal((50, 12))
    D[3, [0, 4]] = np.nan
    fast = LocalizationProblem(ANCHORS, PAIRS, backend="numba")
    slow = LocalizationProblem(ANCHORS, PAIRS, backend="numpy")
    for method in ("gauss-newton", "levenberg-marquardt"):
        a = fast.solve(D, np.ones((3, 2)), method=method)  # type: ignore[arg-type]
        b = slow.solve(D, np.ones((3, 2)), method=method)  # type: ignore[arg-type]
        np.testing.assert_allclose(a.positions, b.positions, atol=1e-9)
        np.testing.assert_array_equal(a.converged, b.converged)
        assert np.abs(a.iterations - b.iterations).max() <= 1


def test_multilateration_start_places_robots_without_anchor_ranges() -> None:
    # robot 2 (node 5) has no beacon range, but 3 ranges to robots placed in round 1
    pairs = np.array(
        [[b, 3 + r] for b in range(3) for r in range(2)]
        + [[0, 6], [1, 6], [2, 6], [3, 5], [4, 5], [5, 6]]
    )
    X = np.array([[4.0, 1.0], [6.5, 3.0], [2.0, 5.0], [7.0, 6.0]])
    d = true_ranges(ANCHORS, X, pairs)
    prob = LocalizationProblem(ANCHORS, pairs)
    np.testing.assert_allclose(prob.initial_guess(d[None])[0], X, atol=1e-9)


# ---------------------------------------------------------------------- iterative solver


def _team(k: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A tiled team (beacons every 10 m, robots on 4 m circles), in-range pairs (12 m)."""
    from coopdiag.cooperation import neighbor_pairs
    from coopdiag.simulation.teams import team_layout

    centers, phases, beacons = team_layout(k)
    X = centers + 4.0 * np.column_stack([np.cos(phases), np.sin(phases)])
    X = X + np.random.default_rng(seed).normal(0.0, 0.3, X.shape)
    pairs = neighbor_pairs(np.vstack([beacons, X]), 12.0)
    return beacons, X, pairs[pairs.max(axis=1) >= beacons.shape[0]]


@pytest.mark.parametrize("method", ["gauss-newton", "levenberg-marquardt"])
def test_iterative_solver_equals_exact_sparse_and_dense(method: str) -> None:
    A, X, P = _team(30)
    rng = np.random.default_rng(3)
    D = true_ranges(A, X, P) + 0.05 * rng.standard_normal((3, P.shape[0]))
    D[1, rng.choice(P.shape[0], 15, replace=False)] = np.nan  # dropouts in one problem
    x0 = X + rng.normal(0.0, 0.2, X.shape)
    kw = {"method": method, "covariance": False, "tol": 1e-12}
    it = LocalizationProblem(A, P, 30, solver="iterative")
    a = it.solve(D, x0, cg_rtol=1e-10, **kw)  # type: ignore[arg-type]
    b = LocalizationProblem(A, P, 30, solver="sparse").solve(D, x0, **kw)  # type: ignore[arg-type]
    c = LocalizationProblem(A, P, 30, solver="dense").solve(D, x0, **kw)  # type: ignore[arg-type]
    assert a.solver == "iterative" and a.converged.all()
    np.testing.assert_allclose(a.positions, b.positions, atol=1e-9)
    np.testing.assert_allclose(a.positions, c.positions, atol=1e-9)
    np.testing.assert_array_equal(a.unlocalizable, b.unlocalizable)
    assert a.cg_iterations is not None and (a.cg_iterations >= a.iterations).all()
    assert b.cg_iterations is None
    assert it._dense_G.size == 0  # no (m, k) dense incidence for the large-team solvers


def test_iterative_solver_from_the_default_start_and_huber_fallback() -> None:
    A, X, P = _team(12, seed=1)
    D = true_ranges(A, X, P)
    res = localize(A, P, D, solver="iterative")  # multilateration start, two phases
    np.testing.assert_allclose(res.positions, X, atol=1e-7)
    rng = np.random.default_rng(2)
    Dn = D + 0.05 * rng.standard_normal(D.shape)
    Dn[5] += 3.0  # an outlier: Huber falls back to the exact sparse solve
    h1 = localize(A, P, Dn, X, loss="huber", solver="iterative")
    h2 = localize(A, P, Dn, X, loss="huber", solver="sparse")
    np.testing.assert_allclose(h1.positions, h2.positions, atol=1e-9)


def test_iterative_solver_rmse_at_the_crlb_by_monte_carlo() -> None:
    A, X, P = _team(40, seed=2)
    rng = np.random.default_rng(11)
    sigma, n = 0.05, 150
    D = true_ranges(A, X, P) + sigma * rng.standard_normal((n, P.shape[0]))
    res = LocalizationProblem(A, P, 40, solver="iterative").solve(
        D, X, two_phase=False, covariance=False, tol=1e-6, cg_rtol=1e-4)
    assert res.converged.all()
    rmse = np.sqrt(np.mean(np.sum((res.positions - X) ** 2, axis=-1)))
    bound = np.sqrt(np.mean(crlb(A, X, P, sigma) ** 2))
    assert rmse == pytest.approx(bound, rel=0.05)  # 6000 robot samples: spread ~ 1 %


def test_iterative_solver_options_are_checked() -> None:
    A, X, P = _team(5)
    prob = LocalizationProblem(A, P, 5, solver="iterative")
    D = true_ranges(A, X, P)
    for bad in ({"cg_rtol": 0.0}, {"cg_rtol": 1.5}, {"cg_max_iter": 0}):
        with pytest.raises(ArgumentError, match="cg_"):
            prob.solve(D, X, **bad)  # type: ignore[arg-type]
    with pytest.raises(ArgumentError, match="iterative"):
        LocalizationProblem(A, P, 5, solver="cholesky")  # type: ignore[arg-type]


def test_iterative_and_sparse_flag_a_robot_with_parallel_ranges() -> None:
    # robot 1 sits on the line through its only partners (beacon 0 and robot 0): both of
    # its range directions are parallel, its 2x2 block of H is singular
    A = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    X = np.array([[4.0, 4.0], [8.0, 8.0]])
    P = np.array([[0, 3], [1, 3], [2, 3], [0, 4], [3, 4]])
    D = true_ranges(A, X, P)
    for solver in ("iterative", "sparse", "dense"):
        res = localize(A, P, D, X, solver=solver)  # type: ignore[arg-type]
        np.testing.assert_array_equal(res.unlocalizable, [False, True], err_msg=solver)
        assert np.isnan(res.positions[1]).all() and not res.converged


@pytest.mark.parametrize(("max_iter", "met"), [(1, False), (50, True)])
def test_tolerance_met_is_reported_apart_from_localizability(max_iter: int, met: bool) -> None:
    # Robot 2 loses every range, so `converged` is False either way; `tolerance_met` tells
    # a solve stopped far from the answer (1 iteration from 30 m off) from a finished one.
    b = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    true = np.array([[3.0, 4.0], [6.0, 2.0], [20.0, 20.0]])
    nodes = np.vstack([b, true])
    pairs = np.array([[i, 3 + j] for j in range(3) for i in range(3)] + [[3, 4], [3, 5], [4, 5]])
    d = np.hypot(*(nodes[pairs[:, 0]] - nodes[pairs[:, 1]]).T)
    d[[k for k, p in enumerate(pairs) if 5 in p]] = np.nan
    # recover=False: a restart from a mirror image would finish the solve
    r = LocalizationProblem(b, pairs, 3).solve(d, np.full((3, 2), -30.0), max_iter=max_iter,
                                               covariance=False, recover=False)
    assert not bool(r.converged)
    assert r.unlocalizable.tolist() == [False, False, True]
    assert bool(r.tolerance_met) is met
    err = np.hypot(*(r.positions[:2] - true[:2]).T)
    assert bool(err.max() < 1e-9) is met


def test_localize_takes_the_problems_backend_and_cg_options() -> None:
    d = np.linalg.norm(np.vstack([ANCHORS, TRUTH_FOR_FACADE])[PAIRS[:, 0]]
                       - np.vstack([ANCHORS, TRUTH_FOR_FACADE])[PAIRS[:, 1]], axis=1)
    ref = LocalizationProblem(ANCHORS, PAIRS, 3, solver="iterative", backend="numpy").solve(
        d, cg_rtol=1e-10, cg_max_iter=50)
    got = localize(ANCHORS, PAIRS, d, solver="iterative", backend="numpy", cg_rtol=1e-10,
                   cg_max_iter=50)
    np.testing.assert_array_equal(got.positions, ref.positions)
    np.testing.assert_allclose(got.positions, TRUTH_FOR_FACADE, atol=1e-8)
    with pytest.raises(ArgumentError, match="cg_max_iter"):
        localize(ANCHORS, PAIRS, d, solver="iterative", cg_max_iter=0)
    with pytest.raises(ArgumentError, match="backend"):
        localize(ANCHORS, PAIRS, d, backend="fortran")  # type: ignore[arg-type]


TRUTH_FOR_FACADE = np.array([[2.0, 1.0], [6.0, 3.0], [4.0, 6.0]])


def test_localize_n_robots_refuses_a_robot_without_ranges() -> None:
    A = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    P = np.array([[0, 3], [1, 3], [2, 3]])  # robot 1 (node 4) has no range
    d = np.array([5.0, 7.0, 8.0])
    assert localize(A, P, d).positions.shape == (1, 2)  # the pairs name one robot
    with pytest.raises(NotLocalizableError, match="for 2 robots"):
        localize(A, P, d, n_robots=2)


def test_a_negative_range_is_refused_with_what_to_do() -> None:
    """Review 11c F8: -2 mm near a beacon refuses the batch; the message says how to pass it."""
    d = np.ones(12)
    d[3] = -0.002
    with pytest.raises(DimensionError, match=r"pair 3 .*set to 0, or to NaN"):
        localize(ANCHORS, PAIRS, d)
    with pytest.raises(DimensionError) as info:
        localize(ANCHORS, PAIRS, np.full(12, 1e200))
    assert "set to 0" not in str(info.value)
