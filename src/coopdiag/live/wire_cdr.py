"""The CDR layer of the live wire format: the ROS 2 message types, serializing and
deserializing them (``rosbags``' serde, the store the bag writer uses) and building
their common parts (stamps, headers, vectors, yaw quaternions); the format:
:mod:`coopdiag.live.wire`."""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coopdiag.errors import LogFormatError
from coopdiag.io.logs.rosbag import builtin_typestore

__all__ = [
    "DIAG_ARRAY",
    "IMU",
    "JOINT_STATE",
    "ODOMETRY",
    "POSE_COV",
    "RANGE",
    "TWIST",
    "TWIST_STAMPED",
    "decode",
    "header_time",
    "ros_header",
    "ros_quaternion",
    "ros_stamp",
    "ros_store",
    "ros_type",
    "ros_vector3",
    "sec_nsec",
    "serialize",
    "yaw_of",
    "yaw_of_xyzw",
]

FloatArray = NDArray[np.float64]

ODOMETRY = "nav_msgs/msg/Odometry"
JOINT_STATE = "sensor_msgs/msg/JointState"
TWIST = "geometry_msgs/msg/Twist"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
IMU = "sensor_msgs/msg/Imu"
RANGE = "uwb_ros/msg/RangeStamped"
POSE_COV = "geometry_msgs/msg/PoseWithCovarianceStamped"
DIAG_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"


@lru_cache(maxsize=1)
def ros_store() -> Any:
    """The type store of every payload (ROS 2 Humble plus coopdiag's definitions), built once."""
    return builtin_typestore(True)


def ros_type(name: str) -> Any:
    """The message class ``name`` of the store (``ros_type(ODOMETRY)(header=..., ...)``)."""
    return ros_store().types[name]


def serialize(msg: Any, msgtype: str) -> bytes:
    """``msg`` as CDR bytes of ``msgtype``."""
    return bytes(ros_store().serialize_cdr(msg, msgtype))


def decode(payload: bytes, msgtype: str) -> Any:
    """Deserialize ``payload`` as the CDR message ``msgtype`` (no other decoder is ever used).

    Raises
    ------
    LogFormatError
        The bytes are not a ``msgtype`` message.
    """
    try:
        return ros_store().deserialize_cdr(payload, msgtype)
    except Exception as exc:  # rosbags raises assorted errors on truncated/garbled input
        raise LogFormatError(
            f"live: a payload of {len(payload)} bytes is not a CDR {msgtype} message "
            f"({type(exc).__name__}: {exc}); check that the publisher uses this type"
        ) from exc


def sec_nsec(t: float) -> tuple[int, int]:
    """``t`` (s) as ROS 2 ``(sec, nanosec)``, the nanoseconds rounded and kept below 1 s."""
    sec = math.floor(t)
    return int(sec), int(min(round((t - sec) * 1e9), 999_999_999))


def ros_stamp(t: float) -> Any:
    """A ``builtin_interfaces/msg/Time`` of ``t`` (s)."""
    sec, nsec = sec_nsec(t)
    return ros_type("builtin_interfaces/msg/Time")(sec=sec, nanosec=nsec)


def ros_header(t: float, frame: str) -> Any:
    """A ``std_msgs/msg/Header`` stamped ``t`` (s) in ``frame``."""
    return ros_type("std_msgs/msg/Header")(stamp=ros_stamp(t), frame_id=frame)


def header_time(header: Any) -> float:
    """The stamp of a message header, in seconds."""
    return float(header.stamp.sec) + 1e-9 * float(header.stamp.nanosec)


def ros_vector3(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Any:
    """A ``geometry_msgs/msg/Vector3``."""
    return ros_type("geometry_msgs/msg/Vector3")(x=float(x), y=float(y), z=float(z))


def ros_quaternion(yaw: float) -> Any:
    """The ``geometry_msgs/msg/Quaternion`` of a rotation by ``yaw`` about z."""
    return ros_type("geometry_msgs/msg/Quaternion")(x=0.0, y=0.0, z=math.sin(yaw / 2),
                                              w=math.cos(yaw / 2))


def yaw_of(q: Any) -> float:
    """The yaw (rad) of a ``geometry_msgs/msg/Quaternion``."""
    return yaw_of_xyzw(q.x, q.y, q.z, q.w)


def yaw_of_xyzw(x: float, y: float, z: float, w: float) -> float:
    """The yaw (rad) of the quaternion ``(x, y, z, w)``."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
