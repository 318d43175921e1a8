"""The live wire format: round trips, and the bag writer's bytes decode identically."""

from __future__ import annotations

from typing import Literal

import numpy as np
import pytest

from coopdiag.errors import LogFormatError
from coopdiag.fusion.records import (
    CommandRecords,
    ImuRecords,
    OdometryRecords,
    RangeRecords,
    RobotStreams,
    TeamLog,
)
from coopdiag.io.logs.bag_writer import _streams
from coopdiag.io.logs.rosbag import builtin_typestore
from coopdiag.live import wire
from coopdiag.logs.team import TeamConfig

RNG = np.random.default_rng(11)


@pytest.mark.parametrize("t", [0.0, 0.1, 12.345678901, 1_700_000_000.25])
def test_odometry_round_trip(t: float) -> None:
    pose, twist = np.array([1.5, -2.25, 2.9]), np.array([0.3, -0.1, 0.05])
    t2, p2, tw2 = wire.decode_odometry(wire.encode_odometry("r0", t, pose, twist))
    assert t2 == pytest.approx(t, abs=1e-9)
    np.testing.assert_allclose(p2, pose, atol=1e-12)
    np.testing.assert_allclose(tw2, twist, atol=0)


@pytest.mark.parametrize("kind,u", [("effort", [0.5, -1.0, 2.0]), ("twist", [0.2, 0.0, -0.4])])
def test_command_round_trip(kind: str, u: list[float]) -> None:
    payload, msgtype = wire.encode_command("r1", 3.5, np.array(u), kind)
    t, u2 = wire.decode_command(payload, msgtype)
    assert t == pytest.approx(3.5)
    np.testing.assert_array_equal(u2, u)


def test_plain_twist_has_no_stamp() -> None:
    store = builtin_typestore(True)
    T = store.types
    vec = T["geometry_msgs/msg/Vector3"]
    msg = T["geometry_msgs/msg/Twist"](linear=vec(x=1.0, y=2.0, z=0.0),
                                       angular=vec(x=0.0, y=0.0, z=3.0))
    payload = bytes(store.serialize_cdr(msg, wire.TWIST))
    assert wire.command_type(payload, "kinematic-omni") == wire.TWIST
    assert wire.command_type(wire.encode_command("r", 1.0, np.zeros(3), "twist")[0],
                             "kinematic-omni") == wire.TWIST_STAMPED
    t, u = wire.decode_command(payload, wire.TWIST)
    assert t is None
    np.testing.assert_array_equal(u, [1.0, 2.0, 3.0])


def test_imu_and_range_round_trip() -> None:
    assert wire.decode_imu(wire.encode_imu("r0", 2.0, 0.1, -0.2, 0.3)) == \
        pytest.approx((2.0, 0.1, -0.2, 0.3))
    assert wire.decode_range(wire.encode_range("r0", 4.0, "1", "101", 3.25, 0.01)) == \
        (4.0, "1", "101", 3.25, 0.01)


@pytest.mark.parametrize("trusted,velocity", [(True, None), (False, [0.1, -0.2, 1e-7])])
def test_estimate_round_trip(trusted: bool, velocity: list[float] | None) -> None:
    a = RNG.standard_normal((3, 3))
    est = wire.Estimate("r2", 7.5, 42, np.array([1.0, 2.0, -0.5]), a @ a.T, trusted,
                        None if velocity is None else np.array(velocity))
    back = wire.decode_estimate(wire.encode_estimate(est), "r2")
    if velocity is None:
        assert back.velocity is None
    else:
        np.testing.assert_array_equal(back.velocity, velocity)
    assert (back.robot, back.seq, back.trusted) == ("r2", 42, trusted)
    assert back.t == pytest.approx(7.5)
    np.testing.assert_allclose(back.pose, est.pose, atol=1e-12)
    np.testing.assert_array_equal(back.cov, est.cov)


def test_foreign_pose_is_untrusted() -> None:
    store = builtin_typestore(True)
    payload = wire.encode_estimate(wire.Estimate("x", 1.0, 1, np.zeros(3), np.eye(3), True))
    msg = store.deserialize_cdr(payload, wire.POSE_COV)
    msg.header.frame_id = "map"
    back = wire.decode_estimate(bytes(store.serialize_cdr(msg, wire.POSE_COV)), "x")
    assert (back.seq, back.trusted) == (0, False)


def test_diagnostics_round_trip() -> None:
    st = wire.Diagnosis("r1", 9.9, "ERROR", "alarm on tau_2", np.array([1.0, 2.0, 0.1]), 0.07,
                        np.array([0.01, -0.02, 1.5]), np.array([False, False, True]), (2,),
                        ("r0", "r2"), ("r3",), ("neighbour r3 stale", "no fix"))
    ok = wire.Diagnosis("r0", 9.8, "OK", "ok", np.zeros(3), 0.05, np.zeros(2),
                        np.zeros(2, dtype=bool), (), (), (), ())
    back = wire.decode_diagnostics(wire.encode_diagnostics([(st, st.pose), (ok, ok.pose)]))
    assert len(back) == 2
    for a, b in zip((st, ok), back, strict=True):
        assert (b.robot, b.level, b.message, b.isolated, b.neighbours_used,
                b.neighbours_stale, b.warnings) == (a.robot, a.level, a.message, a.isolated,
                                                    a.neighbours_used, a.neighbours_stale,
                                                    a.warnings)
        assert b.t == a.t and b.position_sigma == a.position_sigma
        np.testing.assert_array_equal(b.fault_estimate, a.fault_estimate)
        np.testing.assert_array_equal(b.alarms, a.alarms)
        np.testing.assert_array_equal(b.pose, a.pose)


