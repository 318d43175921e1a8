"""Localization integrity: status codes, consistency and flip tests, recovery, trust."""

import numpy as np
import pytest

from coopdiag.cooperation import integrity
from coopdiag.cooperation.localization import LocalizationProblem, localize
from coopdiag.errors import ArgumentError

SQUARE = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]])


def ranges(A, X, P):
    nodes = np.vstack([A, X])
    return np.hypot(*(nodes[P[:, 0]] - nodes[P[:, 1]]).T)


def team(A, X):
    a, k = A.shape[0], X.shape[0]
    return np.array([(b, a + i) for i in range(k) for b in range(a)]
                    + [(a + i, a + j) for i in range(k) for j in range(i + 1, k)])


def test_status_table_is_complete():
    assert integrity.STATUS_NAMES == ("ok", "not_converged", "inconsistent", "ambiguous",
                                      "unlocalizable")
    assert len(integrity.STATUS_MESSAGES) == len(integrity.STATUS_NAMES)
    for code, name in enumerate(integrity.STATUS_NAMES):
        assert integrity.STATUS_MESSAGES[code].startswith(name.replace("_", " "))
    # likelihood ratio 1e-3 : 1  ->  2 log(999)
    assert integrity.flip_threshold(1e-3) == pytest.approx(2 * np.log(999.0))


def test_rejection_counts_hand_value():
    st = np.array([[0, 3, 0], [2, 3, 4], [0, 0, 1]])
    c = integrity.rejection_counts(st)
    assert c["fixes_rejected"] == 5
    assert c["per_robot_fixes_rejected"] == [1, 2, 2]
    assert c["fixes_rejected_by_reason"] == {"not_converged": 1, "inconsistent": 1,
                                             "ambiguous": 2, "unlocalizable": 1}
    assert c["per_robot_fixes_rejected_by_reason"]["ambiguous"] == [0, 2, 0]


def test_mirror_layout_is_flagged_never_trusted():
    # the review's case: beacons (0,0), (5,1e-4), (10,0); the mirror is 8 m off
    A = np.array([[0.0, 0.0], [5.0, 1e-4], [10.0, 0.0]])
    P = np.array([[0, 3], [1, 3], [2, 3]])
    X = np.array([[5.0, 4.0]])
    rng = np.random.default_rng(0)
    D = ranges(A, X, P) + 0.05 * rng.standard_normal((200, 3))
    res = localize(A, P, D, sigma=0.05)
    err = np.hypot(*(res.positions[:, 0] - X[0]).T)
    assert (err > 1.0).any() and (err < 1.0).any()  # both basins are reached
    assert not res.trusted.any()
    np.testing.assert_array_equal(res.status[:, 0], integrity.AMBIGUOUS)
    assert np.all(res.message == integrity.STATUS_MESSAGES[integrity.AMBIGUOUS])


def test_near_collinear_partners_wrong_positions_are_untrusted():
    # robot 1 ranges anchors 0, 1 and robot 0, all three close to the line y = 0
    A = np.array([[0.0, 0.0], [10.0, 0.02], [5.0, 8.0], [0.0, 8.0]])
    P = np.array([[0, 4], [1, 4], [2, 4], [3, 4], [0, 5], [1, 5], [4, 5]])
    X = np.array([[5.0, -0.05], [6.0, 3.0]])
    rng = np.random.default_rng(1)
    for s in (0.03, 0.1):
        D = np.abs(ranges(A, X, P) + s * rng.standard_normal((300, P.shape[0])))
        res = LocalizationProblem(A, P, 2).solve(D, sigma=s)
        err = np.hypot(*(res.positions - X).transpose(2, 0, 1))
        assert not np.any(res.trusted & ~(err <= 10 * s)), s


def test_near_beacon_robot_converges_and_is_accurate():
    # a robot 6 cm from a beacon: Gauss-Newton converges only linearly there; the cost
    # test declares convergence (before: ~0.4 % of these solves "not converged")
    rng = np.random.default_rng(2)
    X = rng.uniform(0, 10, (5, 2))
    X[0] = SQUARE[1] + [-0.05, 0.03]
    P = team(SQUARE, X)
    D = np.abs(ranges(SQUARE, X, P) + 0.1 * rng.standard_normal((800, P.shape[0])))
    res = LocalizationProblem(SQUARE, P, 5).solve(D, sigma=0.1)
    assert res.tolerance_met.mean() >= 0.998  # before the cost test: 0.9957
    assert np.all(res.status != integrity.NOT_CONVERGED)
    err = np.hypot(*(res.positions - X).transpose(2, 0, 1))
    assert np.all(err[res.trusted] < 10 * 0.1)


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_trusted_positions_are_within_k_sigma_on_well_posed_layouts(seed):
    rng = np.random.default_rng(seed)
    X = rng.uniform(1, 9, (4, 2))
    P = team(SQUARE, X)
    s = float(rng.choice([0.01, 0.1, 0.3]))
    D = np.abs(ranges(SQUARE, X, P) + s * rng.standard_normal((300, P.shape[0])))
    res = LocalizationProblem(SQUARE, P, 4).solve(D, sigma=s)
    err = np.hypot(*(res.positions - X).transpose(2, 0, 1))
    assert np.all(err[res.trusted] < 10 * s)
    assert res.trusted.mean() >= 0.97
    # the chi-square statistic follows its distribution: false alarms near 1e-3
    assert (res.problem_status == integrity.INCONSISTENT).mean() < 0.02


