"""The recovery's restarts (cooperation/recovery.py) on layouts of the third review (10e).

The layout and range draw are the reviewer's (``rev10e/repro/r6_island_mg_inf.py``); the
independent truth is scipy ``least_squares`` started at the true positions (the minimum of
the cost nearest the truth).
"""

import numpy as np
import pytest
from scipy.stats import chi2

from coopdiag import LocalizationProblem, localize
from coopdiag.cooperation import recovery

from .conftest import truth_minimum

# fmt: off
ISLAND_A = np.array(
    [[1.291752807892, 0.300132169576], [9.630359264936, -0.257663955507], [-0.093923949819,
    10.263821668559], [9.509273732718, 10.015223449883]])
ISLAND_X_TRUE = np.array(
    [[8.452105787426, 8.765995827252], [3.191997162448, 2.413745292998], [7.347448208673,
    8.099247756556], [5.519341929882, 4.791937225846], [2.844548678373, 6.503077634624],
    [14.76271461923, 8.466395187693], [13.66084367949, 7.634248717462]])
ISLAND_P = np.array(
    [[0, 4], [0, 5], [0, 6], [0, 7], [0, 8], [1, 4], [1, 5], [1, 6], [1, 7], [1, 8], [2, 4], [2,
    5], [2, 6], [2, 7], [2, 8], [3, 4], [3, 5], [3, 6], [3, 7], [3, 8], [4, 5], [4, 6], [4, 7],
    [4, 8], [4, 10], [5, 6], [5, 7], [5, 8], [5, 10], [6, 7], [6, 8], [6, 9], [7, 8], [7, 9], [7,
    10], [8, 9], [9, 10]])
ISLAND_SIGMA = 0.3
ISLAND_D = np.array(
    [11.177100642737, 3.095545748295, 10.055550052169, 5.72659531301, 6.418215979471,
    9.086082058007, 6.373098475869, 8.939162734676, 6.718484427835, 9.585069872299,
    8.370229661812, 8.444513167157, 7.312658216023, 7.544429256938, 4.284608811818,
    1.319235922038, 9.887649004552, 2.670229364798, 6.589688931938, 7.013695098275,
    8.182345248684, 1.23558737602, 5.342931736696, 6.657655122616, 6.027328044655, 6.974157323026,
    3.717567728916, 4.331809736803, 12.268911993217, 3.542261774009, 5.15284606798,
    7.855716680959, 2.978530838826, 10.342290978602, 8.671664023301, 12.064245054816,
    1.642244966466])
# fmt: on


def test_a_wrong_basin_in_the_chi_square_tail_is_restarted() -> None:
    """Island layout: robot 6 30 sigma off at chi2 49.37 (threshold 49.73) was trusted."""
    A, P, D, X, s = ISLAND_A, ISLAND_P, ISLAND_D, ISLAND_X_TRUE, ISLAND_SIGMA
    X_min, c_min = truth_minimum(A, P, D, X, s)
    old = localize(A, P, D, sigma=s, n_robots=len(X), recover=False)
    # the premise: without the recovery the solve ends in the wrong basin, in the tail
    assert np.hypot(*(old.positions[6] - X[6])) > 10 * s
    assert chi2.sf(old.chi2, old.dof) < recovery.SUSPECT_LEVEL
    assert old.chi2 <= old.chi2_threshold and old.trusted[6]
    res = localize(A, P, D, sigma=s, n_robots=len(X))
    assert bool(res.recovered)
    assert float(res.chi2) == pytest.approx(c_min, abs=1e-6)
    np.testing.assert_allclose(res.positions, X_min, atol=1e-6)
    err = np.hypot(*(res.positions - X).T)
    assert not np.any(res.trusted & (err > 10 * s))


