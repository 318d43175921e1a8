"""Group flips at the solution: other configurations of a robot group are found or flagged.

Layouts of the independent review of the localization integrity (docs/paper-notes.md
L17), positions rounded: a solve that ends in a second configuration of a group moves
the group's neighbours by many sigma (found by the group flip refined with every robot
free, then a recovery start), and a small group hanging on the rest through a nearly
collinear attachment of robots (not screenable at set-up) is flipped at the solution.
"""

from __future__ import annotations

import numpy as np
import pytest

import coopdiag as cd

from .conftest import truth_minimum


def _pairs_within(A: np.ndarray, X: np.ndarray, rmax: float) -> np.ndarray:
    nodes = np.vstack([A, X])
    a, n = A.shape[0], nodes.shape[0]
    return np.array([(i, j) for i in range(n) for j in range(max(i + 1, a), n)
                     if np.hypot(*(nodes[i] - nodes[j])) <= rmax])


# anchors, robots, radio range; sigma = 0.1 m
_GROUP = (np.array([[10.19, 23.76], [48.11, 21.6], [16.87, 49.92]]),
          np.array([[41.98, 8.21], [30.94, 54.34], [22.09, 1.03], [25.85, 4.77],
                    [9.46, 23.38], [38.94, 45.52]]), 35.0)
_TRIPLE = (np.array([[1.94, 0.81], [4.16, 0.66], [1.05, 0.7], [2.67, 2.11]]),
           np.array([[5.2, 4.29], [5.16, 2.94], [2.74, 5.23], [1.19, 2.07], [4.65, 5.13],
                     [2.27, -0.03], [4.61, 0.02], [2.72, 1.98], [4.77, 2.71], [0.14, 0.12],
                     [1.99, 1.56], [3.67, 2.46]]), 3.5)


def _solve(layout: tuple[np.ndarray, np.ndarray, float], sigma: float = 0.1,
           n: int = 100) -> tuple[np.ndarray, cd.LocalizationResult]:
    A, X, rmax = layout
    P = _pairs_within(A, X, rmax)
    nodes = np.vstack([A, X])
    d = np.hypot(*(nodes[P[:, 0]] - nodes[P[:, 1]]).T)
    D = np.abs(d + sigma * np.random.default_rng(7).standard_normal((n, P.shape[0])))
    res = cd.localize(A, P, D, sigma=sigma)
    return np.hypot(*(res.positions - X).transpose(2, 0, 1)), res


def test_second_configuration_of_a_group_is_not_trusted() -> None:
    # robots 0, 2, 3 hang on anchors 0, 1 and robot 4 (nearly collinear): the default
    # start ends in their reflection, which moves robot 4 by 14 sigma; before, 280 of the
    # 600 positions > 10 sigma off were trusted (robots 2, 3: 44 m and 36 m off)
    err, res = _solve(_GROUP)
    far = err > 1.0
    assert far.sum() > 100  # the layout's robots 1 and 5 hang on 2 anchors: exact mirrors
    assert (far & res.trusted).sum() <= 0.02 * far.sum()
    assert res.recovered.sum() > 50  # the group flip's configuration was a recovery start


def test_small_group_on_a_collinear_attachment_of_robots_is_flipped() -> None:
    # robots 0, 2, 4 hang on anchor 3 and robots 1, 7, 8, 11 (nearly on a line at the
    # truth: margin 0.056, the mirror 11.8 chi-square units above it): not screenable
    # at set-up (one anchor); before, every one of the 57 positions > 10 sigma off was
    # trusted
    err, res = _solve(_TRIPLE)
    far = err > 1.0
    assert far.sum() > 10
    assert not (far & res.trusted).any()
    # the triple's mirror is within the threshold at the truth too: its robots are
    # ambiguous, the others trusted
    near = err < 0.3
    others = np.ones(12, dtype=bool)
    others[[0, 2, 4]] = False
    assert (near & res.trusted)[:, others].sum() >= 0.97 * near[:, others].sum()


@pytest.mark.parametrize("layout", [_GROUP, _TRIPLE])
def test_group_flips_are_deterministic(layout) -> None:
    _, r1 = _solve(layout, n=20)
    _, r2 = _solve(layout, n=20)
    assert np.array_equal(r1.status, r2.status)
    assert np.array_equal(r1.positions, r2.positions, equal_nan=True)


