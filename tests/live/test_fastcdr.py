"""The fast CDR readers against rosbags' deserializer (the independent truth).

For random messages of every type an agent receives (random strings of any length and
script, any float bit pattern, any stamp, sequences of any length, both byte orders), and
for every truncation and many random corruptions of them: a fast reader returns exactly
rosbags' values or declines (``Unsupported``), and ``wire.decode_*`` either returns
rosbags' values or raises ``LogFormatError`` exactly when rosbags refuses the payload.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from coopdiag.errors import LogFormatError
from coopdiag.live import fastcdr, wire, wire_cdr

STORE = wire_cdr.ros_store()
T = STORE.types
ALPHABET = [*"abcz09_/;=.,-", "é", "ß", "中", "😀", " "]


def _str(rng: np.random.Generator, n_max: int = 12) -> str:
    return "".join(rng.choice(ALPHABET, size=int(rng.integers(0, n_max + 1))))


def _f(rng: np.random.Generator) -> float:
    """Any float64: ordinary, huge, tiny, signed zero, inf, NaN with a payload."""
    k = int(rng.integers(0, 6))
    if k == 0:
        return float(struct.unpack("<d", rng.bytes(8))[0])  # any bit pattern
    if k == 1:
        return float(rng.choice([0.0, -0.0, math.inf, -math.inf, math.nan, 5e-324, 1e308]))
    return float(rng.normal(0.0, 10.0 ** int(rng.integers(-3, 4))))


def _header(rng: np.random.Generator) -> Any:
    stamp = T["builtin_interfaces/msg/Time"](sec=int(rng.integers(-2**31, 2**31)),
                                              nanosec=int(rng.integers(0, 2**32)))
    return T["std_msgs/msg/Header"](stamp=stamp, frame_id=_str(rng, 40))


def _vec(rng: np.random.Generator, name: str, fields: str) -> Any:
    return T[name](**{c: _f(rng) for c in fields})


def _arr(rng: np.random.Generator, n: int) -> np.ndarray:
    return np.array([_f(rng) for _ in range(n)])


def _pose(rng: np.random.Generator) -> Any:
    return T["geometry_msgs/msg/PoseWithCovariance"](
        pose=T["geometry_msgs/msg/Pose"](position=_vec(rng, "geometry_msgs/msg/Point", "xyz"),
                                         orientation=_vec(rng, "geometry_msgs/msg/Quaternion",
                                                          "xyzw")),
        covariance=_arr(rng, 36))


def _twist(rng: np.random.Generator) -> Any:
    return T["geometry_msgs/msg/Twist"](linear=_vec(rng, "geometry_msgs/msg/Vector3", "xyz"),
                                        angular=_vec(rng, "geometry_msgs/msg/Vector3", "xyz"))


def _t(h: Any) -> float:
    return float(h.stamp.sec) + 1e-9 * float(h.stamp.nanosec)


# type -> (random message, fast reader, the same values read from rosbags' object)
CASES: dict[str, tuple[Callable[[np.random.Generator], Any], Callable[[bytes], Any],
                       Callable[[Any], Any]]] = {
    wire.ODOMETRY: (
        lambda r: T[wire.ODOMETRY](header=_header(r), child_frame_id=_str(r), pose=_pose(r),
                                   twist=T["geometry_msgs/msg/TwistWithCovariance"](
                                       twist=_twist(r), covariance=_arr(r, 36))),
        fastcdr.odometry,
        lambda m: (_t(m.header), m.pose.pose.position.x, m.pose.pose.position.y,
                   m.pose.pose.orientation.x, m.pose.pose.orientation.y,
                   m.pose.pose.orientation.z, m.pose.pose.orientation.w,
                   m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.angular.z)),
    wire.POSE_COV: (
        lambda r: T[wire.POSE_COV](header=_header(r), pose=_pose(r)),
        fastcdr.estimate,
        lambda m: (_t(m.header), m.header.frame_id, (
            m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z,
            m.pose.pose.orientation.x, m.pose.pose.orientation.y, m.pose.pose.orientation.z,
            m.pose.pose.orientation.w, *m.pose.covariance.tolist()))),
    wire.IMU: (
        lambda r: T[wire.IMU](header=_header(r),
                              orientation=_vec(r, "geometry_msgs/msg/Quaternion", "xyzw"),
                              orientation_covariance=_arr(r, 9),
                              angular_velocity=_vec(r, "geometry_msgs/msg/Vector3", "xyz"),
                              angular_velocity_covariance=_arr(r, 9),
                              linear_acceleration=_vec(r, "geometry_msgs/msg/Vector3", "xyz"),
                              linear_acceleration_covariance=_arr(r, 9)),
        fastcdr.imu,
        lambda m: (_t(m.header), m.angular_velocity.z, m.linear_acceleration.x,
                   m.linear_acceleration.y)),
    wire.RANGE: (
        lambda r: T[wire.RANGE](header=_header(r), from_id=_str(r), to_id=_str(r),
                                range=_f(r), covariance=_f(r)),
        fastcdr.range_stamped,
        lambda m: (_t(m.header), m.from_id, m.to_id, m.range, m.covariance)),
    wire.JOINT_STATE: (
        lambda r: T[wire.JOINT_STATE](
            header=_header(r), name=[_str(r) for _ in range(int(r.integers(0, 5)))],
            position=_arr(r, int(r.integers(0, 4))), velocity=_arr(r, int(r.integers(0, 4))),
            effort=_arr(r, int(r.integers(0, 5)))),
        fastcdr.joint_state_efforts,
        lambda m: (_t(m.header), tuple(m.effort.tolist()))),
    wire.TWIST_STAMPED: (
        lambda r: T[wire.TWIST_STAMPED](header=_header(r), twist=_twist(r)),
        fastcdr.twist_stamped,
        lambda m: (_t(m.header), m.twist.linear.x, m.twist.linear.y, m.twist.angular.z)),
    wire.TWIST: (
        _twist, fastcdr.twist, lambda m: (m.linear.x, m.linear.y, m.angular.z)),
}


def _same(a: Any, b: Any) -> bool:
    """Equal, floats bit for bit (NaN payloads, signed zeros)."""
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float):
        return struct.pack("<d", a) == struct.pack("<d", b)
    return type(a) is type(b) and a == b


def _truth(msgtype: str, payload: bytes) -> Any:
    """rosbags' values, or None when rosbags refuses the payload."""
    try:
        m = STORE.deserialize_cdr(payload, msgtype)
    except Exception:
        return None
    return CASES[msgtype][2](m)


