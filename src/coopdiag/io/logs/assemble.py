"""From decoded columns (any reader) to a checked :class:`~coopdiag.fusion.TeamLog`.

Readers (bags, tables) produce :class:`RawStream` and :class:`RawRanges` chunks, one per
topic (or table) and source file, still in arrival order and with node ids as strings;
:func:`assemble_team_log` then, per chunk and stream:

1. drops rows with NaN (``"nan"``) or absurd values (``"absurd"``: a range < 0 or above
   ``[ranging] max_range``, a range from a node to itself, a position beyond
   :data:`MAX_POSITION`, a speed beyond :data:`MAX_SPEED`, a turn rate beyond
   :data:`MAX_RATE`);
2. maps node ids to indices (beacons first, then robots): unknown ids are dropped
   (``"unknown_node"``) with a warning naming them;
3. drops late messages (``"late"``, reorder buffer ``[time] reorder_buffer``), then merges
   the chunks of a stream, sorts them by time and drops duplicates (``"duplicate"``);
4. reports gaps, robots never heard (an error if none is), and warns
   (:class:`~coopdiag.errors.LogWarning`) about everything dropped.
"""

from __future__ import annotations

import warnings
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from coopdiag.errors import LogFormatError, LogWarning
from coopdiag.fusion.records import (
    CommandRecords,
    ImuRecords,
    OdometryRecords,
    RangeRecords,
    RobotStreams,
    TeamLog,
    TruthRecords,
)
from coopdiag.io.logs.disorder import gaps, late_mask, sort_dedup
from coopdiag.logs.team import TeamConfig

__all__ = ["MAX_POSITION", "MAX_RATE", "MAX_SPEED", "RawRanges", "RawStream", "assemble_team_log",
           "node_keys"]

FloatArray = NDArray[np.float64]

#: Limits beyond which a value is absurd (dropped): |x|, |y| (m), |vx|, |vy| (m/s),
#: |wz| and |gyro_z| (rad/s).
MAX_POSITION = 1e6
MAX_SPEED = 100.0
MAX_RATE = 100.0

#: Columns of each role: odometry / truth ``x, y, yaw, vx, vy, wz`` (truth: the first
#: three), IMU ``gyro_z, ax, ay``, commands any width.
ROLES = ("odom", "cmd", "imu", "truth")


@dataclass
class RawStream:
    """One chunk of a robot stream: ``role`` in ``"odom", "cmd", "imu", "truth"``."""

    robot: int
    role: str
    t: FloatArray
    arrival: FloatArray
    values: FloatArray
    kind: str = ""
    source: str = ""


@dataclass
class RawRanges:
    """One chunk of ranges; ``src``/``dst`` are node ids (or robot names) as strings."""

    t: FloatArray
    arrival: FloatArray
    src: NDArray[np.str_]
    dst: NDArray[np.str_]
    range: FloatArray
    variance: FloatArray
    source: str = ""


@dataclass
class _Book:
    dropped: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    notes: list[str] = field(default_factory=list)

    def drop(self, reason: str, count: int, what: str) -> None:
        if count:
            self.dropped[reason] += int(count)
            self.notes.append(f"{what}: dropped {count} message(s) as {reason}")


def node_keys(team: TeamConfig, *, names: bool = False) -> dict[str, int]:
    """Node id (as a string) -> node index; with ``names`` robot names map too."""
    nb = len(team.beacons)
    keys = {str(b.id): i for i, b in enumerate(team.beacons)}
    keys.update({str(r.id): nb + k for k, r in enumerate(team.robots)})
    if names:
        for k, r in enumerate(team.robots):
            keys.setdefault(r.name, nb + k)
    return keys


def _absurd_stream(role: str, v: FloatArray) -> NDArray[np.bool_]:
    if role in ("odom", "truth"):
        bad = np.any(np.abs(v[:, :2]) > MAX_POSITION, axis=1)
        if v.shape[1] >= 6:
            bad |= np.any(np.abs(v[:, 3:5]) > MAX_SPEED, axis=1) | (np.abs(v[:, 5]) > MAX_RATE)
        return np.asarray(bad, dtype=np.bool_)
    if role == "imu":
        return np.abs(v[:, 0]) > MAX_RATE
    return np.zeros(v.shape[0], dtype=bool)


