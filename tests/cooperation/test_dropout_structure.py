"""Dropouts: the measured network's exact mirrors and the unlocalizable robots' equations."""

import numpy as np
import pytest

import coopdiag as cd
from coopdiag.analysis.mirror_groups import two_node_groups
from coopdiag.cooperation._loc_structure import disconnected, hanging
from coopdiag.cooperation.localization import LocalizationProblem


def distinct_degree(a: int, k: int, P: np.ndarray) -> np.ndarray:
    deg = np.zeros(k, dtype=int)
    for r in range(k):
        node = a + r
        deg[r] = len({int(q) for p in P for q in p if node in p and q != node})
    return deg


@pytest.mark.parametrize("seed", range(40))
def test_hanging_equals_the_networkx_two_node_groups_of_the_measured_pairs(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a, k = int(rng.integers(3, 6)), int(rng.integers(2, 8))
    P = np.array([(i, j) for i in range(a + k) for j in range(max(i + 1, a), a + k)])
    prob = LocalizationProblem(rng.uniform(0, 10, (a, 2)), P, k)
    masks = rng.random((6, len(P))) < rng.uniform(0.3, 0.9)
    got = hanging(prob, masks)
    for b, mask in enumerate(masks):
        Pm = P[mask]
        deg = distinct_degree(a, k, Pm)
        want = deg == 2
        for C, _ in two_node_groups(a, k, Pm) or []:
            want[C] = True
        # a robot with fewer partners or no path to the anchors is unlocalizable anyway
        keep = (deg >= 2) & ~disconnected(prob, mask[None])[0]
        np.testing.assert_array_equal(got[b][keep], want[keep])


def test_a_robot_hanging_on_two_nodes_only_by_dropouts_is_ambiguous() -> None:
    # robot 1 ranges anchors 0, 1, 2 and robot 0; with its anchor ranges lost it hangs on
    # robot 0 and anchor 0 only: an exact mirror, not "ok"
    A = np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 9.0]])
    X = np.array([[5.0, 3.0], [7.0, 6.0]])
    P = np.array([[0, 3], [1, 3], [2, 3], [0, 4], [1, 4], [2, 4], [3, 4]])
    nodes = np.vstack([A, X])
    d = np.hypot(*(nodes[P[:, 0]] - nodes[P[:, 1]]).T)
    full = cd.localize(A, P, d[None], sigma=0.01)
    assert full.status[0].tolist() == [0, 0]
    lost = d.copy()
    lost[[4, 5]] = np.nan  # robot 1's ranges to anchors 1 and 2
    res = cd.localize(A, P, lost[None], sigma=0.01)
    assert res.status[0, 1] == 3 and not res.trusted[0, 1]


def test_unlocalizable_robots_equations_do_not_make_the_others_inconsistent() -> None:
    # robot 2's range to anchor 3 is lost: one range left (to robot 0), unlocalizable;
    # robots 0 and 1 are well determined and their own ranges consistent
    A = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    X = np.array([[3.0, 4.0], [6.0, 7.0], [1.0, 8.0]])
    P = np.array([[i, 4] for i in range(4)] + [[i, 5] for i in range(4)]
                 + [[4, 5], [4, 6], [3, 6]])
    nodes = np.vstack([A, X])
    d = np.hypot(*(nodes[P[:, 0]] - nodes[P[:, 1]]).T)
    rng = np.random.default_rng(5)
    D = d + 0.02 * rng.standard_normal((50, len(P)))
    D[:, -1] = np.nan
    res = cd.localize(A, P, D, sigma=0.02)
    assert np.all(res.status[:, 2] == 4)
    err = np.hypot(*(res.positions[:, :2] - X[:2]).transpose(2, 0, 1))
    assert np.all(err < 0.2)
    assert np.mean(res.status[:, :2] == 0) > 0.95  # was: every problem inconsistent


