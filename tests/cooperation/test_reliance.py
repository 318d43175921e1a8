"""A range to an untrusted robot verifies nothing (cooperation/reliance.py, L27).

The independent truth: the true positions (a trusted robot is never > 10 sigma off) and
hand-built networks whose structure says which robot is determined without the
untrusted one's range.
"""

import numpy as np

from coopdiag import localize
from coopdiag.cooperation import integrity

nan = float("nan")
# review 11c, 50 % NaN dropouts (F1): robot 0 has 1 partner (unlocalizable), robot 2 is
# ambiguous, robot 1 ranges anchors 0 and 1 and robot 2 only (dof 1); the default solve
# trusted robot 1, 1.3 m (26 sigma) off, held there by its range to robot 2
# fmt: off
CASE = dict(
    anchors=[[3.28513411288637, 2.3611677409658762], [9.351777989179462, 5.0749453636480055],
    [6.5047019127723305, 7.0438298992078066], [8.211512622037617, 2.6321927015885893]],
    truth=[[1.6287578685450823, 4.7379660099975744], [2.3600490572290207, 1.1634552683545953],
    [8.357474399063358, 6.012686678901824]],
    pairs=[[0, 4], [0, 5], [0, 6], [1, 4], [1, 5], [1, 6], [2, 4], [2, 5], [2, 6], [3, 4], [3,
    5], [3, 6], [4, 5], [4, 6], [5, 6]],
    sigma=0.05,
    d=[nan, 1.4439463193787654, 6.330911138087075, nan, 8.049107715844835, nan, nan, nan, nan,
    nan, nan, 3.363901659627544, nan, 6.860466557627881, 7.697943419554952],
)
# fmt: on


def test_a_robot_held_by_an_untrusted_robot_is_not_trusted() -> None:
    A, X, P = np.array(CASE["anchors"]), np.array(CASE["truth"]), np.array(CASE["pairs"])
    D, s = np.array(CASE["d"]), float(CASE["sigma"])
    res = localize(A, P, D, sigma=s, n_robots=len(X))
    err = np.hypot(*(res.positions - X).T)
    assert not np.any(res.trusted & ~(err <= 10 * s))
    assert res.status[2] == integrity.AMBIGUOUS
    # without robot 2's range robot 1 hangs on 2 anchors: an exact mirror
    assert res.status[1] == integrity.AMBIGUOUS


def test_a_robot_its_anchors_determine_stays_trusted() -> None:
    """Robot 0: 3 anchors and a range to robot 1; robot 1: 1 anchor and robot 0 (2
    partners: an exact mirror, ambiguous). dof 1. Without robot 1's range robot 0 still
    has 3 anchors around it: it keeps its trust."""
    A = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    X = np.array([[4.0, 3.0], [7.0, 8.0]])
    P = np.array([[0, 3], [1, 3], [2, 3], [3, 4], [1, 4]])
    nodes = np.vstack([A, X])
    d = np.hypot(*(nodes[P[:, 0]] - nodes[P[:, 1]]).T)
    res = localize(A, P, d + np.array([0.01, -0.01, 0.005, 0.0, 0.01]), sigma=0.05,
                   n_robots=2)
    assert int(res.dof) == 1
    assert res.status[1] == integrity.AMBIGUOUS
    assert res.trusted[0] and np.hypot(*(res.positions[0] - X[0])) < 0.1