def _stream(chunks: list[RawStream], name: str, buffer: float, book: _Book
            ) -> tuple[FloatArray, FloatArray, str] | None:
    ts, vs, kinds = [], [], set()
    for c in chunks:
        what = f"{name} ({c.source})" if c.source else name
        ok_t = np.isfinite(c.t)
        nan = ~(ok_t & np.all(np.isfinite(c.values), axis=1))
        absurd = ~nan & _absurd_stream(c.role, np.where(np.isfinite(c.values), c.values, 0.0))
        book.drop("nan", int(nan.sum()), what)
        book.drop("absurd", int(absurd.sum()), what)
        keep = ~(nan | absurd)
        t, arr, v = c.t[keep], c.arrival[keep], c.values[keep]
        late = late_mask(t, arr, buffer)
        if late.any():
            book.drop("late", int(late.sum()), what)
            back = float(np.max(np.maximum.accumulate(t[np.argsort(arr, kind="stable")]) - t))
            book.notes.append(
                f"{what}: stamps go back by up to {back:.3g} s against arrival order (more "
                f"than [time] reorder_buffer = {buffer:g} s); if the clock was reset, read "
                "the log with [time] source = \"log\""
            )
        ts.append(t[~late])
        vs.append(v[~late])
        kinds.add(c.kind)
    if len(kinds) > 1:
        raise LogFormatError(f"{name}: commands of different kinds {sorted(kinds)} on one robot")
    widths = {v.shape[1] for v in vs}
    if len(widths) > 1:
        raise LogFormatError(f"{name}: chunks with different numbers of values {sorted(widths)}")
    t = np.concatenate(ts)
    v = np.concatenate(vs)
    keep, dup = sort_dedup(t)
    book.drop("duplicate", dup, name)
    t, v = t[keep], v[keep]
    n_gap, longest, at = gaps(t)
    if n_gap:
        book.notes.append(f"{name}: {n_gap} gap(s) in the stream, the longest {longest:.3g} s "
                          f"from t = {at:.6g} s (kept; the estimator predicts across gaps)")
    if t.size == 0:
        return None
    return t, v, kinds.pop()


def _ranges(chunks: list[RawRanges], team: TeamConfig, keys: dict[str, int], buffer: float,
            book: _Book) -> RangeRecords:
    max_range = team.ranging.max_range
    cols: list[tuple[FloatArray, NDArray[np.int64], NDArray[np.int64], FloatArray, FloatArray]]
    cols = []
    unknown: set[str] = set()
    for c in chunks:
        what = f"ranges ({c.source})" if c.source else "ranges"
        usrc, isrc = np.unique(c.src, return_inverse=True)
        udst, idst = np.unique(c.dst, return_inverse=True)
        src = np.array([keys.get(str(s), -1) for s in usrc], dtype=np.int64)[isrc]
        dst = np.array([keys.get(str(s), -1) for s in udst], dtype=np.int64)[idst]
        unk = (src < 0) | (dst < 0)
        unknown.update(str(s) for s in usrc if str(s) not in keys)
        unknown.update(str(s) for s in udst if str(s) not in keys)
        book.drop("unknown_node", int(unk.sum()), what)
        rng = c.range
        nan = ~unk & ~(np.isfinite(rng) & np.isfinite(c.t))
        absurd = ~unk & ~nan & ((rng < 0) | (rng > max_range) | (src == dst))
        book.drop("nan", int(nan.sum()), what)
        book.drop("absurd", int(absurd.sum()), what)
        keep = ~(unk | nan | absurd)
        t, arr = c.t[keep], c.arrival[keep]
        late = late_mask(t, arr, buffer)
        book.drop("late", int(late.sum()), what)
        ok = np.flatnonzero(keep)[~late]
        var = c.variance[ok].astype(np.float64)
        var[~(np.isfinite(var) & (var > 0))] = np.nan
        cols.append((c.t[ok], src[ok], dst[ok], rng[ok].astype(np.float64), var))
    if unknown:
        shown = ", ".join(sorted(unknown)[:10]) + (" ..." if len(unknown) > 10 else "")
        book.notes.append(
            f"ranges to node ids the team file does not name were dropped: {shown} (add them "
            "as [[beacons]] with their positions, or as [[robots]])"
        )
    if not cols:
        e = np.zeros(0)
        return RangeRecords(e, e.astype(np.int64), e.astype(np.int64), e, e)
    t, src, dst, rng, var = (np.concatenate([c[i] for c in cols]) for i in range(5))
    keep, dup = sort_dedup(t, src, dst)
    book.drop("duplicate", dup, "ranges")
    n_gap, longest, at = gaps(t[keep])
    if n_gap:
        book.notes.append(f"ranges: {n_gap} gap(s), the longest {longest:.3g} s from "
                          f"t = {at:.6g} s (kept)")
    return RangeRecords(t[keep], src[keep].astype(np.int64), dst[keep].astype(np.int64),
                        rng[keep], var[keep])


