"""The team engine: reproducibility, numba == numpy, dt vs dt/2, the paper scenario."""

import itertools
import json

import numpy as np
import pytest

from coopdiag.errors import ArgumentError, CoopdiagError, MissingMeasurementError, ScenarioError
from coopdiag.observers import StepSizeError
from coopdiag.simulation import Scenario, SimulationResult, simulate
from coopdiag.simulation.engine import (
    EngineOptions,
    learning_rate,
    observer_design,
    output_matrix,
)

ARRAYS = ("time", "state", "estimate", "reference", "output", "input", "fault",
          "fault_estimate", "residual", "alarm", "fault_alarm", "fix_time", "fix_position",
          "fix_true", "fix_converged", "ranges")


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return Scenario.paper()


def short(s: Scenario, duration: float, fault_at: float | None = None, **kw) -> Scenario:
    ov = {"simulation.duration": duration, **kw}
    if fault_at is not None:
        ov["faults.0.start"] = fault_at
    return s.with_overrides(ov)


def test_same_seed_same_numbers_other_seed_other_numbers(paper):
    s = short(paper, 2.0, 1.0)
    a, b = simulate(s, seed=3), simulate(s, seed=3)
    c = simulate(s, seed=4)
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert not np.array_equal(a.output, c.output)
    assert a.seed == 3 and simulate(s).seed == s.simulation.seed


def test_result_shapes_and_contract(paper):
    s = short(paper, 1.0, 0.5)
    r = simulate(s)
    assert isinstance(r, SimulationResult)
    T, R = 101, 3
    assert r.time.shape == (T,) and r.time[-1] == pytest.approx(1.0)
    for name, shape in (("state", (T, R, 6)), ("estimate", (T, R, 6)), ("output", (T, R, 6)),
                        ("input", (T, R, 3)), ("fault", (T, R, 3)), ("residual", (T, R)),
                        ("alarm", (T, R)), ("threshold", (R,))):
        assert getattr(r, name).shape == shape, name
    K, m = r.fix_time.size, r.pairs.shape[0]
    assert K == 11 and m == 12  # 10 Hz, 3 beacons x 3 robots + 3 robot pairs
    assert r.fix_position.shape == (K, R, 2) and r.ranges.shape == (K, m)
    assert r.state_names[0] == "xQ" and r.input_names == ("tau1", "tau2", "tau3")
    np.testing.assert_array_equal(r.fault[r.time >= 0.5, 0, 0], 5.0)
    json.dumps(r.metrics(), allow_nan=False)


def test_store_every_keeps_every_kth_sample(paper):
    s = short(paper, 1.0, 0.5)
    full = simulate(s)
    half = simulate(s.with_overrides({"simulation.store_every": 2}))
    for name in ("time", "state", "estimate", "output", "fault_estimate", "residual"):
        np.testing.assert_array_equal(getattr(half, name), getattr(full, name)[::2], name)


@pytest.mark.parametrize("extra", [
    {"communication.latency": 0.03, "disturbance.noise_std": 0.5},
    {"control.heading": "path", "control.heading_error": "wrapped", "control.lookahead": 0.5,
     "control.feedback": "estimate", "control.torque_limit": 2.0, "control.rate": 50.0},
])
def test_numba_and_numpy_paths_agree(paper, extra):
    s = short(paper, 1.5, 0.5, **{"control.fault_tolerant": True, **extra})
    a = simulate(s, engine="numba")
    b = simulate(s, engine="numpy")
    for name in ("state", "estimate", "output", "input", "fault_estimate", "residual",
                 "fix_position"):
        x, y = getattr(a, name), getattr(b, name)
        scale = max(1.0, float(np.nanmax(np.abs(y))))
        assert np.nanmax(np.abs(x - y)) <= 1e-9 * scale, name
    np.testing.assert_array_equal(a.alarm, b.alarm)


