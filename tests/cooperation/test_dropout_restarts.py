"""Dropouts and low redundancy: a wrong basin the group flips cannot see is restarted.

The cases are review 11a's (``rev11a/repro_trusted_near_degenerate.py``, branch
``review11a``): NaN dropouts, each problem solved alone; the default solve ended with
robots tens of metres off trusted, in a configuration that ``localizability`` at the fix
calls near-degenerate. The independent truth is scipy ``least_squares`` started at the true
positions (the minimum of the cost nearest the truth), judged on the measured ranges.
The cases of review 11c have 1 redundant equation (L26): ``sparse`` a subset of the pairs
measured (no NaN), ``drop50`` half the ranges NaN; the default solve trusted robots 1-12 m
off.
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
    # review 11c (L26): 1 redundant equation; 4 random starts missed the other minima
    "sparse(192, 0.05)": dict(
        anchors=[[2.5713958724039134, 5.797313964031325], [9.026946436536097,
        3.8860159432951944], [6.917160467838483, 8.609821660180096]],
        truth=[[2.549856613692498, 8.135522823052339], [5.311146116189049, 1.0015864867337472],
        [8.791048885158062, 8.951240129750444]],
        pairs=[[0, 4], [1, 3], [1, 5], [2, 4], [2, 5], [3, 4], [3, 5]],
        sigma=0.05,
        d=[5.550780402254047, 7.721547665171319, 5.004709895739648, 7.756004387600065,
        1.8535663063381382, 7.5884314572334315, 6.233917428604976],
    ),
    "drop50(5, 15)": dict(
        anchors=[[2.739155404426652, 1.6476770898340976], [1.9843409590049643,
        5.441805459251581], [4.376418850413741, 8.253004871207054], [4.9762998916828405,
        5.39508578243729]],
        truth=[[6.681017669886521, 7.827311993052731], [5.677612349505479, 1.2945772259907518],
        [4.673704812094582, 1.2581585959430024]],
        pairs=[[0, 4], [0, 5], [0, 6], [1, 4], [1, 5], [1, 6], [2, 4], [2, 5], [2, 6], [3, 4],
        [3, 5], [3, 6], [4, 5], [4, 6], [5, 6]],
        sigma=0.05,
        d=[nan, 2.8772627605585366, nan, 5.252672460087053, nan, nan, nan, nan, nan,
        2.9691562165767547, 4.108476338583291, 4.100675676607953, 6.585986812666694, nan,
        1.0156046739591367],
    ),
    "drop50(10, 18)": dict(
        anchors=[[7.931354553751437, 9.597893118419474], [0.8418342073080398, 8.59262999963348],
        [7.80092461981929, 0.4237097717808058], [4.441654199395102, 2.6013364763939837]],
        truth=[[4.073964680997201, 4.054435407478305], [4.156216224774675, 1.0780889376286247],
        [3.170075852251599, 3.3202726244700322]],
        pairs=[[0, 4], [0, 5], [0, 6], [1, 4], [1, 5], [1, 6], [2, 4], [2, 5], [2, 6], [3, 4],
        [3, 5], [3, 6], [4, 5], [4, 6], [5, 6]],
        sigma=0.05,
        d=[6.822515676156997, 9.360661699149482, nan, nan, nan, 5.740811835711599, nan, nan,
        nan, nan, 1.4640435647850836, nan, 3.027629886630772, 1.2042662649515732,
        2.473964949614617],
    ),
    "drop50(26, 10)": dict(
        anchors=[[7.273061038959283, 2.6830821854918376], [1.1186189956360248,
        0.5418117123175092], [0.600135124275275, 9.758896178861992], [0.8606753589499905,
        1.4194634863108635]],
        truth=[[8.250727503558778, 1.0698167536836474], [7.629744453414672, 7.222385260835626],
        [8.29928183250539, 6.1486940577206655]],
        pairs=[[0, 4], [0, 5], [0, 6], [1, 4], [1, 5], [1, 6], [2, 4], [2, 5], [2, 6], [3, 4],
        [3, 5], [3, 6], [4, 5], [4, 6], [5, 6]],
        sigma=0.05,
        d=[nan, 4.635274946022755, nan, 7.137743475756729, nan, nan, nan, 7.451692341845635,
        nan, 7.473736199572784, nan, nan, 6.163401150668464, 5.03504998410072,
        1.3114209930624108],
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
