"""Pair-line flips (docs/paper-notes.md L12): the other minima of a robot with few partners."""

import numpy as np
import pytest
from scipy.optimize import minimize

from coopdiag.cooperation import integrity
from coopdiag.cooperation._pair_numba import pair_flip
from coopdiag.cooperation.localization import LocalizationProblem


def ranges(A, X, P):
    nodes = np.vstack([A, X])
    return np.hypot(*(nodes[P[:, 0]] - nodes[P[:, 1]]).T)


def own_cost(p, Q, d):
    return float(np.sum((np.hypot(*(p - Q).T) - d) ** 2))


def local_minima(Q, d, lo, hi, n=241):
    """Every local minimum of a robot's own cost: grid points below their 8 neighbours,
    each refined by BFGS (distinct to 1e-4)."""
    xs, ys = np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n)
    G = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1)
    F = np.sum((np.hypot(*(G[:, :, None] - Q).transpose(3, 0, 1, 2)) - d) ** 2, axis=-1)
    core = F[1:-1, 1:-1]
    low = np.ones_like(core, dtype=bool)
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            if dx or dy:
                low &= core < F[1 + dx:n - 1 + dx, 1 + dy:n - 1 + dy]
    found = []
    for i, j in zip(*np.nonzero(low), strict=True):
        r = minimize(own_cost, G[i + 1, j + 1], args=(Q, d), method="BFGS",
                     options={"gtol": 1e-12})
        if not any(np.hypot(*(r.x - f[0])) < 1e-4 for f in found):
            found.append((r.x, r.fun))
    return found


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_pair_flip_reaches_the_other_minimum_of_a_three_partner_robot(seed):
    # independent truth: the local minima of the robot's own cost, enumerated by BFGS
    rng = np.random.default_rng(seed)
    while True:
        Q = rng.uniform(0, 10, (3, 2))
        p_true = rng.uniform(0, 10, 2)
        d = np.hypot(*(p_true - Q).T) + 0.3 * rng.standard_normal(3)
        mins = local_minima(Q, d, Q.min(0) - 5, Q.max(0) + 5)
        if len(mins) >= 2:
            break
    mins.sort(key=lambda f: f[1])
    sol = mins[0][0]  # the solution the solver would return
    N = np.vstack([Q, sol])
    acc, one, out = np.empty(6), np.empty(2), np.empty(3)
    ptr, idx = np.array([0, 3]), np.arange(3)
    rad = 4 * 0.05  # "distinct": farther than 4 standard deviations of 0.05
    pair_flip(0, sol[0], sol[1], Q[:, 0].copy(), Q[:, 1].copy(), 3, N, ptr, idx, idx, d,
              np.ones(3), 1e-12, 20, rad, acc, one, out)
    others = [f for f in mins[1:] if np.hypot(*(f[0] - sol)) > rad]
    assert np.isfinite(out[2])
    hit = min(others, key=lambda f: np.hypot(*(f[0] - out[:2])))
    # converged: its last step below 0.025 rad; Gauss-Newton converges linearly at a
    # minimum with large residuals, so the point lies within a standard deviation of it
    np.testing.assert_allclose(out[:2], hit[0], atol=rad / 4)
    assert hit[1] - 1e-12 <= out[2] <= hit[1] + 1e-2 * (1 + hit[1])
    assert out[2] == pytest.approx(own_cost(out[:2], Q, d), rel=1e-9)


# benchmarks/bench_integrity.py (seed 20261216), layout 24, sigma 0.3 m, trial 2: robot 2
# ranges 3 anchors only and the default start ends 3.7 m (12.5 sigma) off, at a cost 4 chi2
# units BELOW the truth's minimum; before the pair-line flips it was trusted
A24 = np.array([[0.3452194708979117, 1.2790986777917768], [9.527427054725601, 2.3524581891991447],
                [9.344116257093392, 4.751474283557185], [2.56785515095355, 5.235035518101904],
                [7.402706469312155, 0.5205114869828542], [0.9564726953614511, 1.9938933781689594]])
P24 = np.array([[1, 6], [2, 6], [3, 6], [0, 7], [3, 7], [4, 7], [5, 7], [1, 8], [2, 8], [4, 8],
                [0, 9], [3, 9], [5, 9], [6, 9], [7, 9]])
X24 = np.array([[6.788576647204135, 8.227888229196507], [0.5542629017103173, 0.9668560743742971],
                [9.667316159784992, 0.572790995949477], [0.5666323507808713, 5.614112595301691]])
D24 = np.array([6.167916938014783, 3.9679250388529392, 4.8964999166789935, 0.7309478427230531,
                4.647889229486832, 6.732073261636218, 0.7921610681577396, 2.5440401403070902,
                3.724199810242614, 2.6552057495199337, 4.7411479568253165, 1.79036651722319,
                3.8944467833823797, 6.346656369080938, 4.31492899075551])