@pytest.mark.parametrize("payload", [b"", b"\x00\x01\x00\x00\x01", b"garbage" * 3])
def test_garbage_is_refused(payload: bytes) -> None:
    with pytest.raises(LogFormatError, match="not a CDR"):
        wire.decode_odometry(payload)


def test_keys_follow_the_bridge() -> None:
    team = _team()
    assert wire.robot_keys(team.robots[0]) == {"odom": "r0/odom", "cmd": "r0/cmd",
                                               "imu": "r0/imu", "ranges": "r0/uwb"}
    bare = TeamConfig.model_validate({"robots": [{"name": "bot", "id": 1}]})
    assert wire.robot_keys(bare.robots[0]) == {"odom": "bot/odom", "cmd": "bot/cmd_vel",
                                               "imu": "bot/imu", "ranges": "bot/uwb_range"}
    assert wire.estimate_key("bot") == "bot/coopdiag/estimate"
    with pytest.raises(LogFormatError, match="no valid Zenoh key"):
        wire.topic_key("/a/*/b")


def _team() -> TeamConfig:
    return TeamConfig.model_validate({
        "robots": [{"name": f"r{k}", "id": k + 1, "model": "omni3",
                    "topics": {"odom": f"/r{k}/odom", "cmd": f"/r{k}/cmd", "imu": f"/r{k}/imu",
                               "ranges": f"/r{k}/uwb"}} for k in range(2)],
        "beacons": [{"id": 101, "x": 0.0, "y": 0.0}],
    })


def test_bag_writer_bytes_decode_identically() -> None:
    """The bytes the bag writer writes are what the wire encoder sends, and decode back."""
    n = 7
    t = np.round(np.sort(RNG.uniform(0, 5, n)), 3)
    streams = tuple(RobotStreams(
        odometry=OdometryRecords(t, RNG.standard_normal((n, 3)), RNG.standard_normal((n, 3))),
        commands=CommandRecords(t, RNG.standard_normal((n, 3)), "effort"),
        imu=ImuRecords(t, RNG.standard_normal(n), RNG.standard_normal((n, 2)))) for _ in range(2))
    ranges = RangeRecords(t, np.full(n, 1), np.zeros(n, dtype=np.int64),
                          RNG.uniform(1, 9, n), np.full(n, 0.01))
    log = TeamLog(robots=("r0", "r1"), beacons=np.zeros((1, 2)), ranges=ranges, streams=streams)
    team = _team()
    by_topic = {topic: (mtype, times, mat)
                for topic, mtype, times, mat in _streams(log, team, builtin_typestore(True))}
    s = streams[0]
    _, times, mat = by_topic["/r0/odom"]
    for k in range(n):
        raw = mat[k].tobytes()
        assert raw == wire.encode_odometry("r0", times[k], s.odometry.pose[k],
                                           s.odometry.twist[k])
        tk, pose, tw = wire.decode_odometry(raw)
        assert tk == pytest.approx(t[k], abs=1e-9)
        np.testing.assert_allclose(pose[:2], s.odometry.pose[k, :2], atol=0)
        np.testing.assert_allclose(tw, s.odometry.twist[k], atol=0)
    mtype, _, mat = by_topic["/r0/cmd"]
    for k in range(n):
        raw = mat[k].tobytes()
        assert raw == wire.encode_command("r0", t[k], s.commands.values[k], "effort")[0]
        np.testing.assert_array_equal(wire.decode_command(raw, mtype)[1], s.commands.values[k])
    _, _, mat = by_topic["/r0/imu"]
    for k in range(n):
        raw = mat[k].tobytes()
        assert raw == wire.encode_imu("r0", t[k], s.imu.gyro_z[k], *s.imu.accel[k])
    _, _, mat = by_topic["/r0/uwb"]
    for k in range(n):
        raw = mat[k].tobytes()
        assert raw == wire.encode_range("r0", t[k], "1", "101", ranges.range[k], 0.01)
        assert wire.decode_range(raw)[1:] == ("1", "101", ranges.range[k], 0.01)


@pytest.mark.parametrize("dynamics", ["dynamic", "kinematic"])
def test_command_type_follows_the_registry(dynamics: Literal["dynamic", "kinematic"]) -> None:
    # every registered kind: dynamic ones take efforts, kinematic ones twists
    from coopdiag.models.registry import robot_kind_names

    twist = wire.encode_command("r", 1.0, np.zeros(3), "twist")[0]
    for name in robot_kind_names(dynamics):
        expect = wire.JOINT_STATE if dynamics == "dynamic" else wire.TWIST_STAMPED
        assert wire.command_type(twist, name) == expect
