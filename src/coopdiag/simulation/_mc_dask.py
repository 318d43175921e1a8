"""Execute a campaign's runs on Dask distributed: a LocalCluster or a running scheduler
(:func:`run_campaign`); see :mod:`coopdiag.simulation.montecarlo`.

Storage is the caller's: ``run_campaign`` skips the run ids it is told are done and hands
each finished row to a callback, so an interrupted campaign resumes where it stopped (see
:mod:`coopdiag.io.campaign_store`).

Security: Dask's channel between client, scheduler and workers carries *pickles*, i.e.
code the other side executes. A plain ``tcp://`` scheduler on another machine therefore
lets anyone on the network path read the runs and run code in this process and on the
workers. :func:`check_scheduler` accepts plain ``tcp://`` only to a loopback address
unless told ``insecure=True``; ``tls://`` uses Dask's security configuration
(``distributed.comm.tls.*``: CA file, client certificate and key). The local cluster
serves no HTTP pages (no dashboard and no HTTP routes: its listeners, on loopback, answer 404).
"""

from __future__ import annotations

import contextlib
import ipaddress
import logging
import signal
import socket
import struct
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Mapping
from typing import Any
from urllib.parse import urlsplit

from coopdiag.errors import ArgumentError, DimensionError, SchedulerError
from coopdiag.simulation._mc_sampling import RunSpec

__all__ = ["check_scheduler", "run_campaign"]


def _safe_call(fn: Callable[[RunSpec], Mapping[str, Any]], spec: RunSpec) -> dict[str, Any]:
    """Run one spec; a failure becomes a row with its error instead of an exception."""
    row = spec.as_row()
    try:
        row.update(fn(spec))
        row["error"] = None
    except Exception as exc:  # a failing run is recorded and must not stop the others
        row["error"] = f"{type(exc).__name__}: {exc}"
        row["traceback"] = traceback.format_exc(limit=5)
    return row


def check_scheduler(address: str, *, insecure: bool = False) -> str:
    """Validate a Dask scheduler address before connecting (see the module's security note).

    Parameters
    ----------
    address : str
        ``tcp://host:port`` or ``tls://host:port``.
    insecure : bool
        Allow plain ``tcp://`` to a host that is not a loopback address.

    Returns
    -------
    str
        The address.

    Raises
    ------
    SchedulerError
        If the address is malformed, has another scheme, or is plain ``tcp://`` to a
        non-loopback host without ``insecure``.
    """
    try:
        parts = urlsplit(address)
        port = parts.port
    except ValueError as exc:
        if "out of range" in str(exc):  # urllib: "Port out of range 0-65535"
            raise SchedulerError(f"--scheduler {address!r}: port out of range (0–65535)"
                                 ) from None
        parts, port = None, None
    if parts is None or parts.scheme not in ("tcp", "tls") or not parts.hostname or not port \
            or parts.path not in ("", "/"):
        raise SchedulerError(
            f"--scheduler {address!r}: expected tcp://HOST:PORT or tls://HOST:PORT (the "
            "address a Dask scheduler prints on start)"
        )
    host = parts.hostname
    try:
        loopback = ipaddress.ip_address(host).is_loopback
    except ValueError:
        loopback = host == "localhost"
    if parts.scheme == "tcp" and not loopback and not insecure:
        raise SchedulerError(
            f"--scheduler {address}: plain tcp:// to another host is unencrypted and "
            "unauthenticated, and Dask's channel carries pickles (code the other side "
            "runs); use tls:// with Dask's TLS configuration (distributed.comm.tls), or "
            "pass --insecure on a network you trust"
        )
    return address


@contextlib.contextmanager
def _quiet_dask() -> Any:
    """Silence distributed's loggers (shutdown warnings after an interrupt)."""
    loggers = [logging.getLogger(n) for n in ("distributed", "tornado", "asyncio")]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for lg, lv in zip(loggers, levels, strict=True):
            lg.setLevel(lv)


