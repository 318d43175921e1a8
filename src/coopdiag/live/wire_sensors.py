"""The robots' own streams on the live wire: odometry, commands (wheel efforts or
twists), IMU and UWB ranges, encoded and decoded as their ROS 2 messages (the fast
decoders of :mod:`coopdiag.live.fastcdr` first; the mapping: :mod:`coopdiag.live.wire`)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from coopdiag.live import fastcdr
from coopdiag.live.wire_cdr import (
    IMU,
    JOINT_STATE,
    ODOMETRY,
    RANGE,
    TWIST,
    TWIST_STAMPED,
    decode,
    header_time,
    ros_header,
    ros_quaternion,
    ros_type,
    ros_vector3,
    serialize,
    yaw_of,
    yaw_of_xyzw,
)

__all__ = [
    "command_type",
    "decode_command",
    "decode_imu",
    "decode_odometry",
    "decode_range",
    "encode_command",
    "encode_imu",
    "encode_odometry",
    "encode_range",
]

FloatArray = NDArray[np.float64]

_TWIST_SIZE = 4 + 6 * 8  # CDR header + six float64


def encode_odometry(robot: str, t: float, pose: FloatArray, twist: FloatArray) -> bytes:
    """``nav_msgs/msg/Odometry``: pose (x, y, yaw) in ``<robot>/odom``, body twist (vx, vy, wz)."""
    T = ros_type
    msg = T(ODOMETRY)(
        header=ros_header(t, f"{robot}/odom"), child_frame_id=f"{robot}/base_link",
        pose=T("geometry_msgs/msg/PoseWithCovariance")(
            pose=T("geometry_msgs/msg/Pose")(
                position=T("geometry_msgs/msg/Point")(x=float(pose[0]), y=float(pose[1]), z=0.0),
                orientation=ros_quaternion(float(pose[2]))),
            covariance=np.zeros(36)),
        twist=T("geometry_msgs/msg/TwistWithCovariance")(
            twist=T(TWIST)(linear=ros_vector3(twist[0], twist[1]), angular=ros_vector3(z=twist[2])),
            covariance=np.zeros(36)))
    return serialize(msg, ODOMETRY)


def decode_odometry(payload: bytes) -> tuple[float, FloatArray, FloatArray]:
    """``(t, pose (3,), twist (3,))`` of an Odometry payload."""
    try:
        t, x, y, qx, qy, qz, qw, vx, vy, wz = fastcdr.odometry(payload)
    except fastcdr.Unsupported:
        m = decode(payload, ODOMETRY)
        p, tw = m.pose.pose, m.twist.twist
        pose = np.array([p.position.x, p.position.y, yaw_of(p.orientation)])
        return header_time(m.header), pose, np.array([tw.linear.x, tw.linear.y, tw.angular.z])
    return t, np.array([x, y, yaw_of_xyzw(qx, qy, qz, qw)]), np.array([vx, vy, wz])


def encode_command(robot: str, t: float, u: FloatArray, kind: str) -> tuple[bytes, str]:
    """A command: ``"effort"`` as JointState efforts, ``"twist"`` as TwistStamped (vx, vy, wz).

    Returns
    -------
    (bytes, str)
        Payload and its ROS 2 type.
    """
    if kind == "effort":
        k = len(u)
        msg = ros_type(JOINT_STATE)(header=ros_header(t, f"{robot}/base_link"),
                              name=[f"wheel_{j}" for j in range(k)], position=np.zeros(0),
                              velocity=np.zeros(0), effort=np.asarray(u, dtype=np.float64))
        return serialize(msg, JOINT_STATE), JOINT_STATE
    twist = ros_type(TWIST)(linear=ros_vector3(u[0], u[1]), angular=ros_vector3(z=u[2]))
    msg = ros_type(TWIST_STAMPED)(header=ros_header(t, f"{robot}/base_link"), twist=twist)
    return serialize(msg, TWIST_STAMPED), TWIST_STAMPED


def command_type(payload: bytes, model: str) -> str:
    """The command type of ``payload`` for a robot ``model``: the dynamic models take efforts
    (JointState); the kinematic ones Twist (52 bytes: a plain ``cmd_vel``) or TwistStamped.
    The kind's dynamics come from :func:`coopdiag.models.registry.robot_kind`."""
    if _dynamic(model):
        return JOINT_STATE
    return TWIST if len(payload) == _TWIST_SIZE else TWIST_STAMPED


@lru_cache(maxsize=64)
def _dynamic(model: str) -> bool:
    from coopdiag.models.registry import robot_kind

    return robot_kind(model).dynamics == "dynamic"



def decode_command(payload: bytes, msgtype: str) -> tuple[float | None, FloatArray]:
    """``(t or None, u)`` of a command payload of type ``msgtype`` (Twist has no stamp)."""
    try:
        if msgtype == TWIST:
            return None, np.array(fastcdr.twist(payload))
        if msgtype == JOINT_STATE:
            ts, eff = fastcdr.joint_state_efforts(payload)
            return ts, np.array(eff, dtype=np.float64)
        if msgtype == TWIST_STAMPED:
            ts, vx, vy, wz = fastcdr.twist_stamped(payload)
            return ts, np.array([vx, vy, wz])
    except fastcdr.Unsupported:
        pass
    m = decode(payload, msgtype)
    if msgtype == JOINT_STATE:
        return header_time(m.header), np.asarray(m.effort, dtype=np.float64).copy()
    tw = m if msgtype == TWIST else m.twist
    t = None if msgtype == TWIST else header_time(m.header)
    return t, np.array([tw.linear.x, tw.linear.y, tw.angular.z])


def encode_imu(robot: str, t: float, gyro_z: float, ax: float, ay: float) -> bytes:
    """``sensor_msgs/msg/Imu``: yaw rate and body acceleration (orientation not given)."""
    zero = np.zeros(9)
    msg = ros_type(IMU)(header=ros_header(t, f"{robot}/imu_link"), orientation=ros_quaternion(0.0),
                  orientation_covariance=np.r_[-1.0, np.zeros(8)],
                  angular_velocity=ros_vector3(z=gyro_z), angular_velocity_covariance=zero,
                  linear_acceleration=ros_vector3(ax, ay), linear_acceleration_covariance=zero)
    return serialize(msg, IMU)


def decode_imu(payload: bytes) -> tuple[float, float, float, float]:
    """``(t, gyro_z, ax, ay)`` of an Imu payload."""
    try:
        return fastcdr.imu(payload)
    except fastcdr.Unsupported:
        pass
    m = decode(payload, IMU)
    return (header_time(m.header), float(m.angular_velocity.z), float(m.linear_acceleration.x),
            float(m.linear_acceleration.y))


def encode_range(robot: str, t: float, from_id: str, to_id: str, distance: float,
                 variance: float) -> bytes:
    """``uwb_ros/msg/RangeStamped``: ``from_id -> to_id`` (node ids), metres, m²."""
    msg = ros_type(RANGE)(header=ros_header(t, f"{robot}/uwb"), from_id=str(from_id),
                          to_id=str(to_id), range=float(distance), covariance=float(variance))
    return serialize(msg, RANGE)


def decode_range(payload: bytes) -> tuple[float, str, str, float, float]:
    """``(t, from_id, to_id, range, variance)`` of a RangeStamped payload."""
    try:
        return fastcdr.range_stamped(payload)
    except fastcdr.Unsupported:
        pass
    m = decode(payload, RANGE)
    return header_time(m.header), str(m.from_id), str(m.to_id), float(m.range), float(m.covariance)
