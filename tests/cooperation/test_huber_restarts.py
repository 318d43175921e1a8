"""Huber fixes: restarts from the fits without the excluded ranges (docs/paper-notes.md L28).

The four cases of review 11a finding 4 (``rev11a/repro_huber_far_trusted.py`` on branch
``review11a``): random anchors, all pairs, 1-2 NLOS anchor ranges biased by metres. Before
L28 ``localize(..., loss="huber", sigma=...)`` returned robots metres off and trusted in
each. The truth is judged independently: scipy ``least_squares`` on the ranges without the
outliers, started at the true positions, and the truncated cost
``sum min(r^2 / sigma^2, z^2)`` over every range (``recovery._cost``'s).
"""

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.special import chdtri

from coopdiag.cooperation import inlier_restarts
from coopdiag.cooperation._loc_options import SolveOptions
from coopdiag.cooperation.integrity import flip_threshold
from coopdiag.cooperation.localization import LocalizationProblem, localize
from coopdiag.errors import CoopdiagError

Z2 = float(chdtri(1.0, 1e-3))  # the inlier threshold z^2 at false_alarm 1e-3

CASES = {
    "(23, 0.1, 2)": dict(
        sigma=0.1, outliers=[0],
        anchors=[[1.3939165024759348, 7.7237065469183666], [3.6334819977720056,
                 2.4063692372935277], [3.5475200502037074, 5.1292116243700985]],
        truth=[[7.759438938643177, 4.781113029939565], [1.5809971056819228, 10.537518259107829],
               [1.2975079975727835, 1.4631491747388936]],
        d=[12.006031202403799, 4.755500919266409, 4.115680111265599, 2.8600736047988686,
           8.25982387207613, 5.60915602417271, 6.076032648868946, 2.4941865015030085,
           4.312427037444628, 8.364869509133081, 7.197988097020062, 8.971450625895233]),
    "(34, 0.3, 11)": dict(
        sigma=0.3, outliers=[3],
        anchors=[[3.670151356830643, 4.550244514294185], [6.59585685036266, 8.222072626166515],
                 [6.305265602014554, 2.9532074222353124]],
        truth=[[3.8442228098589393, 5.286321778194863], [-0.8883935690968097,
               7.224281402230309], [10.159067349510384, 6.174434691796202], [8.758364459351588,
               1.7018125407371252], [6.239365204440068, 6.290603337937128]],
        d=[1.0253117883176328, 3.744654036208844, 2.9276101395731065, 16.23042771967422,
           7.666535081197023, 8.556696118049091, 6.9377006479781915, 3.630553040127632,
           5.075536991274788, 5.949558779070329, 6.629509311581435, 2.414043242539673,
           3.087507197632126, 2.3396473475538873, 2.987444051300889, 5.2929726155073995,
           6.877095294217306, 6.074953334976315, 2.4965139682261737, 11.42267248986058,
           11.078368138018677, 6.935103048003091, 4.743909140474127, 4.507818157126578,
           5.363600013880967]),
    "(39, 0.1, 25)": dict(
        sigma=0.1, outliers=[5],
        anchors=[[8.251312050222637, 2.4720808789745394], [8.382706234506177,
                 7.492260746782792], [3.6191446679584804, 0.3871022506389987],
                 [6.418249095740123, 2.1524383272261662]],
        truth=[[4.7944267675169385, 3.5189219848216293], [2.69279020118734, 9.12320410699595],
               [4.891629805965719, 1.4546427178299766]],
        d=[3.5917565032651573, 5.290987415722624, 3.381436837880708, 2.0641735181989365,
           8.60801939757946, 11.576461837204539, 8.806594409096153, 7.81348489206664,
           3.486274871812844, 7.068946262912853, 1.7434875320304586, 1.7671288547716804,
           5.929117122678759, 1.9444035927424548, 7.7904528798228165]),
    "(73, 0.3, 31)": dict(
        sigma=0.3, outliers=[15, 22],
        anchors=[[5.606004395603246, 3.1250884497099762], [9.452632942908949,
                 2.4396496872534223], [5.533825319620278, 6.644687484605899],
                 [8.629087289483515, 2.4772195529677132], [0.7907461042387054,
                 7.244203649526309]],
        truth=[[9.263270538451973, 11.512914106446825], [9.657069015385742, 4.850171101791483],
               [2.8663623211438303, 6.439642029994253], [1.6019659396199901,
               -0.8923496581578692], [6.951805760844506, 3.3013919499034134]],
        d=[9.153583258856706, 9.12406678634942, 5.839815852940451, 8.70260388937765,
           9.28483528448454, 4.249827945679541, 2.7211113002768252, 5.135675418293258,
           2.310787805151945, 9.367093885293892, 4.459887780299285, 7.670749690069005,
           2.5772454127335407, 7.28769438615764, 1.9582529654425787, 17.827819762872167,
           8.862141061765747, 8.122427842996585, 8.369673297311758, 7.947958575384069,
           1.147824600578723, 2.2217013169269215, 11.010404636229605, 1.5176109687630865,
           7.164277295816077, 6.794942477110781, 8.133026041169499, 14.422775376994334,
           8.639769594116876, 7.229809182500338, 10.367831053091718, 2.8207045380472064,
           7.377845493362452, 4.80251038434469, 6.606139399510594]),
}
# loc_families.py huber 150 40 (review 11a): robots ambiguous before L28; the restart moves
# the team within noise to a lower cost, where the checks alone would trust them
KEPT = {
    "(22, 0.1, 8)": dict(
        sigma=0.1, outliers=[9, 12],
        anchors=[[5.212275510579727, 5.783385837572952], [6.973117570459361, 9.478359504866717],
                 [3.7951927135439156, 4.320192411940923]],
        truth=[[-1.399427012425698, 3.8016229923638303], [2.35416213103089, 2.0610773559061055],
               [1.018623878209489, 1.3602876132406596], [6.32008178666525, 9.926812265504731],
               [8.958684979265465, -0.6222227789413239]],
        d=[7.051134942466166, 10.028601603740858, 5.141669228858841, 4.8682220743368685,
           8.538383711985436, 2.5506160169819663, 6.222282113176858, 10.14714634316381,
           4.113649844685374, 8.685764906605744, 0.9243064724819983, 6.047097961169632,
           8.270460737346408, 10.317584313792501, 7.057272435163282, 3.977088884236964,
           3.4419335058432594, 9.877879386862459, 11.257846140445054, 1.4154403174534056,
           8.710528398033869, 6.987801031617827, 9.929025250415288, 8.057047131918829,
           10.881817200133517]),
}
# cases where the inliers' fit from the truth is a minimum the Huber solve reaches
REACHED = ["(23, 0.1, 2)", "(34, 0.3, 11)", "(73, 0.3, 31)"]


