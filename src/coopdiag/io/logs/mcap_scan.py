"""A vectorized scan of MCAP files: every message of the wanted topics, no per-message Python.

``rosbags`` yields one ``(connection, time, bytes)`` tuple per message through three
generator layers (a few microseconds each on an idle core, several times that on a
loaded one). MCAP is a sequence of records ``(opcode u8, length u64, body)``; messages sit
in chunks (optionally zstd- or lz4-compressed). :func:`scan_mcap` walks the top-level
records in Python (channels, chunks: a few thousand), decompresses each chunk with
``rosbags``' own helper (which checks the chunk's size and CRC), finds the record
boundaries inside it with a compiled loop, and reads channel ids and log times of all
message records at once. It returns, per wanted topic, the concatenated message bytes and
their offsets, lengths and log times: what :class:`~coopdiag.io.logs.layout.MessageBatch`
takes.

Only what the MCAP specification (https://mcap.dev/spec) defines is read: magic,
Header, Channel (0x04), Message (0x05) and Chunk (0x06) records; other records are
skipped by their length. Anything unexpected raises, and the caller falls back to
``rosbags``' reader (which then reports a damaged file precisely).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit
from numpy.typing import NDArray

__all__ = ["McapMessages", "scan_mcap"]

_MAGIC = b"\x89MCAP0\r\n"
_CHANNEL, _MESSAGE, _CHUNK = 0x04, 0x05, 0x06


@dataclass(frozen=True)
class McapMessages:
    """The messages of one topic: ``blob[starts[i]:starts[i] + lengths[i]]`` is message i.

    ``blob`` may hold other data (other topics, record headers) between the messages.
    """

    blob: NDArray[np.uint8]
    starts: NDArray[np.int64]
    lengths: NDArray[np.int64]
    log_time_ns: NDArray[np.int64]


@njit(cache=True)
def _records(buf: NDArray[np.uint8], begin: int, end: int
             ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.uint8]]:
    """Offsets of the bodies, their lengths and the opcodes of the records in buf[begin:end]."""
    n_max = (end - begin) // 9 + 1
    offs = np.empty(n_max, np.int64)
    lens = np.empty(n_max, np.int64)
    ops = np.empty(n_max, np.uint8)
    k = 0
    p = begin
    while p + 9 <= end:
        length = 0
        for i in range(8):
            length |= int(buf[p + 1 + i]) << (8 * i)
        if length < 0 or p + 9 + length > end:
            return offs[:0], lens[:0], ops[:0]  # broken: the caller sees no records
        ops[k] = buf[p]
        offs[k] = p + 9
        lens[k] = length
        k += 1
        p += 9 + length
    if p != end:
        return offs[:0], lens[:0], ops[:0]
    return offs[:k], lens[:k], ops[:k]


def _u(buf: NDArray[np.uint8], at: int, size: int) -> int:
    return int.from_bytes(buf[at:at + size].tobytes(), "little")


def _string(buf: NDArray[np.uint8], at: int) -> tuple[str, int]:
    n = _u(buf, at, 4)
    return buf[at + 4:at + 4 + n].tobytes().decode("utf-8"), at + 4 + n


def _gather(buf: NDArray[np.uint8], offs: NDArray[np.int64], size: int) -> NDArray[np.int64]:
    """Little-endian unsigned integers of ``size`` bytes at ``offs`` (vectorized)."""
    b = buf[offs[:, None] + np.arange(size)[None, :]].astype(np.uint64)
    shifts = (8 * np.arange(size)).astype(np.uint64)
    out = np.bitwise_or.reduce(b << shifts[None, :], axis=1).astype(np.int64)
    return np.asarray(out, dtype=np.int64)


class _Collect:
    def __init__(self, topics: set[str]) -> None:
        self.topics = topics
        self.channels: dict[int, str] = {}
        self.parts: list[tuple[NDArray[np.uint8], NDArray[np.int64], NDArray[np.int64],
                               NDArray[np.int64], NDArray[np.int64]]] = []

    def records(self, buf: NDArray[np.uint8], begin: int, end: int) -> None:
        offs, lens, ops = _records(buf, begin, end)
        if end > begin and offs.size == 0:
            raise ValueError("MCAP records do not tile the data (truncated or corrupt)")
        for o in offs[ops == _CHANNEL].tolist():
            topic, _ = _string(buf, o + 4)
            self.channels[_u(buf, o, 2)] = topic
        m = ops == _MESSAGE
        if m.any():
            mo, ml = offs[m], lens[m]
            if np.any(ml < 22):
                raise ValueError("MCAP message record shorter than its header")
            self.parts.append((buf, _gather(buf, mo, 2), mo + 22, ml - 22,
                               _gather(buf, mo + 6, 8)))
        for o, ln in zip(offs[ops == _CHUNK].tolist(), lens[ops == _CHUNK].tolist(),
                         strict=True):
            self.chunk(buf, o, ln)

    def chunk(self, buf: NDArray[np.uint8], o: int, ln: int) -> None:
        from rosbags.rosbag2.storage_mcap import decompress

        size = _u(buf, o + 16, 8)
        crc = _u(buf, o + 24, 4)
        compression, p = _string(buf, o + 28)
        n = _u(buf, p, 8)
        if p + 8 + n > o + ln:
            raise ValueError("MCAP chunk data beyond its record")
        if compression == "":  # scanned in place: the messages stay in the file's buffer
            if size != n or (crc and zlib.crc32(buf[p + 8:p + 8 + n].data) != crc):
                raise ValueError("MCAP chunk size or CRC mismatch")
            self.records(buf, p + 8, p + 8 + n)
            return
        raw = np.frombuffer(decompress(buf[p + 8:p + 8 + n].tobytes(), compression, size, crc),
                            dtype=np.uint8)
        self.records(raw, 0, raw.shape[0])


def scan_mcap(path: Path, topics: set[str]) -> dict[str, McapMessages]:
    """The messages of ``topics`` in one MCAP file, in file order.

    Parameters
    ----------
    path : Path
        An ``.mcap`` file.
    topics : set of str

    Returns
    -------
    dict of str to McapMessages
        Topics of ``topics`` found in the file (with at least one message); they share one
        ``blob`` (the file, or its decompressed chunks back to back).

    Raises
    ------
    ValueError
        Not an MCAP file, or records that do not fit together (truncated or corrupt).
    """
    buf = np.memmap(path, dtype=np.uint8, mode="r")
    if buf.shape[0] < 16 or buf[:8].tobytes() != _MAGIC or buf[-8:].tobytes() != _MAGIC:
        raise ValueError(f"{path}: not a complete MCAP file (magic missing)")
    col = _Collect(topics)
    col.records(buf, 8, buf.shape[0] - 8)
    wanted = {cid: t for cid, t in col.channels.items() if t in topics}
    # one buffer for all: the file itself if no chunk was decompressed, else all of them
    buffers: list[NDArray[np.uint8]] = []
    base: dict[int, int] = {}
    for b, *_ in col.parts:
        if id(b) not in base:
            base[id(b)] = sum(x.shape[0] for x in buffers)
            buffers.append(b)
    if not buffers:
        return {}
    blob = buffers[0] if len(buffers) == 1 else np.concatenate(buffers)
    cid = np.concatenate([p[1] for p in col.parts])
    starts = np.concatenate([p[2] + base[id(p[0])] for p in col.parts])
    lengths = np.concatenate([p[3] for p in col.parts])
    times = np.concatenate([p[4] for p in col.parts])
    order = np.argsort(cid, kind="stable")  # messages of each channel, in file order
    sorted_cid = cid[order]
    out: dict[str, McapMessages] = {}
    for topic in set(wanted.values()):
        ids = [c for c, t in wanted.items() if t == topic]
        pick = np.concatenate([order[np.searchsorted(sorted_cid, c, "left"):
                                     np.searchsorted(sorted_cid, c, "right")] for c in ids])
        if pick.size:
            pick.sort()
            out[topic] = McapMessages(blob, starts[pick], lengths[pick], times[pick])
    return out


def _ranges_index(starts: NDArray[np.int64], lengths: NDArray[np.int64]) -> NDArray[np.int64]:
    """``concatenate([arange(s, s + n) for s, n in ...])`` without a Python loop."""
    total = int(lengths.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    first = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    step = np.ones(total, dtype=np.int64)
    nz = lengths > 0
    step[first[nz]] = starts[nz] - np.concatenate([[0], (starts + lengths - 1)[nz][:-1]])
    step[0] = starts[nz][0]
    return np.cumsum(step)