def test_metrics_at_dt_and_half_dt_agree(paper):
    # sensors, control and ranging keep their rates: halving dt refines the integration only
    s = short(paper, 44.0, 40.0, **{"control.fault_tolerant": True})
    m1 = simulate(s).metrics()
    m2 = simulate(s.with_overrides({"simulation.dt": 0.005})).metrics()
    for key in ("tracking_error_max_m", "position_estimate_max_error_m",
                "identified_fault_size", "localization_rmse_m"):
        assert m2[key] == pytest.approx(m1[key], rel=0.01), key
    # a peak of noise (0.012 against the 0.1 target): 1 % or 1e-3
    assert abs(m2["nominal_fault_estimate_max"] - m1["nominal_fault_estimate_max"]) <= max(
        0.01 * m1["nominal_fault_estimate_max"], 1e-3)
    # threshold-crossing times are discontinuous in the data: the 5 % band is crossed
    # where f_hat is flat, so a 0.013 change of f_hat moves the crossing by 0.1 s
    assert abs(m2["fault_detection_delay_s"] - m1["fault_detection_delay_s"]) <= 0.0101
    assert abs(m2["fault_estimate_settle_5pct_s"] - m1["fault_estimate_settle_5pct_s"]) <= 0.15
    assert m1["false_alarms"] == m2["false_alarms"] == 0


def test_short_paper_run_detects_isolates_and_has_no_false_alarm(paper):
    r = simulate(short(paper, 46.0))
    m = r.metrics()
    assert m["fault_detected"] is True
    assert 0.0 <= m["fault_detection_delay_s"] <= 0.5
    assert m["isolated_actuator"] == 0
    assert m["fault_estimate_settle_5pct_s"] is not None
    assert m["fault_estimate_settle_5pct_s"] <= 4.0
    assert m["identified_fault_size"] == pytest.approx(5.0, rel=0.05)
    assert m["false_alarms"] == 0
    assert m["position_estimate_max_error_m"] <= 0.1
    assert m["nominal_fault_estimate_max"] <= 0.1
    assert not r.alarm[r.time < 40.0].any()
    assert any("phi_dot" in n for n in r.notes)  # the fault spins robot 0 up


def test_fault_tolerant_control_keeps_tracking(paper):
    s = short(paper, 46.0, **{"control.fault_tolerant": True})
    faulty = simulate(short(paper, 46.0)).metrics()
    ftc = simulate(s).metrics()
    assert ftc["tracking_error_max_m"] <= 1.0 < faulty["tracking_error_max_m"]


def test_paper_coefficients_run_without_nan(paper):
    s = short(paper, 44.0, 40.0,
              **{f"robots.{i}.coefficients": "paper" for i in range(3)})
    r = simulate(s)
    assert r.time[-1] == pytest.approx(44.0)
    assert np.all(np.isfinite(r.state)) and np.all(np.isfinite(r.fault_estimate))
    assert np.max(np.abs(r.state[:, 0, 5])) > 100.0  # the spin-up, reported in the notes
    assert any("robot 0: |phi_dot| reached" in n for n in r.notes)


def test_paper_outputs_are_rejected_by_the_observer_design(paper):
    # positions from localization + the paper's [phi, xQ_dot, yQ_dot]: no gyro, no FAFE
    s = short(paper, 1.0, **{"sensors.outputs": "paper", "control.feedback": "estimate"})
    with pytest.raises(MissingMeasurementError, match="phi_dot"):
        simulate(s)


def test_the_papers_one_second_step_is_rejected(paper):
    s = short(paper, 5.0, 3.0, **{"simulation.dt": 1.0, "sensors.rate": 1.0,
                                  "control.rate": 1.0, "ranging.rate": 1.0})
    with pytest.raises(StepSizeError, match="dt = 1 s"):
        simulate(s)


