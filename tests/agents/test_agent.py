"""RobotAgent: dead reckoning, ranges, neighbours, staleness, restart, bad input."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest

from coopdiag.agents import AgentOptions, RobotAgent, SharedEstimate, run_agents
from coopdiag.errors import ArgumentError, DimensionError


def test_dead_reckoning_from_odometry_alone(short_paper: tuple[Any, Any]) -> None:
    _, team = short_paper
    a = RobotAgent(team, "r0")
    v, w = 0.5, 0.2
    for k in range(301):
        a.on_odometry(0.01 * k, [1.0, 2.0, 0.0], [v, 0.0, w])
        a.step(0.01 * k)
    th = w * 3.0
    np.testing.assert_allclose(a.x[:2], [1 + v / w * math.sin(th), 2 + v / w *
                                         (1 - math.cos(th))], atol=1e-5)
    out = a.step(3.1)
    assert out is not None and out.status.level == "WARN"  # no fix, no command
    assert out.status.position_sigma > 0.5 and not out.estimate.trusted


def test_beacon_ranges_localize_within_the_noise(short_paper: tuple[Any, Any]) -> None:
    log, team = short_paper
    res = run_agents(log, team)
    err = np.hypot(*(res.pose[..., :2] - res.truth[..., :2]).transpose(2, 0, 1))
    late = res.time > 3.0
    assert np.sqrt(np.mean(err[late] ** 2)) < 0.05  # ranging sigma 0.05 m, 10 Hz
    assert np.all(res.position_sigma[late] < 0.05)
    assert res.trusted[late].all()
    assert all(c["ranges_neighbour"] > 0 for c in res.counts)


def test_restart_from_a_snapshot_continues_exactly(short_paper: tuple[Any, Any]) -> None:
    log, team = short_paper
    a = run_agents(log, team, loss=0.2, delay_s=0.1, seed=3)
    b = run_agents(log, team, loss=0.2, delay_s=0.1, seed=3, restart={"r0": 4.03, "r2": 6.5})
    np.testing.assert_allclose(b.pose, a.pose, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.fault_estimate, a.fault_estimate, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.position_sigma, a.position_sigma, rtol=0, atol=1e-12)
    assert [s.level for s in b.status[0]] == [s.level for s in a.status[0]]
    assert b.counts == a.counts


def test_snapshot_is_json_and_checked(short_paper: tuple[Any, Any]) -> None:
    _, team = short_paper
    a = RobotAgent(team, "r1")
    a.on_odometry(0.0, [1.0, 1.0, 0.0], [0.1, 0.0, 0.0])
    snap = json.loads(json.dumps(a.snapshot(), allow_nan=False))
    RobotAgent.restore(team, "r1", snap)
    with pytest.raises(DimensionError, match="robot 'r0'"):
        RobotAgent.restore(team, "r0", snap)
    del snap["x"]
    with pytest.raises(DimensionError, match="malformed"):
        RobotAgent.restore(team, "r1", snap)


def _estimate(robot: str, t: float, seq: int, trusted: bool = True) -> SharedEstimate:
    return SharedEstimate(robot, t, seq, np.array([4.0, 0.0, 0.0]), np.eye(3) * 1e-4, trusted)


def test_stale_and_untrusted_neighbours_are_not_used(short_paper: tuple[Any, Any]) -> None:
    _, team = short_paper
    a = RobotAgent(team, "r0", AgentOptions(stale_after_s=0.5))
    a.on_odometry(0.0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    a.on_neighbour(_estimate("r1", 0.0, 1))
    a.on_neighbour(_estimate("r2", 0.0, 1, trusted=False))
    a.on_range(0.1, "r1", 4.0, 0.0025)
    a.on_range(0.1, "r2", 4.0, 0.0025)
    assert a.counts["ranges_neighbour"] == 1 and a.counts["neighbour_untrusted"] == 1
    out = a.step(0.2)
    assert out is not None and out.status.neighbours_used == ("r1",)
    a.on_range(0.7, "r1", 4.0, 0.0025)  # r1 last heard at 0: stale at 0.7
    assert a.counts["ranges_no_neighbour"] >= 1 and a.counts["ranges_neighbour"] == 1
    out = None
    t = 0.7
    while out is None:
        out = a.step(t)
        t += 0.01
    assert out.status.neighbours_stale == ("r1", "r2") and out.status.level == "WARN"
    assert any("r1 silent" in w for w in out.status.warnings)
    a.on_neighbour(_estimate("r1", 0.0, 1))  # a repeated (t, seq) is ignored
    assert a.counts["neighbour_old"] == 1


def test_bad_input_is_refused_by_name(short_paper: tuple[Any, Any]) -> None:
    log, team = short_paper
    with pytest.raises(ArgumentError, match="'zz' is not in the team"):
        RobotAgent(team, "zz")
    a = RobotAgent(team, "r0")
    with pytest.raises(DimensionError, match="odometry pose"):
        a.on_odometry(0.0, [1.0, 2.0], [0.0, 0.0, 0.0])
    with pytest.raises(DimensionError, match="command efforts"):
        a.on_command(0.0, [1.0])
    with pytest.raises(DimensionError, match="finite time"):
        a.step(float("nan"))
    with pytest.raises(ArgumentError, match=r"expected a number, received '1\.0'"):
        a.step("1.0")  # type: ignore[arg-type]
    with pytest.raises(ArgumentError, match=r"SharedEstimate\.robot"):
        SharedEstimate(3, 0.0, 1, np.zeros(3), np.eye(3), True)  # type: ignore[arg-type]
    with pytest.raises(ArgumentError, match=r"SharedEstimate\.t"):
        SharedEstimate("r1", None, 1, np.zeros(3), np.eye(3), True)  # type: ignore[arg-type]
    with pytest.raises(ArgumentError, match="stale_after_s"):
        AgentOptions(stale_after_s=0.0)
    with pytest.raises(DimensionError, match=r"SharedEstimate\.cov"):
        SharedEstimate("r1", 0.0, 1, np.zeros(3), np.ones((2, 2)), True)
    with pytest.raises(ArgumentError, match="loss"):
        run_agents(log, team, loss=1.0)
    with pytest.raises(ArgumentError, match="silent"):
        run_agents(log, team, silent={"zz": (0.0, 1.0)})


def test_neighbour_ranges_alone_localize_consistently(short_paper: tuple[Any, Any]) -> None:
    """Robot r2 without beacon ranges: covariance intersection with its neighbours'
    estimates keeps it localized, its error within 3 sigma (no overconfidence)."""
    import dataclasses

    from coopdiag.fusion.records import RangeRecords

    log, team = short_paper
    r, nb = log.ranges, log.n_beacons
    r2 = nb + 2
    keep = ~(((r.src == r2) & (r.dst < nb)) | ((r.dst == r2) & (r.src < nb)))
    log = dataclasses.replace(log, ranges=RangeRecords(
        r.t[keep], r.src[keep], r.dst[keep], r.range[keep], r.variance[keep]))
    res = run_agents(log, team)
    late = res.time > 3.0
    err = np.hypot(*(res.pose[late, 2, :2] - res.truth[late, 2, :2]).T)
    sig = res.position_sigma[late, 2]
    assert res.counts[2]["ranges_neighbour"] > 100
    assert np.sqrt(np.mean(err**2)) < 0.1 and np.all(sig < 0.2)
    assert np.mean(err <= 3 * sig) > 0.99
    # the others, with beacons, are much more certain: CI does not make r2 overconfident
    assert np.median(sig) > 2 * np.median(res.position_sigma[late, :2])


def test_killed_agent_is_marked_stale_then_taken_back(short_paper: tuple[Any, Any]) -> None:
    log, team = short_paper
    res = run_agents(log, team, restart={"r1": (3.0, 5.0)}, options=AgentOptions(
        stale_after_s=0.5))
    r0 = res.status[0]
    during = [s for s in r0 if 4.0 <= s.t <= 5.0]
    # r1's restored estimate is inflated for the 2 s it was down and it relocalizes
    # (docs/live.md, "Restart and lost lock"): heard again, not stale, but untrusted
    after = [s for s in r0 if s.t >= 5.2]
    assert during and all("r1" in s.neighbours_stale and s.level != "OK" for s in during)
    assert any(any("r1 silent" in w for w in s.warnings) for s in r0)
    assert after and all("r1" not in s.neighbours_stale and "r1" not in s.neighbours_used
                         for s in after)
    assert any(any("r1 heard again" in w for w in s.warnings) for s in r0)
    down = (res.time > 3.0 + 1e-9) & (res.time < 5.0 - 1e-9)
    assert np.all(np.isnan(res.pose[down, 1, 0]))
    back = [s for s in res.status[1] if s.t >= 5.0]
    assert back[0].level == "WARN" and "relocalizing" in back[0].message
    assert all("not diagnosed (own position being relocalized)" in s.message for s in back[1:])
    up = res.time >= 5.0
    err = np.hypot(*(res.pose[up, 1, :2] - res.truth[up, 1, :2]).T)
    assert np.all(err <= 3 * res.position_sigma[up, 1])  # never a confident wrong position
    assert not any(res.onsets)  # no false alarm because of the restart


def test_outliers_are_gated_and_inconsistency_untrusts(short_paper: tuple[Any, Any]) -> None:
    _, team = short_paper  # beacons 101 (0, 0), 102 (5, 8), 103 (10, 0)
    a = RobotAgent(team, "r0", AgentOptions(nis_window=20))
    a.on_odometry(0.0, [3.0, 4.0, 0.0], [0.0, 0.0, 0.0])
    beacons = {"101": (0.0, 0.0), "102": (5.0, 8.0), "103": (10.0, 0.0)}
    t = 0.0
    for _ in range(30):  # consistent ranges: localized and trusted
        t += 0.1
        for b, (bx, by) in beacons.items():
            a.on_range(t, b, math.hypot(3.0 - bx, 4.0 - by), 0.0025)
    assert a._trusted()[0] and a.counts["ranges_rejected"] == 0
    x0 = a.x.copy()
    a.on_range(t, "101", 5.0 + 2.0, 0.0025)  # a 2 m NLOS outlier: gated, counted
    assert a.counts["ranges_rejected"] == 1
    np.testing.assert_array_equal(a.x, x0)
    for k in range(20):  # errors of 2.5 sigma, alternating sign: within the gate ...
        t += 0.1
        for b, (bx, by) in beacons.items():
            a.on_range(t, b, math.hypot(3.0 - bx, 4.0 - by) + 0.125 * (-1) ** k, 0.0025)
    ok, why = a._trusted()
    assert not ok and "inconsistent" in why  # ... but their mean NIS is not chi2


def test_a_silent_robot_is_dropped_and_its_neighbours_say_so(
        short_paper: tuple[Any, Any]) -> None:
    log, team = short_paper
    res = run_agents(log, team, silent={"r1": (3.0, 5.0)})
    assert res.network["silenced"] == 2 * 21  # 21 publications to 2 neighbours
    for i in (0, 2):
        mid = [s for s in res.status[i] if 4.2 <= s.t <= 5.0]
        assert mid and all(s.neighbours_stale == ("r1",) and s.level == "WARN" for s in mid)
        assert all("r1" in s.neighbours_used for s in res.status[i] if s.t >= 5.5)
    assert not any(res.onsets)
