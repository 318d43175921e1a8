"""ROS bags (rosbag2 MCAP / sqlite3, ROS 1) written here with rosbags, read with read_log."""

from __future__ import annotations

import sqlite3
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from coopdiag.errors import LogFormatError, LogWarning
from coopdiag.io.logs import read_log

A, B = 3, 4  # node indices of robots a, b (after the three beacons)


def _team_topics(bags: Any, ts: Any, t0: float = 100.0, lag: float = 0.0
                 ) -> dict[str, tuple[str, list[tuple[float, Any]]]]:
    """Robot a: odom, cmd, imu, ranges; robot b: odom. ``lag``: log time - stamp."""
    times = t0 + 0.1 * np.arange(5)
    odom_a = [(t + lag, bags.odom(ts, t, 1.0 + k, 2.0, 0.1 * k, vx=0.5, wz=0.2))
              for k, t in enumerate(times)]
    odom_b = [(t + lag + 0.05, bags.odom(ts, t + 0.05, -1.0, -k, -0.3)) for k, t in
              enumerate(times)]
    cmd = [(t + lag, bags.make(ts, "sensor_msgs/msg/JointState", header=bags.stamp(t),
                               name=["w0", "w1", "w2"], effort=np.array([k, 1.0, -k])))
           for k, t in enumerate(times)]
    imu = [(t + lag, bags.make(ts, "sensor_msgs/msg/Imu", header=bags.stamp(t),
                               angular_velocity={"z": 0.3 * k},
                               linear_acceleration={"x": 1.0, "y": -k}))
           for k, t in enumerate(times)]
    uwb = [(t + lag, bags.rstamped(ts, t, "1", dst, 3.0 + k, 0.04))
           for k, (t, dst) in enumerate(zip(times, ["101", "102", "103", "2", "101"],
                                            strict=True))]
    return {"/a/odom": ("nav_msgs/msg/Odometry", odom_a),
            "/b/odom": ("nav_msgs/msg/Odometry", odom_b),
            "/a/cmd": ("sensor_msgs/msg/JointState", cmd),
            "/a/imu": ("sensor_msgs/msg/Imu", imu),
            "/a/uwb": ("uwb_ros/msg/RangeStamped", uwb)}


def _check(log: Any, t0: float = 100.0) -> None:
    times = t0 + 0.1 * np.arange(5)
    a, b = log.streams
    np.testing.assert_allclose(a.odometry.t, times, atol=1e-9)
    np.testing.assert_allclose(a.odometry.pose[:, 0], 1.0 + np.arange(5))
    np.testing.assert_allclose(a.odometry.pose[:, 2], 0.1 * np.arange(5), atol=1e-12)
    np.testing.assert_allclose(a.odometry.twist, np.tile([0.5, 0.0, 0.2], (5, 1)))
    np.testing.assert_allclose(b.odometry.pose[:, 1], -np.arange(5))
    assert a.commands.kind == "effort"
    np.testing.assert_allclose(a.commands.values[:, 2], -np.arange(5.0))
    np.testing.assert_allclose(a.imu.gyro_z, 0.3 * np.arange(5))
    np.testing.assert_allclose(a.imu.accel[:, 1], -np.arange(5.0))
    r = log.ranges
    assert r.src.tolist() == [A] * 5 and r.dst.tolist() == [0, 1, 2, B, 0]
    np.testing.assert_allclose(r.range, 3.0 + np.arange(5))
    np.testing.assert_allclose(r.variance, 0.04)
    assert log.dropped == {} and log.n_beacons == 3


@pytest.mark.parametrize("kind", ["mcap", "sqlite3", "ros1"])
def test_storages(bags, tmp_path: Path, kind: str) -> None:
    ts = bags.store(1 if kind == "ros1" else 2)
    path = bags.write_bag(tmp_path / "log", ts, _team_topics(bags, ts), kind=kind)
    log = read_log(path, bags.team())
    _check(log)
    assert ("ROS 1" if kind == "ros1" else "rosbag2") in log.source


def test_folder_of_bags_one_per_robot_merged(bags, tmp_path: Path) -> None:
    ts2, ts1 = bags.store(2), bags.store(1)
    topics2 = _team_topics(bags, ts2)
    topics1 = _team_topics(bags, ts1)
    folder = tmp_path / "team"
    folder.mkdir()
    bags.write_bag(folder / "a", ts2, {k: v for k, v in topics2.items() if k.startswith("/a")})
    bags.write_bag(folder / "b", ts1, {"/b/odom": topics1["/b/odom"]}, kind="ros1")
    log = read_log(folder, bags.team())
    _check(log)
    assert "2 bag(s)" in log.source and "ROS 1 + rosbag2" in log.source


def test_split_stream_over_two_bags_is_merged_in_time_order(bags, tmp_path: Path) -> None:
    ts = bags.store(2)
    topics = _team_topics(bags, ts)
    folder = tmp_path / "team"
    folder.mkdir()
    msgs = topics["/a/odom"][1]
    rest = {k: v for k, v in topics.items() if k != "/a/odom"}
    bags.write_bag(folder / "late", ts, {"/a/odom": ("nav_msgs/msg/Odometry", msgs[::2])})
    bags.write_bag(folder / "early", ts, {**rest, "/a/odom": ("nav_msgs/msg/Odometry",
                                                               msgs[1::2])})
    _check(read_log(folder, bags.team()))