def _fast(msgtype: str, payload: bytes) -> Any:
    try:
        return CASES[msgtype][1](payload)
    except fastcdr.Unsupported:
        return None


def _corruptions(rng: np.random.Generator, b: bytes) -> list[bytes]:
    out = [b[:k] for k in range(len(b))]  # every truncation
    out += [b + rng.bytes(k) for k in (1, 3, 4, 8)]  # trailing bytes (<= 3 are allowed)
    for _ in range(60):
        x = bytearray(b)
        k = int(rng.integers(0, len(x)))
        mode = int(rng.integers(0, 3))
        if mode == 0:
            x[k] = int(rng.integers(0, 256))
        elif mode == 1 and k + 4 <= len(x):  # a wrong length word, small or huge
            x[k:k + 4] = struct.pack("<I", int(rng.choice([0, 1, 2, 7, 2**31, 2**32 - 1])))
        else:
            x[k:k] = rng.bytes(int(rng.integers(1, 5)))  # an inserted run of bytes
        out.append(bytes(x))
    return out


@pytest.mark.parametrize("msgtype", list(CASES))
def test_fast_reader_agrees_with_rosbags_on_random_messages(msgtype: str) -> None:
    rng = np.random.default_rng(len(msgtype))
    make = CASES[msgtype][0]
    for _ in range(40):
        msg = make(rng)
        le = bytes(STORE.serialize_cdr(msg, msgtype, little_endian=True))
        be = bytes(STORE.serialize_cdr(msg, msgtype, little_endian=False))
        truth = _truth(msgtype, le)
        assert truth is not None
        assert _same(_fast(msgtype, le), truth)
        assert _fast(msgtype, be) is None  # big-endian: left to rosbags
        assert _same(_truth(msgtype, be), truth)


@pytest.mark.parametrize("msgtype", list(CASES))
def test_fast_reader_never_accepts_what_rosbags_reads_differently(msgtype: str) -> None:
    """Every truncation and random corruption: the fast reader declines, or gives exactly
    rosbags' values (a corruption inside a float is still a valid message)."""
    rng = np.random.default_rng(7 + len(msgtype))
    make = CASES[msgtype][0]
    declined = accepted = 0
    for _ in range(4):
        le = bytes(STORE.serialize_cdr(make(rng), msgtype, little_endian=True))
        for bad in _corruptions(rng, le):
            fast, truth = _fast(msgtype, bad), _truth(msgtype, bad)
            if fast is None:
                declined += 1
            else:
                accepted += 1
                assert truth is not None and _same(fast, truth), (msgtype, bad)
    assert declined > 0 and accepted > 0  # both branches exercised


DECODERS: dict[str, Callable[[bytes], Any]] = {
    wire.ODOMETRY: wire.decode_odometry,
    wire.IMU: wire.decode_imu,
    wire.RANGE: wire.decode_range,
    wire.JOINT_STATE: lambda p: wire.decode_command(p, wire.JOINT_STATE),
    wire.POSE_COV: lambda p: wire.decode_estimate(p, "r1"),
}


