"""Message adapters: one function per ROS message type, from a :class:`MessageBatch` to columns.

Adding a message type is one entry in :data:`ADAPTERS` (and, for a type that bags may not
embed, its ``.msg`` definition in :data:`DEFINITIONS`). An adapter returns, for all the
messages of one topic at once,

* :class:`Decoded` for robot streams: role ``"pose"`` (``x, y, yaw, vx, vy, wz``: pose in
  the message's frame, body-frame twist), ``"command"`` (``vx, vy, wz`` for twists, the
  efforts for ``JointState``), ``"imu"`` (``gyro_z, ax, ay``);
* :class:`DecodedRanges` for ranging topics: one row per range (a message may carry
  several), the far node named by the id the device reports.

Header stamps of 0 (never set by the driver) are returned as NaN, so the log time is used
for those messages.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from coopdiag.errors import LogFormatError
from coopdiag.io.logs.layout import MessageBatch

__all__ = [
    "ADAPTERS",
    "DEFINITIONS",
    "Adapter",
    "AdapterContext",
    "Decoded",
    "DecodedRanges",
    "normalize_type",
]

FloatArray = NDArray[np.float64]
Role = Literal["pose", "command", "imu", "range"]

#: ``.msg`` definitions of the driver types coopdiag knows without the bag's help (a bag
#: that embeds its own definitions wins). ``uwb_ros/msg/RangeStamped`` is the message
#: ``coopdiag run --record`` writes (range in metres, covariance = variance in m²).
DEFINITIONS: dict[str, str] = {
    "uwb_ros/msg/RangeStamped": (
        "std_msgs/Header header\n"
        "string from_id\n"
        "string to_id\n"
        "float64 range\n"
        "float64 covariance\n"
    ),
    "nlink_parser/msg/LinktrackNode2": (
        "uint8 role\nuint8 id\nfloat32 dis\nfloat32 fp_rssi\nfloat32 rx_rssi\n"
    ),
    "nlink_parser/msg/LinktrackNodeframe2": (
        "std_msgs/Header header\n"
        "int64 unix_timestamp\n"
        "uint8 role\nuint8 id\nuint32 local_time\nuint32 system_time\nfloat32 voltage\n"
        "float32[3] pos_3d\nfloat32[3] eop_3d\nfloat32[3] vel_3d\nfloat32[3] angle_3d\n"
        "float32[4] quaternion\nfloat32[3] imu_gyro_3d\nfloat32[3] imu_acc_3d\n"
        "nlink_parser/LinktrackNode2[] nodes\n"
    ),
    "dwm1001c_ros/msg/Anchor": "string id\ngeometry_msgs/Point location\nfloat64 dist\n",
    "dwm1001c_ros/msg/UWBMeas": "dwm1001c_ros/Anchor[] measurements\n",
}


@dataclass(frozen=True)
class Decoded:
    """A robot stream decoded from one topic.

    Attributes
    ----------
    stamp : (n,) float or None
        ``header.stamp`` (s), NaN where unset; None for types without a header.
    values : (n, k) float
    kind : str
        For commands: ``"twist"`` or ``"effort"``.
    """

    stamp: FloatArray | None
    values: FloatArray
    kind: str = ""


@dataclass(frozen=True)
class DecodedRanges:
    """The ranges of one ranging topic, one row per range.

    Attributes
    ----------
    stamp : (n,) float or None
        Per *message*, as in :class:`Decoded`.
    owner : (N,) int
        The message each range came in.
    remote : (N,) str
        The far node's id as the device reports it.
    local : (N,) str or None
        The near node's id when the message names it; None: the topic's robot.
    range : (N,) float
        Metres.
    variance : (N,) float
        m², NaN when not reported.
    """

    stamp: FloatArray | None
    owner: NDArray[np.intp]
    remote: NDArray[np.str_]
    local: NDArray[np.str_] | None
    range: FloatArray
    variance: FloatArray


@dataclass(frozen=True)
class AdapterContext:
    """Settings an adapter may need (from the team file's ``[ranging]``)."""

    frame_id_pattern: re.Pattern[str]


@dataclass(frozen=True)
class Adapter:
    """What a message type gives (``role``) and how (``decode``)."""

    role: Role
    decode: Callable[[MessageBatch, AdapterContext], Decoded | DecodedRanges]


def normalize_type(msgtype: str) -> str:
    """``"nav_msgs/Odometry"`` (ROS 1 style) -> ``"nav_msgs/msg/Odometry"``."""
    parts = msgtype.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else msgtype


def _stamp(b: MessageBatch, prefix: str = "header") -> FloatArray | None:
    if not b.has(prefix):
        return None
    sec = b.field(f"{prefix}.stamp.sec").astype(np.float64)
    nsec = b.field(f"{prefix}.stamp.nanosec").astype(np.float64)
    t = sec + 1e-9 * nsec
    t[(sec == 0) & (nsec == 0)] = np.nan
    return t


def _yaw(qx: FloatArray, qy: FloatArray, qz: FloatArray, qw: FloatArray) -> FloatArray:
    return np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def odometry(b: MessageBatch, ctx: AdapterContext) -> Decoded:
    """``nav_msgs/msg/Odometry``: pose ``x, y, yaw`` (yaw from the quaternion), body twist."""
    p = "pose.pose."
    yaw = _yaw(*(b.field(f"{p}orientation.{c}") for c in "xyzw"))
    tw = "twist.twist."
    values = np.column_stack([
        b.field(f"{p}position.x"), b.field(f"{p}position.y"), yaw,
        b.field(f"{tw}linear.x"), b.field(f"{tw}linear.y"), b.field(f"{tw}angular.z"),
    ])
    return Decoded(_stamp(b), values)


def _twist(b: MessageBatch, prefix: str) -> FloatArray:
    return np.column_stack([b.field(f"{prefix}linear.x"), b.field(f"{prefix}linear.y"),
                            b.field(f"{prefix}angular.z")])


def twist(b: MessageBatch, ctx: AdapterContext) -> Decoded:
    """``geometry_msgs/msg/Twist``: commanded body velocity ``vx, vy, wz`` (no header)."""
    return Decoded(None, _twist(b, ""), "twist")


def twist_stamped(b: MessageBatch, ctx: AdapterContext) -> Decoded:
    """``geometry_msgs/msg/TwistStamped``: as Twist, with a header stamp."""
    return Decoded(_stamp(b), _twist(b, "twist."), "twist")


def joint_effort(b: MessageBatch, ctx: AdapterContext) -> Decoded:
    """``sensor_msgs/msg/JointState``: the efforts (wheel torques, N m), one per joint."""
    effort = b.field("effort")
    if b.n and effort.shape[1] == 0:
        raise LogFormatError(
            f"{b.source}: JointState messages without efforts; a command topic of a "
            "dynamic model needs the wheel torques in `effort`"
        )
    return Decoded(_stamp(b), effort.astype(np.float64), "effort")


def imu(b: MessageBatch, ctx: AdapterContext) -> Decoded:
    """``sensor_msgs/msg/Imu``: yaw rate (rad/s) and body acceleration ``ax, ay`` (m/s²)."""
    values = np.column_stack([b.field("angular_velocity.z"), b.field("linear_acceleration.x"),
                              b.field("linear_acceleration.y")])
    return Decoded(_stamp(b), values)


def range_frame_id(b: MessageBatch, ctx: AdapterContext) -> DecodedRanges:
    """``sensor_msgs/msg/Range``: the far node from ``header.frame_id`` (team file regex)."""
    frames = b.field("header.frame_id")
    remote = np.empty(b.n, dtype=object)
    for f in np.unique(frames):  # a handful of distinct frame ids
        m = ctx.frame_id_pattern.search(str(f))
        if m is None:
            raise LogFormatError(
                f"{b.source}: header.frame_id {str(f)!r} does not match [ranging] "
                f"frame_id_pattern {ctx.frame_id_pattern.pattern!r}; set a pattern whose "
                "group `remote` names the far node"
            )
        remote[frames == f] = m.group("remote")
    rng = b.field("range").astype(np.float64)
    return DecodedRanges(_stamp(b), np.arange(b.n, dtype=np.intp), remote.astype(str), None,
                         rng, np.full(b.n, np.nan))


def _ids(values: NDArray[np.generic]) -> NDArray[np.str_]:
    return np.asarray(values).astype(np.int64).astype(str) if values.dtype.kind in "iu" \
        else np.asarray(values).astype(str)


def uwb_range_stamped(b: MessageBatch, ctx: AdapterContext) -> DecodedRanges:
    """``uwb_ros/msg/RangeStamped``: ``from_id -> to_id``, range (m), covariance (m²)."""
    cov = b.field("covariance").astype(np.float64) if b.has("covariance") else \
        np.full(b.n, np.nan)
    return DecodedRanges(_stamp(b), np.arange(b.n, dtype=np.intp), _ids(b.field("to_id")),
                         _ids(b.field("from_id")), b.field("range").astype(np.float64), cov)


def nlink_nodeframe2(b: MessageBatch, ctx: AdapterContext) -> DecodedRanges:
    """Nooploop ``nlink_parser/msg/LinktrackNodeframe2``: ``nodes[]`` (or ``node[]``) ids, dis.

    Both layouts: the headered snake_case one (``header``, ``nodes``) and the older
    camelCase one without header (``node``, stamped by the log time).
    """
    seq = "nodes" if b.has("nodes") else "node"
    if not b.has(seq):
        raise LogFormatError(f"{b.source}: {b.msgtype} has neither `nodes` nor `node`")
    ids, owner = b.ragged(f"{seq}[].id")
    dis, _ = b.ragged(f"{seq}[].dis")
    return DecodedRanges(_stamp(b), owner, _ids(ids), None, dis.astype(np.float64),
                         np.full(dis.shape[0], np.nan))


def dwm1001_uwbmeas(b: MessageBatch, ctx: AdapterContext) -> DecodedRanges:
    """Qorvo DWM1001 ``dwm1001c_ros/msg/UWBMeas``: ``measurements[]`` anchor id and dist (m)."""
    ids, owner = b.ragged("measurements[].id")
    dist, _ = b.ragged("measurements[].dist")
    return DecodedRanges(_stamp(b), owner, _ids(ids), None, dist.astype(np.float64),
                         np.full(dist.shape[0], np.nan))


#: Message type -> adapter. The ``ranges`` topics use the adapter the team file's
#: ``[ranging] adapter`` names (so a driver fork with another package name but the same
#: fields works); the other topics the adapter of their type.
ADAPTERS: dict[str, Adapter] = {
    "nav_msgs/msg/Odometry": Adapter("pose", odometry),
    "geometry_msgs/msg/Twist": Adapter("command", twist),
    "geometry_msgs/msg/TwistStamped": Adapter("command", twist_stamped),
    "sensor_msgs/msg/JointState": Adapter("command", joint_effort),
    "sensor_msgs/msg/Imu": Adapter("imu", imu),
    "sensor_msgs/msg/Range": Adapter("range", range_frame_id),
    "uwb_ros/msg/RangeStamped": Adapter("range", uwb_range_stamped),
    "nlink_parser/msg/LinktrackNodeframe2": Adapter("range", nlink_nodeframe2),
    "dwm1001c_ros/msg/UWBMeas": Adapter("range", dwm1001_uwbmeas),
}
