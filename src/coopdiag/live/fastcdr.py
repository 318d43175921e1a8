"""Fast CDR readers of the fixed-layout messages an agent receives (docs/live.md, "Cost").

``rosbags``' deserializer builds one Python object per nested message (Header, Time, Pose,
Point, Quaternion, ...) and costs 30-50 µs per message; an agent receives ~700 messages/s.
These readers take the few fields the agent uses straight from the bytes at offsets
computed from the message's strings, with ``struct``. They follow ``rosbags``' CDR rules
exactly (alignment relative to the end of the 4-byte encapsulation header, strings with a
length that counts their NUL terminator, ``size`` checks of sequences, at most 3 trailing
bytes) and accept only little-endian CDR.

The two messages an agent publishes (its estimate and its diagnosis) are written by
:func:`write_estimate` and :func:`write_diagnostics`, byte for byte what ``rosbags``'
serializer writes (tested on random values and strings).

Contract: a reader either returns exactly the values ``rosbags`` would give or raises
:class:`Unsupported`; :mod:`coopdiag.live.wire` then decodes the payload with ``rosbags``,
which returns its values or raises :class:`~coopdiag.errors.LogFormatError` (a malformed or
truncated payload is never read into a wrong value; ``tests/live/test_fastcdr.py`` checks
the two agree on random messages and on every truncation and random corruption of them).
Nothing is decoded with pickle.
"""

from __future__ import annotations

import struct
from typing import Any

__all__ = [
    "Unsupported",
    "estimate",
    "imu",
    "joint_state_efforts",
    "odometry",
    "range_stamped",
    "twist",
    "twist_stamped",
    "write_diagnostics",
    "write_estimate",
]

_LE = b"\x00\x01"
_U32 = struct.Struct("<I").unpack_from
_STAMP = struct.Struct("<iI").unpack_from
_F85 = struct.Struct("<85d").unpack_from  # Odometry: pose 7 + cov 36, twist 6 + cov 36
_F43 = struct.Struct("<43d").unpack_from  # PoseWithCovariance: pose 7 + cov 36
_F37 = struct.Struct("<37d").unpack_from  # Imu after its header
_F2 = struct.Struct("<2d").unpack_from
_F6 = struct.Struct("<6d").unpack_from
#: rosbags' Typestore default (sequences longer than this are refused)
MAX_SEQUENCE = 4294967295


class Unsupported(Exception):  # noqa: N818 - a signal to fall back, not an error
    """This reader cannot vouch for the payload: decode it with ``rosbags`` instead."""


def _string(b: bytes, p: int, n: int) -> tuple[str, int]:
    """The CDR string at relative offset ``p`` (4-aligned): (text, offset after it)."""
    p = (p + 3) & -4
    if p + 8 > n:  # the length word (+4 for the encapsulation header)
        raise Unsupported
    (size,) = _U32(b, p + 4)
    end = p + 4 + size
    if size < 1 or end + 4 > n or b[end + 3] != 0:
        raise Unsupported
    try:
        s = b[p + 8:end + 3].decode()
    except UnicodeDecodeError:
        raise Unsupported from None
    return s, end


def _header(b: bytes) -> tuple[float, str, int, int]:
    """``(t, frame_id, relative offset after the header, payload length)``."""
    n = len(b)
    if n < 16 or b[:2] != _LE:
        raise Unsupported
    sec, nsec = _STAMP(b, 4)
    frame, p = _string(b, 8, n)
    return float(sec) + 1e-9 * float(nsec), frame, p, n


def _end(p: int, n: int) -> None:
    """rosbags' size rule: at most 3 bytes after the last field."""
    if p + 4 > n or n - 4 - p > 3:
        raise Unsupported


def _floats(b: bytes, p: int, n: int, count: int) -> int:
    """8-align ``p``; check ``count`` float64 fit; return the aligned offset."""
    p = (p + 7) & -8
    if p + 4 + 8 * count > n:
        raise Unsupported
    return p


def _stamped_floats(b: bytes, count: int, unpack: Any) -> tuple[float, str, tuple[float, ...]]:
    """A header followed by ``count`` float64 (8-aligned) and nothing else."""
    t, frame, p, n = _header(b)
    p = _floats(b, p, n, count)
    v: tuple[float, ...] = unpack(b, p + 4)
    _end(p + 8 * count, n)
    return t, frame, v


def odometry(b: bytes) -> tuple[float, float, float, float, float, float, float, float, float,
                                float]:
    """``nav_msgs/msg/Odometry``: ``(t, x, y, qx, qy, qz, qw, vx, vy, wz)``."""
    t, _, p, n = _header(b)
    _, p = _string(b, p, n)  # child_frame_id
    p = _floats(b, p, n, 85)
    v = _F85(b, p + 4)
    _end(p + 680, n)
    return t, v[0], v[1], v[3], v[4], v[5], v[6], v[43], v[44], v[48]