def test_robot_out_of_range_is_flagged_not_crashed(paper):
    # 4.5 m range: robots on the circle often see fewer than the ranges they need
    s = short(paper, 10.0, **{"communication.range": 4.5})
    r = simulate(s)
    assert np.all(np.isfinite(r.state))
    assert not r.fix_converged.all()
    assert np.all(np.isnan(r.fix_position[~r.fix_converged]))
    assert any("no position fix" in n for n in r.notes)


def test_threshold_from_a_nominal_run(paper):
    from coopdiag.diagnosis import threshold_from_nominal

    s = short(paper, 8.0, 7.0, **{"diagnosis.threshold": "nominal"})
    r = simulate(s, seed=2)
    nominal = simulate(s.with_overrides({"faults": [], "diagnosis.threshold": 1.0}), seed=3)
    expected = threshold_from_nominal(nominal.residual, nominal.time, k=6.0, startup=5.0)
    np.testing.assert_allclose(r.threshold, expected)


def test_learning_rate_normalization(paper):
    from coopdiag.models import Omni3

    model = Omni3()
    design, _ = observer_design(model, output_matrix(model, "full"), paper)
    Psi = learning_rate(design, paper)
    phis = 2 * np.pi * np.arange(7) / 7  # another exact grid for the heading mean
    H = np.mean([(design.EB0 + np.cos(p) * design.EBc + np.sin(p) * design.EBs).T @ design.P
                 @ (design.EB0 + np.cos(p) * design.EBc + np.sin(p) * design.EBs)
                 for p in phis], axis=0)
    np.testing.assert_allclose(Psi @ H, paper.observer.psi * np.eye(3), atol=1e-9)
    raw = learning_rate(design, paper.with_overrides({"observer.psi_scaling": "none",
                                                      "observer.psi": [1e-4, 2e-4, 3e-4]}))
    np.testing.assert_allclose(raw, np.diag([1e-4, 2e-4, 3e-4]))


def test_bad_arguments(paper):
    with pytest.raises(ScenarioError):
        simulate({"robots": []})  # type: ignore[arg-type]
    with pytest.raises(CoopdiagError, match="engine"):
        simulate(paper, engine="fortran")  # type: ignore[arg-type]
    with pytest.raises(CoopdiagError, match="seed"):
        simulate(paper, seed=-1)


@pytest.mark.parametrize("seed", [True, 2**64, -1, 1.0, "1"])
def test_the_seed_is_checked_by_the_one_seed_check(paper, seed):
    # a bool is not an integer, and a seed outside 0..2**64-1 is refused (check_seed)
    with pytest.raises(ArgumentError, match=r"^seed: expected an integer in 0\.\.2\^64-1"):
        simulate(paper, seed=seed)


# ---------------------------------------------------------------------- large teams


@pytest.fixture(scope="module")
def team100():
    from coopdiag.simulation import team_scenario

    s = team_scenario(100, duration=2.0, store_every=1)
    return s, simulate(s)


def test_large_team_ranges_sparse_pairs_and_localizes(team100):
    from coopdiag.cooperation import crlb, neighbor_pairs

    s, r = team100
    R, a = 100, len(s.beacons)
    m = r.pairs.shape[0]
    assert m <= 30 * R < R * (R - 1) // 2 + a * R  # candidate pairs grow like R, not R^2
    assert r.ranges.shape == (r.fix_time.size, m)
    assert r.fix_converged.all() and not r.notes
    # every pair in range at a fix is a candidate, and the others were not measured
    cand = {tuple(p) for p in r.pairs.tolist()}
    for k in (0, r.fix_time.size - 1):
        nodes = np.vstack([r.beacons, r.fix_true[k]])
        inr = neighbor_pairs(nodes, s.communication.range)
        inr = inr[inr.max(axis=1) >= a]
        assert {tuple(p) for p in inr.tolist()} <= cand
        measured = {tuple(p) for p in r.pairs[np.isfinite(r.ranges[k])].tolist()}
        assert measured == {tuple(p) for p in inr.tolist()}
    # snapshot errors of the iterative solver at the Cramer-Rao bound of the measured pairs
    err2, bound2 = [], []
    for k in range(r.fix_time.size):
        ok = np.isfinite(r.ranges[k])
        P = r.pairs[ok]
        sig = np.full(P.shape[0], s.ranging.sigma / np.sqrt(2.0))  # two-way averaged
        bound2.append(crlb(r.beacons, r.fix_true[k], P, sig) ** 2)
        err2.append(np.sum((r.fix_position[k] - r.fix_true[k]) ** 2, axis=1))
    ratio = np.sqrt(np.mean(err2) / np.mean(bound2))
    assert 0.85 < ratio < 1.15  # 2100 robot-fixes: sampling spread ~ 2 %


