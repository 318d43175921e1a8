"""Restart from an old snapshot, lost lock and clock jumps (review of issue 11, findings 1, 4)."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from coopdiag.agents import AgentOptions, RobotAgent, run_agents
from coopdiag.agents.relocalize import inflate_for_gap, inflate_lost

BEACONS = {"101": (0.0, 0.0), "102": (5.0, 8.0), "103": (10.0, 0.0)}


def test_restart_from_a_13_s_old_snapshot_recovers_and_never_alarms(
        make_paper_log: Callable[..., tuple[Any, Any]]) -> None:
    log, team = make_paper_log(26.0, None)
    down, up = 5.0, 18.0
    res = run_agents(log, team, restart={"r0": (down, up)})
    i = res.robots.index("r0")
    err = np.hypot(*(res.pose[:, i, :2] - res.truth[:, i, :2]).T)
    sig = res.position_sigma[:, i]
    after = res.time >= up
    # the reported sigma covers the error at every published sample, or it is untrusted
    covered = (err <= 4.0 * sig) | ~res.trusted[:, i]
    assert covered[after].all()
    assert (err[after] <= 4.0 * sig[after]).all()  # here even while relocalizing
    # back to the normal level (ranging sigma 0.05 m) within init_window + 1 s
    back = res.time >= up + 7.0
    assert back.any() and err[back].max() < 0.1 and res.trusted[back, i].all()
    assert res.counts[i]["relocalizations"] == 1
    assert not res.alarm[:, i].any() and not res.fault_alarm[:, i].any()
    assert res.onsets[i] == ()
    msgs = [s.message for s in res.status[i] if up <= s.t < up + 5.0]
    assert msgs and all("not diagnosed (own position being relocalized)" in m for m in msgs)


def _drive(a: RobotAgent, t0: float, t1: float, truth: Callable[[float], tuple[float, float]],
           v: float) -> list[tuple[float, float, float, bool]]:
    """Feed odometry (50 Hz, body vx = v, yaw 0) and beacon ranges (10 Hz) of a robot at
    ``truth(t)``; returns (t, error, sigma, trusted) at every published output."""
    out = []
    for k in range(round(t0 * 100), round(t1 * 100)):
        t = k / 100.0
        if k % 2 == 0:
            a.on_odometry(t, [*truth(t), 0.0], [v, 0.0, 0.0])
            a.on_command(t, [v, 0.0, 0.0])
        if k % 10 == 0:
            px, py = truth(t)
            for b, (bx, by) in BEACONS.items():
                a.on_range(t, b, math.hypot(px - bx, py - by), 0.0025)
        o = a.step(t)
        if o is not None:
            px, py = truth(t)
            e = math.hypot(float(a.x[0]) - px, float(a.x[1]) - py)
            out.append((t, e, o.status.position_sigma, o.estimate.trusted))
    return out


def test_lost_lock_is_detected_and_relocalized(short_paper: tuple[Any, Any]) -> None:
    _, team = short_paper
    v = 0.5

    def truth(t: float) -> tuple[float, float]:
        return 2.0 + v * t, 3.0

    a = RobotAgent(team, "r0")
    _drive(a, 0.0, 2.0, truth, v)
    assert a._trusted()[0]
    a.x = a.x + np.array([4.0, 3.0, 0.0])  # locked onto a wrong solution, confidently
    out = _drive(a, 2.0, 12.0, truth, v)
    assert a.counts["relocalizations"] == 1
    # never trusted while wrong, and the sigma covers the error once it is declared lost
    assert all(tr is False or e <= 4 * s for _, e, s, tr in out)
    lost = [t for t, e, s, tr in out if e > 4 * s]
    assert lost and max(lost) < 3.5  # the lost_after rejected ranges (10 at 30 Hz)
    late = [e for t, e, s, tr in out if t > 10.0]
    assert max(late) < 0.05
    assert all(tr for t, _, _, tr in out if t > 10.0)


def test_inflation_bounds() -> None:
    P = np.diag([0.01, 0.04, 0.001])
    Pn = inflate_for_gap(P, 10.0, 0.5, 0.2)
    # per axis sigma >= sigma_axis + v g (Minkowski), heading capped at the uniform circle
    assert math.sqrt(Pn[0, 0]) >= 0.1 + 5.0 and math.sqrt(Pn[1, 1]) >= 0.2 + 5.0 - 1e-12
    assert Pn[2, 2] == pytest.approx(math.pi**2 / 3)
    np.testing.assert_array_equal(inflate_for_gap(P, 0.0, 0.5, 0.2), P)
    Pl = inflate_lost(P, np.array([8.0, 1.0, 0.0]), np.array([0.0, 0.0]), 5.0, 0.0025)
    # the robot is on the circle of radius 5 about the beacon: error <= |x - b| + z + 3 sigma
    assert Pl[0, 0] == Pl[1, 1] == pytest.approx((math.hypot(8, 1) + 5.0 + 0.15) ** 2)


def test_a_stamp_far_ahead_is_refused_and_a_real_gap_adopted(
        short_paper: tuple[Any, Any]) -> None:
    _, team = short_paper
    v = 0.5

    def truth(t: float) -> tuple[float, float]:
        return 2.0 + v * t, 3.0

    a = RobotAgent(team, "r1")
    _drive(a, 0.0, 3.0, truth, v)
    a.on_odometry(503.0, [0.0, 0.0, 0.0], [v, 0.0, 0.0])  # one forged stamp, +500 s
    assert a.counts["implausible_stamp"] == 1 and a.t_filter < 4.0
    assert not a.plausible_time(503.0)  # coopdiag.live does not adopt it as its clock
    rest = _drive(a, 3.0, 5.0, truth, v)
    assert a.counts["late"] == 0 and rest[-1][3] and rest[-1][1] < 0.05
    warn = a.step(5.1)
    assert warn is not None
    # a real jump (a 10 s outage of every stream) is adopted after jump_confirm messages
    _drive(a, 15.0, 16.0, truth, v)
    assert a.t_filter > 15.5
    # a snapshot holding a poisoned clock: the streams rewind it, it relocalizes
    a.t_filter = 600.0
    snap = json.loads(json.dumps(a.snapshot()))
    b = RobotAgent.restore(team, "r1", snap, AgentOptions())
    out = _drive(b, 16.0, 30.0, truth, v)
    assert b.counts["clock_rewound"] == 1 and b.t_filter < 31.0
    assert out[-1][3] and out[-1][1] < 0.05


def test_a_restarted_neighbour_is_taken_and_a_forged_one_cannot_silence_it(
        short_paper: tuple[Any, Any]) -> None:
    from coopdiag.agents import SharedEstimate

    _, team = short_paper
    a = RobotAgent(team, "r0")
    a.on_odometry(0.0, [3.0, 4.0, 0.0], [0.0, 0.0, 0.0])
    a.step(5.0)

    def est(t: float, seq: int) -> SharedEstimate:
        return SharedEstimate("r1", t, seq, np.array([1.0, 1.0, 0.0]), np.eye(3) * 1e-4, True)

    a.on_neighbour(est(4.0, 300))
    a.on_neighbour(est(4.5, 1))  # r1 restarted without its state: seq from 0 again
    assert a.neighbour_estimates["r1"].seq == 1 and a.counts["neighbour_old"] == 0
    a.on_neighbour(est(4.4, 2))  # older stamp: reordered by the network, ignored
    assert a.neighbour_estimates["r1"].t == 4.5 and a.counts["neighbour_old"] == 1
    a.on_neighbour(est(1e6, 10**9))  # forged: far ahead of the clock, refused
    assert a.counts["neighbour_future"] == 1 and a.neighbour_estimates["r1"].seq == 1
    a.on_neighbour(est(4.6, 2))
    assert a.neighbour_estimates["r1"].t == 4.6
