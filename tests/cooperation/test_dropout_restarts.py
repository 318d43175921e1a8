"""Dropouts: a wrong basin the set-up's group flips cannot see is restarted (L25).

The cases are review 11a's (``rev11a/repro_trusted_near_degenerate.py``, branch
``review11a``): NaN dropouts, each problem solved alone; the default solve ended with
robots tens of metres off trusted, in a configuration that ``localizability`` at the fix
calls near-degenerate. The independent truth is scipy ``least_squares`` started at the true
positions (the minimum of the cost nearest the truth), judged on the measured ranges.
"""

import numpy as np
import pytest

from coopdiag import localize
from coopdiag.cooperation import recovery
from coopdiag.cooperation.integrity import flip_threshold

from .conftest import truth_minimum

nan = float("nan")
# fmt: off
CASES = {
    "hetero(88, 0.1, 16)": dict(
        anchors=[[44.27479062641562, 40.468642977377954], [38.59919908062575, 40.97337747415661],
        [8.147722000187446, 0.6254844662192338], [43.00145578986931, 40.20894456535988]],
        truth=[[7.373774774785254, 44.384462837578276], [11.716028863544551, 55.52039612100299],
        [38.26373577893019, 27.57311613330046]],
        pairs=[[0, 4], [1, 4], [2, 4], [3, 4], [0, 5], [1, 5], [2, 5], [3, 5], [0, 6], [1, 6], [2,
        6], [3, 6], [4, 5], [4, 6], [5, 6]],
        sigma=[0.051733242807051306, 0.08517073368822213, 0.11877491355692087, 0.11694460480096167,
        0.05825359234933066, 0.03716951989240012, 0.045113412657469334, 0.2124171179266204,
        0.09703867044105995, 0.08811704775806246, 0.2684423941011103, 0.03956989633556174,
        0.0293071622798015, 0.024926490288473338, 0.052185371893340236],
        d=[37.20926748627128, nan, 43.91393603377195, nan, nan, 30.553433274075196, nan,
        34.803897280336514, 14.264586035517997, 13.434661307070634, nan, nan, 11.961078098925219,
        nan, 38.579539482684375],
    ),
    "drop(25, 0.03, 6)": dict(
        anchors=[[6.67587924312275, 2.1419126300862033], [2.7306499461635036, 0.8989396877441547],
        [5.732201573565438, 2.2905041493601654]],
        truth=[[5.492619612254832, 10.420043256889015], [1.9451009489200013, 2.0208717481698866],
        [0.33293730317453374, -0.8567841866314929], [1.6636591878787286, 5.819245371853546]],
        pairs=[[0, 3], [1, 3], [2, 3], [0, 4], [1, 4], [2, 4], [0, 5], [1, 5], [2, 5], [0, 6], [1,
        6], [2, 6], [3, 4], [3, 5], [3, 6], [4, 5], [4, 6], [5, 6]],
        sigma=0.03,
        d=[nan, 9.883104237892828, 8.096653499164162, nan, 1.372873986962101, 3.8478522186285034,
        7.069519973862245, 2.938629557987549, 6.245827848915378, nan, 5.023967973967688,
        5.353051420124759, nan, 12.361153147087135, 5.956791420444995, 3.292055437132891,
        3.783961440653588, nan],
    ),
    "drop(36, 0.3, 32)": dict(
        anchors=[[0.8315607659711421, 5.01127387126206], [7.690958881474742, 4.178983708255566],
        [2.763236862064492, 8.73983229907654]],
        truth=[[4.894910083278225, 5.938301532334542], [8.061685043751126, 7.0962585188016245],
        [4.9866523424281555, 11.3931933999031], [-0.7442914444206086, 1.699969174860608],
        [1.807226561374244, 9.781476837664401]],
        pairs=[[0, 3], [1, 3], [2, 3], [0, 4], [1, 4], [2, 4], [0, 5], [1, 5], [2, 5], [0, 6], [1,
        6], [2, 6], [0, 7], [1, 7], [2, 7], [3, 4], [3, 5], [3, 6], [3, 7], [4, 5], [4, 6], [4, 7],
        [5, 6], [5, 7], [6, 7]],
        sigma=0.3,
        d=[4.099591502601494, 2.8377298343984316, 4.0408677755829885, nan, 2.6618209756158344,
        5.535976255299651, nan, 7.775914752818733, 3.6038377205070162, nan, 8.728427027623871,
        7.689759972472525, 5.07811047266179, 7.684533103547916, 1.381647848441921,
        2.6157056833133554, 5.582827924800063, 7.2365835922280555, 4.705213070952406,
        5.293514836224214, nan, 7.676541261314884, nan, 3.5501318654291567, 8.643627527834315],
    ),
}
# fmt: on


@pytest.mark.parametrize("name", list(CASES))
def test_a_dropout_wrong_basin_is_restarted_or_its_robots_ambiguous(name: str) -> None:
    """Before: far robots trusted. Now the truth's minimum is found, or the robots ambiguous.

    hetero: the truth's minimum (chi2 0.002) is far below the solution the default start
    ends in (3.42): the restart reaches it. drop: the solve's configuration and the
    truth's minimum fit within the flip threshold of each other (the data cannot tell
    them apart, and drop(25)'s is even the lower one): the robots they place apart are
    ambiguous.
    """
    c = CASES[name]
    A, X, P = np.array(c["anchors"]), np.array(c["truth"]), np.array(c["pairs"])
    D, s = np.array(c["d"]), np.broadcast_to(np.asarray(c["sigma"], dtype=float), (len(P),))
    ok = np.isfinite(D)
    X_min, c_min = truth_minimum(A, P[ok], D[ok], X, s[ok])
    assert np.all(np.hypot(*(X_min - X).T) <= 10 * s.max())  # the truth's basin
    sig = c["sigma"] if np.ndim(c["sigma"]) == 0 else s
    res = localize(A, P, D, sigma=sig, n_robots=len(X))
    err = np.hypot(*(res.positions - X).T)
    assert not np.any(res.trusted & (err > 10 * s.max()))
    if c_min < float(res.chi2) - recovery.IMPROVE:
        pytest.fail(f"a lower minimum near the truth was left: {c_min} < {float(res.chi2)}")
    apart = np.hypot(*(X_min - res.positions).T) > 10 * s.max()
    if apart.any():  # another configuration within the flip threshold: not trusted
        assert c_min - float(res.chi2) < flip_threshold(1e-3)
        assert not np.any(res.trusted[apart])
    else:
        assert float(res.chi2) == pytest.approx(c_min, abs=1e-6)
