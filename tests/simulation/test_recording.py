"""Recorded sensor streams of a run, against an analytic circular motion (exact truth)."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest

from coopdiag.io.logs import read_log
from coopdiag.io.logs.bag_writer import recording_team, write_recording
from coopdiag.simulation.recording import record
from coopdiag.simulation.result import SimulationResult
from coopdiag.simulation.scenario import Scenario

R_CIRCLE, OMEGA = 2.0, 0.5


def _result(**over: object) -> SimulationResult:
    sc = Scenario.paper().with_overrides({"simulation.duration": 5.0, "faults": [], **over})
    t = np.arange(501) * 0.01
    R = sc.n_robots
    ph = OMEGA * t[:, None] + np.arange(R)[None, :]
    state = np.stack([5 + R_CIRCLE * np.cos(ph), 4 + R_CIRCLE * np.sin(ph), ph,
                      -R_CIRCLE * OMEGA * np.sin(ph), R_CIRCLE * OMEGA * np.cos(ph),
                      np.full_like(ph, OMEGA)], axis=-1)
    u = np.stack([np.sin(t), np.cos(t), t], axis=-1)[:, None, :] * (1 + np.arange(R))[None, :, None]
    z = np.zeros_like(state)
    beacons = np.array([b.position for b in sc.beacons], dtype=float)
    return SimulationResult(
        time=t, state=state, estimate=z, reference=z, output=z, input=u, fault=np.zeros_like(u),
        fault_estimate=np.zeros_like(u), residual=np.zeros((t.size, R)),
        threshold=np.ones(R), alarm=np.zeros((t.size, R), bool), fix_time=np.zeros(0),
        fix_position=np.zeros((0, R, 2)), fix_true=np.zeros((0, R, 2)),
        fix_converged=np.zeros((0, R), bool), ranges=np.zeros((0, 0)),
        pairs=np.zeros((0, 2), np.int64), beacons=beacons, state_names=(), output_names=(),
        input_names=(), scenario=sc, seed=3, wall_time_s=0.0)


def _true_range(res: SimulationResult, t: np.ndarray, src: np.ndarray, dst: np.ndarray
                ) -> np.ndarray:
    a = res.beacons.shape[0]
    ph = OMEGA * t[:, None] + np.arange(res.n_robots)[None, :]
    robots = np.stack([5 + R_CIRCLE * np.cos(ph), 4 + R_CIRCLE * np.sin(ph)], -1)
    nodes = np.concatenate([np.broadcast_to(res.beacons, (t.size, a, 2)), robots], 1)
    k = np.arange(t.size)
    return np.hypot(*(nodes[k, src] - nodes[k, dst]).T)


def test_streams_match_the_motion_within_the_noise() -> None:
    res = _result()
    sens = res.scenario.sensors
    log = record(res)
    o = log.streams[1].odometry
    assert o.t.size == 501 and o.t[1] == pytest.approx(0.01)
    # body twist of a circle with phi = omega t + k: (0, r omega, omega)
    err = o.twist - [0.0, R_CIRCLE * OMEGA, OMEGA]
    assert np.abs(err.mean(0)).max() < 4 * sens.velocity_std / np.sqrt(501) * 3
    np.testing.assert_allclose(err[:, :2].std(0), sens.velocity_std, rtol=0.15)
    np.testing.assert_allclose((o.pose[:, 2] - (OMEGA * o.t + 1)).std(), sens.phi_std, rtol=0.15)
    truth = log.streams[1].truth.pose
    np.testing.assert_allclose(o.pose[0, :2], truth[0, :2])
    assert np.abs(o.pose[:, :2] - truth[:, :2]).max() < 0.02  # dead reckoning: small drift
    imu = log.streams[2].imu
    np.testing.assert_allclose(imu.accel[5:-5], np.tile([-R_CIRCLE * OMEGA**2, 0.0],
                                                        (491, 1)), atol=1e-3)
    assert imu.gyro_z.std() == pytest.approx(sens.phidot_std, rel=0.15)
    c = log.streams[2].commands
    assert c.kind == "effort" and c.t.size == 501
    np.testing.assert_allclose(c.values, res.input[:, 2, :])
    r = log.ranges
    sigma = res.scenario.ranging.sigma
    # snapshot: every instant (10 Hz) x (9 robot-beacon + 6 directed robot-robot) pairs
    assert len(r) == 51 * 15
    resid = r.range - _true_range(res, r.t, r.src, r.dst)
    assert abs(resid.mean()) < 4 * sigma / np.sqrt(len(r))
    assert resid.std() == pytest.approx(sigma, rel=0.1)
    assert set(np.unique(r.src)) == {3, 4, 5}
    # deterministic
    again = record(res)
    np.testing.assert_array_equal(again.ranges.range, r.range)
    np.testing.assert_array_equal(again.streams[0].odometry.pose, log.streams[0].odometry.pose)


def test_streams_are_the_rates_of_the_pose_not_the_velocity_states() -> None:
    """Regression: the paper's Dx drives x, y and phi directly, so the velocity states are
    not the pose's rates; the recorded twist and gyro must be the motion's (else the fused
    heading drifts by ~0.8 rad and the recorded paper run does not fuse)."""
    res = _result()
    t = res.time[:, None]
    state = res.state.copy()
    state[:, :, 3] += 0.05 * np.sin(2.1 * t)  # what 0.2 [sin 0.5t + ...] through Dx does
    state[:, :, 5] += 0.4 * np.sin(0.5 * t) + 0.2 * np.sin(2.1 * t)
    log = record(dataclasses.replace(res, state=state))
    sens = res.scenario.sensors
    for s in log.streams:
        err = s.odometry.twist - [0.0, R_CIRCLE * OMEGA, OMEGA]
        assert np.sqrt(np.mean(err**2, axis=0)).max() < 1.3 * sens.velocity_std
        assert np.sqrt(np.mean((s.imu.gyro_z - OMEGA) ** 2)) < 1.3 * sens.phidot_std
        assert np.abs(s.odometry.pose[:, :2] - s.truth.pose[:, :2]).max() < 0.02


def test_tdma_schedule_with_scale_and_offset() -> None:
    res = _result(**{"ranging.schedule": "tdma", "ranging.slot": 0.02, "ranging.scale": 1.02,
                     "ranging.bias": 0.1})
    r = record(res).ranges
    assert len(r) == 251  # one pair per 20 ms slot over 5 s
    np.testing.assert_allclose(np.diff(r.t), 0.02)
    pairs = list(zip(r.src.tolist(), r.dst.tolist(), strict=True))
    assert pairs[:15] == pairs[15:30] and len(set(pairs[:15])) == 15  # the pairs in turn
    resid = r.range - (1.02 * _true_range(res, r.t, r.src, r.dst) + 0.1)
    assert abs(resid.mean()) < 4 * 0.05 / np.sqrt(251)
    assert resid.std() == pytest.approx(0.05, rel=0.15)


def test_bag_round_trip(tmp_path: Path) -> None:
    res = _result(**{"ranging.schedule": "tdma"})
    want = record(res)
    path = write_recording(tmp_path / "rec", res)
    assert (path / "team.toml").is_file() and (path / "metadata.yaml").is_file()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no leftovers
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = read_log(path)  # team.toml from the folder
    assert got.robots == want.robots and got.dropped == {}
    for a, b in zip(got.streams, want.streams, strict=True):
        np.testing.assert_allclose(a.odometry.t, b.odometry.t, atol=2e-9)
        np.testing.assert_allclose(a.odometry.pose[:, :2], b.odometry.pose[:, :2])
        np.testing.assert_allclose(np.angle(np.exp(1j * (a.odometry.pose[:, 2] -
                                                         b.odometry.pose[:, 2]))), 0, atol=1e-12)
        np.testing.assert_allclose(a.odometry.twist, b.odometry.twist)
        np.testing.assert_allclose(a.commands.values, b.commands.values)
        np.testing.assert_allclose(a.imu.gyro_z, b.imu.gyro_z)
        np.testing.assert_allclose(a.truth.pose[:, :2], b.truth.pose[:, :2])
    np.testing.assert_allclose(got.ranges.t, want.ranges.t, atol=2e-9)
    assert got.ranges.src.tolist() == want.ranges.src.tolist()
    assert got.ranges.dst.tolist() == want.ranges.dst.tolist()
    np.testing.assert_allclose(got.ranges.range, want.ranges.range)
    np.testing.assert_allclose(got.ranges.variance, 0.05**2)
    team = recording_team(res.scenario)
    assert [r.id for r in team.robots] == [1, 2, 3] and team.beacons[0].id == 101
    with pytest.raises(Exception, match="exists"):
        write_recording(path, res)


def test_recorded_simulation_matches_its_truth(tmp_path: Path) -> None:
    """A real (short) paper run: ranges agree with the true distances within the noise."""
    from coopdiag.simulation.engine import simulate

    sc = Scenario.paper().with_overrides({"simulation.duration": 2.0, "faults": []})
    res = simulate(sc, seed=5)
    log = read_log(write_recording(tmp_path / "rec", res))
    r = log.ranges
    nodes_t = np.concatenate([np.broadcast_to(res.beacons, (res.time.size, 3, 2)),
                              res.state[:, :, :2]], 1)
    k = np.searchsorted(res.time, r.t - 1e-9)
    true = np.hypot(*(nodes_t[k, r.src] - nodes_t[k, r.dst]).T)
    assert np.abs(r.range - true).max() < 5 * sc.ranging.sigma
    o = log.streams[0].odometry
    tr = log.streams[0].truth
    assert np.abs(np.angle(np.exp(1j * (o.pose[:, 2] - tr.pose[:, 2])))).max() < \
        5 * sc.sensors.phi_std


def test_recording_team_keeps_the_scenarios_observer(tmp_path: Path) -> None:
    """live's agents design the observers `run` does (review of issue 11, finding 7)."""
    from coopdiag.agents import RobotAgent
    from coopdiag.io.logs.bag_writer import team_to_toml
    from coopdiag.io.team_file import load_team

    sc = Scenario.paper()
    assert sc.observer.psi == 3.0  # the default of a team file is 2.0
    path = tmp_path / "team.toml"
    path.write_text(team_to_toml(recording_team(sc)))
    team = load_team(path)  # what `coopdiag live` writes and its agents read
    assert team.observer.model_dump() == sc.observer.model_dump()
    default = team.model_copy(update={"observer": type(team.observer)()})
    psi = RobotAgent(team, "r0").diagnoser.Psi
    psi_default = RobotAgent(default, "r0").diagnoser.Psi
    np.testing.assert_allclose(psi, 1.5 * psi_default, rtol=1e-9)  # normalized: psi H^-1