@pytest.mark.parametrize("source", ["header", "log"])
def test_header_or_log_time(bags, tmp_path: Path, source: str) -> None:
    ts = bags.store(2)
    path = bags.write_bag(tmp_path / "log", ts, _team_topics(bags, ts, lag=0.25))
    log = read_log(path, bags.team(time={"source": source}))
    lag = 0.25 if source == "log" else 0.0
    np.testing.assert_allclose(log.streams[0].odometry.t, 100.0 + 0.1 * np.arange(5) + lag,
                               atol=1e-9)
    np.testing.assert_allclose(log.ranges.t, 100.0 + 0.1 * np.arange(5) + lag, atol=1e-9)


def test_disorder_in_a_bag(bags, tmp_path: Path) -> None:
    ts = bags.store(2)
    topics = _team_topics(bags, ts)
    odo = topics["/a/odom"][1]
    # arrival order 0, 2, 1 (1 is 0.1 s late: within the 0.5 s buffer), a duplicate of 3,
    # a NaN pose, and a message 2 s late
    disorder = [odo[0], odo[2], odo[1], odo[3], (odo[3][0] + 0.01, odo[3][1]), odo[4],
                (101.0, bags.odom(ts, 100.45, np.nan, 0.0, 0.0)),
                (101.1, bags.odom(ts, 99.0, 7.0, 7.0, 0.0))]
    uwb = topics["/a/uwb"][1] + [
        (100.6, bags.rstamped(ts, 100.6, "1", "101", -0.5)),
        (100.7, bags.rstamped(ts, 100.7, "1", "101", 500.0)),
        (100.8, bags.rstamped(ts, 100.8, "1", "999", 4.0)),
        (100.9, bags.rstamped(ts, 100.9, "1", "101", np.nan)),
    ]
    topics["/a/odom"] = ("nav_msgs/msg/Odometry", disorder)
    topics["/a/uwb"] = ("uwb_ros/msg/RangeStamped", uwb)
    path = bags.write_bag(tmp_path / "log", ts, topics)
    with pytest.warns(LogWarning, match="999"):
        log = read_log(path, bags.team())
    np.testing.assert_allclose(log.streams[0].odometry.pose[:, 0], 1.0 + np.arange(5))
    assert log.dropped == {"nan": 2, "late": 1, "duplicate": 1, "absurd": 2,
                           "unknown_node": 1}
    assert len(log.ranges) == 5
    assert any("reorder_buffer" in n for n in log.notes)


def test_unknown_topic_lists_the_available_ones(bags, tmp_path: Path) -> None:
    ts = bags.store(2)
    topics = _team_topics(bags, ts)
    del topics["/a/imu"]
    path = bags.write_bag(tmp_path / "log", ts, topics)
    with pytest.raises(LogFormatError, match=r"not in the log: /a/imu.*/a/odom \(nav_msgs"):
        read_log(path, bags.team())


def test_wrong_type_for_a_role(bags, tmp_path: Path) -> None:
    ts = bags.store(2)
    topics = _team_topics(bags, ts)
    topics["/a/imu"] = topics["/a/odom"]
    path = bags.write_bag(tmp_path / "log", ts, topics)
    with pytest.raises(LogFormatError,
                       match=r"/a/imu .*nav_msgs/msg/Odometry.*sensor_msgs/msg/Imu"):
        read_log(path, bags.team())


def test_bag_without_definitions(bags, tmp_path: Path) -> None:
    """An old sqlite3 bag stores no definitions: known types still read, custom ones named."""
    ts = bags.store(2, {"my_pkg/msg/Thing": "float64 value\n"})
    topics = _team_topics(bags, ts)
    path = bags.write_bag(tmp_path / "old", ts, topics, kind="sqlite3")
    db = next(path.glob("*.db3"))
    with sqlite3.connect(db) as con:
        con.execute("delete from message_definitions")
    _check(read_log(path, bags.team()))
    topics["/a/uwb"] = ("my_pkg/msg/Thing", [(100.0, ts.types["my_pkg/msg/Thing"](value=1.0))])
    path = bags.write_bag(tmp_path / "old2", ts, topics, kind="sqlite3")
    with sqlite3.connect(next(path.glob("*.db3"))) as con:
        con.execute("delete from message_definitions")
    with pytest.raises(LogFormatError, match=r"my_pkg/msg/Thing.*does not define"):
        read_log(path, bags.team())


@pytest.mark.parametrize("damage", ["truncated", "garbage"])
def test_corrupt_or_truncated_bag(bags, tmp_path: Path, damage: str) -> None:
    ts = bags.store(2)
    path = bags.write_bag(tmp_path / "log", ts, _team_topics(bags, ts))
    mcap = next(path.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2] if damage == "truncated" else
                     data[:8] + bytes(range(256)) * 8)
    with pytest.raises(LogFormatError, match="corrupt or truncated"):
        read_log(path, bags.team())