def test_outlier_is_inconsistent_and_names_the_robot():
    X = np.array([[3.0, 4.0], [6.0, 2.0], [7.0, 7.0]])
    P = team(SQUARE, X)
    D = ranges(SQUARE, X, P) + 0.01 * np.random.default_rng(6).standard_normal(P.shape[0])
    D[0] += 2.0  # anchor 0 - robot 0: a non-line-of-sight excess
    res = localize(SQUARE, P, D, sigma=0.01)
    assert res.problem_status == integrity.INCONSISTENT
    assert res.status[0] == integrity.INCONSISTENT and not res.trusted[0]
    assert res.chi2 > res.chi2_threshold and res.dof == P.shape[0] - 6


def test_wrong_basin_is_recovered():
    # start robot 0 at its mirror across the line of... a far start: the solve must end
    # at the truth (recovered, or directly) and be trusted
    A = np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 0.8]])
    P = np.array([[0, 3], [1, 3], [2, 3]])
    X = np.array([[5.0, 4.0]])
    D = ranges(A, X, P) + np.array([0.01, -0.01, 0.005])
    bad = localize(A, P, D, np.array([[5.0, -3.0]]), sigma=0.01, recover=False)
    good = localize(A, P, D, np.array([[5.0, -3.0]]), sigma=0.01)
    assert np.hypot(*(bad.positions[0] - X[0])) > 1.0 and not bad.trusted.any()
    assert good.recovered and np.hypot(*(good.positions[0] - X[0])) < 0.1


def test_dropouts_give_unlocalizable_code_and_nan():
    X = np.array([[3.0, 4.0], [6.0, 2.0]])
    P = team(SQUARE, X)
    D = ranges(SQUARE, X, P)
    D[[i for i, p in enumerate(P) if 5 in p]] = np.nan
    res = localize(SQUARE, P, D, sigma=0.05)
    assert res.status.tolist() == [integrity.OK, integrity.UNLOCALIZABLE]
    assert res.trusted.tolist() == [True, False]
    assert res.problem_status == integrity.UNLOCALIZABLE


@pytest.mark.parametrize("solver", ["iterative", "sparse"])
def test_checks_run_on_the_large_team_solvers(solver):
    rng = np.random.default_rng(7)
    X = rng.uniform(1, 9, (5, 2))
    P = team(SQUARE, X)
    D = ranges(SQUARE, X, P) + 0.05 * rng.standard_normal((20, P.shape[0]))
    D[0, 0] += 3.0
    res = LocalizationProblem(SQUARE, P, 5, solver=solver).solve(D, X, sigma=0.05)
    assert res.problem_status[0] == integrity.INCONSISTENT
    assert res.trusted[1:].mean() >= 0.9
    assert np.all(np.isfinite(res.dop))


@pytest.mark.parametrize("bad", [0.0, -1.0, np.nan, [0.1, 0.2]])
def test_bad_sigma_raises(bad):
    X = np.array([[3.0, 4.0]])
    P = team(SQUARE, X)
    with pytest.raises(ArgumentError, match="sigma"):
        localize(SQUARE, P, ranges(SQUARE, X, P), sigma=bad)


def test_default_start_places_robots_with_two_anchor_ranges():
    # neither robot has 3 anchor ranges: the old fallback start (around the anchors'
    # centroid) ended in the wrong basin in 50 of 50 solves at sigma 0.01 m (x0 = ones in 0)
    A = np.array([[7.51, 7.479], [3.562, 3.531], [3.911, 8.39], [0.243, 2.114]])
    P = np.array([[1, 4], [3, 4], [0, 5], [1, 5], [4, 5]])
    X = np.array([[5.969, 0.353], [7.744, 1.318]])
    prob = LocalizationProblem(A, P, 2)
    np.testing.assert_allclose(prob.initial_guess(ranges(A, X, P)[None])[0], X, atol=1e-9)
    D = np.abs(ranges(A, X, P) + 0.01 * np.random.default_rng(0).standard_normal((50, 5)))
    res = prob.solve(D, sigma=0.01)
    err = np.hypot(*(res.positions - X).transpose(2, 0, 1))
    assert np.all(err < 0.1) and res.trusted.all()