@pytest.mark.parametrize("height, mirrored", [(0.0, True), (0.01, True), (3.0, False)])
def test_a_group_the_dropouts_hang_on_three_collinear_nodes_is_ambiguous(height, mirrored):
    # robots 0, 1 range each other and anchors 0, 1, 2 (on y = 0, anchor 2 at `height`);
    # their ranges to anchor 3 and robot 2 are lost: reflected across the line they keep
    # every measured range (nearly, at 1 cm), so they are not trusted at either image
    A = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, height], [10.0, 15.0]])
    X = np.array([[6.0, -4.0], [13.0, -5.0], [9.0, 6.0]])
    a, k = 4, 3
    P = np.array([(i, j) for i in range(a + k) for j in range(max(i + 1, a), a + k)])
    nodes = np.vstack([A, X])
    d = np.hypot(*(nodes[P[:, 0]] - nodes[P[:, 1]]).T)
    D = d + 0.01 * np.random.default_rng(2).standard_normal((40, len(d)))
    lost = np.array([(p[0] == 3 and p[1] in (4, 5)) or (p[0] in (4, 5) and p[1] == 6)
                     for p in P.tolist()])
    D[:, lost] = np.nan
    res = cd.localize(A, P, D, sigma=0.01)
    flagged = res.status[:, :2] == 3
    assert flagged.all() if mirrored else not flagged.any()
    assert not (res.trusted[:, :2] & (np.hypot(*(res.positions[:, :2] - X[:2])
                                                 .transpose(2, 0, 1)) > 0.1)).any()


def test_static_two_node_groups_are_found_above_the_networkx_limit() -> None:
    # 5 anchors and 105 robots (110 nodes > TWO_CUT_MAX_NODES): a chain-like network with
    # a robot pair hanging on robots 10 and 11 and a triple hanging on anchors 0 and 1
    # only; the set-up's compiled search flags exactly networkx's groups (run here
    # without its size limit) and the 2-partner robots
    from coopdiag.analysis.mirror_groups import TWO_CUT_MAX_NODES, _two_node_groups
    from coopdiag.cooperation._loc_structure import static_ambiguous

    rng = np.random.default_rng(3)
    a, k = 5, 105
    assert a + k > TWO_CUT_MAX_NODES
    pairs = set()
    for r in range(k - 5):  # each of robots 0..99 ranges 3 earlier nodes
        node = a + r
        for q in rng.choice(node, size=min(3, node), replace=False):
            pairs.add((int(q), node))
    for r in (100, 101):  # the pair on robots 10, 11
        pairs |= {(a + 10, a + r), (a + 11, a + r)}
    pairs.add((a + 100, a + 101))
    for r in (102, 103, 104):  # the triple on anchors 0, 1
        pairs |= {(0, a + r), (1, a + r)}
    pairs |= {(a + 102, a + 103), (a + 103, a + 104)}
    P = np.array(sorted(pairs))
    deg = distinct_degree(a, k, P)
    got = static_ambiguous(a, k, P, deg)
    want = deg == 2
    groups = _two_node_groups(a, k, np.ascontiguousarray(P, dtype=np.intp).tobytes(), len(P))
    for C, _ in groups:
        want[C] = True
    assert want[[100, 101, 102, 103, 104]].all()
    np.testing.assert_array_equal(got, want)


def test_the_team_flip_uses_the_anchors_measured_in_each_problem() -> None:
    # review 10e's layout (5 anchors, 3 robots); ranges 2 and 14 unmeasured leave anchor 2
    # without a measured range: the team's mirror across the line of the 4 others fits
    # the same data. With NaN for them the team flip reflected across all 5 anchors'
    # line: 1081 of 1243 positions > 10 sigma off trusted at sigma 0.1 m (0 with the
    # pairs removed); now both forms flag them (docs/paper-notes.md L21)
    A = np.array([[4.9235, 3.3582], [3.1561, 6.0586], [9.6056, 4.7858], [6.1097, 1.9683],
                  [1.0494, 8.7957]])
    X = np.array([[3.6392, 6.9928], [2.4319, 8.5213], [0.6258, 5.0219]])
    P = np.array([[0, 5], [1, 5], [2, 5], [3, 5], [4, 5], [0, 6], [1, 6], [4, 6], [5, 6],
                  [0, 7], [1, 7], [3, 7], [4, 7], [5, 7], [6, 7]])
    nodes = np.vstack([A, X])
    d = np.hypot(*(nodes[P[:, 0]] - nodes[P[:, 1]]).T)
    D = np.abs(d + 0.1 * np.random.default_rng(5).standard_normal((400, len(d))))
    D[:, [2, 14]] = np.nan
    keep = np.isfinite(D[0])
    nan = LocalizationProblem(A, P, 3).solve(D, sigma=0.1)
    removed = LocalizationProblem(A, P[keep], 3).solve(D[:, keep], sigma=0.1)
    far = np.hypot(*(nan.positions - X).transpose(2, 0, 1)) > 1.0
    assert far.sum() > 50
    assert not (far & nan.trusted).any()
    # the set-up's flip groups still differ between the two forms (from the pair lists):
    # a few statuses do
    assert (nan.status == removed.status).mean() >= 0.99
