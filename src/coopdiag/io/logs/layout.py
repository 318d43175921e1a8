"""Vectorized field extraction from serialized ROS messages (CDR for ROS 2, ROS 1 wire format).

Deserializing a message object per message costs tens of microseconds (an
``nav_msgs/msg/Odometry`` takes ~23 µs with ``rosbags``' typestore), too slow for logs of
millions of messages. Messages of one topic almost always share one *layout*: the same
string lengths and sequence counts, hence every field at the same byte offset. So a
:class:`MessageBatch` walks the type definition once over a template message, records the
offset of every primitive field and of every length prefix, and reads a field for all
messages of that layout at once (a compiled gather of just that field's bytes from the
buffer holding the messages, then one ``numpy`` view). A message whose length
prefixes differ from the template's starts a new layout (the walk is repeated for it), so
variable-length messages (a node list that grows) are still read exactly, just with one
walk per distinct layout.

Wire formats
------------
* CDR (ROS 2, XCDR1 little endian): a 4-byte encapsulation header, then the fields, each
  aligned to its own size (at most 8) relative to the end of the header; strings are a
  ``uint32`` length that counts a terminating NUL, then the bytes; sequences a ``uint32``
  count, then the elements.
* ROS 1: no header, no alignment, strings without NUL.

Field paths are dotted names (``"header.stamp.sec"``, ``"pose.pose.position.x"``); the
elements of a sequence or array of messages are ``"nodes[3].dis"``, and ``"nodes[].dis"``
asks for all of them (a *ragged* field, see :meth:`MessageBatch.ragged`).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from coopdiag.errors import LogFormatError

__all__ = ["Layout", "MessageBatch", "walk"]

# rosbags' field-description node types (rosbags.typesys.base.Nodetype).
_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4

_PRIMITIVES: dict[str, str] = {
    "bool": "u1", "byte": "u1", "char": "u1", "octet": "u1", "int8": "i1", "uint8": "u1",
    "int16": "<i2", "uint16": "<u2", "int32": "<i4", "uint32": "<u4", "int64": "<i8",
    "uint64": "<u8", "float32": "<f4", "float64": "<f8",
}

FieldDefs = Mapping[str, Any]


@dataclass(frozen=True)
class Leaf:
    """A primitive field at a fixed offset: ``count`` values of ``dtype`` (or a string)."""

    offset: int
    dtype: str  # numpy dtype, or "S" for a string of ``count`` bytes
    count: int


@dataclass(frozen=True)
class Layout:
    """Where every field of one message layout lies.

    Attributes
    ----------
    size : int
        Serialized length (bytes).
    leaves : dict of str to Leaf
        Every primitive field (and string), by path.
    marks : tuple of int
        Offsets of the ``uint32`` length prefixes (strings, sequences): two messages of
        the same size and the same bytes there have the same layout.
    """

    size: int
    leaves: dict[str, Leaf]
    marks: tuple[int, ...]


class _Walker:
    def __init__(self, raw: bytes, defs: FieldDefs, cdr: bool) -> None:
        self.raw = raw
        self.defs = defs
        self.cdr = cdr
        self.pos = 4 if cdr else 0
        self.leaves: dict[str, Leaf] = {}
        self.marks: list[int] = []

    def align(self, size: int) -> None:
        if self.cdr and size > 1:
            self.pos += (-(self.pos - 4)) % min(size, 8)

    def u32(self) -> int:
        self.align(4)
        if self.pos + 4 > len(self.raw):
            raise LogFormatError("message shorter than its type definition (truncated data)")
        self.marks.append(self.pos)
        v = int.from_bytes(self.raw[self.pos:self.pos + 4], "little")
        self.pos += 4
        return v

    def message(self, msgtype: str, prefix: str) -> None:
        try:
            _consts, fields = self.defs[msgtype]
        except KeyError:
            raise LogFormatError(
                f"message type {msgtype!r}: no definition (neither in the bag nor known to "
                "coopdiag)"
            ) from None
        if not fields:  # an empty message carries one placeholder byte in CDR
            self.pos += 1 if self.cdr else 0
            return
        for name, desc in fields:
            self.field(desc, f"{prefix}{name}")

    def field(self, desc: tuple[int, Any], path: str) -> None:
        kind, spec = desc
        if kind == _BASE:
            self.base(spec[0], path, 1)
        elif kind == _NAME:
            self.message(spec, path + ".")
        elif kind in (_ARRAY, _SEQUENCE):
            (ekind, espec), length = spec
            n = int(length) if kind == _ARRAY else self.u32()
            if ekind == _BASE and espec[0] in _PRIMITIVES:
                self.base(espec[0], path, n)
            else:
                for i in range(n):
                    self.field((ekind, espec), f"{path}[{i}]")
        else:  # pragma: no cover - rosbags has no other node types
            raise LogFormatError(f"{path}: unsupported field kind {kind}")

    def base(self, typ: str, path: str, count: int) -> None:
        if typ == "string":
            n = self.u32()
            length = max(n - 1, 0) if self.cdr else n
            self.leaves[path] = Leaf(self.pos, "S", length)
            self.pos += n
            return
        dt = _PRIMITIVES.get(typ)
        if dt is None:
            raise LogFormatError(f"{path}: unsupported primitive type {typ!r}")
        size = np.dtype(dt).itemsize
        if count:
            self.align(size)
        self.leaves[path] = Leaf(self.pos, dt, count)
        self.pos += size * count


def walk(raw: bytes, msgtype: str, defs: FieldDefs, *, cdr: bool) -> Layout:
    """The layout of one serialized message.

    Parameters
    ----------
    raw : bytes
        One serialized message.
    msgtype : str
        Its type, e.g. ``"nav_msgs/msg/Odometry"``.
    defs : mapping
        ``rosbags`` field definitions (``Typestore.fielddefs``) holding the type and every
        type it nests.
    cdr : bool
        CDR (ROS 2) or ROS 1 wire format.

    Returns
    -------
    Layout

    Raises
    ------
    LogFormatError
        A type without definition, or a message shorter than its definition.
    """
    w = _Walker(raw, defs, cdr)
    w.message(msgtype, "")
    if w.pos > len(raw):
        raise LogFormatError(
            f"{msgtype}: a message of {len(raw)} bytes is shorter than its definition "
            f"({w.pos} bytes): truncated or written with another definition"
        )
    return Layout(len(raw), w.leaves, tuple(w.marks))


@njit(cache=True)
def _cols(blob: NDArray[np.uint8], starts: NDArray[np.int64], size: int) -> NDArray[np.uint8]:
    """``blob[starts[i]:starts[i] + size]`` for every i, as rows (a compiled copy loop)."""
    out = np.empty((starts.shape[0], size), dtype=np.uint8)
    for i in range(starts.shape[0]):
        s = starts[i]
        for j in range(size):
            out[i, j] = blob[s + j]
    return out


class _Rows:
    """Messages of one size in a buffer; bytes are copied out only for the fields read.

    Touching only the bytes of the fields read (tens of bytes of an Odometry's 724) keeps
    the memory written small: copying whole messages out of a large log costs more in
    fresh memory than all the decoding.
    """

    def __init__(self, blob: NDArray[np.uint8], starts: NDArray[np.int64], size: int) -> None:
        self.blob = blob
        self.starts = np.ascontiguousarray(starts, dtype=np.int64)
        self.size = size
        self.n = int(self.starts.shape[0])

    def cols(self, offset: int, size: int) -> NDArray[np.uint8]:
        """Bytes ``offset .. offset + size`` of every message, shape (n, size)."""
        return _cols(self.blob, self.starts + offset, size)

    def row(self, i: int) -> bytes:
        """Message i."""
        s = int(self.starts[i])
        return self.blob[s:s + self.size].tobytes()

    def take(self, which: NDArray[np.intp]) -> _Rows:
        """The messages ``which``."""
        return _Rows(self.blob, self.starts[which], self.size)


def _ragged_pattern(path: str) -> re.Pattern[str]:
    return re.compile(re.escape(path).replace(r"\[\]", r"\[(\d+)\]") + "$")


class MessageBatch:
    """The messages of one topic, with vectorized access to their fields.

    Parameters
    ----------
    raws : sequence of bytes
        The serialized messages, in the order read.
    log_time : (n,) float
        The recorder's receive time of each (s).
    msgtype : str
    defs : mapping
        Field definitions (see :func:`walk`).
    cdr : bool
        CDR (ROS 2) or ROS 1 wire format.
    source : str
        Topic (and bag) for error messages.

    Raises
    ------
    LogFormatError
        A message that does not match its definition, or big-endian CDR.
    """

    def __init__(self, raws: Sequence[bytes], log_time: NDArray[np.float64], msgtype: str,
                 defs: FieldDefs, *, cdr: bool, source: str = "") -> None:
        self.msgtype = msgtype
        self.defs = defs
        self.source = source or msgtype
        self.log_time = np.asarray(log_time, dtype=np.float64)
        self.n = len(raws)
        # groups: (message indices, layout, where those messages' bytes are)
        self._groups: list[tuple[NDArray[np.intp], Layout, _Rows]] = []
        if self.n == 0:
            return
        lengths = np.fromiter((len(r) for r in raws), dtype=np.int64, count=self.n)
        blob = np.frombuffer(b"".join(raws), dtype=np.uint8)
        self._build(blob, lengths, cdr)

    @classmethod
    def from_buffer(cls, blob: NDArray[np.uint8], starts: NDArray[np.int64],
                    lengths: NDArray[np.int64], log_time: NDArray[np.float64], msgtype: str,
                    defs: FieldDefs, *, cdr: bool, source: str = "") -> MessageBatch:
        """The batch of messages ``blob[starts[i]:starts[i] + lengths[i]]``."""
        batch = cls([], log_time, msgtype, defs, cdr=cdr, source=source)
        batch.n = int(lengths.shape[0])
        if batch.n:
            s, n = np.asarray(starts, dtype=np.int64), np.asarray(lengths, dtype=np.int64)
            if s.min() < 0 or int((s + n).max()) > blob.shape[0]:
                raise LogFormatError(f"{source}: messages beyond the end of the data")
            batch._build(blob, n, cdr, s)
        return batch

    def _build(self, blob: NDArray[np.uint8], lengths: NDArray[np.int64], cdr: bool,
               starts: NDArray[np.int64] | None = None) -> None:
        if starts is None:
            starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        for size in np.unique(lengths):
            idx = np.flatnonzero(lengths == size)
            self._split(idx, _Rows(blob, starts[idx], int(size)), cdr)

    def _split(self, idx: NDArray[np.intp], mat: _Rows, cdr: bool) -> None:
        if cdr:
            if mat.size < 4:
                raise LogFormatError(f"{self.source}: a message shorter than its CDR header")
            if np.any(mat.cols(1, 1) != 1):
                raise LogFormatError(
                    f"{self.source}: big-endian (or non-CDR) messages; coopdiag reads "
                    "little-endian CDR (what every ROS 2 middleware writes on x86 and ARM)"
                )
        rest = np.arange(idx.size)
        while rest.size:
            try:
                layout = walk(mat.row(int(rest[0])), self.msgtype, self.defs, cdr=cdr)
            except LogFormatError as exc:
                raise LogFormatError(f"{self.source}: {exc}") from None
            rows = mat if rest.size == mat.n else mat.take(rest)
            same = np.ones(rest.size, dtype=bool)
            for m in layout.marks:
                c = rows.cols(m, 4)
                same &= np.all(c == c[0], axis=1)
            if same.all():  # the common case: one layout for every message left
                self._groups.append((idx[rest], layout, rows))
                return
            self._groups.append((idx[rest[same]], layout, rows.take(np.flatnonzero(same))))
            rest = rest[~same]

    @property
    def n_layouts(self) -> int:
        """Number of distinct layouts (1 for a fixed-size topic)."""
        return len(self._groups)

    def has(self, path: str) -> bool:
        """Whether the type has a (non-ragged) field ``path`` (a message or a primitive)."""
        typ: Any = self.msgtype
        for part in path.split("."):
            entry = self.defs.get(typ) if isinstance(typ, str) else None
            if entry is None:
                return False
            found = dict(entry[1]).get(part)
            if found is None:
                return False
            typ = found[1] if found[0] == _NAME else None
        return True

    @staticmethod
    def _extract(mat: _Rows, leaf: Leaf) -> NDArray[Any]:
        if leaf.dtype == "S":
            if leaf.count == 0:
                return np.full(mat.n, "", dtype="U1")
            return mat.cols(leaf.offset, leaf.count).view(f"S{leaf.count}").ravel().astype(str)
        size = np.dtype(leaf.dtype).itemsize * leaf.count
        if size == 0:
            return np.zeros((mat.n, 0), dtype=leaf.dtype)
        return mat.cols(leaf.offset, size).view(leaf.dtype)

    def field(self, path: str) -> NDArray[Any]:
        """A field of every message.

        Parameters
        ----------
        path : str
            Dotted path to a primitive, a fixed array, a sequence of primitives (equal
            length in every message) or a string.

        Returns
        -------
        ndarray
            Shape ``(n,)`` for a scalar or a string (``str`` values), ``(n, k)`` for an
            array or sequence of k numbers (float64 for floats, int64 for integers).

        Raises
        ------
        LogFormatError
            No such field, or a sequence whose length differs between messages.
        """
        out: NDArray[Any] | None = None
        width: int | None = None
        for idx, layout, mat in self._groups:
            leaf = layout.leaves.get(path)
            if leaf is None:
                raise LogFormatError(f"{self.source}: type {self.msgtype} has no field {path!r}")
            vals = self._extract(mat, leaf)
            if leaf.dtype != "S":
                vals = vals.astype(np.float64 if vals.dtype.kind == "f" else np.int64)
                if leaf.count == 1 and not self._is_array(path):
                    vals = vals[:, 0]
            if out is None:
                width = vals.shape[1] if vals.ndim == 2 else None
                shape = (self.n,) if width is None else (self.n, width)
                out = np.empty(shape, dtype=vals.dtype if vals.dtype.kind != "U" else object)
            elif (vals.shape[1] if vals.ndim == 2 else None) != width:
                raise LogFormatError(
                    f"{self.source}: field {path!r} has {width} values in some messages and "
                    f"{vals.shape[1] if vals.ndim == 2 else 1} in others"
                )
            out[idx] = vals
        if out is None:
            return np.empty(0)
        return out.astype(str) if out.dtype == object else out

    def _is_array(self, path: str) -> bool:
        """Whether ``path`` is declared as an array or sequence (not a scalar)."""
        *head, last = path.split(".")
        typ: Any = self.msgtype
        for part in head:
            typ = dict(self.defs[typ][1])[part][1]
        kind = dict(self.defs[typ][1])[last][0]
        return bool(kind in (_ARRAY, _SEQUENCE))

    def ragged(self, path: str) -> tuple[NDArray[Any], NDArray[np.intp]]:
        """A field of every element of a sequence of messages, e.g. ``"nodes[].dis"``.

        Returns
        -------
        values : ndarray, shape (N,)
            The field of every element of every message, message by message, elements in
            order (float64 numbers, int64 integers or ``str``).
        owner : ndarray of intp, shape (N,)
            The index of the message each value belongs to.
        """
        pattern = _ragged_pattern(path)
        parts: list[tuple[NDArray[np.intp], NDArray[np.intp], NDArray[Any]]] = []
        for idx, layout, mat in self._groups:
            hits = sorted((int(mm.group(1)), leaf) for p, leaf in layout.leaves.items()
                          if (mm := pattern.match(p)))
            for pos, leaf in hits:
                vals = self._extract(mat, leaf)
                if leaf.dtype != "S":
                    vals = vals[:, 0].astype(np.float64 if vals.dtype.kind == "f" else np.int64)
                parts.append((idx, np.full(idx.size, pos, dtype=np.intp), vals))
        if not parts:
            return np.empty(0), np.empty(0, dtype=np.intp)
        owner = np.concatenate([p[0] for p in parts])
        element = np.concatenate([p[1] for p in parts])
        values = np.concatenate([p[2] for p in parts])
        order = np.lexsort((element, owner))
        return values[order], owner[order].astype(np.intp)