def test_huber_consistency_runs_on_the_inliers():
    X = np.array([[3.0, 4.0], [6.0, 2.0], [7.0, 7.0]])
    P = team(SQUARE, X)
    rng = np.random.default_rng(9)
    D = ranges(SQUARE, X, P) + 0.01 * rng.standard_normal((200, P.shape[0]))
    D[:, 0] += 0.3  # a 30-sigma NLOS excess on one range of every problem
    lin = localize(SQUARE, P, D, sigma=0.01)
    hub = localize(SQUARE, P, D, sigma=0.01, loss="huber")
    err = np.hypot(*(hub.positions - X).transpose(2, 0, 1))
    assert np.all(lin.problem_status == integrity.INCONSISTENT)
    assert np.all(err < 0.1)  # the robust loss removed the outlier ...
    assert hub.trusted.mean() >= 0.97  # ... and the test on the inliers passes
    # the outlier is left out of the test (and, rarely, a 3.3-sigma inlier)
    assert hub.dof.max() == P.shape[0] - 1 - 6 and (hub.dof == hub.dof.max()).mean() > 0.97


def test_noise_estimated_from_a_batch_without_sigma():
    X = np.array([[3.0, 4.0], [6.0, 2.0], [7.0, 7.0]])
    P = team(SQUARE, X)
    rng = np.random.default_rng(10)
    D = ranges(SQUARE, X, P) + 0.05 * rng.standard_normal((400, P.shape[0]))
    D[:5, 0] += 2.0  # 5 problems with an outlier
    res = localize(SQUARE, P, D)
    ref = localize(SQUARE, P, D, sigma=0.05)
    assert np.all(np.isfinite(res.chi2))  # the test ran, at the estimated noise
    np.testing.assert_allclose(res.chi2 / ref.chi2, res.chi2[0] / ref.chi2[0])
    assert abs(np.sqrt(ref.chi2[0] / res.chi2[0]) - 1.0) < 0.05  # sigma estimate within 5 %
    assert np.all(res.problem_status[:5] == integrity.INCONSISTENT)
    assert res.trusted[5:].mean() >= 0.97
    # a batch too small to estimate from: no test (chi2 NaN), the sigma-free checks only
    one = localize(SQUARE, P, D[5:6])
    assert np.isnan(one.chi2).all() and one.trusted.all()


def test_random_restarts_recover_a_wrong_basin_and_keep_good_fixes():
    A = np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 0.8]])
    P = np.array([[0, 3], [1, 3], [2, 3]])
    X = np.array([[5.0, 4.0]])
    D = ranges(A, X, P) + np.array([0.01, -0.01, 0.005])
    start = np.array([[5.0, -3.0]])  # the other basin
    bad = localize(A, P, D, start, sigma=0.01, recover=False)
    res = localize(A, P, D, start, sigma=0.01, recover=False, starts=8, seed=0)
    assert np.hypot(*(bad.positions[0] - X[0])) > 1.0
    assert res.recovered and np.hypot(*(res.positions[0] - X[0])) < 0.1
    rng = np.random.default_rng(12)
    Xs = rng.uniform(1, 9, (3, 2))
    Ps = team(SQUARE, Xs)
    Ds = ranges(SQUARE, Xs, Ps) + 0.05 * rng.standard_normal((100, Ps.shape[0]))
    r = LocalizationProblem(SQUARE, Ps, 3).solve(Ds, sigma=0.05, starts=4, seed=1)
    assert r.trusted.mean() >= 0.97
    assert np.all(np.hypot(*(r.positions - Xs).transpose(2, 0, 1))[r.trusted] < 0.5)


@pytest.mark.parametrize("bad", [-1, 1.5, True])
def test_bad_starts_raises(bad):
    X = np.array([[3.0, 4.0]])
    P = team(SQUARE, X)
    with pytest.raises(ArgumentError, match="starts"):
        localize(SQUARE, P, ranges(SQUARE, X, P), starts=bad)


@pytest.mark.parametrize(("code", "remedy"), [
    (integrity.NOT_CONVERGED, "raise max_iter"),
    (integrity.INCONSISTENT, "loss='huber'"),
    (integrity.AMBIGUOUS, "add a range"),
    (integrity.UNLOCALIZABLE, "3 partners"),
])
def test_every_failing_status_says_what_would_fix_it(code: int, remedy: str) -> None:
    # the review of issue 10 (finding 3): a status names its cause and a remedy
    msg = str(integrity.messages(np.array([code]))[0])
    assert msg.startswith(integrity.STATUS_NAMES[code].replace("_", " ") + ":")
    assert remedy in msg
