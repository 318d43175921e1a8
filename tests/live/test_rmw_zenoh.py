"""The rmw_zenoh key layout: keys, attachments, and an agent + monitor round trip.

Expected keys are written by hand from rmw_zenoh_cpp's layout
``<domain_id>/<topic>/<pkg>::msg::dds_::<Name>_/<RIHS01 hash>`` (docs/live.md), the hash
computed here by rosbags' ROS 2 Jazzy store (the wire module uses the project's store).
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from coopdiag.errors import LogFormatError
from coopdiag.live import wire
from coopdiag.live.agent_proc import AgentNode
from coopdiag.live.monitor import Monitor
from coopdiag.live.transport import Session, zenoh_config

from .conftest import deliver
from .test_agent_node import TEAM, Stub

JAZZY = get_typestore(Stores.ROS2_JAZZY)
RMW = wire.KeyLayout("rmw_zenoh", 7)


@pytest.mark.parametrize(("topic", "msgtype", "dds"), [
    ("/r0/odom", "nav_msgs/msg/Odometry", "nav_msgs::msg::dds_::Odometry_"),
    ("/r0/imu", "sensor_msgs/msg/Imu", "sensor_msgs::msg::dds_::Imu_"),
    ("r0/cmd_vel", "geometry_msgs/msg/Twist", "geometry_msgs::msg::dds_::Twist_"),
    ("/r1/coopdiag/estimate", "geometry_msgs/msg/PoseWithCovarianceStamped",
     "geometry_msgs::msg::dds_::PoseWithCovarianceStamped_"),
    ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray",
     "diagnostic_msgs::msg::dds_::DiagnosticArray_"),
])
def test_keys_in_both_layouts(topic: str, msgtype: str, dds: str) -> None:
    bare = topic.strip("/")
    assert wire.data_key(topic, msgtype) == bare
    assert wire.data_key(topic, msgtype, wire.BRIDGE) == bare
    want = f"7/{bare}/{dds}/{JAZZY.hash_rihs01(msgtype)}"
    assert wire.data_key(topic, msgtype, RMW) == want
    assert wire.topic_of(want, RMW) == bare
    assert wire.data_key(topic, "*", RMW) == f"7/{bare}/*/*"


def test_known_hash_and_errors() -> None:
    # rosbags' Jazzy hash of Odometry, written out (the RIHS01 of ROS 2 Jazzy's definition)
    assert wire.data_key("/r0/odom", wire.ODOMETRY, wire.KeyLayout("rmw_zenoh", 0)) == (
        "0/r0/odom/nav_msgs::msg::dds_::Odometry_/"
        "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0")
    with pytest.raises(LogFormatError, match="domain"):
        wire.topic_of("3/r0/odom/a/b", RMW)
    with pytest.raises(LogFormatError, match="domain id"):
        wire.KeyLayout("rmw_zenoh", 300)
    with pytest.raises(LogFormatError, match="key layout"):
        wire.KeyLayout("dds")  # type: ignore[arg-type]


def test_attachment_is_zenoh_ext_serialization() -> None:
    from zenoh import ZBytes
    from zenoh.ext import Int64, z_deserialize, z_serialize

    gid = bytes(range(16))
    att = wire.Attachment(42, 1_765_000_000_123_456_789, gid)
    raw = wire.encode_attachment(att)
    assert raw == z_serialize((Int64(42), Int64(1_765_000_000_123_456_789))).to_bytes() + gid
    assert z_deserialize(tuple[Int64, Int64], ZBytes(raw[:16])) == (42, 1_765_000_000_123_456_789)
    assert wire.decode_attachment(raw) == att
    with pytest.raises(LogFormatError, match="32 bytes"):
        wire.decode_attachment(raw[:-1])


def test_agent_and_monitor_round_trip_in_rmw_layout(_router) -> None:  # type: ignore[no-untyped-def]
    _, ep = _router

    def client() -> Session:
        return Session(zenoh_config(mode="client", connect=[ep]), RMW)

    robot, agent_s, mon_s, raw = client(), client(), client(), client()
    try:
        stub = Stub()
        node = AgentNode(TEAM, "r0", agent_s, agent=stub)
        mon = Monitor(mon_s, ["r0", "r1"])
        diag_key = (f"7/diagnostics/diagnostic_msgs::msg::dds_::DiagnosticArray_/"
                    f"{JAZZY.hash_rihs01('diagnostic_msgs/msg/DiagnosticArray')}")
        atts: list[bytes] = []
        got = threading.Event()

        def on_raw(sample) -> None:  # type: ignore[no-untyped-def]
            assert str(sample.key_expr) == diag_key
            atts.append(sample.attachment.to_bytes())
            got.set()

        sub = raw._z.declare_subscriber(diag_key, on_raw)
        odom_key = wire.data_key("/r0/odom", wire.ODOMETRY, RMW)
        arrived = threading.Event()
        raw._z.declare_subscriber(odom_key, lambda s: arrived.set())
        t = 1.0

        def put_odom() -> None:
            nonlocal t
            t += 0.01
            robot.put("r0/odom", wire.encode_odometry("r0", t, np.zeros(3), np.zeros(3)),
                      wire.ODOMETRY)

        assert deliver(put_odom, arrived)
        robot.put("r1/coopdiag/estimate", wire.encode_estimate(
            wire.Estimate("r1", 1.0, 9, np.zeros(3), np.eye(3), True)), wire.POSE_COV)
        deadline = time.monotonic() + 10
        while (not got.is_set() or not mon.diagnoses() or
               ("nb", "r1", 9, True) not in stub.calls) and time.monotonic() < deadline:
            put_odom()
            node.inbox.wait(0.02)
            node.process()
        assert ("nb", "r1", 9, True) in stub.calls
        assert any(c[0] == "odom" for c in stub.calls)
        assert mon.diagnoses()[-1].robot == "r0"
        a = [wire.decode_attachment(x) for x in atts]
        assert [x.sequence_number for x in a] == list(range(1, len(a) + 1))
        assert all(abs(x.source_timestamp / 1e9 - time.time()) < 60 for x in a)
        assert len({x.source_gid for x in a}) == 1
        sub.undeclare()
    finally:
        for s in (robot, agent_s, mon_s, raw):
            s.close()
