"""Read ROS bags (rosbag2 with MCAP or sqlite3 storage, ROS 1 ``.bag``) through ``rosbags``.

A LOG argument is one bag (a rosbag2 folder with ``metadata.yaml``, a ``.mcap`` or
``.db3`` file, a ROS 1 ``.bag`` file) or a folder holding several (one per robot, say);
their messages are merged in time order. Message definitions come from the bag
(``rosbags.highlevel.AnyReader`` registers the ones a bag embeds); a type a bag does not
define is taken from ``rosbags``' ROS 2 Humble / ROS 1 Noetic stores or from
:data:`~coopdiag.io.logs.adapters.DEFINITIONS`, and a type found nowhere is an error naming
it. The only per-message Python work is collecting the raw bytes the reader yields; fields
are decoded for a whole topic at once (:class:`~coopdiag.io.logs.layout.MessageBatch`).
"""

from __future__ import annotations

import re
from collections import ChainMap, defaultdict
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from coopdiag.errors import LogFormatError
from coopdiag.io.logs.adapters import (
    ADAPTERS,
    DEFINITIONS,
    Adapter,
    AdapterContext,
    Decoded,
    DecodedRanges,
    normalize_type,
)
from coopdiag.io.logs.assemble import RawRanges, RawStream
from coopdiag.io.logs.layout import MessageBatch
from coopdiag.logs.team import TeamConfig

__all__ = ["bags_at", "builtin_typestore", "find_bags", "is_bag", "read_bags"]

_BAG_SUFFIXES = (".bag", ".mcap", ".db3")
#: Which adapter role each team-file topic needs.
_ROLE_OF_TOPIC = {"odom": "pose", "truth": "pose", "cmd": "command", "imu": "imu",
                  "ranges": "range"}


@lru_cache(maxsize=2)
def builtin_typestore(ros2: bool = True) -> Any:
    """``rosbags``' ROS 2 Humble (or ROS 1 Noetic) store plus coopdiag's driver types.

    Parameters
    ----------
    ros2 : bool

    Returns
    -------
    rosbags.typesys.store.Typestore
    """
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE if ros2 else Stores.ROS1_NOETIC)
    types: dict[str, Any] = {}
    for name, text in DEFINITIONS.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def is_bag(path: Path) -> bool:
    """Whether ``path`` is one bag (rosbag2 folder, ``.mcap``/``.db3``/``.bag`` file)."""
    if path.is_dir():
        return (path / "metadata.yaml").is_file()
    return path.suffix in _BAG_SUFFIXES


def bags_at(path: Path) -> list[Path]:
    """The bags at ``path``: itself, or the bags in a folder (sorted by name); may be empty."""
    if is_bag(path):
        return [path]
    if path.is_dir():
        return sorted(p for p in path.iterdir() if not p.name.startswith(".") and is_bag(p))
    return []


def find_bags(path: Path) -> list[Path]:
    """The bags a LOG argument names: itself, or the bags in a folder (sorted by name).

    Raises
    ------
    LogFormatError
        No such path, or a folder without any bag.
    """
    if not path.exists():
        raise LogFormatError(f"{path}: no such file or folder")
    bags = bags_at(path)
    if bags:
        return bags
    raise LogFormatError(
        f"{path}: not a ROS bag (a rosbag2 folder with metadata.yaml, a .mcap/.db3 or a ROS 1 "
        ".bag file) nor a folder holding some"
    )


def _topic_roles(team: TeamConfig) -> dict[str, list[tuple[int, str]]]:
    roles: dict[str, list[tuple[int, str]]] = defaultdict(list)
    for k, r in enumerate(team.robots):
        for role, topic in r.topics.model_dump().items():
            if topic:
                roles[topic].append((k, role))
    return roles