def _start_local_cluster(n_workers: int, say: Callable[[str], None]) -> Any:
    """A LocalCluster whose worker processes ignore SIGINT; a Ctrl-C meanwhile is kept.

    A Ctrl-C at the terminal reaches every process of the group. The workers must ignore
    it (this process closes them: no traceback from each worker), this process must not
    (an ignored Ctrl-C is lost and the campaign would go on). So the workers are forked by
    multiprocessing's fork server, started here with SIGINT ignored for the instant of its
    ``exec`` (it and every worker it forks then ignore SIGINT), while this process notes a
    Ctrl-C during the cluster's start, closes the cluster once it is up and raises
    ``KeyboardInterrupt``; a second Ctrl-C raises at once. ``say`` is told "starting N local
    worker processes" once a Ctrl-C is handled so.
    """
    import multiprocessing.forkserver

    import dask
    from dask.distributed import LocalCluster
    from distributed.utils import get_mp_context

    main = threading.current_thread() is threading.main_thread()
    seen: list[int] = []

    def note(signum: int, frame: object) -> None:
        if seen:
            raise KeyboardInterrupt
        seen.append(signum)

    # no dashboard and no HTTP routes (health, metrics) on the scheduler or the workers;
    # the scheduler's (empty) HTTP listener takes a free loopback port, not 8787
    config: dict[str, Any] = {"distributed.scheduler.http.routes": [],
                              "distributed.worker.http.routes": [],
                              "distributed.worker.multiprocessing-method": "forkserver"}
    with dask.config.set(config):
        if main:
            get_mp_context()  # sets the fork server's preloaded modules
            old = signal.signal(signal.SIGINT, signal.SIG_IGN)
            try:
                multiprocessing.forkserver.ensure_running()
            finally:
                signal.signal(signal.SIGINT, note)
        say(f"starting {n_workers} local worker process{'es' if n_workers > 1 else ''}")
        try:
            cluster = LocalCluster(
                n_workers=n_workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                silence_logs=logging.CRITICAL,
            )
        finally:
            if main:
                signal.signal(signal.SIGINT, old)
    if seen:
        with _quiet_dask():
            cluster.close()
        raise KeyboardInterrupt
    return cluster


#: Largest first message (bytes) accepted from a scheduler: its handshake is ~1 kB. Dask
#: itself would allocate whatever length a peer announces (MemoryError on junk).
_MAX_HANDSHAKE = 1 << 20


def _probe_scheduler(address: str, timeout: float) -> None:
    """Check that ``address`` answers like a Dask scheduler before Dask reads from it.

    A Dask scheduler sends its handshake as soon as a connection opens: an 8-byte length,
    then that many bytes starting with a frame count and the frame lengths. For ``tcp://``
    the first message is read here (at most ``_MAX_HANDSHAKE`` bytes, within ``timeout``);
    for ``tls://`` only the TCP connection is tried (the message is encrypted).

    Raises
    ------
    SchedulerError
        If nothing listens, nothing answers in time, or the answer is not Dask's.
    """
    parts = urlsplit(address)
    host, port = parts.hostname or "", int(parts.port or 0)
    deadline = time.monotonic() + timeout

    def fail(why: str, hint: str = "check the address, or raise --connect-timeout"
             ) -> SchedulerError:
        return SchedulerError(f"--scheduler {address}: {why}; {hint}")

    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except OSError as exc:
        raise fail(f"no Dask scheduler answered within {timeout:g} s "
                   f"({exc.strerror or type(exc).__name__})") from None
    with sock:
        if parts.scheme != "tcp":
            return

        def read(n: int) -> bytes:
            buf = b""
            while len(buf) < n:
                sock.settimeout(max(deadline - time.monotonic(), 1e-3))
                chunk = sock.recv(n - len(buf))
                if not chunk:
                    raise EOFError
                buf += chunk
            return buf

        try:
            (n,) = struct.unpack("<Q", read(8))
            if not 16 <= n <= _MAX_HANDSHAKE:
                raise ValueError
            body = read(n)
            (frames,) = struct.unpack_from("<Q", body)
            if not 1 <= frames <= (n - 8) // 8:
                raise ValueError
        except TimeoutError:
            raise fail("it accepted the connection but did not answer as a Dask scheduler "
                       f"within {timeout:g} s") from None
        except (EOFError, ValueError, struct.error, OSError):
            raise fail("it answered, but it is not a Dask scheduler (its first message is "
                       "not Dask's handshake)", "check the address and the port") from None


