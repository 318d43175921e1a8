"""The log diagnosis pipeline on a synthetic team (truth + noise as the fusion result)."""

from __future__ import annotations

from dataclasses import replace
from types import ModuleType
from typing import Any

import numpy as np
import pytest

from coopdiag.errors import DimensionError
from coopdiag.fusion.records import CommandRecords, RobotStreams, TeamLog
from coopdiag.logs.pipeline import diagnose_log
from coopdiag.logs.team import TeamConfig


def test_faulty_robot_detected_isolated_identified(faulty: tuple[Any, ...],
                                                   synth: ModuleType) -> None:
    _, _, _, d = faulty
    alpha, beta, gamma = d.findings
    assert not alpha.detected and alpha.diagnosed  # nominal robot: no alarm
    assert beta.detected and beta.first_alarm is not None
    delay = beta.first_alarm - (synth.T0 + 13.0)
    assert 0.0 <= delay < 1.0
    assert beta.actuator == 0  # vx
    assert beta.size == pytest.approx(-0.12, abs=0.015)
    # no alarm before the onset (the thresholds come from [t0+2, t0+10] s)
    assert not np.any(d.alarm[d.time < synth.T0 + 13.0])
    # gamma has no command topic: localized, not diagnosed, and says so
    assert not gamma.diagnosed and "no command" in gamma.status
    assert np.all(np.isnan(d.residual[:, 2])) and not np.any(d.alarm[:, 2])
    assert np.isinf(d.threshold[2])
    assert np.all(np.isfinite(d.position[d.fusion.localized[:, 2], 2]))


def test_time_not_shifted_and_names(faulty: tuple[Any, ...]) -> None:
    _, team, fusion, d = faulty
    np.testing.assert_array_equal(d.time, fusion.time)
    assert d.robots == tuple(r.name for r in team.robots)
    assert d.actuator_names == (("v", "omega"), ("vx", "vy", "omega"), ("vx", "vy", "omega"))
    assert d.fault_estimate.shape == (d.time.size, 3, 3)
    assert np.all(np.isnan(d.fault_estimate[:, 0, 2]))  # the unicycle has 2 inputs


def test_metrics_position_errors_against_truth(faulty: tuple[Any, ...]) -> None:
    log, _, fusion, d = faulty
    m = d.metrics()
    i = 1
    tr = log.streams[i].truth
    x = np.interp(fusion.time, tr.t, tr.pose[:, 0])
    y = np.interp(fusion.time, tr.t, tr.pose[:, 1])
    ok = fusion.localized[:, i]
    e = np.hypot(fusion.pose[ok, i, 0] - x[ok], fusion.pose[ok, i, 1] - y[ok])
    assert m["per_robot"]["position_estimate_rmse_m"][i] == pytest.approx(
        np.sqrt(np.mean(e**2)), rel=1e-9)
    assert m["position_estimate_max_error_m"] == pytest.approx(
        max(m["per_robot"]["position_estimate_max_error_m"]))
    assert m["diagnosed_robots"] == 2 and m["alarmed_robots"] == 1
    assert m["per_robot"]["diagnosed"] == [True, True, False]
    assert m["fusion_nis_mean"] == pytest.approx(1.02)


def test_nominal_log_no_alarm_and_fixed_threshold(synth: ModuleType) -> None:
    log, team, fusion = synth.synthetic_log(duration=16.0, fault_at=None, seed=1)
    calls: list[int] = []

    def fuse(lg: TeamLog, tm: TeamConfig) -> Any:
        calls.append(1)
        return fusion

    d = diagnose_log(log, team, fuse=fuse)
    assert calls == [1]
    assert not np.any(d.alarm)
    fixed = team.model_copy(update={"diagnosis": team.diagnosis.model_copy(
        update={"threshold": 0.5})})
    d2 = diagnose_log(log, fixed, fusion)
    np.testing.assert_array_equal(d2.threshold, [0.5, 0.5, np.inf])
    # a nominal stretch cut short by the end of the log is used, with a warning
    short = synth.team_config(nominal_duration=30.0)
    d3 = diagnose_log(log, short, fusion)
    assert np.all(np.isfinite(d3.threshold[:2]))
    assert any("less than nominal_duration" in w for w in d3.warnings)


