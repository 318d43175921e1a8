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
from coopdiag.live import fastcdr, wire

STORE = wire._store()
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
