"""Zenoh sessions on loopback, publish/subscribe, and a seeded network-fault layer.

Topology of ``coopdiag live``: one Zenoh *router* listens on ``tcp/127.0.0.1:<port>`` (the
replay publisher's session), every agent and the monitor are *clients* connecting to it.
Multicast and gossip scouting are off, so sessions find each other only through the
endpoints given (two test runs on different ports never cross). ``coopdiag agent`` alone
connects to ``tcp/127.0.0.1:7447`` by default: the port zenohd and zenoh-bridge-ros2dds
listen on. Another configuration (TLS, access control, other hosts: docs/live.md) is a
Zenoh JSON5 file given with ``--zenoh-config``.

:class:`NetworkFaults` acts on the **receive side** of an agent, on its neighbours'
estimates: every sample is dropped with probability ``loss``, else delivered after
``delay_s + U(0, jitter_s)`` seconds (a jitter larger than the publish period reorders
samples). Draws come from ``numpy.random.default_rng([seed, 0x11E7])``.

This module imports ``zenoh`` (the ``[live]`` extra); ``import coopdiag`` does not import it.
"""

from __future__ import annotations

import hashlib
import heapq
import itertools
import json
import math
import socket
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from coopdiag.errors import ArgumentError, LogFormatError

__all__ = [
    "DEFAULT_ENDPOINT",
    "Fifo",
    "Inbox",
    "NetworkFaults",
    "Session",
    "free_port",
    "loopback_endpoint",
    "zenoh_config",
]

#: where ``coopdiag agent`` / ``monitor`` connect by default (zenohd / the bridge's port)
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
_FAULT_TAG = 0x11E7
Mode = Literal["router", "peer", "client"]


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def loopback_endpoint(port: int) -> str:
    """``tcp/127.0.0.1:<port>``."""
    return f"tcp/127.0.0.1:{int(port)}"


def zenoh_config(*, mode: Mode = "client", listen: Sequence[str] = (),
                 connect: Sequence[str] = (), config_file: Path | None = None) -> Any:
    """A ``zenoh.Config``: the given endpoints, multicast and gossip scouting off.

    Parameters
    ----------
    mode : {"router", "peer", "client"}
    listen, connect : sequence of str
        Zenoh endpoints (``tcp/127.0.0.1:7447``, ``tls/host:7447``, ...).
    config_file : Path, optional
        A Zenoh JSON5 configuration (TLS certificates, access control) used as the base;
        the endpoints given here replace its own when not empty.

    Raises
    ------
    LogFormatError
        The configuration file cannot be read by Zenoh.
    """
    import zenoh

    try:
        conf = zenoh.Config.from_file(str(config_file)) if config_file else zenoh.Config()
    except Exception as exc:
        raise LogFormatError(f"--zenoh-config {config_file}: Zenoh cannot read it ({exc})"
                             ) from exc
    if config_file is None:
        conf.insert_json5("mode", json.dumps(mode))
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("scouting/gossip/enabled", "false")
    if listen or config_file is None:
        conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return conf


