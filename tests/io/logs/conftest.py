"""Bags written with rosbags in the tests themselves: message builders and writers."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from coopdiag.io.logs.adapters import DEFINITIONS
from coopdiag.logs.team import TeamConfig

_DT = {"float32": np.float32, "float64": np.float64, "int8": np.int8, "uint8": np.uint8,
       "int16": np.int16, "uint16": np.uint16, "int32": np.int32, "uint32": np.uint32,
       "int64": np.int64, "uint64": np.uint64, "bool": np.bool_, "byte": np.uint8,
       "char": np.uint8}

#: The older Nooploop layout: camelCase, no header, `node[]`.
NLINK_CAMEL = {
    "nlink_parser/msg/LinktrackNode2": "uint8 role\nuint8 id\nfloat32 dis\nfloat32 fpRssi\n"
                                       "float32 rxRssi\n",
    "nlink_parser/msg/LinktrackNodeframe2": (
        "uint8 role\nuint8 id\nuint32 localTime\nuint32 systemTime\nfloat32 voltage\n"
        "float32[3] pos\nfloat32[3] eop\nfloat32[3] vel\nfloat32[3] angle\nfloat32[4] q\n"
        "float32[3] imuGyro\nfloat32[3] imuAcc\nnlink_parser/LinktrackNode2[] node\n"),
}


def store(ros: int = 2, extra: Mapping[str, str] | None = None) -> Any:
    """A fresh typestore (ROS 2 Humble or ROS 1 Noetic) with the driver types."""
    ts = get_typestore(Stores.ROS2_HUMBLE if ros == 2 else Stores.ROS1_NOETIC)
    types: dict[str, Any] = {}
    for name, text in {**DEFINITIONS, **(extra or {})}.items():
        types.update(get_types_from_msg(text, name))
    ts.register(types)
    return ts


def make(ts: Any, msgtype: str, **values: Any) -> Any:
    """A message with every field defaulted (0, "", empty), nested values as dicts."""
    _consts, fields = ts.fielddefs[msgtype]
    kw: dict[str, Any] = {}
    for name, (kind, spec) in fields:
        given = values.get(name)
        if kind == 1:  # base
            typ = spec[0]
            kw[name] = given if given is not None else ("" if typ == "string" else
                                                         _DT[typ](0) if typ != "bool" else False)
        elif kind == 2:  # nested message
            kw[name] = given if given is not None and not isinstance(given, dict) else \
                make(ts, spec, **(given or {}))
        else:  # array / sequence
            (ekind, espec), n = spec
            if ekind == 1 and espec[0] != "string":
                dt = _DT[espec[0]]
                kw[name] = np.asarray(given if given is not None else np.zeros(n if kind == 3
                                                                               else 0), dtype=dt)
            elif ekind == 1:
                kw[name] = list(given or [""] * (n if kind == 3 else 0))
            else:
                items = given or ([{}] * (n if kind == 3 else 0))
                kw[name] = [x if not isinstance(x, dict) else make(ts, espec, **x) for x in items]
    return ts.types[msgtype](**kw)


def stamp(t: float) -> dict[str, Any]:
    sec = int(np.floor(t))
    return {"stamp": {"sec": sec, "nanosec": round((t - sec) * 1e9)}}


Messages = Sequence[tuple[float, Any]]  # (log time s, message)


def write_bag(path: Path, ts: Any, topics: Mapping[str, tuple[str, Messages]], *,
              kind: str = "mcap") -> Path:
    """Write a bag: ``kind`` in mcap, sqlite3 (rosbag2) or ros1 (``path`` gets ``.bag``)."""
    if kind == "ros1":
        from rosbags.rosbag1 import Writer as Ros1Writer

        path = path.with_suffix(".bag")
        with Ros1Writer(path) as w:
            for topic, (msgtype, msgs) in topics.items():
                c = w.add_connection(topic, msgtype, typestore=ts)
                for t, m in msgs:
                    w.write(c, round(t * 1e9), ts.serialize_ros1(m, msgtype))
        return path
    from rosbags.rosbag2 import StoragePlugin, Writer

    plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as w:
        for topic, (msgtype, msgs) in topics.items():
            c = w.add_connection(topic, msgtype, typestore=ts)
            for t, m in msgs:
                w.write(c, round(t * 1e9), ts.serialize_cdr(m, msgtype))
    return path


def team(**over: Any) -> TeamConfig:
    """Two robots (ids 1, 2), three beacons (ids 101-103), all topics of robot a."""
    data: dict[str, Any] = {
        "robots": [
            {"name": "a", "model": "omni3", "id": 1,
             "topics": {"odom": "/a/odom", "cmd": "/a/cmd", "imu": "/a/imu",
                        "ranges": "/a/uwb"}},
            {"name": "b", "model": "kinematic-omni", "id": 2, "topics": {"odom": "/b/odom"}},
        ],
        "beacons": [{"id": 101, "x": 0.0, "y": 0.0}, {"id": 102, "x": 10.0, "y": 0.0},
                    {"id": 103, "x": 5.0, "y": 8.0}],
    }
    data.update(over)
    return TeamConfig.model_validate(data)


def odom(ts: Any, t: float, x: float, y: float, yaw: float, vx: float = 0.0,
         wz: float = 0.0, frame: str = "odom") -> Any:
    return make(ts, "nav_msgs/msg/Odometry", header={**stamp(t), "frame_id": frame},
                pose={"pose": {"position": {"x": x, "y": y},
                               "orientation": {"z": np.sin(yaw / 2), "w": np.cos(yaw / 2)}}},
                twist={"twist": {"linear": {"x": vx}, "angular": {"z": wz}}})


def rstamped(ts: Any, t: float, src: str, dst: str, d: float, var: float = 0.01) -> Any:
    return make(ts, "uwb_ros/msg/RangeStamped", header=stamp(t), from_id=src, to_id=dst,
                range=d, covariance=var)


@pytest.fixture
def bags() -> Any:
    """The helpers, as one namespace."""
    class _B:
        pass

    ns = _B()
    for f in (store, make, stamp, write_bag, team, odom, rstamped):
        setattr(ns, f.__name__, f)
    ns.NLINK_CAMEL = NLINK_CAMEL  # type: ignore[attr-defined]
    return ns


Factory = Callable[..., Any]