def test_large_team_numba_and_numpy_paths_agree():
    from coopdiag.simulation import team_scenario

    s = team_scenario(40, duration=0.3, store_every=1,
                      overrides={"disturbance.noise_std": 0.3, "communication.latency": 0.02})
    a = simulate(s, engine="numba")
    b = simulate(s, engine="numpy")
    for name in ("state", "estimate", "output", "input", "fault_estimate", "residual",
                 "fix_position"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.nanmax(np.abs(x - y)) <= 1e-9 * max(1.0, float(np.nanmax(np.abs(y)))), name


def test_inputs_in_blocks_give_the_same_run(paper):
    # without sensor and disturbance noise nothing but the ranges is drawn, so one block
    # for the whole run and one block per ranging interval must give the same numbers
    s = short(paper, 1.0, 0.45, **{"sensors.phi_std": 0.0, "sensors.velocity_std": 0.0,
                                   "sensors.phidot_std": 0.0, "simulation.store_every": 3})
    one = simulate(s)
    many = simulate(s, options=EngineOptions(block_values=1))
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(one, name), getattr(many, name), err_msg=name)
    assert many.fault[many.time >= 0.45, 0, 0].min() == 5.0


def test_disturbance_blocks_continue_the_noise(paper):
    from coopdiag.simulation import _inputs as eng
    from coopdiag.simulation import disturbance_signal

    cfg = paper.disturbance.model_copy(update={"noise_std": 0.4, "noise_bandwidth": 2.0})
    t = np.arange(41) * 0.005
    whole = disturbance_signal(cfg, 3, 2, t, np.random.default_rng(5))
    np.testing.assert_array_equal(
        eng.disturbance_block(cfg, 3, 2, t, np.random.default_rng(5), {}), whole)
    # blocks share their boundary sample and draw the rest in order: the same series
    rng, carry = np.random.default_rng(5), {}
    parts = [eng.disturbance_block(cfg, 3, 2, t[i:j], rng, carry)
             for i, j in ((0, 11), (10, 30), (29, 41))]
    np.testing.assert_allclose(np.concatenate([parts[0], parts[1][1:], parts[2][1:]]), whole,
                               rtol=1e-12, atol=1e-12)


def test_ranges_of_robot_zero_only_beyond_the_store_budget():
    from coopdiag.simulation import team_scenario

    s = team_scenario(9, duration=0.5)
    full = simulate(s)
    small = simulate(s, options=EngineOptions(ranges_store_max=10))
    a = len(s.beacons)
    keep = (full.pairs == a).any(axis=1)
    np.testing.assert_array_equal(small.pairs, full.pairs[keep])
    np.testing.assert_array_equal(small.ranges, full.ranges[:, keep])
    np.testing.assert_array_equal(small.state, full.state)
    assert any("robot 0's" in n for n in small.notes)


