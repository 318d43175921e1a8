"""Write a team's streams as a rosbag2 folder (MCAP storage) with its team file.

:func:`write_team_bag` writes a :class:`~coopdiag.fusion.TeamLog` on the topics a
:class:`~coopdiag.logs.TeamConfig` names, with the message types the readers take:
``nav_msgs/msg/Odometry`` (odometry, truth), ``sensor_msgs/msg/JointState`` efforts or
``geometry_msgs/msg/TwistStamped`` (commands), ``sensor_msgs/msg/Imu`` and
``uwb_ros/msg/RangeStamped`` (ranges, published on the measuring robot's ranges topic; the
custom type's definition is embedded in the MCAP, so any reader gets it from the bag).
Header stamps and log times are the record times. The folder is written under a
temporary name and renamed when complete (nothing is left on failure), with
``team.toml`` beside the bag's data.

Messages are serialized vectorized: one template message per topic (and range pair) is
serialized by ``rosbags``, and the fields are written for all messages at once at the
offsets its layout gives (:mod:`coopdiag.io.logs.layout`).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from coopdiag.errors import LogFormatError
from coopdiag.fusion.records import TeamLog
from coopdiag.io.atomic import OutputTransaction, atomic_write_text
from coopdiag.io.logs.layout import walk
from coopdiag.io.logs.read import TEAM_FILE_NAME
from coopdiag.io.logs.rosbag import builtin_typestore
from coopdiag.io.scenario_file import dumps_toml
from coopdiag.logs.team import TeamConfig

if TYPE_CHECKING:
    from coopdiag.simulation.result import SimulationResult
    from coopdiag.simulation.scenario import Scenario

__all__ = ["recording_team", "team_to_toml", "write_recording", "write_team_bag"]

FloatArray = NDArray[np.float64]


def team_to_toml(team: TeamConfig) -> str:
    """The TOML text of a team file (reads back with :func:`~coopdiag.io.load_team`)."""
    return dumps_toml(team.model_dump(mode="python"))


class _Topic:
    """The serialized messages of one topic: a template and per-path columns."""

    def __init__(self, store: Any, msgtype: str, template: Any) -> None:
        self.msgtype = msgtype
        self.raw = np.frombuffer(store.serialize_cdr(template, msgtype), dtype=np.uint8)
        self.layout = walk(self.raw.tobytes(), msgtype, store.fielddefs, cdr=True)

    def fill(self, t: FloatArray, columns: Mapping[str, NDArray[Any]]) -> NDArray[np.uint8]:
        n = t.shape[0]
        mat = np.tile(self.raw, (n, 1))
        sec = np.floor(t)
        cols = dict(columns)
        if "header.stamp.sec" in self.layout.leaves:
            cols["header.stamp.sec"] = sec
            cols["header.stamp.nanosec"] = np.minimum(np.round((t - sec) * 1e9), 999_999_999)
        for path, vals in cols.items():
            leaf = self.layout.leaves[path]
            v = np.asarray(vals).astype(leaf.dtype).reshape(n, leaf.count)
            size = np.dtype(leaf.dtype).itemsize * leaf.count
            mat[:, leaf.offset:leaf.offset + size] = v.view(np.uint8).reshape(n, size)
        return mat


def _types(store: Any) -> dict[str, Any]:
    types: dict[str, Any] = store.types
    return types


def _header(store: Any, frame: str) -> Any:
    T = _types(store)
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0),
                                    frame_id=frame)


def _odometry(store: Any, frame: str, child: str) -> Any:
    T = _types(store)
    vec = T["geometry_msgs/msg/Vector3"]
    return T["nav_msgs/msg/Odometry"](
        header=_header(store, frame), child_frame_id=child,
        pose=T["geometry_msgs/msg/PoseWithCovariance"](
            pose=T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)),
            covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](linear=vec(x=0.0, y=0.0, z=0.0),
                                               angular=vec(x=0.0, y=0.0, z=0.0)),
            covariance=np.zeros(36)),
    )


def _pose_columns(pose: FloatArray, twist: FloatArray | None) -> dict[str, NDArray[Any]]:
    half = 0.5 * pose[:, 2]
    cols: dict[str, NDArray[Any]] = {
        "pose.pose.position.x": pose[:, 0], "pose.pose.position.y": pose[:, 1],
        "pose.pose.orientation.z": np.sin(half), "pose.pose.orientation.w": np.cos(half),
    }
    if twist is not None:
        cols.update({"twist.twist.linear.x": twist[:, 0], "twist.twist.linear.y": twist[:, 1],
                     "twist.twist.angular.z": twist[:, 2]})
    return cols


def _streams(log: TeamLog, team: TeamConfig, store: Any
             ) -> list[tuple[str, str, FloatArray, NDArray[np.uint8]]]:
    """(topic, msgtype, times, message matrix) for every stream."""
    T = _types(store)
    out: list[tuple[str, str, FloatArray, NDArray[np.uint8]]] = []
    for entry, s in zip(team.robots, log.streams, strict=True):
        tp, name = entry.topics, entry.name
        if s.odometry is not None and tp.odom:
            top = _Topic(store, "nav_msgs/msg/Odometry", _odometry(store, f"{name}/odom",
                                                                   f"{name}/base_link"))
            o = s.odometry
            out.append((tp.odom, top.msgtype, o.t, top.fill(o.t, _pose_columns(o.pose, o.twist))))
        if s.truth is not None and tp.truth:
            top = _Topic(store, "nav_msgs/msg/Odometry", _odometry(store, "world",
                                                                   f"{name}/base_link"))
            tr = s.truth
            out.append((tp.truth, top.msgtype, tr.t, top.fill(tr.t, _pose_columns(tr.pose,
                                                                                  None))))
        if s.imu is not None and tp.imu:
            zero, vec = np.zeros(9), T["geometry_msgs/msg/Vector3"]
            msg = T["sensor_msgs/msg/Imu"](
                header=_header(store, f"{name}/imu_link"),
                orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
                orientation_covariance=np.r_[-1.0, np.zeros(8)],  # orientation not given
                angular_velocity=vec(x=0.0, y=0.0, z=0.0), angular_velocity_covariance=zero,
                linear_acceleration=vec(x=0.0, y=0.0, z=0.0),
                linear_acceleration_covariance=zero)
            top = _Topic(store, "sensor_msgs/msg/Imu", msg)
            i = s.imu
            out.append((tp.imu, top.msgtype, i.t, top.fill(i.t, {
                "angular_velocity.z": i.gyro_z, "linear_acceleration.x": i.accel[:, 0],
                "linear_acceleration.y": i.accel[:, 1]})))
        if s.commands is not None and tp.cmd:
            c = s.commands
            if c.kind == "effort":
                k = c.values.shape[1]
                msg = T["sensor_msgs/msg/JointState"](
                    header=_header(store, f"{name}/base_link"),
                    name=[f"wheel_{j}" for j in range(k)], position=np.zeros(0),
                    velocity=np.zeros(0), effort=np.zeros(k))
                top = _Topic(store, "sensor_msgs/msg/JointState", msg)
                out.append((tp.cmd, top.msgtype, c.t, top.fill(c.t, {"effort": c.values})))
            else:
                vec = T["geometry_msgs/msg/Vector3"]
                msg = T["geometry_msgs/msg/TwistStamped"](
                    header=_header(store, f"{name}/base_link"),
                    twist=T["geometry_msgs/msg/Twist"](linear=vec(x=0.0, y=0.0, z=0.0),
                                                       angular=vec(x=0.0, y=0.0, z=0.0)))
                top = _Topic(store, "geometry_msgs/msg/TwistStamped", msg)
                out.append((tp.cmd, top.msgtype, c.t, top.fill(c.t, {
                    "twist.linear.x": c.values[:, 0], "twist.linear.y": c.values[:, 1],
                    "twist.angular.z": c.values[:, 2]})))
    out.extend(_range_streams(log, team, store))
    return out


def _range_streams(log: TeamLog, team: TeamConfig, store: Any
                   ) -> list[tuple[str, str, FloatArray, NDArray[np.uint8]]]:
    r = log.ranges
    nb = log.n_beacons
    ids = [str(b.id) for b in team.beacons] + [str(e.id) for e in team.robots]
    # published by the measuring robot: a range whose first end is a beacon is turned round
    src = np.where(r.src >= nb, r.src, r.dst)
    dst = np.where(r.src >= nb, r.dst, r.src)
    out = []
    msgtype = "uwb_ros/msg/RangeStamped"
    T = _types(store)
    for a, b in sorted(set(zip(src.tolist(), dst.tolist(), strict=True))):
        topic = team.robots[a - nb].topics.ranges
        if not topic:
            continue
        m = (src == a) & (dst == b)
        msg = T[msgtype](header=_header(store, f"{team.robots[a - nb].name}/uwb"),
                         from_id=ids[a], to_id=ids[b], range=0.0, covariance=0.0)
        top = _Topic(store, msgtype, msg)
        var = np.where(np.isfinite(r.variance[m]), r.variance[m], 0.0)
        out.append((topic, msgtype, r.t[m], top.fill(r.t[m], {"range": r.range[m],
                                                            "covariance": var})))
    return out


def write_team_bag(dest: str | os.PathLike[str], log: TeamLog, team: TeamConfig) -> Path:
    """Write ``log`` as a rosbag2 folder (MCAP) at ``dest``, with ``dest/team.toml``.

    Parameters
    ----------
    dest : path-like
        The bag folder to create; it must not exist.
    log : TeamLog
        The streams (node indices as in ``team``: its beacons, then its robots).
    team : TeamConfig
        Topic names and node ids; written as ``team.toml``.

    Returns
    -------
    Path
        ``dest``.

    Raises
    ------
    LogFormatError
        ``dest`` exists, or ``log`` and ``team`` disagree on the robots.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    target = Path(dest)
    if target.exists():
        raise LogFormatError(f"{target}: exists; a recording is written into a new folder")
    if len(team.robots) != log.n_robots or len(team.beacons) != log.n_beacons:
        raise LogFormatError(
            f"write_team_bag: the log has {log.n_robots} robots and {log.n_beacons} beacons, "
            f"the team file {len(team.robots)} and {len(team.beacons)}"
        )
    store = builtin_typestore(True)
    streams = _streams(log, team, store)
    with OutputTransaction(target) as tx:
        inner = tx.staging / "bag"
        with Writer(inner, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            conns = {}
            for topic, msgtype, _t, _m in streams:
                if topic not in conns:
                    conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
            t_all = np.concatenate([s[2] for s in streams]) if streams else np.zeros(0)
            which = np.concatenate([np.full(s[2].shape[0], k) for k, s in enumerate(streams)]
                                   ) if streams else np.zeros(0, dtype=np.int64)
            row = np.concatenate([np.arange(s[2].shape[0]) for s in streams]) if streams \
                else np.zeros(0, dtype=np.int64)
            order = np.argsort(t_all, kind="stable")
            stamps = np.round(t_all * 1e9).astype(np.int64)
            handles = [(conns[s[0]], s[3]) for s in streams]
            write = writer.write
            for w, r, ns in zip(which[order].tolist(), row[order].tolist(),
                                stamps[order].tolist(), strict=True):
                conn, mat = handles[w]  # the writer takes one message per call
                write(conn, ns, mat[r].tobytes())
        for p in inner.iterdir():
            shutil.move(str(p), tx.staging / p.name)
        inner.rmdir()
        atomic_write_text(tx.staging / TEAM_FILE_NAME, team_to_toml(team))
    return target


def recording_team(scenario: Scenario) -> TeamConfig:
    """The team file of a recorded simulation of ``scenario``.

    Robots ``r0, r1, ...`` with ranging ids ``1, 2, ...`` and topics ``/r<k>/odom``,
    ``/r<k>/cmd``, ``/r<k>/imu``, ``/r<k>/uwb``, ``/r<k>/truth``; beacons with ids
    ``101, 102, ...``; ``[ranging] sigma``, ``[observer]`` and ``[diagnosis]`` from the
    scenario, ``[fusion] dt_out`` the sensors' period (the observers then step as often as
    the simulation's sensors are read).
    """
    from coopdiag.simulation.recording import robot_names

    names = robot_names(len(scenario.robots))
    robots = [
        {"name": n, "model": r.model, "id": k + 1,
         "topics": {"odom": f"/{n}/odom", "cmd": f"/{n}/cmd", "imu": f"/{n}/imu",
                    "ranges": f"/{n}/uwb", "truth": f"/{n}/truth"}}
        for k, (n, r) in enumerate(zip(names, scenario.robots, strict=True))
    ]
    beacons = [{"id": 101 + i, "x": float(b.position[0]), "y": float(b.position[1])}
               for i, b in enumerate(scenario.beacons)]
    return TeamConfig.model_validate({
        "robots": robots, "beacons": beacons,
        "ranging": {"adapter": "uwb_ros/msg/RangeStamped",
                    "sigma": max(float(scenario.ranging.sigma), 1e-3),
                    "max_range": max(2.0 * float(scenario.communication.range), 1.0)},
        # the diagnosis steps its observers on the fused grid: the sensors' period
        "fusion": {"dt_out": 1.0 / float(scenario.sensors.rate)},
        # the scenario's observer (psi, sigma, mu, ...): live's agents and `diagnose` of a
        # recording then design the same observers as `run`
        "observer": scenario.observer.model_dump(mode="python"),
        "diagnosis": scenario.diagnosis.model_dump(mode="python"),
    })


def write_recording(dest: str | os.PathLike[str], result: SimulationResult,
                    seed: int | None = None) -> Path:
    """Record a simulation run as a rosbag2 folder with ``team.toml`` (``run --record``).

    Parameters
    ----------
    dest : path-like
        New folder.
    result : SimulationResult
    seed : int, optional
        Sensor-noise seed (default the run's).

    Returns
    -------
    Path
    """
    from coopdiag.simulation.recording import record

    team = recording_team(result.scenario)
    return write_team_bag(dest, record(result, seed), team)
