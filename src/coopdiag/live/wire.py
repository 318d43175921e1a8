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
"""

from __future__ import annotations

import math
import re
import struct
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from coopdiag.errors import LogFormatError
from coopdiag.io.logs.rosbag import builtin_typestore
from coopdiag.live import fastcdr
from coopdiag.logs.team import RobotEntry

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

FloatArray = NDArray[np.float64]

ODOMETRY = "nav_msgs/msg/Odometry"
JOINT_STATE = "sensor_msgs/msg/JointState"
TWIST = "geometry_msgs/msg/Twist"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
IMU = "sensor_msgs/msg/Imu"
RANGE = "uwb_ros/msg/RangeStamped"
POSE_COV = "geometry_msgs/msg/PoseWithCovarianceStamped"
DIAG_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
#: key of the team's diagnosis (ROS 2 topic ``/diagnostics``)
DIAGNOSTICS_KEY = "diagnostics"
_FRAME = re.compile(r"^(?P<frame>[^;]*);seq=(?P<seq>\d+);trusted=(?P<trusted>[01])"
                    r"(?:;v=(?P<v>[^;]+))?$")
_TWIST_SIZE = 4 + 6 * 8  # CDR header + six float64
_POSE_IDX = (0, 1, 5)  # x, y, yaw in the 6x6 (x, y, z, roll, pitch, yaw) covariance


@lru_cache(maxsize=1)
def _store() -> Any:
    return builtin_typestore(True)


def _T(name: str) -> Any:
    return _store().types[name]


def _ser(msg: Any, msgtype: str) -> bytes:
    return bytes(_store().serialize_cdr(msg, msgtype))


def decode(payload: bytes, msgtype: str) -> Any:
    """Deserialize ``payload`` as the CDR message ``msgtype`` (no other decoder is ever used).

    Raises
    ------
    LogFormatError
        The bytes are not a ``msgtype`` message.
    """
    try:
        return _store().deserialize_cdr(payload, msgtype)
    except Exception as exc:  # rosbags raises assorted errors on truncated/garbled input
        raise LogFormatError(
            f"live: a payload of {len(payload)} bytes is not a CDR {msgtype} message "
            f"({type(exc).__name__}: {exc}); check that the publisher uses this type"
        ) from exc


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
        return str(_store().hash_rihs01(msgtype))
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


def _sec_nsec(t: float) -> tuple[int, int]:
    sec = math.floor(t)
    return int(sec), int(min(round((t - sec) * 1e9), 999_999_999))


def _stamp_of(t: float) -> Any:
    sec, nsec = _sec_nsec(t)
    return _T("builtin_interfaces/msg/Time")(sec=sec, nanosec=nsec)


def _header(t: float, frame: str) -> Any:
    return _T("std_msgs/msg/Header")(stamp=_stamp_of(t), frame_id=frame)


def _t(header: Any) -> float:
    return float(header.stamp.sec) + 1e-9 * float(header.stamp.nanosec)


def _vec(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Any:
    return _T("geometry_msgs/msg/Vector3")(x=float(x), y=float(y), z=float(z))


def _quat(yaw: float) -> Any:
    return _T("geometry_msgs/msg/Quaternion")(x=0.0, y=0.0, z=math.sin(yaw / 2),
                                              w=math.cos(yaw / 2))


def _yaw(q: Any) -> float:
    return _yaw4(q.x, q.y, q.z, q.w)


def _yaw4(x: float, y: float, z: float, w: float) -> float:
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def encode_odometry(robot: str, t: float, pose: FloatArray, twist: FloatArray) -> bytes:
    """``nav_msgs/msg/Odometry``: pose (x, y, yaw) in ``<robot>/odom``, body twist (vx, vy, wz)."""
    T = _T
    msg = T(ODOMETRY)(
        header=_header(t, f"{robot}/odom"), child_frame_id=f"{robot}/base_link",
        pose=T("geometry_msgs/msg/PoseWithCovariance")(
            pose=T("geometry_msgs/msg/Pose")(
                position=T("geometry_msgs/msg/Point")(x=float(pose[0]), y=float(pose[1]), z=0.0),
                orientation=_quat(float(pose[2]))),
            covariance=np.zeros(36)),
        twist=T("geometry_msgs/msg/TwistWithCovariance")(
            twist=T(TWIST)(linear=_vec(twist[0], twist[1]), angular=_vec(z=twist[2])),
            covariance=np.zeros(36)))
    return _ser(msg, ODOMETRY)


def decode_odometry(payload: bytes) -> tuple[float, FloatArray, FloatArray]:
    """``(t, pose (3,), twist (3,))`` of an Odometry payload."""
    try:
        t, x, y, qx, qy, qz, qw, vx, vy, wz = fastcdr.odometry(payload)
    except fastcdr.Unsupported:
        m = decode(payload, ODOMETRY)
        p, tw = m.pose.pose, m.twist.twist
        return (_t(m.header), np.array([p.position.x, p.position.y, _yaw(p.orientation)]),
                np.array([tw.linear.x, tw.linear.y, tw.angular.z]))
    return t, np.array([x, y, _yaw4(qx, qy, qz, qw)]), np.array([vx, vy, wz])


def encode_command(robot: str, t: float, u: FloatArray, kind: str) -> tuple[bytes, str]:
    """A command: ``"effort"`` as JointState efforts, ``"twist"`` as TwistStamped (vx, vy, wz).

    Returns
    -------
    (bytes, str)
        Payload and its ROS 2 type.
    """
    if kind == "effort":
        k = len(u)
        msg = _T(JOINT_STATE)(header=_header(t, f"{robot}/base_link"),
                              name=[f"wheel_{j}" for j in range(k)], position=np.zeros(0),
                              velocity=np.zeros(0), effort=np.asarray(u, dtype=np.float64))
        return _ser(msg, JOINT_STATE), JOINT_STATE
    msg = _T(TWIST_STAMPED)(header=_header(t, f"{robot}/base_link"),
                            twist=_T(TWIST)(linear=_vec(u[0], u[1]), angular=_vec(z=u[2])))
    return _ser(msg, TWIST_STAMPED), TWIST_STAMPED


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
        return _t(m.header), np.asarray(m.effort, dtype=np.float64).copy()
    tw = m if msgtype == TWIST else m.twist
    t = None if msgtype == TWIST else _t(m.header)
    return t, np.array([tw.linear.x, tw.linear.y, tw.angular.z])


def encode_imu(robot: str, t: float, gyro_z: float, ax: float, ay: float) -> bytes:
    """``sensor_msgs/msg/Imu``: yaw rate and body acceleration (orientation not given)."""
    zero = np.zeros(9)
    msg = _T(IMU)(header=_header(t, f"{robot}/imu_link"), orientation=_quat(0.0),
                  orientation_covariance=np.r_[-1.0, np.zeros(8)],
                  angular_velocity=_vec(z=gyro_z), angular_velocity_covariance=zero,
                  linear_acceleration=_vec(ax, ay), linear_acceleration_covariance=zero)
    return _ser(msg, IMU)


def decode_imu(payload: bytes) -> tuple[float, float, float, float]:
    """``(t, gyro_z, ax, ay)`` of an Imu payload."""
    try:
        return fastcdr.imu(payload)
    except fastcdr.Unsupported:
        pass
    m = decode(payload, IMU)
    return (_t(m.header), float(m.angular_velocity.z), float(m.linear_acceleration.x),
            float(m.linear_acceleration.y))


def encode_range(robot: str, t: float, from_id: str, to_id: str, distance: float,
                 variance: float) -> bytes:
    """``uwb_ros/msg/RangeStamped``: ``from_id -> to_id`` (node ids), metres, m²."""
    msg = _T(RANGE)(header=_header(t, f"{robot}/uwb"), from_id=str(from_id), to_id=str(to_id),
                    range=float(distance), covariance=float(variance))
    return _ser(msg, RANGE)


def decode_range(payload: bytes) -> tuple[float, str, str, float, float]:
    """``(t, from_id, to_id, range, variance)`` of a RangeStamped payload."""
    try:
        return fastcdr.range_stamped(payload)
    except fastcdr.Unsupported:
        pass
    m = decode(payload, RANGE)
    return _t(m.header), str(m.from_id), str(m.to_id), float(m.range), float(m.covariance)


@dataclass(frozen=True)
class Estimate:
    """A shared estimate as it travels (the fields of ``coopdiag.agents.SharedEstimate``)."""

    robot: str
    t: float
    seq: int
    pose: FloatArray
    cov: FloatArray
    trusted: bool
    velocity: FloatArray | None = None


def encode_estimate(est: Any, frame: str = "map") -> bytes:
    """``PoseWithCovarianceStamped`` of a shared estimate (any object with its fields)."""
    cov6 = np.zeros((6, 6))
    cov3 = np.asarray(est.cov, dtype=np.float64).reshape(3, 3)
    cov6[np.ix_(_POSE_IDX, _POSE_IDX)] = cov3
    tag = f"{frame};seq={int(est.seq)};trusted={int(bool(est.trusted))}"
    vel = getattr(est, "velocity", None)
    if vel is not None:
        tag += ";v=" + ",".join(repr(float(v)) for v in np.asarray(vel).ravel())
    yaw = float(est.pose[2])
    values = (float(est.pose[0]), float(est.pose[1]), 0.0, 0.0, 0.0, math.sin(yaw / 2),
              math.cos(yaw / 2), *cov6.reshape(36).tolist())
    return fastcdr.write_estimate(*_sec_nsec(float(est.t)), tag, values)


def decode_estimate(payload: bytes, robot: str) -> Estimate:
    """The :class:`Estimate` of ``robot`` (the key's robot) in a PoseWithCovarianceStamped.

    A frame id without coopdiag's ``;seq=..;trusted=..`` suffix gives ``seq = 0``,
    ``trusted = False``.
    """
    try:
        t, frame, v = fastcdr.estimate(payload)
        pose = np.array([v[0], v[1], _yaw4(v[3], v[4], v[5], v[6])])
        cov = np.array([[v[7 + 6 * i + j] for j in _POSE_IDX] for i in _POSE_IDX])
    except fastcdr.Unsupported:
        m = decode(payload, POSE_COV)
        t, frame, p = _t(m.header), str(m.header.frame_id), m.pose.pose
        pose = np.array([p.position.x, p.position.y, _yaw(p.orientation)])
        cov = np.asarray(m.pose.covariance, dtype=np.float64).reshape(6, 6)[
            np.ix_(_POSE_IDX, _POSE_IDX)].copy()
    fr = _FRAME.match(frame)
    vel = None
    if fr and fr["v"]:
        try:
            vel = np.array([float(v) for v in fr["v"].split(",")])
        except ValueError as exc:
            raise LogFormatError(f"live: estimate of {robot}: velocity {fr['v']!r} in "
                                 "frame_id is not three numbers") from exc
    return Estimate(robot=robot, t=t, seq=int(fr["seq"]) if fr else 0, pose=pose, cov=cov,
                    trusted=bool(fr and fr["trusted"] == "1"), velocity=vel)


@dataclass(frozen=True)
class Diagnosis:
    """One robot's diagnosis as it travels (``coopdiag.agents.AgentStatus`` plus its pose)."""

    robot: str
    t: float
    level: str
    message: str
    pose: FloatArray
    position_sigma: float
    fault_estimate: FloatArray
    alarms: NDArray[np.bool_]
    isolated: tuple[int, ...]
    neighbours_used: tuple[str, ...]
    neighbours_stale: tuple[str, ...]
    warnings: tuple[str, ...]
    trusted: bool = True


_LEVEL_BYTE = {"OK": 0, "WARN": 1, "ERROR": 2, "STALE": 3}
_BYTE_LEVEL = {v: k for k, v in _LEVEL_BYTE.items()}


def _split(s: str) -> tuple[str, ...]:
    return tuple(x for x in s.split(",") if x)


def encode_diagnostics(items: list[tuple[Any, FloatArray]], trusted: bool | None = None
                       ) -> bytes:
    """A DiagnosticArray, one status per ``(AgentStatus-like, pose (3,))`` item.

    ``trusted``: whether the pose passed the agent's checks (default: the items' own
    ``trusted`` attribute, else True).
    """
    statuses = []
    t_max = 0.0
    for st, pose in items:
        t_max = max(t_max, float(st.t))
        fh = np.asarray(st.fault_estimate, dtype=np.float64).ravel()
        al = np.asarray(st.alarms, dtype=bool).ravel()
        vals = [("t", repr(float(st.t))), ("x", repr(float(pose[0]))),
                ("y", repr(float(pose[1]))), ("yaw", repr(float(pose[2]))),
                ("position_sigma", repr(float(st.position_sigma))),
                ("trusted", "1" if (getattr(st, "trusted", True) if trusted is None
                                    else trusted) else "0")]
        vals += [(f"f_hat_{j}", repr(float(v))) for j, v in enumerate(fh)]
        vals += [(f"alarm_{j}", "1" if v else "0") for j, v in enumerate(al)]
        vals += [("isolated", ",".join(str(int(i)) for i in st.isolated)),
                 ("neighbours_used", ",".join(st.neighbours_used)),
                 ("neighbours_stale", ",".join(st.neighbours_stale)),
                 ("warnings", " | ".join(st.warnings))]
        statuses.append((_LEVEL_BYTE[st.level], f"coopdiag/{st.robot}", str(st.message),
                         str(st.robot), vals))
    return fastcdr.write_diagnostics(*_sec_nsec(t_max), "", statuses)


def decode_diagnostics(payload: bytes) -> list[Diagnosis]:
    """The coopdiag statuses of a DiagnosticArray (statuses not named ``coopdiag/...`` skipped).

    Raises
    ------
    LogFormatError
        Not a DiagnosticArray, or a coopdiag status with a missing or malformed value.
    """
    m = decode(payload, DIAG_ARRAY)
    out = []
    for s in m.status:
        if not str(s.name).startswith("coopdiag/"):
            continue
        v = {str(kv.key): str(kv.value) for kv in s.values}
        try:
            m_act = sum(1 for k in v if k.startswith("f_hat_"))
            out.append(Diagnosis(
                robot=str(s.hardware_id), t=float(v["t"]),
                level=_BYTE_LEVEL[int(s.level)], message=str(s.message),
                pose=np.array([float(v["x"]), float(v["y"]), float(v["yaw"])]),
                position_sigma=float(v["position_sigma"]),
                fault_estimate=np.array([float(v[f"f_hat_{j}"]) for j in range(m_act)]),
                alarms=np.array([v[f"alarm_{j}"] == "1" for j in range(m_act)], dtype=bool),
                isolated=tuple(int(i) for i in _split(v["isolated"])),
                neighbours_used=_split(v["neighbours_used"]),
                neighbours_stale=_split(v["neighbours_stale"]),
                warnings=tuple(w for w in v["warnings"].split(" | ") if w),
                trusted=v.get("trusted", "1") == "1"))
        except (KeyError, ValueError) as exc:
            raise LogFormatError(f"live: diagnostics status {s.name!r} is malformed ({exc}); "
                                 "it must carry the values listed in docs/live.md") from exc
    return out