class Session:
    """A Zenoh session with cached publishers (``put``) and subscribers (``subscribe``).

    Publishers are reliable and *block* when a queue is full (Zenoh's default drops): a
    slow agent then slows the replay instead of losing samples silently (a lost command or
    odometry sample restarts an observer). Losses are injected on purpose only, by
    :class:`NetworkFaults`.

    ``layout`` (:class:`coopdiag.live.wire.KeyLayout`, default the bridge's) maps the ROS 2
    data: a ``put`` or subscription given a ``msgtype`` uses
    :func:`~coopdiag.live.wire.data_key` (rmw_zenoh: ``<domain>/<topic>/<type>/<hash>``,
    each sample with rmw_zenoh's attachment), and the keys handed to callbacks are mapped
    back to the bridge's (:func:`~coopdiag.live.wire.topic_of`), so callers see one layout.
    Keys without a ``msgtype`` (coopdiag's own ``coopdiag/ready/...``) are used as given.
    """

    def __init__(self, config: Any, layout: Any = None) -> None:
        import zenoh

        from coopdiag.live import wire

        self._zenoh = zenoh
        self._wire = wire
        self.layout = wire.BRIDGE if layout is None else layout
        self._rmw = self.layout.name == "rmw_zenoh"
        self._z = zenoh.open(config)
        self._pubs: dict[str, Any] = {}
        self._seq: dict[str, int] = {}
        self._subs: list[Any] = []

    def put(self, key: str, payload: bytes, msgtype: str | None = None) -> None:
        """Publish ``payload`` on ``key`` (a ROS 2 topic when ``msgtype`` is given, mapped by
        the session's layout; one declared publisher per key)."""
        if msgtype is not None:
            key = self._wire.data_key(key, msgtype, self.layout)
        pub = self._pubs.get(key)
        if pub is None:
            z = self._zenoh
            pub = self._pubs[key] = self._z.declare_publisher(
                key, congestion_control=z.CongestionControl.BLOCK,
                reliability=z.Reliability.RELIABLE)
        if self._rmw and msgtype is not None:
            seq = self._seq[key] = self._seq.get(key, 0) + 1
            gid = hashlib.blake2b(f"{self._z.zid()}/{key}".encode(), digest_size=16).digest()
            pub.put(payload, attachment=self._wire.encode_attachment(
                self._wire.Attachment(seq, time.time_ns(), gid)))
            return
        pub.put(payload)

    def _sub_key(self, keyexpr: str, msgtype: str | None) -> str:
        return keyexpr if msgtype is None else self._wire.data_key(keyexpr, msgtype,
                                                                    self.layout)

    def subscribe(self, keyexpr: str, callback: Callable[[str, bytes], None],
                  msgtype: str | None = None) -> None:
        """Call ``callback(key, payload)`` for every sample on ``keyexpr``.

        The callback runs in Zenoh's network thread (``handlers.Callback(indirect=False)``),
        so the samples of all subscriptions of this session arrive in the order the link
        delivered them. zenoh-python's default (a Python thread per subscriber) reorders
        samples *across* keys by up to hundreds of milliseconds under load: an agent then
        saw its robot's IMU or ranges after later odometry and dropped them as late
        (docs/live.md, "Ordering"). Keep ``callback`` short (it blocks the link).

        ``msgtype``: ``keyexpr`` is a ROS 2 topic of this type (``"*"``: any type), mapped
        by the session's layout; the attachment of a sample is not read.
        """
        layout, topic_of = self.layout, self._wire.topic_of
        rmw = self._rmw and msgtype is not None

        def on_sample(sample: Any) -> None:
            k = str(sample.key_expr)
            callback(topic_of(k, layout) if rmw else k, sample.payload.to_bytes())

        handler = self._zenoh.handlers.Callback(on_sample, indirect=False)
        self._subs.append(self._z.declare_subscriber(self._sub_key(keyexpr, msgtype),
                                                     handler))

    def subscribe_fifo(self, keyexpr: str, *, remote_only: bool = False,
                       capacity: int = 65536, msgtype: str | None = None) -> Fifo:
        """A subscriber whose samples wait in a Zenoh FIFO until :meth:`Fifo.drain` takes them.

        No Python code runs per sample in Zenoh's thread (a callback takes the GIL for every
        sample, and waits for it while the agent computes: measured 54 µs of CPU per sample
        with the callback and the :class:`Inbox` hand-over, 34 µs with a FIFO drained every
        5 ms, docs/live.md "Cost"). A full FIFO blocks the link, as a slow callback did
        (the publishers block in turn: nothing is dropped). Samples of one FIFO keep their
        order; the agent merges several FIFOs by stamp.

        Parameters
        ----------
        keyexpr : str
        remote_only : bool
            Skip this session's own publications (a node hears its own estimate otherwise).
        capacity : int
            Samples the FIFO holds before it blocks the link.
        msgtype : str, optional
            As in :meth:`subscribe`.
        """
        z = self._zenoh
        kw = {"allowed_origin": z.Locality.REMOTE} if remote_only else {}
        sub = self._z.declare_subscriber(self._sub_key(keyexpr, msgtype),
                                         z.handlers.FifoChannel(capacity), **kw)
        self._subs.append(sub)
        layout = self.layout
        unmap = (lambda k: self._wire.topic_of(k, layout)) if (
            self._rmw and msgtype is not None) else None
        return Fifo(sub, unmap)

    def close(self) -> None:
        """Undeclare everything and close the session (idempotent)."""
        for s in self._subs:
            s.undeclare()
        for p in self._pubs.values():
            p.undeclare()
        self._subs.clear()
        self._pubs.clear()
        if not self._z.is_closed():
            self._z.close()

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Fifo:
    """One FIFO subscription of :meth:`Session.subscribe_fifo`."""

    def __init__(self, sub: Any, unmap: Callable[[str], str] | None = None) -> None:
        self._try = sub.try_recv
        self._unmap = unmap

    def drain(self, out: list[tuple[str, bytes]], key: str | None = None) -> int:
        """Append every waiting sample to ``out`` as ``(key, payload)``; return how many.

        ``key``: the key to report (an exact-key subscription; saves reading it per sample).
        """
        n = 0
        get, unmap = self._try, self._unmap
        while (s := get()) is not None:
            k = key if key is not None else (
                str(s.key_expr) if unmap is None else unmap(str(s.key_expr)))
            out.append((k, s.payload.to_bytes()))
            n += 1
        return n


