"""Vectorized field extraction against rosbags' own deserializer (the independent truth)."""

from __future__ import annotations

import numpy as np
import pytest

from coopdiag.errors import LogFormatError
from coopdiag.io.logs.layout import MessageBatch, walk


@pytest.mark.parametrize("ros", [2, 1])
def test_fields_match_rosbags_deserializer(bags, ros: int) -> None:
    ts = bags.store(ros)
    rng = np.random.default_rng(0)
    msgs = []
    for i in range(12):  # frame ids of varying length: several layouts
        m = bags.make(ts, "sensor_msgs/msg/JointState",
                      header={**bags.stamp(100 + 0.37 * i), "frame_id": "f" * (i % 4)},
                      name=["w0", "wheel1", "w2"], position=rng.normal(size=(i // 4) % 2),
                      effort=rng.normal(size=3))
        msgs.append(m)
    ser = ts.serialize_cdr if ros == 2 else ts.serialize_ros1
    de = ts.deserialize_cdr if ros == 2 else ts.deserialize_ros1
    raws = [ser(m, "sensor_msgs/msg/JointState") for m in msgs]
    b = MessageBatch(raws, np.zeros(12), "sensor_msgs/msg/JointState", ts.fielddefs,
                     cdr=ros == 2)
    assert b.n_layouts == 8  # 4 frame-id lengths x 2 position lengths
    back = [de(r, "sensor_msgs/msg/JointState") for r in raws]
    np.testing.assert_array_equal(b.field("effort"), np.array([m.effort for m in back]))
    np.testing.assert_array_equal(b.field("header.stamp.sec"),
                                  [m.header.stamp.sec for m in back])
    np.testing.assert_array_equal(b.field("header.stamp.nanosec"),
                                  [m.header.stamp.nanosec for m in back])
    assert b.field("header.frame_id").tolist() == [m.header.frame_id for m in back]
    with pytest.raises(LogFormatError, match="in some messages"):
        b.field("position")  # 0 or 1 values: not one column
    with pytest.raises(LogFormatError, match="no field"):
        b.field("nope")


def test_ragged_sequence_of_messages(bags) -> None:
    ts = bags.store(2)
    counts = [0, 2, 3, 2]
    msgs = [bags.make(ts, "dwm1001c_ros/msg/UWBMeas", measurements=[
        {"id": f"A{i}{j}", "dist": 1.0 + i + 0.1 * j, "location": {"x": float(j)}}
        for j in range(c)]) for i, c in enumerate(counts)]
    raws = [ts.serialize_cdr(m, "dwm1001c_ros/msg/UWBMeas") for m in msgs]
    b = MessageBatch(raws, np.zeros(4), "dwm1001c_ros/msg/UWBMeas", ts.fielddefs, cdr=True)
    dist, owner = b.ragged("measurements[].dist")
    ids, _ = b.ragged("measurements[].id")
    want = [(i, 1.0 + i + 0.1 * j, f"A{i}{j}") for i, c in enumerate(counts) for j in range(c)]
    assert owner.tolist() == [w[0] for w in want]
    np.testing.assert_allclose(dist, [w[1] for w in want])
    assert ids.tolist() == [w[2] for w in want]


def test_truncated_message_is_named(bags) -> None:
    ts = bags.store(2)
    raw = ts.serialize_cdr(bags.odom(ts, 1.0, 1, 2, 0.3), "nav_msgs/msg/Odometry")
    with pytest.raises(LogFormatError, match="shorter than"):
        walk(raw[:100], "nav_msgs/msg/Odometry", ts.fielddefs, cdr=True)
    with pytest.raises(LogFormatError, match="no definition"):
        walk(raw, "my_pkg/msg/Unknown", ts.fielddefs, cdr=True)
    be = bytearray(raw)
    be[1] = 0
    with pytest.raises(LogFormatError, match="big-endian"):
        MessageBatch([bytes(be)], np.zeros(1), "nav_msgs/msg/Odometry", ts.fielddefs, cdr=True)
