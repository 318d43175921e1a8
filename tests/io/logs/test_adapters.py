"""Each ranging adapter, through a bag that embeds the driver's own definition."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from coopdiag.errors import LogFormatError
from coopdiag.io.logs import read_log
from coopdiag.io.logs.adapters import ADAPTERS, normalize_type

A, B = 3, 4


def _read(bags: Any, tmp_path: Path, ts: Any, msgtype: str, msgs: list[tuple[float, Any]],
          cmd: tuple[str, Any] | None = None, **team: Any) -> Any:
    odo = [(100.0, bags.odom(ts, 100.0, 0, 0, 0))]
    path = bags.write_bag(tmp_path / "log", ts, {
        "/a/odom": ("nav_msgs/msg/Odometry", odo), "/b/odom": ("nav_msgs/msg/Odometry", odo),
        "/a/cmd": cmd or ("geometry_msgs/msg/Twist", [
            (100.0, bags.make(ts, "geometry_msgs/msg/Twist", linear={"x": 0.7}))]),
        "/a/imu": ("sensor_msgs/msg/Imu", [(100.0, bags.make(ts, "sensor_msgs/msg/Imu",
                                                               header=bags.stamp(100.0)))]),
        "/a/uwb": (msgtype, msgs)})
    return read_log(path, bags.team(**team))


def test_sensor_msgs_range_remote_from_frame_id(bags, tmp_path: Path) -> None:
    ts = bags.store(2)
    msgs = [(100.0 + k, bags.make(ts, "sensor_msgs/msg/Range",
                                  header={**bags.stamp(100.0 + k), "frame_id": f},
                                  range=np.float32(2.5 + k)))
            for k, f in enumerate(["uwb/102", "uwb/2", "uwb_node_101"])]
    log = _read(bags, tmp_path, ts, "sensor_msgs/msg/Range", msgs,
                ranging={"frame_id_pattern": r"(?P<remote>\d+)$"})
    assert log.ranges.src.tolist() == [A] * 3 and log.ranges.dst.tolist() == [1, B, 0]
    np.testing.assert_allclose(log.ranges.range, [2.5, 3.5, 4.5])
    assert np.isnan(log.ranges.variance).all()
    cmd = log.streams[0].commands  # geometry_msgs/Twist: no header, the log time
    assert cmd.kind == "twist" and cmd.t.tolist() == [100.0]
    np.testing.assert_allclose(cmd.values, [[0.7, 0.0, 0.0]])
    with pytest.raises(LogFormatError, match="does not match"):
        _read(bags, tmp_path / "x", ts, "sensor_msgs/msg/Range", msgs,
              ranging={"frame_id_pattern": r"anchor(?P<remote>\d+)"})


def _nodes(ids: list[int], snake: bool) -> list[dict[str, Any]]:
    return [{"id": i, "dis": np.float32(1.0 + i / 100), ("fp_rssi" if snake else "fpRssi"):
             np.float32(-80.0)} for i in ids]


@pytest.mark.parametrize("layout", ["snake_headered", "camel"])
def test_nooploop_linktrack_nodeframe2(bags, tmp_path: Path, layout: str) -> None:
    snake = layout == "snake_headered"
    ts = bags.store(2, None if snake else bags.NLINK_CAMEL)
    t = "nlink_parser/msg/LinktrackNodeframe2"
    key = "nodes" if snake else "node"
    frames = [[101, 102, 103], [2], [], [103, 2]]
    msgs = []
    for k, ids in enumerate(frames):
        extra = {"header": bags.stamp(100.0 + k)} if snake else {}
        msgs.append((100.0 + k + 0.3, bags.make(ts, t, id=1, **extra, **{key: _nodes(ids, snake)})))
    log = _read(bags, tmp_path, ts, t, msgs)
    want = [(k, i) for k, ids in enumerate(frames) for i in ids]
    idx = {101: 0, 102: 1, 103: 2, 2: B}
    assert log.ranges.dst.tolist() == [idx[i] for _, i in want]
    np.testing.assert_allclose(log.ranges.range, [1.0 + i / 100 for _, i in want], rtol=1e-6)
    # the headered layout is stamped by its header, the old one by the log time
    lag = 0.0 if snake else 0.3
    np.testing.assert_allclose(log.ranges.t, [100.0 + k + lag for k, _ in want], atol=1e-9)


def test_dwm1001_uwbmeas(bags, tmp_path: Path) -> None:
    ts = bags.store(2)
    t = "dwm1001c_ros/msg/UWBMeas"
    msgs = [(100.0, bags.make(ts, t, measurements=[
        {"id": "101", "location": {"x": 0.0}, "dist": 4.25},
        {"id": "C694", "dist": 3.0},  # an anchor the team file does not name
        {"id": "103", "dist": 5.5}]))]
    with pytest.warns(Warning, match="C694"):
        log = _read(bags, tmp_path, ts, t, msgs)
    assert log.ranges.dst.tolist() == [0, 2]
    np.testing.assert_allclose(log.ranges.range, [4.25, 5.5])
    assert log.dropped == {"unknown_node": 1}


def test_registry_and_names() -> None:
    assert normalize_type("nav_msgs/Odometry") == "nav_msgs/msg/Odometry"
    assert {a.role for a in ADAPTERS.values()} == {"pose", "command", "imu", "range"}
    assert ADAPTERS["sensor_msgs/msg/JointState"].role == "command"


def test_twist_stamped_commands(bags, tmp_path: Path) -> None:
    ts = bags.store(2)
    cmd = ("geometry_msgs/msg/TwistStamped", [
        (100.0 + k + 0.2, bags.make(ts, "geometry_msgs/msg/TwistStamped",
                                    header=bags.stamp(100.0 + k),
                                    twist={"linear": {"x": 0.1 * k, "y": -0.1},
                                           "angular": {"z": 0.5}})) for k in range(3)])
    uwb = [(100.0, bags.rstamped(ts, 100.0, "1", "101", 3.0))]
    log = _read(bags, tmp_path, ts, "uwb_ros/msg/RangeStamped", uwb, cmd=cmd)
    c = log.streams[0].commands
    assert c.kind == "twist"
    np.testing.assert_allclose(c.t, [100.0, 101.0, 102.0], atol=1e-9)  # header stamps
    np.testing.assert_allclose(c.values, [[0.0, -0.1, 0.5], [0.1, -0.1, 0.5],
                                          [0.2, -0.1, 0.5]])