def test_robots_never_heard(bags, tmp_path: Path) -> None:
    ts = bags.store(2)
    topics = _team_topics(bags, ts)
    topics["/b/odom"] = ("nav_msgs/msg/Odometry", [])
    topics["/a/uwb"] = ("uwb_ros/msg/RangeStamped", topics["/a/uwb"][1][:3])  # not to b
    path = bags.write_bag(tmp_path / "log", ts, topics)
    with pytest.warns(LogWarning, match="never heard in the log: b"):
        log = read_log(path, bags.team())
    assert log.streams[1].odometry is None
    empty = {k: (v[0], []) for k, v in topics.items()}
    path = bags.write_bag(tmp_path / "empty", ts, empty)
    with pytest.raises(LogFormatError, match="no robot of the team file is heard"):
        read_log(path, bags.team())


def test_not_a_bag_and_no_team_file(bags, tmp_path: Path) -> None:
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(LogFormatError, match="not a ROS bag"):
        read_log(tmp_path, bags.team())
    with pytest.raises(LogFormatError, match="no such file"):
        read_log(tmp_path / "nope", bags.team())
    with pytest.raises(LogFormatError, match="no team file given"):
        read_log(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing to warn about in a clean bag
        ts = bags.store(2)
        _check(read_log(bags.write_bag(tmp_path / "ok", ts, _team_topics(bags, ts)),
                        bags.team()))


@pytest.mark.parametrize("compression", ["none", "file", "message", "storage"])
def test_mcap_fast_scan_agrees_with_rosbags(bags, tmp_path: Path, monkeypatch,
                                            compression: str) -> None:
    """The vectorized MCAP scan gives what rosbags' own iteration gives, compressed or not."""
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

    import coopdiag.io.logs.rosbag as rb

    ts = bags.store(2)
    topics = _team_topics(bags, ts)
    path = tmp_path / "log"
    if compression == "none":
        bags.write_bag(path, ts, topics)
    else:
        w = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        # file: the whole MCAP zstd-compressed; message: each message; storage: each chunk
        w.set_compression(CompressionMode[compression.upper()], CompressionFormat.ZSTD)
        with w:
            for topic, (msgtype, msgs) in topics.items():
                c = w.add_connection(topic, msgtype, typestore=ts)
                for t, m in msgs:
                    w.write(c, round(t * 1e9), ts.serialize_cdr(m, msgtype))
    fast = read_log(path, bags.team())
    _check(fast)
    monkeypatch.setattr(rb, "_fast_mcap", lambda *a: None)
    slow = read_log(path, bags.team())
    for a, b in zip(fast.streams, slow.streams, strict=True):
        np.testing.assert_array_equal(a.odometry.pose, b.odometry.pose)
    np.testing.assert_array_equal(fast.ranges.t, slow.ranges.t)


def test_mcap_fast_scan_is_used(bags, tmp_path: Path, monkeypatch) -> None:
    from rosbags.highlevel import AnyReader

    ts = bags.store(2)
    path = bags.write_bag(tmp_path / "log", ts, _team_topics(bags, ts))

    def no(*a: Any, **k: Any) -> Any:
        raise AssertionError("rosbags' per-message iteration used")

    monkeypatch.setattr(AnyReader, "messages", no)
    _check(read_log(path, bags.team()))
    _check(read_log(next(path.glob("*.mcap")), bags.team()))  # a bare .mcap file


@pytest.mark.parametrize("compression", ["none", "lz4"])
def test_mcap_from_another_writer(bags, tmp_path: Path, monkeypatch, compression: str
                                  ) -> None:
    """A bare .mcap written by the `mcap` library (chunk CRCs set) reads the same."""
    from mcap.writer import CompressionType, Writer
    from rosbags.highlevel import AnyReader

    ts = bags.store(2)
    topics = _team_topics(bags, ts)
    path = tmp_path / "other.mcap"
    with path.open("wb") as f:
        w = Writer(f, compression=CompressionType[compression.upper()], chunk_size=2048)
        w.start(profile="ros2", library="test")
        channels = {}
        for topic, (msgtype, _msgs) in topics.items():
            text, _ = ts.generate_msgdef(msgtype, ros_version=2)
            sid = w.register_schema(name=msgtype, encoding="ros2msg", data=text.encode())
            channels[topic] = w.register_channel(topic=topic, message_encoding="cdr",
                                                 schema_id=sid)
        for topic, (msgtype, msgs) in topics.items():
            for t, m in msgs:
                ns = round(t * 1e9)
                w.add_message(channels[topic], log_time=ns, data=bytes(ts.serialize_cdr(
                    m, msgtype)), publish_time=ns)
        w.finish()
    with monkeypatch.context() as m:
        m.setattr(AnyReader, "messages", None)  # the fast scan only
        _check(read_log(path, bags.team()))
    data = bytearray(path.read_bytes())
    data[200] ^= 0xFF  # inside the first chunk: its CRC no longer matches
    path.write_bytes(bytes(data))
    with pytest.raises(LogFormatError):
        read_log(path, bags.team())