# fmt: off
CLUSTERS_A = np.array(
    [[0.749436480669, 15.761509235295], [11.132101546885, 7.649020863189], [11.083311711975,
    5.196074611601], [1.637010491769, 8.792952420058]])
CLUSTERS_X_TRUE = np.array(
    [[11.056083468923, 11.176963212164], [10.658732248171, 11.717728820486], [16.714188314087,
    15.591250688671], [16.653202688269, 16.054174387779], [16.739237118067, 16.061275139774]])
CLUSTERS_P = np.array(
    [[0, 4], [1, 4], [2, 4], [3, 4], [0, 5], [1, 5], [2, 5], [3, 5], [4, 5], [1, 6], [2, 6], [4,
    6], [5, 6], [1, 7], [2, 7], [4, 7], [5, 7], [6, 7], [1, 8], [2, 8], [4, 8], [5, 8], [6, 8],
    [7, 8]])
CLUSTERS_SIGMA = 0.3
CLUSTERS_D = np.array(
    [11.441351542831, 4.394971733999, 5.726398594905, 9.168351716563, 10.827170758059,
    4.57122402319, 6.43924440012, 9.632401690449, 1.727393823163, 9.450099370662, 12.175635785807,
    6.487440837591, 7.252520640346, 10.682637343005, 12.718034182954, 7.838700337361,
    7.594931666382, 0.442249357188, 10.596701702807, 12.243150196697, 7.463624229066,
    7.6531898509, 0.999112979825, 0.22994632352])
CHAIN_A = np.array(
    [[0.049943024405, -0.37842360294], [4.137345810139, -0.032843057869], [-0.045077671434,
    3.703259787391], [3.522093199079, 4.229674492271]])
CHAIN_X_TRUE = np.array(
    [[4.491102703861, 3.034194891056], [5.420802878058, 3.094047657209], [8.896625408602,
    3.402776925622], [9.804262282492, 0.846283252333], [12.402291330366, 2.376735465792],
    [12.86958568716, 2.055857880437], [18.018318665155, 3.535201397392]])
CHAIN_P = np.array(
    [[1, 4], [1, 5], [1, 7], [2, 4], [2, 5], [3, 4], [3, 5], [3, 6], [4, 5], [4, 6], [4, 7], [5,
    6], [5, 7], [5, 8], [6, 7], [6, 8], [6, 9], [7, 8], [7, 9], [7, 10], [8, 9], [8, 10], [9, 10]])
CHAIN_SIGMA = 0.1
CHAIN_D = np.array(
    [3.208330322851, 3.348400423717, 5.674987472545, 4.414686642628, 5.61726780744,
    1.530557805185, 2.208088769694, 5.6161189176, 0.95010310586, 4.214205476077, 5.69391444491,
    3.597119322752, 4.891341797782, 7.15043968602, 2.762823021652, 3.6497632754, 4.179655427483,
    2.953373667954, 3.291289905242, 8.694765625078, 0.664692924783, 5.673608902645,
    5.488363585903])
CORRIDOR_A = np.array(
    [[0.0, 0.0], [0.0, 6.0], [60.0, 6.0], [120.0, 0.0]])
CORRIDOR_X = np.array(  # the truth
    [[71.98659362589856, 3.826743457386479], [56.358327695172136, 3.335258716322378],
    [28.329184002771377, 4.095206834538802], [17.655780395899964, 3.558281744830858],
    [72.62824155506303, 4.4640293622592235], [7.107968486901768, 0.5071549762438189],
    [78.58531807638482, 4.412603931139573], [116.3649515891556, 5.175332244466256],
    [31.954523016330786, 4.326422530021905], [34.26165974783186, 5.4125017221420455]])
CORRIDOR_P = np.array(
    [[2, 4], [2, 5], [0, 6], [1, 6], [2, 6], [0, 7], [1, 7], [2, 8], [0, 9], [1, 9], [2, 10], [3,
    11], [0, 12], [1, 12], [2, 12], [0, 13], [1, 13], [2, 13], [4, 5], [4, 8], [4, 10], [4, 13],
    [5, 6], [5, 7], [5, 8], [5, 10], [5, 12], [5, 13], [6, 7], [6, 9], [6, 12], [6, 13], [7, 9],
    [7, 12], [7, 13], [8, 10], [8, 13], [9, 12], [9, 13], [10, 11], [12, 13]])
