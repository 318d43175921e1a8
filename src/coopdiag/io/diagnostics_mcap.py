"""``diagnostics.mcap``: a diagnosed log as MCAP, to open in Foxglove beside the original bag.

Channels
--------
``/diagnostics``
    ``diagnostic_msgs/msg/DiagnosticArray``, CDR-encoded (schema encoding ``ros2msg``, the
    full message definition with its dependencies, so Foxglove and ROS 2 tools decode it).
    One message per published sample, one status per robot and actuator: name
    ``fdi/<robot>/actuator<j>``, ``hardware_id`` the robot, ``values`` (KeyValue)
    ``residual``, ``threshold``, ``fault_estimate``, ``command``, ``unit``, ``input``.
    Level (a byte): ``STALE`` (3) for a robot that is not diagnosed or not armed at that
    instant; ``OK`` (0) without alarm; ``ERROR`` (2) for an actuator while its own alarm
    (``|f_hat_j|`` above its threshold, :attr:`LogDiagnosis.fault_alarm`) is on; ``WARN``
    (1) for the robot's actuators while its residual alarm is on and none of its actuator
    alarms is (a fault not isolated). A diagnosis without actuator alarms (built by hand)
    falls back to ``ERROR`` on the largest ``|f_hat_j|`` during the residual alarm.
``/coopdiag/<robot>/pose``
    JSON (schema encoding ``jsonschema``, schema name ``foxglove.PoseInFrame``): the best
    pose estimate as ``timestamp``, ``frame_id``, ``pose.position``, ``pose.orientation``
    (a yaw quaternion); only while the robot is localized.
``/coopdiag/<robot>/residual``
    JSON ``{t, residual, threshold, alarm, active}`` (diagnosed robots).
``/coopdiag/<robot>/fault_estimate``
    JSON ``{t, <input name>: f_hat_j, ...}`` (diagnosed robots).

Times: a message's log and publish time is its sample time in integer nanoseconds on the
log's clock (no shift), so the file lines up with the recording. Non-finite numbers are
written as JSON ``null``. The file is written under a temporary name and moved into place
(:func:`coopdiag.io.atomic.atomic_path`).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from mcap.writer import CompressionType, Writer

from coopdiag.io.atomic import atomic_path
from coopdiag.logs.result import LogDiagnosis

__all__ = ["DIAGNOSTICS_TOPIC", "LEVELS", "diagnostics_levels", "write_diagnostics_mcap"]

#: topic of the DiagnosticArray channel
DIAGNOSTICS_TOPIC = "/diagnostics"
#: ``diagnostic_msgs/msg/DiagnosticStatus`` levels
LEVELS = {"OK": 0, "WARN": 1, "ERROR": 2, "STALE": 3}
_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"

_POSE_SCHEMA: dict[str, Any] = {
    "title": "foxglove.PoseInFrame",
    "type": "object",
    "properties": {
        "timestamp": {"type": "object", "properties": {
            "sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "frame_id": {"type": "string"},
        "pose": {"type": "object", "properties": {
            "position": {"type": "object", "properties": {
                "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}},
            "orientation": {"type": "object", "properties": {
                "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"},
                "w": {"type": "number"}}},
        }},
    },
}
_RESIDUAL_SCHEMA: dict[str, Any] = {
    "title": "coopdiag.Residual",
    "type": "object",
    "properties": {"t": {"type": "number"}, "residual": {"type": ["number", "null"]},
                   "threshold": {"type": ["number", "null"]}, "alarm": {"type": "boolean"},
                   "active": {"type": "boolean"}},
}


def _num(x: float) -> float | None:
    v = float(x)
    return v if math.isfinite(v) else None


def _ns(t: float) -> int:
    return round(float(t) * 1e9)


def diagnostics_levels(diag: LogDiagnosis) -> np.ndarray:
    """The status level of every robot and actuator at every sample (module docstring).

    Parameters
    ----------
    diag : LogDiagnosis

    Returns
    -------
    ndarray of uint8, shape (T, R, F)
        ``LEVELS`` values; padding actuators (a robot with fewer inputs) are ``STALE``.
    """
    T, R, F = diag.fault_estimate.shape
    lv = np.full((T, R, F), LEVELS["STALE"], dtype=np.uint8)
    for i in range(R):
        m = len(diag.actuator_names[i])
        if not diag.findings[i].diagnosed or m == 0:
            continue
        on = diag.active[:, i]
        al = diag.alarm[:, i] & on
        sub = np.where(on[:, None], LEVELS["OK"], LEVELS["STALE"]).astype(np.uint8)
        sub = np.repeat(sub, m, axis=1)
        if diag.fault_alarm is not None:
            ch = diag.fault_alarm[:, i, :m] & on[:, None]
            sub[al & ~ch.any(axis=1)] = LEVELS["WARN"]
            sub[ch] = LEVELS["ERROR"]
        else:
            fh = np.abs(np.nan_to_num(diag.fault_estimate[:, i, :m]))
            sub[al] = LEVELS["WARN"]
            worst = np.argmax(fh, axis=1)
            rows = np.flatnonzero(al)
            sub[rows, worst[rows]] = LEVELS["ERROR"]
        lv[:, i, :m] = sub
    return lv


def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def write_diagnostics_mcap(
    diag: LogDiagnosis,
    path: str | os.PathLike[str],
    *,
    frame_id: str = "map",
    diagnostics_rate: float = 10.0,
) -> Path:
    """Write ``diagnostics.mcap`` (module docstring) atomically.

    Parameters
    ----------
    diag : LogDiagnosis
    path : path-like
        Destination; its directory must exist.
    frame_id : str
        Frame of the poses (the beacons' frame).
    diagnostics_rate : float
        Largest rate (Hz) of ``/diagnostics`` messages (the grid is decimated to it; the
        JSON channels keep every sample).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ValueError
        A non-positive ``diagnostics_rate``.
    """
    if not (math.isfinite(diagnostics_rate) and diagnostics_rate > 0):
        raise ValueError(f"diagnostics_rate: expected a positive rate (Hz), received "
                         f"{diagnostics_rate!r}")
    ts = _typestore()
    T = ts.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    Status, KeyValue, Array = (T["diagnostic_msgs/msg/DiagnosticStatus"],
                               T["diagnostic_msgs/msg/KeyValue"], T[_ARRAY])
    msgdef, _ = ts.generate_msgdef(_ARRAY, ros_version=2)
    time = diag.time
    dt = float(np.median(np.diff(time))) if time.size > 1 else 1.0
    every = max(1, round(1.0 / (diagnostics_rate * dt)))
    levels = diagnostics_levels(diag)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="coopdiag")
        sid = w.register_schema(_ARRAY, "ros2msg", msgdef.encode())
        cid_diag = w.register_channel(DIAGNOSTICS_TOPIC, "cdr", sid)
        pose_sid = w.register_schema("foxglove.PoseInFrame", "jsonschema",
                                     json.dumps(_POSE_SCHEMA).encode())
        res_sid = w.register_schema("coopdiag.Residual", "jsonschema",
                                    json.dumps(_RESIDUAL_SCHEMA).encode())
        chans: dict[tuple[str, int], int] = {}
        for i, name in enumerate(diag.robots):
            chans[("pose", i)] = w.register_channel(f"/coopdiag/{name}/pose", "json", pose_sid)
            if diag.findings[i].diagnosed:
                names = diag.actuator_names[i]
                fsid = w.register_schema(f"coopdiag.FaultEstimate.{name}", "jsonschema",
                                         json.dumps({
                                             "title": f"coopdiag.FaultEstimate.{name}",
                                             "type": "object",
                                             "properties": {"t": {"type": "number"}, **{
                                                 n: {"type": ["number", "null"]}
                                                 for n in names}}}).encode())
                chans[("residual", i)] = w.register_channel(
                    f"/coopdiag/{name}/residual", "json", res_sid)
                chans[("fault", i)] = w.register_channel(
                    f"/coopdiag/{name}/fault_estimate", "json", fsid)
        seq: dict[int, int] = {}

        def put(cid: int, t_ns: int, data: bytes) -> None:
            seq[cid] = seq.get(cid, 0) + 1
            w.add_message(cid, log_time=t_ns, data=data, publish_time=t_ns, sequence=seq[cid])

        pose = diag.fusion.pose
        for k in range(time.size):
            t = float(time[k])
            t_ns = _ns(t)
            sec, nsec = divmod(t_ns, 1_000_000_000)
            for i in range(len(diag.robots)):
                if diag.fusion.localized[k, i] and np.all(np.isfinite(pose[k, i])):
                    yaw = float(pose[k, i, 2])
                    msg = {"timestamp": {"sec": sec, "nsec": nsec}, "frame_id": frame_id,
                           "pose": {"position": {"x": float(pose[k, i, 0]),
                                                 "y": float(pose[k, i, 1]), "z": 0.0},
                                    "orientation": {"x": 0.0, "y": 0.0,
                                                    "z": math.sin(yaw / 2),
                                                    "w": math.cos(yaw / 2)}}}
                    put(chans[("pose", i)], t_ns, json.dumps(msg).encode())
                if ("residual", i) in chans:
                    msg_r = {"t": t, "residual": _num(diag.residual[k, i]),
                             "threshold": _num(diag.threshold[i]),
                             "alarm": bool(diag.alarm[k, i]), "active": bool(diag.active[k, i])}
                    put(chans[("residual", i)], t_ns, json.dumps(msg_r).encode())
                    msg_f: dict[str, Any] = {"t": t}
                    for j, n in enumerate(diag.actuator_names[i]):
                        msg_f[n] = _num(diag.fault_estimate[k, i, j])
                    put(chans[("fault", i)], t_ns, json.dumps(msg_f).encode())
            if k % every:
                continue
            statuses = []
            for i, name in enumerate(diag.robots):
                fnd = diag.findings[i]
                for j, n in enumerate(diag.actuator_names[i]):
                    lv = int(levels[k, i, j])
                    if not fnd.diagnosed:
                        text = f"not diagnosed: {fnd.status}"
                    elif lv == LEVELS["STALE"]:
                        text = "diagnosis not armed (start-up, gap or not localized)"
                    elif lv == LEVELS["ERROR"]:
                        text = "alarm: fault isolated to this actuator"
                    elif lv == LEVELS["WARN"]:
                        text = "residual alarm on this robot, no actuator isolated"
                    else:
                        text = "ok"
                    vals = [
                        ("residual", diag.residual[k, i]), ("threshold", diag.threshold[i]),
                        ("fault_estimate", diag.fault_estimate[k, i, j]),
                        ("command", diag.command[k, i, j]),
                    ]
                    kv = [KeyValue(key=a, value=repr(_num(b)) if _num(b) is not None else "nan")
                          for a, b in vals]
                    kv.append(KeyValue(key="input", value=n))
                    kv.append(KeyValue(key="unit", value=diag.actuator_units[i][j]))
                    statuses.append(Status(level=lv, name=f"fdi/{name}/actuator{j}",
                                           message=text, hardware_id=name, values=kv))
            arr = Array(header=Header(stamp=Time(sec=sec, nanosec=nsec), frame_id=""),
                        status=statuses)
            put(cid_diag, t_ns, bytes(ts.serialize_cdr(arr, _ARRAY)))
        w.finish()
    return Path(path)
