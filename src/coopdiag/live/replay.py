"""Replay a team's recorded streams over Zenoh in real time (× speed).

The payloads are the bag writer's (:mod:`coopdiag.io.logs.bag_writer`: the same CDR bytes a
``run --record`` bag holds, serialized vectorized), published on the keys of
:func:`coopdiag.live.wire.robot_keys` (truth topics are not published: agents never see
the truth). Message ``k`` with stamp ``t_k`` is published at wall time
``start + (t_k - t_0) / speed``.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from coopdiag.fusion.records import TeamLog
from coopdiag.io.logs.bag_writer import _streams
from coopdiag.io.logs.rosbag import builtin_typestore
from coopdiag.live.transport import Session
from coopdiag.live.wire import topic_key
from coopdiag.logs.team import TeamConfig

__all__ = ["Replay", "replay_schedule"]


@dataclass(frozen=True)
class Replay:
    """The messages to publish, in time order: stamps, keys, payload bytes, robot index."""

    t: NDArray[np.float64]
    keys: tuple[str, ...]
    key_index: NDArray[np.intp]
    payloads: tuple[bytes, ...]
    robot: NDArray[np.intp]
    #: the ROS 2 type of each key (empty: none known, the keys published as given)
    msgtypes: tuple[str, ...] = ()

    def rate(self) -> float:
        """Messages per second of team time."""
        span = float(self.t[-1] - self.t[0]) if self.t.size > 1 else 1.0
        return self.t.size / max(span, 1e-9)


def replay_schedule(log: TeamLog, team: TeamConfig) -> Replay:
    """Serialize every robot stream of ``log`` (truth excluded) and sort by stamp."""
    truth = {r.topics.truth for r in team.robots if r.topics.truth}
    owner = {}
    for i, r in enumerate(team.robots):
        for tp in (r.topics.odom, r.topics.cmd, r.topics.imu, r.topics.ranges):
            if tp:
                owner[tp] = i
    ts, ki, rows, rob = [], [], [], []
    keys: list[str] = []
    types: list[str] = []
    mats: list[NDArray[np.uint8]] = []
    for topic, msgtype, t, mat in _streams(log, team, builtin_typestore(True)):
        if topic in truth or topic not in owner or t.size == 0:
            continue
        key = topic_key(topic)
        if key not in keys:
            keys.append(key)
            types.append(msgtype)
        ts.append(t)
        ki.append(np.full(t.size, keys.index(key)))
        rows.append(np.arange(t.size) + sum(m.shape[0] for m in mats))
        rob.append(np.full(t.size, owner[topic]))
        mats.append(mat)
    if not ts:
        e = np.zeros(0, dtype=np.intp)
        return Replay(np.zeros(0), (), e, (), e)
    t_all = np.concatenate(ts)
    order = np.argsort(t_all, kind="stable")
    payload_rows = np.concatenate(rows)[order]
    # one bytes object per message: a matrix per topic, rows of the topic's fixed size
    flat = [m[r].tobytes() for m in mats for r in range(m.shape[0])]
    return Replay(t_all[order], tuple(keys), np.concatenate(ki)[order].astype(np.intp),
                  tuple(flat[i] for i in payload_rows.tolist()),
                  np.concatenate(rob)[order].astype(np.intp), tuple(types))


def publish(replay: Replay, session: Session, *, speed: float = 1.0,
            stop: threading.Event | None = None, until_s: float | None = None,
            published: list[float] | None = None) -> int:
    """Publish ``replay`` in real time × ``speed``; returns the number of messages sent.

    Parameters
    ----------
    stop : threading.Event, optional
        Set to stop early.
    until_s : float, optional
        Stop after this much team time.
    published : list, optional
        Receives each message's wall publication time (``time.monotonic()``).
    """
    if replay.t.size == 0:
        return 0
    t0 = float(replay.t[0])
    start = time.monotonic()
    keys = replay.keys
    types = replay.msgtypes or (None,) * len(keys)
    sent = 0
    for t, k, p in zip(replay.t.tolist(), replay.key_index.tolist(), replay.payloads,
                       strict=True):
        if until_s is not None and t - t0 > until_s:
            break
        due = start + (t - t0) / speed
        wait = due - time.monotonic()
        if wait > 0:
            if stop is not None:
                if stop.wait(wait):
                    break
            else:
                time.sleep(wait)
        elif stop is not None and stop.is_set():
            break
        session.put(keys[k], p, types[k])
        if published is not None:
            published.append(time.monotonic())
        sent += 1
    return sent