def assemble_team_log(streams: list[RawStream], ranges: list[RawRanges], team: TeamConfig, *,
             source: str, names: bool = False, warn: bool = True) -> TeamLog:
    """Clean and merge decoded chunks into a :class:`~coopdiag.fusion.TeamLog`.

    Parameters
    ----------
    streams, ranges : lists of chunks
        As produced by a reader.
    team : TeamConfig
    source : str
        What was read (for the report).
    names : bool
        Whether range ends may be robot names (tables) besides node ids.
    warn : bool
        Emit every note as a :class:`~coopdiag.errors.LogWarning`.

    Returns
    -------
    TeamLog

    Raises
    ------
    LogFormatError
        No robot heard at all, or inconsistent chunks of one stream.
    """
    book = _Book()
    buffer = team.time.reorder_buffer
    keys = node_keys(team, names=names)
    rr = _ranges(ranges, team, keys, buffer, book)
    by: dict[tuple[int, str], list[RawStream]] = defaultdict(list)
    for s in streams:
        by[(s.robot, s.role)].append(s)
    robots = []
    for k, r in enumerate(team.robots):
        got: dict[str, tuple[FloatArray, FloatArray, str] | None] = {
            role: _stream(by[(k, role)], f"{r.name} {role}", buffer, book) if by[(k, role)]
            else None for role in ROLES
        }
        odo, cmd, imu, tru = (got[role] for role in ROLES)
        robots.append(RobotStreams(
            odometry=None if odo is None else OdometryRecords(odo[0], odo[1][:, :3].copy(),
                                                              odo[1][:, 3:6].copy()),
            commands=None if cmd is None else CommandRecords(
                cmd[0], cmd[1], "effort" if cmd[2] == "effort" else "twist"),
            imu=None if imu is None else ImuRecords(imu[0], imu[1][:, 0].copy(),
                                                    imu[1][:, 1:3].copy()),
            truth=None if tru is None else TruthRecords(tru[0], tru[1][:, :3].copy()),
        ))
    nb = len(team.beacons)
    in_range = set(np.unique(np.concatenate([rr.src, rr.dst])).tolist()) if len(rr) else set()
    heard = [any(x is not None for x in (s.odometry, s.commands, s.imu)) or (nb + k) in in_range
             for k, s in enumerate(robots)]
    if not any(heard):
        raise LogFormatError(
            f"{source}: no robot of the team file is heard (no odometry, command or IMU "
            "message on their topics and no range to or from their ids); check the topics "
            "and ids of [[robots]] against the log"
        )
    silent = [r.name for r, h in zip(team.robots, heard, strict=True) if not h]
    if silent:
        book.notes.append(f"robots never heard in the log: {', '.join(silent)}")
    if warn:
        for note in book.notes:
            warnings.warn(note, LogWarning, stacklevel=3)
    return TeamLog(
        robots=tuple(r.name for r in team.robots),
        beacons=np.array([[b.x, b.y] for b in team.beacons], dtype=np.float64).reshape(-1, 2),
        ranges=rr,
        streams=tuple(robots),
        dropped=dict(book.dropped),
        source=source,
        notes=tuple(book.notes),
    )