def test_robot_outside_its_neighbourhood_widens_it(monkeypatch):
    # disks of radius 0 around the circle centres: every robot (4 m from its centre) is
    # outside its disk at the first fix, misses partners there, and ranges with every
    # partner in range from the next fix on
    from coopdiag.cooperation import neighbor_pairs
    from coopdiag.simulation import _ranging, team_scenario

    orig = _ranging.reach_disks
    monkeypatch.setattr(_ranging, "reach_disks",
                        lambda s, x: (orig(s, x)[0], np.zeros(len(x))))
    s = team_scenario(9, duration=1.0)
    r = simulate(s)
    assert sum("neighbourhood was widened" in n for n in r.notes) == 9
    a = len(s.beacons)
    for k in range(r.fix_time.size):
        nodes = np.vstack([r.beacons, r.fix_true[k]])
        inr = neighbor_pairs(nodes, s.communication.range)
        inr = {tuple(p) for p in inr[inr.max(axis=1) >= a].tolist()}
        measured = {tuple(p) for p in r.pairs[np.isfinite(r.ranges[k])].tolist()}
        assert measured < inr if k == 0 else measured == inr, k
    assert r.fix_converged[1:].all()


@pytest.mark.parametrize(("engine", "parallel"),
                         [("numba", False), ("numpy", False), ("numba", True)])
def test_a_diverging_run_is_cut_short_with_every_robot_stored(paper, engine, parallel):
    # A huge fault drives robot 0 to inf at t = 1 s: the run stops there, keeps a finite
    # last sample for every robot (not only those before robot 0 in the loop) and says so.
    scn = paper.with_overrides(
        {
            "faults": [{"robot": 0, "actuator": 0, "magnitude": 1e150, "start": 1.0}],
            "simulation.duration": 3.0,
            "diagnosis.threshold": 1.0,
        }
    )
    with np.errstate(all="ignore"):
        res = simulate(scn, engine=engine,
                       options=EngineOptions(parallel=parallel, parallel_above=1))
    assert res.time[-1] == pytest.approx(1.0)
    assert np.isfinite(res.state).all()
    assert np.isfinite(res.residual).all()
    assert any(n.startswith("diverged at t = 1.01 s (robot 0)") for n in res.notes), res.notes


def test_a_residual_overflow_is_a_divergence_not_a_bad_input(paper):
    # 1e300 N m: the states stay finite one more step, the residual norm overflows first.
    scn = paper.with_overrides({"faults": [{"robot": 0, "magnitude": 1e300, "start": 1.0}],
                                "simulation.duration": 2.0, "diagnosis.threshold": 1.0})
    with np.errstate(all="ignore"):
        res = simulate(scn)
    assert np.isfinite(res.residual).all() and res.time[-1] < 1.0 + 1e-9
    assert any(n.startswith("diverged at t = 1") and "(robot 0)" in n for n in res.notes)


def test_input_blocks_tile_the_run_without_overlap(paper, monkeypatch):
    # Each block of inputs starts where the previous one ended (on an event), so the
    # disturbance noise carried across a boundary continues from the right sample.
    from coopdiag.simulation import _inputs

    spans: list[tuple[int, int]] = []
    make = _inputs.make_block

    def recording(scn, S, kb, ke, rng, carry):
        spans.append((kb, ke))
        return make(scn, S, kb, ke, rng, carry)

    monkeypatch.setattr(_inputs, "make_block", recording)
    s = short(paper, 1.0, None, **{"disturbance.noise_std": 0.5, "communication.latency": 0.03})
    simulate(s, options=EngineOptions(block_values=100))  # blocks of ~5 steps, not on events
    assert len(spans) > 3
    assert spans[0][0] == 0 and spans[-1][1] == s.n_steps + 1
    assert all(a[1] == b[0] for a, b in itertools.pairwise(spans))