@dataclass(frozen=True)
class NetworkFaults:
    """Receive-side network faults (module docstring).

    Attributes
    ----------
    loss : float
        Drop probability, in [0, 0.3].
    delay_s : float
        Fixed delay (s), in [0, 0.2].
    jitter_s : float
        Extra uniform delay in [0, jitter_s] (s), in [0, 0.2]; reorders samples closer in
        time than it.
    seed : int
    """

    loss: float = 0.0
    delay_s: float = 0.0
    jitter_s: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name, hi in (("loss", 0.3), ("delay_s", 0.2), ("jitter_s", 0.2)):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 <= v <= hi):
                raise ArgumentError(f"network faults: {name} = {v!r}; expected a number in "
                                    f"[0, {hi}]")

    @property
    def active(self) -> bool:
        """Whether any fault is set."""
        return self.loss > 0 or self.delay_s > 0 or self.jitter_s > 0


class Inbox:
    """Thread-safe queue of received samples, released when due (faults applied on ``put``).

    Zenoh's callback thread calls :meth:`put`; the agent's loop calls :meth:`wait` and
    :meth:`pop_due`. Samples are released in order of their due time (ties: arrival order).
    """

    def __init__(self, faults: NetworkFaults | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.faults = faults or NetworkFaults()
        self._rng = np.random.default_rng([int(self.faults.seed), _FAULT_TAG])
        self._clock = clock
        self._heap: list[tuple[float, int, str, bytes]] = []
        self._count = itertools.count()
        self._cv = threading.Condition()
        self.received = 0
        self.dropped = 0

    def put(self, key: str, payload: bytes, faulty: bool = True) -> None:
        """Queue one sample; with ``faulty``, maybe drop it, else delay it."""
        now = self._clock()
        f = self.faults
        with self._cv:
            self.received += 1
            due = now
            if faulty and f.active:
                if f.loss > 0 and self._rng.random() < f.loss:
                    self.dropped += 1
                    return
                due = now + f.delay_s + (f.jitter_s * self._rng.random() if f.jitter_s else 0.0)
            heapq.heappush(self._heap, (due, next(self._count), key, payload))
            self._cv.notify()

    def pop_due(self) -> list[tuple[str, bytes]]:
        """The samples due now, in due order."""
        now = self._clock()
        out = []
        with self._cv:
            while self._heap and self._heap[0][0] <= now:
                _, _, k, p = heapq.heappop(self._heap)
                out.append((k, p))
        return out

    def wait(self, timeout: float) -> None:
        """Block until a sample may be due or ``timeout`` seconds pass."""
        with self._cv:
            if self._heap:
                timeout = min(timeout, max(0.0, self._heap[0][0] - self._clock()))
            if timeout > 0:
                self._cv.wait(timeout)

    def __len__(self) -> int:
        with self._cv:
            return len(self._heap)