def test_command_gap_restarts_and_warns(synth: ModuleType) -> None:
    log, team, fusion = synth.synthetic_log(duration=16.0, fault_at=None, seed=2)
    c = log.streams[0].commands
    keep = (c.t < synth.T0 + 11.0) | (c.t > synth.T0 + 12.0)
    s0 = replace(log.streams[0], commands=CommandRecords(c.t[keep], c.values[keep], "twist"))
    log2 = replace(log, streams=(s0, *log.streams[1:]))
    d = diagnose_log(log2, team, fusion)
    assert any("gap" in w and "alpha" in w for w in d.warnings)
    t = d.time - synth.T0
    gap = (t > 11.6) & (t < 12.0)
    assert not np.any(d.active[gap, 0]) and np.all(np.isnan(d.residual[gap, 0]))
    # re-armed startup (2 s) after the gap
    assert not np.any(d.active[(t > 12.0) & (t < 13.9), 0])
    assert np.all(d.active[(t > 14.2) & (t < 15.9), 0])


@pytest.mark.parametrize("problem", ["effort", "names", "nominal_too_long", "width"])
def test_bad_input_named(synth: ModuleType, problem: str) -> None:
    log, team, fusion = synth.synthetic_log(duration=12.0, fault_at=None)
    if problem == "effort":
        c = log.streams[0].commands
        s0 = RobotStreams(commands=CommandRecords(c.t, c.values[:, :2], "effort"))
        log = replace(log, streams=(s0, *log.streams[1:]))
        match = "kinematic model"
    elif problem == "width":
        c = log.streams[1].commands
        s1 = RobotStreams(commands=CommandRecords(c.t, c.values[:, :2], "twist"))
        log = replace(log, streams=(log.streams[0], s1, log.streams[2]))
        match = "3 columns"
    elif problem == "names":
        fusion = replace(fusion, robots=("alpha", "b", "gamma"))
        match = "team file lists"
    else:
        team = synth.team_config(nominal_duration=30.0, startup=15.0)
        match = "fault-free stretch"
    with pytest.raises(DimensionError, match=match):
        diagnose_log(log, team, fusion)


def test_torque_robot_from_efforts_and_odometry(synth: ModuleType) -> None:
    """A differential drive logging wheel efforts; its velocity comes from the odometry
    twist rotated to the world frame (the estimator's velocity is withheld)."""
    log, team, fusion = synth.torque_log("unicycle", fault=(1, 9.0, 0.005))
    fusion = replace(fusion, velocity=np.full_like(fusion.velocity, np.nan))
    d = diagnose_log(log, team, fusion)
    f = d.findings[0]
    assert f.detected and f.actuator == 1
    assert 0.0 <= f.first_alarm - (synth.T0 + 9.0) < 0.5
    assert f.size == pytest.approx(0.005, rel=0.1)
    assert not np.any(d.alarm[d.time < synth.T0 + 9.0])
    assert d.actuator_units[0] == ("N m", "N m")
    # without odometry either, the torque model has no velocity: a named error
    from coopdiag.errors import MissingMeasurementError

    bare = replace(log, streams=(replace(log.streams[0], odometry=None),))
    with pytest.raises(MissingMeasurementError, match="odometry"):
        diagnose_log(bare, team, fusion)


def test_robot_without_nominal_samples_not_diagnosed(synth: ModuleType) -> None:
    """alpha's commands start too late for its fault-free stretch: alpha is reported, the
    others are still diagnosed."""
    log, _, fusion = synth.synthetic_log(duration=14.0, fault_at=None, seed=3)
    c = log.streams[0].commands
    late = c.t > synth.T0 + 11.0
    s0 = replace(log.streams[0], commands=CommandRecords(c.t[late], c.values[late], "twist"))
    d = diagnose_log(replace(log, streams=(s0, *log.streams[1:])),
                     synth.team_config(startup=4.0), fusion)
    assert not d.findings[0].diagnosed and "fault-free stretch" in d.findings[0].status
    assert any("alpha" in w and "fault-free stretch" in w for w in d.warnings)
    assert d.findings[1].diagnosed and np.isfinite(d.threshold[1])
    assert np.all(np.isnan(d.fault_estimate[:, 0])) and not np.any(d.active[:, 0])