def case(name):
    c = CASES[name] if name in CASES else KEPT[name]
    A, T, d = np.array(c["anchors"]), np.array(c["truth"]), np.array(c["d"])
    a, k = len(A), len(T)
    P = np.array([(j, a + r) for r in range(k) for j in range(a)]
                 + [(a + r, a + s) for r in range(k) for s in range(r + 1, k)])
    out = np.zeros(len(P), dtype=bool)
    out[c["outliers"]] = True
    return A, P, T, d, out, float(c["sigma"])


def ranges(A, X, P):
    nodes = np.vstack([A, X])
    return np.hypot(*(nodes[P[:, 0]] - nodes[P[:, 1]]).T)


def truncated(A, X, P, d, s):
    return float(np.sum(np.minimum(((ranges(A, X, P) - d) / s) ** 2, Z2)))


def truth_side(A, P, T, d, out, s, loss="linear"):
    """scipy's fit started at the truth: the inliers (linear), or every range (Huber)."""
    keep = ~out if loss == "linear" else np.ones_like(out)
    k = len(T)
    sol = least_squares(lambda z: (ranges(A, z.reshape(k, 2), P[keep]) - d[keep]) / s,
                        T.ravel(), loss=loss, f_scale=1.345, xtol=1e-12, ftol=1e-12,
                        gtol=1e-12)
    return sol.x.reshape(k, 2)


@pytest.mark.parametrize("name", list(CASES))
def test_no_trusted_robot_far_off(name):
    A, P, T, d, out, s = case(name)
    res = localize(A, P, d, sigma=s, n_robots=len(T), loss="huber")
    err = np.hypot(*(res.positions - T).T)
    ml = truth_side(A, P, T, d, out, s)
    # the premise: near the truth a fit exists that is cheaper on the truncated cost
    assert np.hypot(*(ml - T).T).max() < 10 * s
    assert truncated(A, ml, P, d, s) < truncated(A, res.positions, P, d, s) + flip_threshold(1e-3)
    assert not (res.trusted & (err > 10 * s)).any()