def test_a_problem_outside_the_tail_is_not_restarted() -> None:
    """A consistent fix below the tail quantile: the result is that of recover=False."""
    rng = np.random.default_rng(5)
    A, X = ISLAND_A, ISLAND_X_TRUE
    nodes = np.vstack([A, X])
    d = np.hypot(*(nodes[ISLAND_P[:, 0]] - nodes[ISLAND_P[:, 1]]).T)
    prob = LocalizationProblem(A, ISLAND_P, len(X))
    D = d + 0.01 * rng.standard_normal((40, d.size))
    plain = prob.solve(D, sigma=0.01, recover=False)
    quiet = chi2.sf(plain.chi2, plain.dof) > recovery.SUSPECT_LEVEL
    assert quiet.sum() >= 30
    res = prob.solve(D, sigma=0.01)
    np.testing.assert_array_equal(res.positions[quiet], plain.positions[quiet])
    np.testing.assert_array_equal(res.status[quiet], plain.status[quiet])
    assert not res.recovered[quiet].any()


@pytest.mark.parametrize("batch", [1, 5, 37])
def test_the_restarts_do_not_depend_on_the_batch(batch: int) -> None:
    """The same starts for every suspect, in chunks: a problem's result is its own."""
    A, P, X, s = ISLAND_A, ISLAND_P, ISLAND_X_TRUE, ISLAND_SIGMA
    rng = np.random.default_rng(11)
    nodes = np.vstack([A, X])
    d = np.hypot(*(nodes[P[:, 0]] - nodes[P[:, 1]]).T)
    D = np.vstack([ISLAND_D, np.abs(d + s * rng.standard_normal((batch - 1, d.size)))])
    prob = LocalizationProblem(A, P, len(X))
    res = prob.solve(D, sigma=s)
    alone = prob.solve(D[:1], sigma=s)
    np.testing.assert_array_equal(res.positions[:1], alone.positions)
    np.testing.assert_array_equal(res.status[:1], alone.status)
    assert bool(res.recovered[0])


nan = float("nan")
# review 11d: a Huber problem whose exclusion pass made its robots inconsistent (the
# checks' need_recovery, computed before that pass, said no) was recovered only when
# another problem of its batch needed recovery: alone 16 / 79 / 137 sigma off, beside
# another problem 0.6 / 0.9 / 1.8 sigma and trusted
# fmt: off
HUBER_BATCH = dict(
    anchors=[[7.6958383556013965, 5.46094209626566], [1.7133276730340563, 1.597937802487841],
             [8.078186960165684, 4.205763857788752], [8.750592825007145, 4.411242940233536]],
    pairs=[[0, 4], [1, 4], [2, 4], [3, 4], [0, 5], [1, 5], [2, 5], [3, 5], [0, 6], [1, 6],
           [2, 6], [3, 6], [4, 5], [4, 6], [5, 6]],
    sigma=0.04110605062003263,
    other=[5.27463616411747, nan, 4.784463237399513, 5.385038035221358, 1.54788593121657,
           7.370784918214779, 0.5092242547206185, 0.20162155732096615, 5.3708639397931215,
           8.558094335289967, 5.5618668410350365, 6.298510976967132, 5.158671268675651,
           2.7670877766094604, 6.071249599727737],
    d=[6.982194333479051, 0.488258262246873, 6.805601473091401, 14.393788393943668,
       4.607871593578642, 3.9423752470832585, 3.7461747801021965, 4.333571829920311,
       5.983779140890703, 3.7422116576529723, 5.1304155217161735, 5.732993988464817,
       3.984008833013327, 4.007011117442362, nan],
    truth=[[1.632962437837403, 2.0288452474218], [5.580502995073488, 1.381677685986341],
           [5.123632314352675, 0.10454453861120538]],
)
# fmt: on


def test_a_huber_problem_is_recovered_alone_as_in_a_batch() -> None:
    c = HUBER_BATCH
    A, P, X, s = np.array(c["anchors"]), np.array(c["pairs"]), np.array(c["truth"]), c["sigma"]
    d = np.array(c["d"])
    alone = localize(A, P, d[None], sigma=s, n_robots=3, loss="huber")
    pair = localize(A, P, np.stack([np.array(c["other"]), d]), sigma=s, n_robots=3,
                    loss="huber")
    np.testing.assert_array_equal(alone.positions[0], pair.positions[1])
    np.testing.assert_array_equal(alone.status[0], pair.status[1])
    err = np.hypot(*(alone.positions[0] - X).T)
    assert not np.any(alone.trusted[0] & (err > 10 * s))
    assert np.all(err < 3 * s)  # recovered to the truth's basin, as in the batch