def test_wrong_minimum_of_a_three_anchor_robot_is_untrusted_and_the_truth_trusted():
    prob = LocalizationProblem(A24, P24, 4)
    res = prob.solve(D24, sigma=0.3)
    err = np.hypot(*(res.positions - X24).T)
    assert err[2] > 10 * 0.3  # the data's own minimum: far from the truth
    assert not res.trusted[2]
    assert res.status[2] == integrity.AMBIGUOUS
    # the truth's minimum is the alternative found: its gap is within the flip threshold
    assert abs(res.flip_gap[2]) < integrity.flip_threshold(integrity.FALSE_ALARM)
    # the same layout with exact ranges: the truth is found; at sigma 0.3 m robot 3's
    # other minimum, refined with every robot free (L13), is 11.8 chi2 units above it:
    # within the flip threshold, ambiguous (rightly); at 0.2 m (gap 41) the truth is trusted
    exact = prob.solve(ranges(A24, X24, P24), sigma=0.2)
    assert exact.trusted.all()
    np.testing.assert_allclose(exact.positions, X24, atol=1e-6)


# bench_integrity.py (seed 20261216), layout 28, sigma 0.1 m, trial 911: robots 1 and 2 hang
# off anchors 1, 4 and robot 0 (a 3-node cut); the default start ends in the pair's other
# configuration, 5.6 and 4.3 m off, at a cost 12.6 chi2 units BELOW the truth's minimum.
# The group flip reached it only with robot 0 held (gap 15.9 > 13.8): it was trusted.
A28 = np.array([[0.11943492048050564, 8.605627459547303], [8.179787798557042, 8.494308922180378],
                [1.1024021926178618, 4.585692902034605], [1.7557462074032082, 0.06345246291588613],
                [2.2097410609831125, 1.625697784713993]])
P28 = np.array([[0, 5], [2, 5], [3, 5], [4, 5], [1, 6], [4, 6], [5, 6], [1, 7], [5, 7], [6, 7]])
X28 = np.array([[3.7876803744326573, 2.7918358413380187], [8.517691790125872, 4.393398857669527],
                [9.243132791795123, 6.410940024036812]])
D28 = np.array([6.853162825932232, 3.3084729531604427, 3.5679340194330837, 2.116869802591429,
                4.0686302997646715, 6.6827363156228206, 5.151024395009219, 2.302631125976785,
                6.605974119680899, 1.9423699093599431])


def test_group_mirror_refined_with_every_robot_free_is_untrusted_and_the_truth_trusted():
    prob = LocalizationProblem(A28, P28, 3)
    res = prob.solve(D28, sigma=0.1)
    err = np.hypot(*(res.positions - X28).T)
    assert np.all(err[1:] > 10 * 0.1)
    assert not res.trusted[1:].any()
    np.testing.assert_array_equal(res.status[1:], integrity.AMBIGUOUS)
    # started at the truth: the group flip finds the data's minimum 12.6 below the
    # truth's, a recovery start (docs/paper-notes.md L17): the lowest cost is kept, and
    # the truth's configuration it replaced, within the flip threshold, makes robots 1
    # and 2 ambiguous (the data cannot tell the two apart)
    at_truth = prob.solve(D28, X28, sigma=0.1)
    assert at_truth.recovered
    np.testing.assert_allclose(at_truth.positions, res.positions, atol=1e-6)
    np.testing.assert_array_equal(at_truth.status[1:], integrity.AMBIGUOUS)
    assert not at_truth.trusted[1:].any()
    # exact ranges: the truth; at sigma 0.1 m even the exact data's mirror is within the
    # flip threshold (ambiguous, rightly); at 0.05 m it is not, and the truth is trusted
    exact = prob.solve(ranges(A28, X28, P28), sigma=0.05)
    assert exact.trusted.all()
    np.testing.assert_allclose(exact.positions, X28, atol=1e-6)


# benchmarks/bench_integrity.py (seed 20261216), wrong local minima the L12 flips missed
# (docs/paper-notes.md L13); the truth's minimum is lower in each case

# layout 9, sigma 0.1 m, trial 651: robot 2 (5 partners) ends 4.2 m (42 sigma) off; its
# pair flip, partners held, reaches the truth's minimum at a gap of 14.1 (> 13.8): trusted.
# Freed, its partners move about 1 sigma and the gap is 4.0
L9 = (np.array([[7.924582190421983, 7.26704309164819], [3.5943734299121175, 4.846055985118247],
                 [1.895615125379544, 8.125303418739623], [4.714082282876586, 2.2478968543712394],
                 [8.582531005209418, 8.594744615019152]]),
       np.array([[0, 5], [1, 5], [2, 5], [3, 5], [4, 5], [0, 6], [1, 6], [2, 6], [3, 6], [4, 6],
                 [5, 6], [1, 7], [2, 7], [3, 7], [5, 7], [6, 7]]),
       np.array([[2.5358417890960006, 5.860952125376555], [3.163395067787934, 7.654399487327432],
                 [2.5790032093988735, 1.8532498624932603]]),
       np.array([5.6549058211673895, 1.317804157235274, 2.449058594052812, 4.243067077306879,
                 6.604317122639066, 4.829930752294189, 2.7948847854377568, 1.416160184955229,
                 5.965881375344829, 5.548479191562146, 1.9653422888907361, 3.060750913369053,
                 6.4058635906031, 2.2004069255691925, 4.176337521521066, 5.5665594996213645]),
       0.1, 2)