CORRIDOR_D = np.array(
    [12.250531428545061, 4.540255809705895, 28.78947172586509, 28.508282889569,
    31.803425583700385, 18.043093260401488, 17.893522442784946, 12.84218357223931,
    7.200709339489536, 8.932551717919571, 18.674646376708385, 6.306756660730488, 32.2892265636599,
    32.05296151389127, 28.051192492450976, 34.64738931982623, 34.31851417163999,
    25.773950418098117, 15.693675981662068, 1.0469286924074677, 6.496130988541869,
    37.90000694566679, 28.04930728161728, 38.55281648946999, 16.317821185054793,
    22.362936857235425, 24.4975810835531, 22.12511544663645, 10.79626377385334,
    21.295637046231462, 3.614410887861597, 6.1615651266508324, 10.942589991057872,
    14.320574168071419, 16.673089453475004, 5.92184292989258, 38.38176576219987,
    25.268575915316674, 27.539210380920863, 37.80810447744991, 2.5563217118194967])
CORRIDOR_S = 0.1
# fmt: on


def test_an_alternative_within_the_flip_threshold_makes_its_robots_ambiguous() -> None:
    """Cluster layout (review 10e r3): robots 2-4 40 sigma off at chi2 31.24.

    The truth's minimum (scipy from the truth) is at 31.88; the group (2, 3, 4) flipped
    across its attachment and refined with every robot free reaches it only when the
    robots' simultaneous steps are damped (they overshot into a 2-cycle before).
    """
    A, P, D, X, s = CLUSTERS_A, CLUSTERS_P, CLUSTERS_D, CLUSTERS_X_TRUE, CLUSTERS_SIGMA
    c_min = truth_minimum(A, P, D, X, s)[1]
    res = cd.localize(A, P, D, sigma=s, n_robots=len(X))
    err = np.hypot(*(res.positions - X).T)
    assert res.chi2 < c_min  # the answer fits better: the data do not tell them apart
    assert np.all(err[2:] > 10 * s)
    assert res.status[2:].tolist() == [3, 3, 3] and not res.trusted[2:].any()


def test_a_four_robot_group_nearly_collinear_at_the_solution_is_flagged() -> None:
    """Chain layout (review 10e r1): robot 2 39 sigma off at chi2 5.84, trusted before.

    The group of robots (2, 4, 5, 6) hangs on one anchor and 3 robots whose margin is
    0.08 at the answer (above the set-up screen: only one anchor is known there); its
    refined mirror is within the flip threshold: the moved robots are ambiguous.
    """
    A, P, D, X, s = CHAIN_A, CHAIN_P, CHAIN_D, CHAIN_X_TRUE, CHAIN_SIGMA
    res = cd.localize(A, P, D, sigma=s, n_robots=len(X))
    err = np.hypot(*(res.positions - X).T)
    assert err[2] > 10 * s and res.chi2 < truth_minimum(A, P, D, X, s)[1]
    assert not np.any(res.trusted & (err > 10 * s))
    assert res.status[2] == 3


def test_a_corridor_group_beyond_the_first_ranked_ones_is_flipped() -> None:
    """Corridor (review 10f F1): robot 1 was trusted 49.8 sigma off, chi2 17.50.

    The truth's minimum (16.94) moves robots (0, 1, 4, 6, 7), candidate group 167 by rank
    of 505 (only 32 were flipped); at the solution its attachment's margin is 0.04, its
    flip refined with every robot free reaches chi2 22.8 in 3 rounds, not yet converged
    but within the flip threshold: an alternative the data do not rule out.
    """
    A, P, D, X, s = CORRIDOR_A, CORRIDOR_P, CORRIDOR_D, CORRIDOR_X, CORRIDOR_S
    res = cd.localize(A, P, D, sigma=s, n_robots=len(X))
    err = np.hypot(*(res.positions - X).T)
    assert err[1] > 10 * s and res.chi2 - truth_minimum(A, P, D, X, s)[1] < 13.8
    assert not np.any(res.trusted & (err > 10 * s))
