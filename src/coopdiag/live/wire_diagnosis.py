"""What coopdiag itself puts on the live wire: the shared estimates
(``PoseWithCovarianceStamped``, sequence number, trust and velocity in the frame id) and
the team's diagnosis (``DiagnosticArray``); the format: :mod:`coopdiag.live.wire`."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coopdiag.errors import LogFormatError
from coopdiag.live import fastcdr
from coopdiag.live.wire_cdr import (
    DIAG_ARRAY,
    POSE_COV,
    decode,
    header_time,
    sec_nsec,
    yaw_of,
    yaw_of_xyzw,
)

__all__ = [
    "Diagnosis",
    "Estimate",
    "decode_diagnostics",
    "decode_estimate",
    "encode_diagnostics",
    "encode_estimate",
]

FloatArray = NDArray[np.float64]

_FRAME = re.compile(r"^(?P<frame>[^;]*);seq=(?P<seq>\d+);trusted=(?P<trusted>[01])"
                    r"(?:;v=(?P<v>[^;]+))?$")
_POSE_IDX = (0, 1, 5)  # x, y, yaw in the 6x6 (x, y, z, roll, pitch, yaw) covariance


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
    return fastcdr.write_estimate(*sec_nsec(float(est.t)), tag, values)


def decode_estimate(payload: bytes, robot: str) -> Estimate:
    """The :class:`Estimate` of ``robot`` (the key's robot) in a PoseWithCovarianceStamped.

    A frame id without coopdiag's ``;seq=..;trusted=..`` suffix gives ``seq = 0``,
    ``trusted = False``.
    """
    try:
        t, frame, v = fastcdr.estimate(payload)
        pose = np.array([v[0], v[1], yaw_of_xyzw(v[3], v[4], v[5], v[6])])
        cov = np.array([[v[7 + 6 * i + j] for j in _POSE_IDX] for i in _POSE_IDX])
    except fastcdr.Unsupported:
        m = decode(payload, POSE_COV)
        t, frame, p = header_time(m.header), str(m.header.frame_id), m.pose.pose
        pose = np.array([p.position.x, p.position.y, yaw_of(p.orientation)])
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
    return fastcdr.write_diagnostics(*sec_nsec(t_max), "", statuses)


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