# layout 32, sigma 0.3 m, trial 161: robot 0 (7 partners, margin 0.25: above the line
# flip's screen 0.25 and the pair search's 5 partners) ends 12.4 sigma off, 17.7 chi2 units
# above the truth's minimum, which its best-fit line reflection reaches
L32 = (np.array([[1.3339944568456485, 0.7371801569038527], [7.360660802072267, 9.541638739713354],
                 [5.4468812737693995, 3.4666377519042104],
                 [0.5964321472987621, 0.0951516798026153], [8.844401315955553, 3.7934851038204798],
                 [8.757288981411392, 6.493823424914066]]),
       np.array([[0, 6], [2, 6], [3, 6], [4, 6], [5, 6], [0, 7], [1, 7], [2, 7], [3, 7], [4, 7],
                 [5, 7], [6, 7], [1, 8], [2, 8], [4, 8], [5, 8], [6, 8], [7, 8]]),
       np.array([[2.6671636692922798, 3.7963082161234496], [6.2742474161681985, 3.745551819693962],
                 [6.487913895858161, 5.971185697988438]]),
       np.array([3.8091850626603057, 3.315172254259121, 4.109156694155607, 5.666408781166727,
                 7.053474002574343, 5.381208073739147, 6.250914889418035, 0.8429623572020211,
                 6.900220329220501, 2.810981454959943, 3.7320227745590957, 3.7237934297485227,
                 3.4801715856320525, 2.7162451369740404, 3.513462362312737, 2.777075524355518,
                 4.15115596617985, 2.4215199244711183]),
       0.3, 0)
# layout 33, sigma 0.3 m, trial 1998: robot 3 (5 partners, margin 0.46: above the old pair
# screen 0.45) ends 22 sigma off, 10 chi2 units above the truth's minimum
L33 = (np.array([[2.5870659032807275, 3.7576851231122244], [5.247634420667934, 5.025603222419024],
                 [3.432137551494754, 8.402392835380333], [2.2665396862827425, 7.97313599952095],
                 [6.598732578652453, 4.544716166822105]]),
       np.array([[0, 5], [1, 5], [2, 5], [3, 5], [4, 5], [0, 6], [1, 6], [2, 6], [3, 6], [4, 6],
                 [5, 6], [0, 7], [1, 7], [2, 7], [3, 7], [4, 7], [5, 7], [6, 7], [0, 8], [1, 8],
                 [4, 8], [5, 8], [6, 8]]),
       np.array([[4.518118391875788, 3.028323905704001], [6.529665831013471, 3.479824494268958],
                 [7.064718778544848, 6.934180890821793],
                 [4.3533391865531215, 0.27534654917107493]]),
       np.array([2.750057755400865, 2.329410273443614, 5.509342022492812, 5.55082316432971,
                 2.6623710926969752, 4.162472234330956, 2.108366458836111, 5.9748138449899,
                 6.1014961265792005, 1.2206935538509072, 1.970185395436095, 5.497282486646309,
                 3.0347285950720875, 4.295666651444887, 4.965184005257309, 2.381608976796175,
                 4.399304373707409, 3.395962751082201, 3.4252180383324817, 4.147296660351995,
                 4.955203231980852, 3.5745466676434106, 4.723414606606269]),
       0.3, 3)


@pytest.mark.parametrize("case", [L9, L32, L33], ids=["L9-solo-polish", "L32-line-7-partners",
                                                       "L33-pair-screen"])
def test_wrong_local_minimum_reached_by_a_freed_or_wider_flip_is_not_trusted(case):
    A, P, X, D, sigma, r = case
    prob = LocalizationProblem(A, P, X.shape[0])
    raw = prob.solve(D, sigma=sigma, recover=False)
    assert np.hypot(*(raw.positions[r] - X[r])) > 10 * sigma  # the wrong minimum
    assert not raw.trusted[r]
    assert raw.flip_gap[r] < integrity.flip_threshold(integrity.FALSE_ALARM)
    # with recovery: never far and trusted (recovered onto the truth, or untrusted)
    res = prob.solve(D, sigma=sigma)
    far = np.hypot(*(res.positions - X).T) > 10 * sigma
    assert not (far & res.trusted).any()
    # exact ranges: the truth is found and trusted
    exact = prob.solve(ranges(A, X, P), sigma=sigma)
    assert exact.trusted.all()
    np.testing.assert_allclose(exact.positions, X, atol=1e-6)