def test_non_uniform_fusion_grid_resampled(synth: ModuleType) -> None:
    """An estimator grid with jittered steps is resampled onto a uniform one (with a
    warning); the heading is interpolated through the +-pi wrap."""
    log, team, fusion = synth.synthetic_log(duration=14.0, fault_at=None, seed=4)
    rng = np.random.default_rng(0)
    keep = np.sort(np.concatenate([[0], rng.choice(np.arange(1, fusion.time.size - 1),
                                                   fusion.time.size // 2, replace=False),
                                   [fusion.time.size - 1]]))
    sub = replace(fusion, time=fusion.time[keep], pose=fusion.pose[keep],
                  pose_causal=fusion.pose_causal[keep], pose_std=fusion.pose_std[keep],
                  velocity=fusion.velocity[keep], localized=fusion.localized[keep])
    d = diagnose_log(log, team, sub)
    assert any("not uniform" in w for w in d.warnings)
    steps = np.diff(d.time)
    np.testing.assert_allclose(steps, steps[0], rtol=1e-6)
    assert d.time[0] == fusion.time[0]
    # the resampled pose stays close to the true one (linear interpolation of a smooth path)
    err = d.position_errors()
    assert err is not None and np.nanmax(err[0]) < 0.05
    assert d.truth is not None
    dyaw = np.angle(np.exp(1j * (d.heading - d.truth[:, :, 2])))
    assert np.nanmax(np.abs(dyaw)) < 0.05
    assert np.nanmax(np.abs(d.heading)) <= np.pi
    assert not np.any(d.alarm)


def test_per_actuator_findings_two_faults_and_levels(synth: ModuleType) -> None:
    """Per-actuator isolation: a persistent vx deficit from 13 s and an omega fault over
    [17, 20) s on beta are two findings with their own actuators, onsets and sizes; the
    /diagnostics level is ERROR exactly on the alarmed actuators."""
    from coopdiag.io.diagnostics_mcap import LEVELS, diagnostics_levels

    log, team, fusion = synth.synthetic_log(duration=24.0, fault_at=13.0,
                                            extra=((2, 17.0, 20.0, 0.25),))
    d = diagnose_log(log, team, fusion)
    beta = d.findings[1]
    assert [f.actuator for f in beta.faults] == [0, 2]
    vx, om = beta.faults
    assert 0.0 <= vx.start - (synth.T0 + 13.0) < 0.5 and vx.size == pytest.approx(-0.12, abs=0.015)
    assert 0.0 <= om.start - (synth.T0 + 17.0) < 0.5
    assert 0.0 <= om.end - (synth.T0 + 20.0) < 1.5 and om.size == pytest.approx(0.25, abs=0.06)
    assert beta.actuator == 0 and not d.findings[0].faults  # alpha: nominal, no finding
    assert d.fault_alarm is not None and d.fault_threshold is not None
    lv = diagnostics_levels(d)
    np.testing.assert_array_equal(lv[:, 1] == LEVELS["ERROR"], d.fault_alarm[:, 1])
    m = d.metrics()
    assert [(e["robot"], e["actuator_name"]) for e in m["findings"]] == [("beta", "vx"),
                                                                        ("beta", "omega")]
    assert m["per_robot"]["findings"] == [0, 2, None]
    # the argmax rule (kept as an option) names one actuator for the whole log
    d2 = diagnose_log(log, synth.team_config(isolation="mean_abs"), fusion)
    assert d2.findings[1].actuator == 0 and d2.findings[1].faults == ()


def test_fault_threshold_list_must_fit_the_model(synth: ModuleType) -> None:
    log, _, fusion = synth.synthetic_log(duration=12.0, fault_at=None)
    team = synth.team_config(fault_threshold=[0.1, 0.1, 0.1])  # alpha has 2 inputs
    with pytest.raises(DimensionError, match=r"alpha.*2 actuators.*3 values"):
        diagnose_log(log, team, fusion)


def test_a_velocity_deficit_of_0_2_is_found_on_vx_with_its_size(synth: ModuleType) -> None:
    """The reviewer's case (docs/logs.md, step 5): a -0.2 m/s ``vx`` deficit on a robot
    moving at these speeds, default ``"nominal"`` thresholds: found by the per-actuator
    alarm on ``vx`` with its size, no finding on the healthy robot."""
    log, team, fusion = synth.synthetic_log(duration=24.0, fault_at=16.0, deficit=-0.2, seed=3)
    d = diagnose_log(log, team, fusion)
    alpha, beta, _ = d.findings
    assert alpha.diagnosed and not alpha.faults and not alpha.detected
    assert beta.faults, "the deficit was missed"
    first = beta.faults[0]
    assert first.actuator == 0 and 0.0 <= first.start - (synth.T0 + 16.0) < 1.5
    assert {f.actuator for f in beta.faults} == {0}
    assert first.size == pytest.approx(-0.2, abs=0.03)
