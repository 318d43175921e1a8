"""Benchmark: reading a recorded team log (rosbag2, MCAP) into a TeamLog.

Run: ``.venv/bin/python benchmarks/bench_logs.py`` (``--quick``: a 1-minute log, best of 2).

The log: 10 robots on circles around 4 beacons for 10 minutes, each with odometry
(``nav_msgs/msg/Odometry``) at 50 Hz, commands (``sensor_msgs/msg/JointState`` efforts)
at 50 Hz, IMU (``sensor_msgs/msg/Imu``) at 100 Hz and ranging (``uwb_ros/msg/RangeStamped``,
one partner per message in turn) at 10 Hz: 1.26 million messages, written once with
:func:`coopdiag.io.logs.bag_writer.write_team_bag` (not timed). Then, in this process:

1. ``read_log`` (bag -> TeamLog: messages read, fields decoded, cleaned, sorted), best of 3
   (2 with ``--quick``; the first call of a process also compiles or loads the MCAP
   scanner), and its realtime factor (log duration / read time);
2. only iterating over the raw messages with ``rosbags.highlevel.AnyReader`` (what a
   reader built on ``rosbags``' iteration pays before decoding anything; ``read_log``
   scans MCAP files itself, :mod:`coopdiag.io.logs.mcap_scan`);
3. the baseline: ``rosbags``' typestore deserialization of every message into an object
   (``deserialize_cdr``) and reading the fields from it, timed on the first 100 000
   messages and reported per message and extrapolated to the whole log.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from coopdiag.fusion.records import (
    CommandRecords,
    ImuRecords,
    OdometryRecords,
    RangeRecords,
    RobotStreams,
    TeamLog,
)
from coopdiag.io.logs import read_log
from coopdiag.io.logs.bag_writer import write_team_bag
from coopdiag.logs.team import TeamConfig

N_ROBOTS, N_BEACONS = 10, 4


def _team() -> TeamConfig:
    robots = [{"name": f"r{k}", "model": "omni3", "id": k + 1,
               "topics": {"odom": f"/r{k}/odom", "cmd": f"/r{k}/cmd", "imu": f"/r{k}/imu",
                          "ranges": f"/r{k}/uwb"}} for k in range(N_ROBOTS)]
    beacons = [{"id": 101 + i, "x": x, "y": y}
               for i, (x, y) in enumerate([(0.0, 0.0), (20.0, 0.0), (20.0, 20.0), (0.0, 20.0)])]
    return TeamConfig.model_validate({"robots": robots, "beacons": beacons})


def _log(duration: float, seed: int = 0) -> TeamLog:
    rng = np.random.default_rng(seed)
    streams = []
    t_odo = np.arange(0.0, duration, 1 / 50)
    t_imu = np.arange(0.0, duration, 1 / 100)
    for k in range(N_ROBOTS):
        w = 2 * np.pi / (60 + 5 * k)
        ph = w * t_odo + k
        pose = np.column_stack([10 + 5 * np.cos(ph), 10 + 5 * np.sin(ph), ph + np.pi / 2])
        twist = np.column_stack([5 * w * np.ones_like(ph), np.zeros_like(ph), w * np.ones_like(ph)])
        streams.append(RobotStreams(
            odometry=OdometryRecords(t_odo, pose, twist + 0.01 * rng.standard_normal(twist.shape)),
            commands=CommandRecords(t_odo, rng.standard_normal((t_odo.size, 3)), "effort"),
            imu=ImuRecords(t_imu, w + 0.01 * rng.standard_normal(t_imu.size),
                           0.1 * rng.standard_normal((t_imu.size, 2))),
        ))
    t_rng = np.arange(0.0, duration, 1 / 10)
    n_nodes = N_BEACONS + N_ROBOTS
    src = np.repeat(np.arange(N_BEACONS, n_nodes), t_rng.size)
    partner = (np.arange(t_rng.size)[None, :] + np.arange(N_ROBOTS)[:, None] + 1) % n_nodes
    dst = partner.ravel()
    dst = np.where(dst == src, (dst + 1) % n_nodes, dst)
    t = np.tile(t_rng, N_ROBOTS) + 1e-4 * (src - N_BEACONS)
    order = np.argsort(t, kind="stable")
    ranges = RangeRecords(t[order], src[order].astype(np.int64), dst[order].astype(np.int64),
                          5 + 10 * rng.random(t.size), np.full(t.size, 0.01))
    return TeamLog(tuple(f"r{k}" for k in range(N_ROBOTS)),
                   np.array([[0.0, 0.0], [20.0, 0.0], [20.0, 20.0], [0.0, 20.0]]), ranges,
                   tuple(streams))


def _iterate(bag: Path) -> int:
    from rosbags.highlevel import AnyReader

    n = 0
    with AnyReader([bag]) as reader:
        for _ in reader.messages():
            n += 1
    return n


def _baseline(bag: Path, limit: int) -> tuple[int, float]:
    from rosbags.highlevel import AnyReader

    n = 0
    t0 = time.perf_counter()
    with AnyReader([bag]) as reader:
        for conn, _t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.msgtype.endswith("Odometry"):
                _ = (msg.header.stamp.sec, msg.pose.pose.position.x, msg.pose.pose.position.y,  # type: ignore[attr-defined]
                     msg.pose.pose.orientation.z, msg.twist.twist.linear.x)  # type: ignore[attr-defined]
            n += 1
            if n >= limit:
                break
    return n, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a 1-minute log, one repeat")
    args = ap.parse_args()
    duration = 60.0 if args.quick else 600.0
    repeats = 2 if args.quick else 3
    team = _team()
    tmp = Path(tempfile.mkdtemp(prefix="bench_logs_"))
    try:
        bag = tmp / "team"
        t0 = time.perf_counter()
        log = _log(duration)
        write_team_bag(bag, log, team)
        n_msgs = _iterate(bag)
        size = sum(p.stat().st_size for p in bag.iterdir()) / 1e6
        print(f"log: {N_ROBOTS} robots, {duration:g} s, {n_msgs} messages, {size:.0f} MB "
              f"(written in {time.perf_counter() - t0:.1f} s)")
        walls, cpus = [], []
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                got = read_log(bag, team)
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        wall, cpu = min(walls), min(cpus)
        odo = sum(s.odometry.t.size for s in got.streams if s.odometry is not None)
        assert odo == N_ROBOTS * int(duration * 50) and len(got.ranges) == log.ranges.t.size
        print(f"read_log: {wall:.2f} s wall, {cpu:.2f} s CPU (best of {repeats}) = "
              f"{n_msgs / wall / 1e6:.2f} M msg/s, realtime factor {duration / wall:.0f}x "
              f"(CPU: {duration / cpu:.0f}x); {len(got.ranges)} ranges, {odo} odometry "
              f"samples, dropped {got.dropped}")
        t0 = time.perf_counter()
        _iterate(bag)
        floor = time.perf_counter() - t0
        print(f"rosbags AnyReader iteration only: {floor:.2f} s "
              f"({floor / n_msgs * 1e6:.2f} us/msg); iteration / read_log = {floor / wall:.1f}")
        n_base, base = _baseline(bag, 100_000)
        per = base / n_base
        print(f"baseline (rosbags deserialize per message, first {n_base}): {per * 1e6:.1f} "
              f"us/msg -> {per * n_msgs:.1f} s for the log (extrapolated); "
              f"baseline / read_log = {per * n_msgs / wall:.1f}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