@pytest.mark.parametrize("msgtype", list(DECODERS))
def test_wire_decoders_refuse_exactly_what_rosbags_refuses(msgtype: str) -> None:
    rng = np.random.default_rng(3 + len(msgtype))
    le = bytes(STORE.serialize_cdr(CASES[msgtype][0](rng), msgtype, little_endian=True))
    for bad in _corruptions(rng, le)[::3]:
        truth = _truth(msgtype, bad)
        if truth is None:
            with pytest.raises(LogFormatError, match=msgtype):
                DECODERS[msgtype](bad)
        else:
            DECODERS[msgtype](bad)  # decodes (the values: the tests above)


def test_wire_decoders_give_rosbags_values_through_the_fast_path() -> None:
    rng = np.random.default_rng(5)
    for _ in range(20):
        m = CASES[wire.ODOMETRY][0](rng)
        le = bytes(STORE.serialize_cdr(m, wire.ODOMETRY))
        be = bytes(STORE.serialize_cdr(m, wire.ODOMETRY, little_endian=False))
        for a, b in zip(wire.decode_odometry(le), wire.decode_odometry(be), strict=True):
            np.testing.assert_array_equal(a, b)  # fast (LE) and rosbags (BE) paths agree
        m = CASES[wire.POSE_COV][0](rng)
        ea = wire.decode_estimate(bytes(STORE.serialize_cdr(m, wire.POSE_COV)), "r1")
        eb = wire.decode_estimate(bytes(STORE.serialize_cdr(m, wire.POSE_COV,
                                                            little_endian=False)), "r1")
        assert (ea.t, ea.seq, ea.trusted) == (eb.t, eb.seq, eb.trusted)
        np.testing.assert_array_equal(ea.pose, eb.pose)
        np.testing.assert_array_equal(ea.cov, eb.cov)


def _rosbags_estimate(est: wire.Estimate, frame: str) -> bytes:
    """The old encoder, through rosbags' serializer (the reference)."""
    cov6 = np.zeros((6, 6))
    cov6[np.ix_((0, 1, 5), (0, 1, 5))] = est.cov
    sec = math.floor(est.t)
    stamp = T["builtin_interfaces/msg/Time"](
        sec=int(sec), nanosec=int(min(round((est.t - sec) * 1e9), 999_999_999)))
    yaw = float(est.pose[2])
    msg = T[wire.POSE_COV](
        header=T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame),
        pose=T["geometry_msgs/msg/PoseWithCovariance"](
            pose=T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=float(est.pose[0]),
                                                      y=float(est.pose[1]), z=0.0),
                orientation=T["geometry_msgs/msg/Quaternion"](
                    x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))),
            covariance=cov6.reshape(36)))
    return bytes(STORE.serialize_cdr(msg, wire.POSE_COV, little_endian=True))


def _finite(rng: np.random.Generator) -> float:
    v = _f(rng)
    return v if math.isfinite(v) and abs(v) < 1e300 else 0.5


def test_estimate_writer_is_rosbags_byte_for_byte() -> None:
    """Any finite pose (an agent only shares finite ones), any covariance bits."""
    rng = np.random.default_rng(21)
    for k in range(60):
        vel = None if k % 3 == 0 else np.array([_f(rng), _f(rng), _f(rng)])
        est = wire.Estimate("r1", float(rng.uniform(0, 2e9)) if k % 2 else abs(_finite(rng)) % 1e6,
                            int(rng.integers(0, 2**40)), np.array([_finite(rng) for _ in range(3)]),
                            np.array([[_f(rng) for _ in range(3)] for _ in range(3)]),
                            bool(k % 2), vel)
        frame = _str(rng, 8)
        tag = f"{frame};seq={est.seq};trusted={int(est.trusted)}" + (
            "" if vel is None else ";v=" + ",".join(repr(float(v)) for v in vel))
        assert wire.encode_estimate(est, frame) == _rosbags_estimate(est, tag)


def test_diagnostics_writer_is_rosbags_byte_for_byte() -> None:
    rng = np.random.default_rng(22)
    for _ in range(40):
        statuses = []
        for _ in range(int(rng.integers(0, 4))):
            values = [T["diagnostic_msgs/msg/KeyValue"](key=_str(rng, 9), value=_str(rng, 30))
                      for _ in range(int(rng.integers(0, 6)))]
            statuses.append(T["diagnostic_msgs/msg/DiagnosticStatus"](
                level=int(rng.integers(0, 4)), name=_str(rng), message=_str(rng, 40),
                hardware_id=_str(rng, 5), values=values))
        sec, nsec = int(rng.integers(0, 2**31)), int(rng.integers(0, 10**9))
        frame = _str(rng, 3)
        msg = T[wire.DIAG_ARRAY](header=T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id=frame),
            status=statuses)
        ref = bytes(STORE.serialize_cdr(msg, wire.DIAG_ARRAY, little_endian=True))
        got = fastcdr.write_diagnostics(sec, nsec, frame, [
            (s.level, s.name, s.message, s.hardware_id, [(v.key, v.value) for v in s.values])
            for s in statuses])
        assert got == ref