@pytest.mark.parametrize("name", REACHED)
def test_the_fix_near_the_truth_is_reached(name):
    """Within 10 sigma everywhere, at a truncated cost within the flip threshold of the
    inliers' fit from the truth (before L28: 39.9 / 77.8 / 129.3 against 14.3 / 24.3 / 42.3)."""
    A, P, T, d, out, s = case(name)
    res = localize(A, P, d, sigma=s, n_robots=len(T), loss="huber")
    assert np.hypot(*(res.positions - T).T).max() < 10 * s
    ml = truth_side(A, P, T, d, out, s)
    assert truncated(A, res.positions, P, d, s) < truncated(A, ml, P, d, s) + flip_threshold(1e-3)
    assert res.recovered


def test_where_the_huber_minimum_itself_is_far_the_robots_are_not_trusted():
    """(39, 0.1, 25): the Huber minimum nearest the truth (scipy from the truth, every
    range) leaves robot 1 more than 10 sigma off at a higher truncated cost than the
    solve's: the robust loss cannot give the inliers' fix. Robots 0 and 1 are untrusted."""
    A, P, T, d, out, s = case("(39, 0.1, 25)")
    hub = truth_side(A, P, T, d, out, s, loss="huber")
    assert np.hypot(*(hub[1] - T[1])) > 10 * s
    res = localize(A, P, d, sigma=s, n_robots=len(T), loss="huber")
    assert truncated(A, res.positions, P, d, s) < truncated(A, hub, P, d, s)
    err = np.hypot(*(res.positions - T).T)
    assert not res.trusted[err > 10 * s].any()


def test_a_restart_that_leaves_robots_in_place_keeps_them_ambiguous():
    """(22, 0.1, 8): the restart lowers the truncated cost by less than the flip threshold
    and leaves robots 0, 2-4 within noise of where they were (15-140 sigma off), ambiguous
    there; the inliers' fit from the truth is within the threshold of it. Without the
    rule (``inlier_restarts._keep_doubts``) the new solution's checks trusted all four."""
    A, P, T, d, out, s = case("(22, 0.1, 8)")
    res = localize(A, P, d, sigma=s, n_robots=len(T), loss="huber")
    err = np.hypot(*(res.positions - T).T)
    ml = truth_side(A, P, T, d, out, s)
    assert np.hypot(*(ml - T).T).max() < 10 * s
    assert abs(truncated(A, ml, P, d, s) - truncated(A, res.positions, P, d, s)) < flip_threshold(
        1e-3)
    assert res.recovered and (err > 10 * s).sum() == 4
    assert not (res.trusted & (err > 10 * s)).any()


def test_the_restart_does_not_depend_on_the_batch():
    A, P, T, d, _, s = case("(34, 0.3, 11)")
    clean = ranges(A, T, P)
    D = np.stack([clean, d, clean + 0.01])
    batch = localize(A, P, D, sigma=s, n_robots=len(T), loss="huber")
    alone = localize(A, P, d, sigma=s, n_robots=len(T), loss="huber")
    np.testing.assert_array_equal(batch.positions[1], alone.positions)
    np.testing.assert_array_equal(batch.status[1], alone.status)


def test_linear_loss_and_no_sigma_are_untouched():
    A, P, T, d, _, s = case("(23, 0.1, 2)")
    prob = LocalizationProblem(A, P, n_robots=len(T))
    D = d[None].copy()
    for opts, sig in ((SolveOptions(loss="linear"), np.full(len(P), s)),
                      (SolveOptions(loss="huber"), None)):
        o = prob._solve_flat(D, prob.initial_guess(D), sig, opts)
        before = o["solved"].copy()
        assert not inlier_restarts.restart_inliers(prob, D, o, sig, opts).any()
        np.testing.assert_array_equal(o["solved"], before)


def test_linear_pass_is_a_flag():
    with pytest.raises(CoopdiagError):
        SolveOptions(linear_pass="no")  # type: ignore[arg-type]
