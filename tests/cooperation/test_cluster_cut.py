"""A robot group hanging on 2 anchors (review 10, finding 1): never trusted, always listed.

The layout is the reviewer's (5 anchors, 14 robots in two clusters, 80 m square): robots 2,
5, 7, 8, 9 and 10 range to the rest of the network only through anchors 2 and 4, so their
reflection across the line of those anchors keeps every range (docs/paper-notes.md L14).
Before the fix, 120 sub-groups of the cluster whose only known attachment nodes are those 2
anchors crowded the real group out of the 32 flip-tested ones: 95 of 200 solves landed in
the mirror, all trusted.
"""

from __future__ import annotations

import warnings

import numpy as np

from coopdiag import localizability
from coopdiag.cooperation import integrity
from coopdiag.cooperation.localization import localize
from coopdiag.errors import LocalizabilityWarning

A = np.array([[68.52666973211424, 6.493909502866826], [27.085336101357633, 72.50218015214563],
              [5.0168429302149775, 34.70271218406455], [77.99764670942407, 39.300842881741225],
              [30.65279162814889, 14.78807029216143]])
X = np.array([
    [26.63652533208273, 70.7593759245852], [31.35071247629161, 66.88864976575807],
    [15.412381125490644, 3.3699793486283482], [27.515177773012994, 70.26933356753834],
    [23.233159144995525, 63.55746537093487], [12.010363934859289, 1.2005525215859207],
    [31.667421661684852, 64.144284484978], [18.112810191934212, 0.4547708078229784],
    [6.232338388171765, 0.23956403601046494], [10.927324544838228, 3.669856450751123],
    [17.554192031209467, 5.931301355093298], [26.47997938657813, 68.20453054461483],
    [31.513560276327713, 65.47418172165392], [27.78901449695958, 63.09552246726298]])
_ROWS = {1: [5, 6, 8, 9, 11, 16, 17, 18], 2: list(range(5, 19)), 4: [7, 10, 12, 13, 14, 15, 18],
         5: [6, 8, 9, 11, 16, 17, 18], 6: [8, 9, 11, 16, 17, 18], 7: [10, 12, 13, 14, 15],
         8: [9, 11, 16, 17, 18], 9: [11, 16, 17, 18], 10: [12, 13, 14, 15], 11: [16, 17, 18],
         12: [13, 14, 15], 13: [14, 15], 14: [15], 16: [17, 18], 17: [18]}
PAIRS = np.array([[i, j] for i, js in _ROWS.items() for j in js])
CLUSTER = [2, 5, 7, 8, 9, 10]
SIGMA = 0.01


def _ranges(pairs: np.ndarray, n: int, seed: int) -> np.ndarray:
    nodes = np.vstack([A, X])
    d = np.linalg.norm(nodes[pairs[:, 0]] - nodes[pairs[:, 1]], axis=1)
    return d + SIGMA * np.random.default_rng(seed).standard_normal((n, len(pairs)))


def test_layout_is_the_reviewers() -> None:
    assert PAIRS.shape == (72, 2)
    cluster_nodes = {5 + r for r in CLUSTER}
    outside = {int(v) for p in PAIRS.tolist() for v in p
               if (p[0] in cluster_nodes) != (p[1] in cluster_nodes)} - cluster_nodes
    assert outside == {2, 4}  # the cluster ranges to the rest through anchors 2 and 4 only


def test_two_node_cluster_is_ambiguous_in_every_solve() -> None:
    with warnings.catch_warnings():  # every candidate group kept (docs/paper-notes.md L23)
        warnings.simplefilter("error", LocalizabilityWarning)
        r = localize(A, PAIRS, _ranges(PAIRS, 16, 0), sigma=SIGMA)
    err = np.linalg.norm(r.positions - X, axis=-1)
    mirrored = (err[:, CLUSTER] > 1.0).all(axis=1)
    assert 2 <= mirrored.sum() <= 14  # the test sees both the truth and the mirror
    # every robot of the cluster, right or mirrored: untrusted, ambiguous
    assert not r.trusted[:, CLUSTER].any()
    assert (r.status[:, CLUSTER] == integrity.AMBIGUOUS).all()
    assert r.ambiguous[:, CLUSTER].all()
    rest = [i for i in range(14) if i not in CLUSTER]
    assert not r.ambiguous[:, rest].any()
    assert r.trusted[:, rest].mean() > 0.95 and err[:, rest].max() < 0.2
    for kw in ({}, {"positions": X, "sigma": SIGMA}):
        rep = localizability(A, 14, PAIRS, **kw)
        assert rep.ambiguous == tuple(CLUSTER) and rep.globally_unique is False


def test_one_more_range_to_a_third_node_makes_it_trusted() -> None:
    tied = np.vstack([PAIRS, [[0, 5 + CLUSTER[0]]]])  # robot 2 to anchor 0
    rep = localizability(A, 14, tied, positions=X, sigma=SIGMA)
    assert rep.globally_unique is True and rep.ambiguous == ()
    # the localizer's per-solve test keeps all 178 candidate groups on 3+ nodes (the first
    # 32 by rank always flipped, the others when nearly collinear at the solution), as
    # the analysis above examined them: no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error", LocalizabilityWarning)
        r = localize(A, tied, _ranges(tied, 16, 1), sigma=SIGMA)
    err = np.linalg.norm(r.positions - X, axis=-1)
    assert err.max() < 0.2 and not r.ambiguous.any()
    assert r.trusted.mean() > 0.95


def test_two_node_cluster_stays_ambiguous_when_a_range_drops_out() -> None:
    # a dropout elsewhere switches to the per-solve structure: the mirror flag must survive
    D = _ranges(PAIRS, 4, 3)
    D[:, int(np.flatnonzero((PAIRS == [5, 6]).all(axis=1))[0])] = np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("error", LocalizabilityWarning)
        r = localize(A, PAIRS, D, sigma=SIGMA)
    assert r.ambiguous[:, CLUSTER].all()
    assert not r.trusted[:, CLUSTER].any()
