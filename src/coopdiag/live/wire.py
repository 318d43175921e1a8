"""The live wire format: ROS 2 messages, CDR-serialized, on zenoh-bridge-ros2dds keys.

Every payload is a CDR-serialized ROS 2 message (``rosbags``' serde, the ROS 2 Humble store
plus :data:`coopdiag.io.logs.adapters.DEFINITIONS`, the same store the bag writer uses), so
a ROS 2 node reached through ``zenoh-bridge-ros2dds`` reads and writes the same bytes. A
ROS 2 topic ``/r0/odom`` is the key ``r0/odom`` (the topic without its leading slash, as
the bridge maps topics by default); the opt-in rmw_zenoh layout (:class:`KeyLayout`,
:func:`data_key`) puts the same payloads on rmw_zenoh_cpp's keys instead. The mapping
(docs/live.md):

==============================  ==============================  ===============================
stream                          key                             ROS 2 type
==============================  ==============================  ===============================
odometry                        team ``odom`` topic             ``nav_msgs/msg/Odometry``
                                (default ``<robot>/odom``)
commands                        team ``cmd`` topic              ``sensor_msgs/msg/JointState``
                                (default ``<robot>/cmd_vel``)   (efforts),
                                                                ``geometry_msgs/msg/Twist`` or
                                                                ``TwistStamped``
IMU                             team ``imu`` topic              ``sensor_msgs/msg/Imu``
                                (default ``<robot>/imu``)
ranges                          team ``ranges`` topic           ``uwb_ros/msg/RangeStamped``
                                (default ``<robot>/uwb_range``)
shared estimate                 ``<robot>/coopdiag/estimate``   ``geometry_msgs/msg/``
                                                                ``PoseWithCovarianceStamped``
diagnosis                       ``diagnostics``                 ``diagnostic_msgs/msg/``
                                                                ``DiagnosticArray``
==============================  ==============================  ===============================

A shared estimate's ``header.frame_id`` is ``map;seq=<n>;trusted=<0|1>[;v=<vx>,<vy>,<wz>]``
(ROS 2 messages have no sequence number, the message no velocity: ``v`` is the world-frame
velocity and yaw rate, ``repr`` floats, absent when unknown); a plain frame id (a foreign
publisher) decodes as untrusted, which an agent does not use. The pose covariance (row-major
6x6 over x, y, z, roll, pitch, yaw) holds the (x, y, yaw) block. A diagnosis is one
``DiagnosticStatus`` per robot (name ``coopdiag/<robot>``, ``hardware_id`` the robot, level
OK/WARN/ERROR) whose ``values`` carry ``t``, ``x``, ``y``, ``yaw``, ``position_sigma``,
``f_hat_<j>``, ``alarm_<j>``, ``isolated``, ``neighbours_used``, ``neighbours_stale``,
``warnings`` (numbers as ``repr(float)``, lists comma-separated, warnings separated by ``" |
"``).

Nothing is ever decoded with pickle: a payload is parsed as the named CDR type or refused
with :class:`~coopdiag.errors.LogFormatError`. The streams an agent receives are read by
:mod:`coopdiag.live.fastcdr` (the same values as ``rosbags``, 10-20 times faster); a
payload it cannot vouch for (big-endian, malformed, truncated) goes to ``rosbags``, which
decodes it or refuses it.

The format is written by job: the message types and CDR serde in
:mod:`~coopdiag.live.wire_cdr`, the keys and attachments in :mod:`~coopdiag.live.wire_keys`,
the robots' streams in :mod:`~coopdiag.live.wire_sensors`, the shared estimates and the
diagnosis in :mod:`~coopdiag.live.wire_diagnosis`; this module re-exports them all.
"""

from __future__ import annotations

from coopdiag.live.wire_cdr import DIAG_ARRAY as DIAG_ARRAY
from coopdiag.live.wire_cdr import IMU as IMU
from coopdiag.live.wire_cdr import JOINT_STATE as JOINT_STATE
from coopdiag.live.wire_cdr import (
    ODOMETRY,
    RANGE,
    decode,
)
from coopdiag.live.wire_cdr import POSE_COV as POSE_COV
from coopdiag.live.wire_cdr import TWIST as TWIST
from coopdiag.live.wire_cdr import TWIST_STAMPED as TWIST_STAMPED
from coopdiag.live.wire_diagnosis import (
    Diagnosis,
    Estimate,
    decode_diagnostics,
    decode_estimate,
    encode_diagnostics,
    encode_estimate,
)
from coopdiag.live.wire_keys import (
    BRIDGE,
    DIAGNOSTICS_KEY,
    Attachment,
    KeyLayout,
    data_key,
    decode_attachment,
    encode_attachment,
    estimate_key,
    robot_keys,
    topic_key,
    topic_of,
)
from coopdiag.live.wire_sensors import (
    command_type,
    decode_command,
    decode_imu,
    decode_odometry,
    decode_range,
    encode_command,
    encode_imu,
    encode_odometry,
    encode_range,
)

__all__ = [
    "BRIDGE",
    "DIAGNOSTICS_KEY",
    "ODOMETRY",
    "RANGE",
    "Attachment",
    "Diagnosis",
    "Estimate",
    "KeyLayout",
    "command_type",
    "data_key",
    "decode",
    "decode_attachment",
    "decode_command",
    "decode_diagnostics",
    "decode_estimate",
    "decode_imu",
    "decode_odometry",
    "decode_range",
    "encode_attachment",
    "encode_command",
    "encode_diagnostics",
    "encode_estimate",
    "encode_imu",
    "encode_odometry",
    "encode_range",
    "estimate_key",
    "robot_keys",
    "topic_key",
    "topic_of",
]