def estimate(b: bytes) -> tuple[float, str, tuple[float, ...]]:
    """``geometry_msgs/msg/PoseWithCovarianceStamped``: ``(t, frame_id, 43 floats)``
    (position 3, orientation 4, row-major 6x6 covariance)."""
    return _stamped_floats(b, 43, _F43)


def imu(b: bytes) -> tuple[float, float, float, float]:
    """``sensor_msgs/msg/Imu``: ``(t, gyro_z, ax, ay)``."""
    t, _, v = _stamped_floats(b, 37, _F37)
    # orientation 4, its covariance 9, angular velocity 3, covariance 9, acceleration 3
    return t, v[15], v[25], v[26]


def range_stamped(b: bytes) -> tuple[float, str, str, float, float]:
    """``uwb_ros/msg/RangeStamped``: ``(t, from_id, to_id, range, covariance)``."""
    t, _, p, n = _header(b)
    a, p = _string(b, p, n)
    c, p = _string(b, p, n)
    p = _floats(b, p, n, 2)
    r, cov = _F2(b, p + 4)
    _end(p + 16, n)
    return t, a, c, r, cov


def joint_state_efforts(b: bytes) -> tuple[float, tuple[float, ...]]:
    """``sensor_msgs/msg/JointState``: ``(t, effort)`` (names, positions, velocities checked
    and skipped)."""
    t, _, p, n = _header(b)
    p = (p + 3) & -4
    if p + 8 > n:
        raise Unsupported
    (k,) = _U32(b, p + 4)
    p += 4
    if p + 5 * k + 4 > n:
        raise Unsupported
    for _ in range(k):
        _, p = _string(b, p, n)
    eff: tuple[float, ...] = ()
    for _ in range(3):  # position, velocity, effort: sequence<float64>
        p = (p + 3) & -4
        if p + 8 > n:
            raise Unsupported
        (k,) = _U32(b, p + 4)
        p += 4
        if p + 8 * k + 4 > n or k > MAX_SEQUENCE:
            raise Unsupported
        if k:
            p = _floats(b, p, n, k)
            eff = struct.unpack_from(f"<{k}d", b, p + 4)
            p += 8 * k
        else:
            eff = ()
    _end(p, n)
    return t, eff


def twist_stamped(b: bytes) -> tuple[float, float, float, float]:
    """``geometry_msgs/msg/TwistStamped``: ``(t, vx, vy, wz)``."""
    t, _, v = _stamped_floats(b, 6, _F6)
    return t, v[0], v[1], v[5]


def twist(b: bytes) -> tuple[float, float, float]:
    """``geometry_msgs/msg/Twist``: ``(vx, vy, wz)``."""
    n = len(b)
    if n < 52 or b[:2] != _LE:
        raise Unsupported
    v = _F6(b, 4)
    _end(48, n)
    return v[0], v[1], v[5]


# -- writers: the agent's two outputs, byte for byte what rosbags' serializer writes -------
_I32U32 = struct.Struct("<iI").pack
_U32P = struct.Struct("<I").pack
_F43P = struct.Struct("<43d").pack


class _Writer:
    """Little-endian CDR: alignment relative to the end of the encapsulation header."""

    __slots__ = ("b",)

    def __init__(self) -> None:
        self.b = bytearray(b"\x00\x01\x00\x00")

    def align(self, k: int) -> None:
        pad = -(len(self.b) - 4) % k
        if pad:
            self.b += bytes(pad)

    def string(self, s: str) -> None:
        e = s.encode()
        self.align(4)
        self.b += _U32P(len(e) + 1)
        self.b += e
        self.b += b"\x00"

    def header(self, sec: int, nanosec: int, frame: str) -> None:
        self.b += _I32U32(sec, nanosec)
        self.string(frame)


def write_estimate(sec: int, nanosec: int, frame: str, values: tuple[float, ...]) -> bytes:
    """``geometry_msgs/msg/PoseWithCovarianceStamped`` from its 43 floats (position 3,
    orientation 4, row-major 6x6 covariance)."""
    w = _Writer()
    w.header(sec, nanosec, frame)
    w.align(8)
    w.b += _F43P(*values)
    return bytes(w.b)


def write_diagnostics(sec: int, nanosec: int, frame: str,
                      statuses: list[tuple[int, str, str, str, list[tuple[str, str]]]]
                      ) -> bytes:
    """``diagnostic_msgs/msg/DiagnosticArray``: ``(level, name, message, hardware_id,
    [(key, value), ...])`` per status."""
    w = _Writer()
    w.header(sec, nanosec, frame)
    w.align(4)
    w.b += _U32P(len(statuses))
    for level, name, message, hw, values in statuses:
        w.b.append(level)
        w.string(name)
        w.string(message)
        w.string(hw)
        w.align(4)
        w.b += _U32P(len(values))
        for k, v in values:
            w.string(k)
            w.string(v)
    return bytes(w.b)
