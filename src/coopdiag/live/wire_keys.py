"""The keys of the live wire format: which Zenoh key carries which ROS 2 topic, in the
bridge's layout or rmw_zenoh's (:class:`KeyLayout`), and rmw_zenoh's per-sample
attachment (the mapping: :mod:`coopdiag.live.wire`)."""

from __future__ import annotations

import struct
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

from coopdiag.errors import LogFormatError
from coopdiag.live.wire_cdr import ros_store
from coopdiag.logs.team import RobotEntry

__all__ = [
    "BRIDGE",
    "DIAGNOSTICS_KEY",
    "Attachment",
    "KeyLayout",
    "data_key",
    "decode_attachment",
    "encode_attachment",
    "estimate_key",
    "robot_keys",
    "topic_key",
    "topic_of",
]

#: key of the team's diagnosis (ROS 2 topic ``/diagnostics``)
DIAGNOSTICS_KEY = "diagnostics"


def topic_key(topic: str) -> str:
    """The Zenoh key of a ROS 2 topic as the bridge maps it: ``/r0/odom`` -> ``r0/odom``."""
    key = topic.strip("/")
    if not key or "//" in key or any(c in key for c in "*$?#"):
        raise LogFormatError(f"live: topic {topic!r} has no valid Zenoh key; use a ROS 2 topic "
                             "name such as /r0/odom")
    return key


@dataclass(frozen=True)
class KeyLayout:
    """How a ROS 2 topic becomes a Zenoh key (docs/live.md, "What was tried").

    ``"bridge"`` (default): zenoh-bridge-ros2dds's, the topic without its leading slash
    (``/r0/odom`` -> ``r0/odom``). ``"rmw_zenoh"``: rmw_zenoh_cpp's data keys,
    ``<domain_id>/<topic>/<DDS type name>/<RIHS01 type hash>`` (:func:`data_key`), every
    sample published with rmw_zenoh's attachment (:func:`encode_attachment`).
    """

    name: Literal["bridge", "rmw_zenoh"] = "bridge"
    domain_id: int = 0

    def __post_init__(self) -> None:
        if self.name not in ("bridge", "rmw_zenoh"):
            raise LogFormatError(f"live: key layout {self.name!r} is unknown; use bridge or "
                                 "rmw_zenoh")
        if not 0 <= int(self.domain_id) <= 232:
            raise LogFormatError(f"live: ROS domain id {self.domain_id} is out of range; use "
                                 "0..232 (ROS_DOMAIN_ID)")


#: zenoh-bridge-ros2dds's layout (the default)
BRIDGE = KeyLayout()


def _dds_type(msgtype: str) -> str:
    """``nav_msgs/msg/Odometry`` -> ``nav_msgs::msg::dds_::Odometry_`` (the DDS name)."""
    pkg, kind, name = msgtype.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


@lru_cache(maxsize=64)
def _type_hash(msgtype: str) -> str:
    try:
        return str(ros_store().hash_rihs01(msgtype))
    except Exception as exc:  # rosbags: unknown type
        raise LogFormatError(f"live: no type hash for {msgtype!r} ({exc}); use a ROS 2 type "
                             "the wire format knows (docs/live.md)") from exc


def data_key(topic: str, msgtype: str, layout: KeyLayout = BRIDGE) -> str:
    """The Zenoh key of ROS 2 ``topic`` carrying ``msgtype`` in ``layout``: the one mapping
    every publisher and subscriber uses.

    ``msgtype="*"`` (rmw_zenoh layout) matches any type and hash (a subscription); topic
    may itself be a key expression (``**/coopdiag/estimate``).

    >>> data_key("/r0/odom", "nav_msgs/msg/Odometry")
    'r0/odom'
    >>> data_key("/r0/odom", "*", KeyLayout("rmw_zenoh", 3))
    '3/r0/odom/*/*'
    """
    key = topic.strip("/") if "*" in topic else topic_key(topic)
    if layout.name == "bridge":
        return key
    if msgtype == "*":
        return f"{int(layout.domain_id)}/{key}/*/*"
    return f"{int(layout.domain_id)}/{key}/{_dds_type(msgtype)}/{_type_hash(msgtype)}"


def topic_of(key: str, layout: KeyLayout = BRIDGE) -> str:
    """The bridge key (topic without leading slash) of a received ``key``: the inverse of
    :func:`data_key` (rmw_zenoh: the domain and the type/hash chunks dropped)."""
    if layout.name == "bridge":
        return key
    parts = key.split("/")
    if len(parts) < 4 or parts[0] != str(int(layout.domain_id)):
        raise LogFormatError(f"live: key {key!r} is not an rmw_zenoh data key of domain "
                             f"{layout.domain_id} (<domain>/<topic>/<type>/<hash>)")
    return "/".join(parts[1:-2])


@dataclass(frozen=True)
class Attachment:
    """rmw_zenoh's per-sample attachment: publisher sequence number (from 1), source
    timestamp (ns since the epoch), the publisher's 16-byte gid."""

    sequence_number: int
    source_timestamp: int
    source_gid: bytes


_ATTACHMENT = struct.Struct("<qq16s")


def encode_attachment(att: Attachment) -> bytes:
    """The attachment bytes as rmw_zenoh_cpp writes them (zenoh-ext serializer: int64,
    int64 little-endian, then the gid as a fixed 16-byte array, no length prefix)."""
    if len(att.source_gid) != 16:
        raise LogFormatError(f"live: a source gid has 16 bytes, not {len(att.source_gid)}")
    return _ATTACHMENT.pack(int(att.sequence_number), int(att.source_timestamp),
                            bytes(att.source_gid))


def decode_attachment(data: bytes) -> Attachment:
    """Inverse of :func:`encode_attachment`.

    Raises
    ------
    LogFormatError
        Not 32 bytes.
    """
    if len(data) != _ATTACHMENT.size:
        raise LogFormatError(f"live: an rmw_zenoh attachment has {_ATTACHMENT.size} bytes, "
                             f"not {len(data)}")
    seq, ts, gid = _ATTACHMENT.unpack(data)
    return Attachment(seq, ts, gid)


def robot_keys(entry: RobotEntry) -> dict[str, str]:
    """The keys of one robot's streams: ``odom``, ``cmd``, ``imu``, ``ranges`` (docstring table)."""
    tp = entry.topics
    defaults = {"odom": "odom", "cmd": "cmd_vel", "imu": "imu", "ranges": "uwb_range"}
    return {k: topic_key(getattr(tp, k) or f"{entry.name}/{d}") for k, d in defaults.items()}


def estimate_key(robot: str) -> str:
    """Key of a robot's shared estimate: ``<robot>/coopdiag/estimate``."""
    return topic_key(f"{robot}/coopdiag/estimate")