def _adapter(topic: str, msgtype: str, role: str, team: TeamConfig) -> Adapter:
    need = _ROLE_OF_TOPIC[role]
    own = ADAPTERS.get(msgtype)
    if need == "range":
        if own is not None and own.role == "range":
            return own
        configured = ADAPTERS.get(normalize_type(team.ranging.adapter))
        if configured is None or configured.role != "range":
            known = ", ".join(k for k, a in ADAPTERS.items() if a.role == "range")
            raise LogFormatError(
                f"[ranging] adapter {team.ranging.adapter!r}: not a ranging message type "
                f"coopdiag reads; supported: {known}"
            )
        return configured
    if own is None or own.role != need:
        ok = ", ".join(k for k, a in ADAPTERS.items() if a.role == need)
        raise LogFormatError(
            f"topic {topic} ({role}) has type {msgtype}, which coopdiag does not read as "
            f"{role}; supported: {ok}"
        )
    return own


def _wrap(bag: Path, exc: BaseException) -> LogFormatError:
    return LogFormatError(
        f"{bag}: cannot read the bag ({type(exc).__name__}: {exc}); it is corrupt or "
        "truncated (a recorder killed mid-write): re-record it, or repair it (`ros2 bag "
        "reindex` for rosbag2, `rosbag reindex` for ROS 1)"
    )


def _read_one(bag: Path, team: TeamConfig, roles: Mapping[str, list[tuple[int, str]]],
              found: dict[str, str]) -> tuple[list[RawStream], list[RawRanges]]:
    from rosbags.highlevel import AnyReader

    ros2 = bag.suffix != ".bag"
    store = builtin_typestore(ros2)
    try:
        reader = AnyReader([bag], default_typestore=store)
        reader.open()
    except Exception as exc:  # rosbags raises many types for broken files
        raise _wrap(bag, exc) from None
    streams: list[RawStream] = []
    ranges: list[RawRanges] = []
    try:
        conns = [c for c in reader.connections if c.topic in roles]
        for c in reader.connections:
            found.setdefault(c.topic, normalize_type(c.msgtype))
        if not conns:
            return streams, ranges
        defs: Mapping[str, Any] = ChainMap(dict(reader.typestore.fielddefs),
                                           dict(store.fielddefs))
        batches = _fast_mcap(reader, bag, conns) if ros2 else None
        raws: dict[str, list[bytes]] = defaultdict(list)
        stamps: dict[str, list[int]] = defaultdict(list)
        if batches is None:
            try:
                for conn, t, raw in reader.messages(connections=conns):
                    raws[conn.topic].append(raw)
                    stamps[conn.topic].append(t)
            except Exception as exc:
                raise _wrap(bag, exc) from None
    finally:
        reader.close()
    ctx = AdapterContext(re.compile(team.ranging.frame_id_pattern))
    types = {c.topic: normalize_type(c.msgtype) for c in conns}
    for topic, msgtype in types.items():
        if msgtype not in defs:
            raise LogFormatError(
                f"{bag}: topic {topic} has type {msgtype}, which the bag does not define and "
                "coopdiag does not know; record with definitions embedded (rosbag2 MCAP "
                "does), or convert the bag with the package's messages installed"
            )
        source = f"{topic} in {bag.name}"
        if batches is not None:
            if topic not in batches:
                continue  # the topic is in the bag but has no message
            got = batches[topic]
            arrival = got.log_time_ns.astype(np.float64) * 1e-9
            batch = MessageBatch.from_buffer(got.blob, got.starts, got.lengths, arrival,
                                             msgtype, defs, cdr=True, source=source)
        else:
            if not raws.get(topic):
                continue
            arrival = np.asarray(stamps[topic], dtype=np.float64) * 1e-9
            batch = MessageBatch(raws[topic], arrival, msgtype, defs, cdr=ros2, source=source)
        uses = roles[topic]
        for role in {r for _, r in uses}:
            adapter = _adapter(topic, msgtype, role, team)
            out = adapter.decode(batch, ctx)
            robots = [k for k, r in uses if r == role]
            t_msg = _clock(out.stamp, arrival, team)
            if isinstance(out, DecodedRanges):
                ranges.append(_ranges(out, t_msg, arrival, robots, team, topic, bag))
            else:
                assert isinstance(out, Decoded)
                for k in robots:
                    streams.append(RawStream(k, role, t_msg, arrival, out.values, out.kind,
                                             f"{topic} in {bag.name}"))
    return streams, ranges