def test_fixes_are_accepted_per_robot_and_rejections_counted(paper, monkeypatch):
    # robot 2 loses its ranges to beacon 0 and to robots 0, 1 at every fix: 2 partners left,
    # its mirror image fits (ambiguous) and its fixes are rejected; robots 0 and 1 keep
    # theirs (per-robot acceptance), and metrics.json counts the rejections by reason
    from coopdiag.simulation import _ranging

    real = _ranging.measure_ranges

    def lossy(nodes, pairs, cfg, rng, n_anchors=None, directions=None):
        d = real(nodes, pairs, cfg, rng, n_anchors=n_anchors, directions=directions)
        lost = (pairs[:, 1] == 5) & np.isin(pairs[:, 0], [0, 3, 4])
        return np.where(lost, np.nan, d)

    monkeypatch.setattr(_ranging, "measure_ranges", lossy)
    r = simulate(short(paper, 0.2, 0.1))
    assert r.fix_status is not None
    np.testing.assert_array_equal(r.fix_converged, r.fix_status == 0)
    assert not r.fix_converged[:, 2].any()
    assert r.fix_converged[:, :2].all()
    m = r.metrics()
    assert m["fixes_rejected"] == m["per_robot"]["fixes_rejected"][2] == r.fix_time.size
    assert m["fixes_rejected_ambiguous"] == r.fix_time.size
    assert m["per_robot"]["fixes_rejected_ambiguous"] == [0, 0, r.fix_time.size]


def test_the_lost_fix_note_counts_the_rejections_by_reason():
    from coopdiag.cooperation.integrity import INCONSISTENT, OK, UNLOCALIZABLE
    from coopdiag.simulation._assemble import lost_fix_note as _lost_fix_note

    status = [np.array([OK, OK]), np.array([INCONSISTENT, OK]), np.array([INCONSISTENT, OK]),
              np.array([UNLOCALIZABLE, OK]), np.array([OK, OK])]
    ok = [s == OK for s in status]
    ok[4] = np.array([False, True])  # status ok but not trusted / non-finite
    note = _lost_fix_note(0, status, ok, 5)
    assert note.startswith("robot 0: no position fix at 4 of 5 ranging instants: ")
    assert "2 rejected as inconsistent (range residuals fail the chi-square test at " \
           "false-alarm 0.001)" in note
    assert "1 unlocalizable" in note and "1 untrusted or non-finite" in note


def test_parallel_kernel_gives_the_serial_run_bit_for_bit():
    # robots are independent between two localization events: prange over robots must
    # not change a single bit (no sum across robots, each robot's sequence unchanged)
    from coopdiag.simulation import team_scenario

    s = team_scenario(20, duration=0.5, store_every=1,
                      overrides={"disturbance.noise_std": 0.3, "communication.latency": 0.03})
    serial = simulate(s, options=EngineOptions(parallel=False))
    par = simulate(s, options=EngineOptions(parallel=True, parallel_above=1))
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(serial, name), getattr(par, name), err_msg=name)


@pytest.mark.parametrize(("field", "value"), [
    ("block_values", 0), ("ranges_store_max", 1.5), ("pair_margin", -1.0),
    ("iterative_tol", 0.0), ("iterative_cg_rtol", float("nan")), ("parallel", 1),
    ("iterative_above", -1), ("parallel_above", True),
])
def test_engine_options_refuse_bad_values_by_name(field, value):
    with pytest.raises(CoopdiagError, match=f"EngineOptions.{field}"):
        EngineOptions(**{field: value})


def test_simulate_refuses_options_of_another_type(paper):
    with pytest.raises(CoopdiagError, match="options"):
        simulate(short(paper, 0.1), options={"parallel": False})  # type: ignore[arg-type]


def test_two_way_dropout_fixes_are_tested_at_the_noise_they_have() -> None:
    # a two-way range that lost one direction has sigma, not sigma / sqrt(2): tested at
    # sigma / sqrt(2) about 3 % of clean instants came out inconsistent (review 10c F12)
    scn = Scenario.paper().with_overrides({
        "ranging.dropout": 0.5, "ranging.two_way": True, "ranging.two_way_anchors": True,
        "simulation.duration": 40.0})
    st = np.asarray(simulate(scn, seed=3).fix_status)
    clean = ~((st == 3) | (st == 4)).any(axis=1)
    bad = int((st[clean] == 2).any(axis=1).sum())
    assert clean.sum() > 100
    assert bad <= 2