def _connect(scheduler: str, timeout: float) -> Any:
    """A Client of ``scheduler``, or SchedulerError after ``timeout`` (+ 1 s) at most.

    ``Client(timeout=...)`` does not bound the handshake: a port that accepts connections
    but does not speak Dask's protocol would hang it, so it is made in a daemon thread.
    """
    from dask.distributed import Client

    box: dict[str, Any] = {}

    def make() -> None:
        try:
            box["client"] = Client(scheduler, timeout=timeout)
        except BaseException as exc:  # handed to the caller below
            box["error"] = exc

    th = threading.Thread(target=make, name="coopdiag-connect", daemon=True)
    th.start()
    th.join(timeout + 1.0)
    if "client" in box:
        return box["client"]
    why = (f"{type(box['error']).__name__}: {box['error']}" if "error" in box
           else "it accepted the connection but did not answer as a Dask scheduler")
    raise SchedulerError(
        f"--scheduler {scheduler}: no Dask scheduler answered within {timeout:g} s ({why}); "
        "check the address, or raise --connect-timeout"
    )


def run_campaign(
    fn: Callable[[RunSpec], Mapping[str, Any]],
    specs: Iterable[RunSpec],
    *,
    done: Iterable[int] = (),
    on_row: Callable[[dict[str, Any]], object],
    scheduler: str | None = None,
    n_workers: int = 2,
    progress: Callable[[int, int], None] | None = None,
    connect_timeout: float = 5.0,
    status: Callable[[str], None] | None = None,
) -> int:
    """Execute the runs not yet done on Dask and hand each finished row to ``on_row``.

    Parameters
    ----------
    fn : callable
        ``fn(spec) -> mapping`` computing one run's metrics; must be picklable (a
        module-level function or a ``functools.partial`` of one). Exceptions it raises are
        caught and recorded in the row's ``error`` field.
    specs : iterable of RunSpec
        All runs of the campaign.
    done : iterable of int
        Run ids already finished; they are skipped.
    on_row : callable
        Called in this process with each finished row, as soon as it arrives (store it).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:port``, ``tls://host:port``;
        check it with :func:`check_scheduler` first); None starts a ``LocalCluster`` with
        ``n_workers`` single-threaded worker processes.
    n_workers : int
        Workers of the local cluster.
    progress : callable, optional
        Called as ``progress(finished, total)`` after each row.
    connect_timeout : float
        Seconds to wait for the scheduler to answer.
    status : callable, optional
        Called with a short text at each stage before the first row (starting workers,
        connecting, designing observers).

    Returns
    -------
    int
        Number of runs executed (0 when nothing was missing: then no cluster is started).

    Raises
    ------
    DimensionError
        If ``n_workers < 1`` or run ids repeat.
    SchedulerError
        If the scheduler does not answer as a Dask scheduler within ``connect_timeout``.
    """
    if n_workers < 1:
        raise ArgumentError(f"n_workers: expected >= 1, received {n_workers}")
    all_specs = list(specs)
    ids = [s.run_id for s in all_specs]
    if len(set(ids)) != len(ids):
        raise DimensionError("specs: run ids repeat")
    done_set = set(done)
    todo = [s for s in all_specs if s.run_id not in done_set]
    if not todo:
        return 0
    from dask.distributed import Client, as_completed

    say = status or (lambda _msg: None)
    cluster = None
    with _quiet_dask():
        if scheduler is None:
            cluster = _start_local_cluster(n_workers, say)
            try:
                client = Client(cluster, timeout=connect_timeout)
            except BaseException:  # Ctrl-C or a failure: no worker is left behind
                cluster.close()
                raise
        else:
            say(f"connecting to the scheduler {scheduler}")
            _probe_scheduler(scheduler, connect_timeout)
            client = _connect(scheduler, connect_timeout)
    try:
        futures = [client.submit(_safe_call, fn, s, pure=False) for s in todo]
        say("designing observers on the workers and running the first runs")
        for k, fut in enumerate(as_completed(futures), start=1):
            on_row(fut.result())
            if progress is not None:
                progress(k, len(todo))
    finally:
        with _quiet_dask():
            client.close()
            if cluster is not None:
                cluster.close()
    return len(todo)