def _fast_mcap(reader: Any, bag: Path, conns: list[Any]) -> dict[str, Any] | None:
    """The wanted topics of an MCAP-stored bag by :func:`scan_mcap`; None: use rosbags."""
    from coopdiag.io.logs.mcap_scan import McapMessages, scan_mcap

    try:
        per_message = reader.readers[0].compression_mode == "message"
    except Exception:
        per_message = True
    if per_message:  # each message zstd-compressed: rosbags decompresses them
        return None
    storage = getattr(reader.readers[0], "storage", None)
    parts = getattr(storage, "storages", None) or [storage]
    found_paths = [getattr(p, "path", None) for p in parts]
    paths = [Path(p) for p in found_paths if p is not None]
    if not paths or len(paths) < len(found_paths) or any(p.suffix != ".mcap" for p in paths):
        return None
    topics = {c.topic for c in conns}
    try:
        found: dict[str, list[McapMessages]] = defaultdict(list)
        for p in paths:
            for topic, msgs in scan_mcap(p, topics).items():
                found[topic].append(msgs)
    except Exception:  # anything unexpected: rosbags reads it (and names a damage)
        return None
    if any(len(items) > 1 for items in found.values()):
        return None  # a bag split over several files: rosbags merges them
    return {topic: items[0] for topic, items in found.items()}


def _clock(stamp: np.ndarray | None, arrival: np.ndarray, team: TeamConfig) -> np.ndarray:
    if team.time.source == "log" or stamp is None:
        return arrival
    return np.where(np.isfinite(stamp), stamp, arrival)


def _ranges(out: DecodedRanges, t_msg: np.ndarray, arrival: np.ndarray, robots: list[int],
            team: TeamConfig, topic: str, bag: Path) -> RawRanges:
    if out.local is None:
        if len(robots) > 1:
            names = ", ".join(team.robots[k].name for k in robots)
            raise LogFormatError(
                f"topic {topic} is the ranges topic of several robots ({names}) but its "
                "messages do not name the near node; give each robot its own ranges topic"
            )
        local = np.full(out.owner.shape[0], str(team.robots[robots[0]].id))
    else:
        local = out.local
    return RawRanges(t_msg[out.owner], arrival[out.owner], local.astype(str),
                     out.remote.astype(str), out.range, out.variance, f"{topic} in {bag.name}")


def read_bags(path: Path, team: TeamConfig) -> tuple[list[RawStream], list[RawRanges], str]:
    """Decode every team-file topic of the bags at ``path``.

    Parameters
    ----------
    path : Path
        One bag or a folder of bags.
    team : TeamConfig

    Returns
    -------
    streams, ranges : lists of chunks
        For :func:`~coopdiag.io.logs.assemble.assemble_team_log`.
    source : str
        A description of what was read.

    Raises
    ------
    LogFormatError
        A corrupt or truncated bag, a topic of the team file in none of the bags (the
        message lists the topics there are), an unsupported or undefined message type.
    """
    bags = find_bags(path)
    roles = _topic_roles(team)
    found: dict[str, str] = {}
    streams: list[RawStream] = []
    ranges: list[RawRanges] = []
    for bag in bags:
        s, r = _read_one(bag, team, roles, found)
        streams += s
        ranges += r
    missing = sorted(t for t in roles if t not in found)
    if missing:
        avail = ", ".join(f"{t} ({m})" for t, m in sorted(found.items())) or "none"
        raise LogFormatError(
            f"{path}: topics of the team file not in the log: {', '.join(missing)}; the log "
            f"has: {avail}. Fix [robots.topics] in the team file"
        )
    kinds = sorted({"ROS 1" if b.suffix == ".bag" else "rosbag2" for b in bags})
    return streams, ranges, f"{path} ({len(bags)} bag(s), {' + '.join(kinds)})"
