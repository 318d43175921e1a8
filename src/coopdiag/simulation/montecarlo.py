"""Monte-Carlo fault campaigns: sampled runs, executed on Dask distributed.

A campaign is a list of :class:`RunSpec` (seed and sampled fault of each run) drawn by
:func:`sample_runs`, executed by :func:`run_campaign` on a Dask cluster (a
``LocalCluster`` by default, or a running scheduler given by address). Storage is the
caller's: ``run_campaign`` skips the run ids it is told are done and hands each finished
row to a callback, so an interrupted campaign resumes where it stopped (see
:mod:`coopdiag.io.campaign_store`).

Run ``i`` of a campaign with seed ``s`` draws from ``SeedSequence([s, i])``, so a run's
fault and noise do not depend on how many runs the campaign has: growing a campaign from
100 to 1000 runs keeps the first 100.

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
import math
import signal
import socket
import struct
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass
from typing import Any
from urllib.parse import urlsplit

import numpy as np

from coopdiag._validation import check_choice, check_int, check_interval, check_number, check_seed
from coopdiag.diagnosis.fault_kinds import fault_kind_names
from coopdiag.diagnosis.metrics import fault_free_mask
from coopdiag.errors import ArgumentError, DimensionError, SchedulerError
from coopdiag.simulation.engine import simulate
from coopdiag.simulation.scenario import Scenario

__all__ = [
    "FaultSampling",
    "RunSpec",
    "campaign_run",
    "check_scheduler",
    "run_campaign",
    "sample_runs",
]

@dataclass(frozen=True)
class FaultSampling:
    """How a campaign draws the fault of each run.

    Parameters
    ----------
    fault_free_share : float
        Probability that a run has no fault, in [0, 1].
    robots : tuple of int, optional
        Robots a fault may hit (0-based); None = every robot.
    actuators : tuple of int, optional
        Actuators a fault may hit (0-based); None = every actuator.
    magnitude : (float, float)
        Range of the fault size |f| (N m), drawn uniformly; the sign is random.
    onset_fraction : (float, float)
        Range of the onset time as a fraction of the run's duration.
    kinds : tuple of str
        Fault kinds to draw from uniformly: names of the fault-kind registry
        (:func:`coopdiag.diagnosis.fault_kinds.fault_kind_names`: ``"abrupt"``,
        ``"ramp"``, ``"intermittent"`` or one registered since).

    Raises
    ------
    ArgumentError
        Every bad field at once, each named (``FaultSampling.magnitude: ...``): a value of
        the wrong type or out of range. ``robots`` / ``actuators`` beyond the team are
        refused by :func:`sample_runs`, which knows the team.
    """

    fault_free_share: float = 0.2
    robots: tuple[int, ...] | None = None
    actuators: tuple[int, ...] | None = None
    magnitude: tuple[float, float] = (2.0, 8.0)
    onset_fraction: tuple[float, float] = (0.3, 0.6)
    kinds: tuple[str, ...] = ("abrupt",)

    def __post_init__(self) -> None:
        f = "FaultSampling."
        problems: list[str] = []
        checks: list[Callable[[], object]] = [
            lambda: check_number(self.fault_free_share, f + "fault_free_share", low=0.0,
                                 high=1.0),
            lambda: check_interval(self.magnitude, f + "magnitude", low=0.0, low_open=True),
            lambda: check_interval(self.onset_fraction, f + "onset_fraction", low=0.0,
                                   high=1.0, high_open=True),
            lambda: _check_indices(self.robots, f + "robots"),
            lambda: _check_indices(self.actuators, f + "actuators"),
            lambda: _check_kinds(self.kinds, f + "kinds"),
        ]
        for check in checks:
            try:
                check()
            except ArgumentError as exc:
                problems.append(str(exc))
        if problems:
            raise ArgumentError("; ".join(problems))


def _check_indices(value: object, name: str) -> None:
    """None, or a non-empty tuple of indices >= 0 (their upper bound: :func:`sample_runs`)."""
    if value is None:
        return
    if not isinstance(value, (tuple, list)) or not value:
        raise ArgumentError(f"{name}: expected None (every one) or a non-empty tuple of "
                            f"0-based indices, received {value!r}")
    for i, v in enumerate(value):
        check_int(v, f"{name}[{i}]", low=0)


def _check_kinds(value: object, name: str) -> None:
    if not isinstance(value, (tuple, list)) or not value:
        raise ArgumentError(f"{name}: expected a non-empty tuple of fault kinds (some of "
                            f"{fault_kind_names()}), received {value!r}")
    known = fault_kind_names()
    for i, v in enumerate(value):
        check_choice(v, f"{name}[{i}]", known)


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign.

    Attributes
    ----------
    run_id : int
        Index of the run in the campaign.
    seed : int
        Seed of the run's simulation.
    robot, actuator : int or None
        Faulty robot and actuator (0-based); None for a fault-free run.
    magnitude : float
        Signed fault size (0 for a fault-free run).
    onset : float
        Fault onset time (s); NaN for a fault-free run.
    kind : str or None
        Fault kind.
    """

    run_id: int
    seed: int
    robot: int | None
    actuator: int | None
    magnitude: float
    onset: float
    kind: str | None

    @property
    def faulty(self) -> bool:
        """Whether this run has a fault."""
        return self.robot is not None

    def as_row(self) -> dict[str, Any]:
        """Return the spec as a flat dict (NaN onset becomes None)."""
        d = asdict(self)
        if isinstance(d["onset"], float) and math.isnan(d["onset"]):
            d["onset"] = None
        return d


def sample_runs(
    n_runs: int,
    *,
    n_robots: int,
    n_actuators: int,
    duration: float,
    sampling: FaultSampling | None = None,
    seed: int = 0,
) -> list[RunSpec]:
    """Draw the runs of a campaign.

    Parameters
    ----------
    n_runs : int
        Number of runs (>= 1).
    n_robots, n_actuators : int
        Team size and actuators per robot.
    duration : float
        Duration of a run (s); onsets are drawn as fractions of it.
    sampling : FaultSampling, optional
        Fault distribution; default :class:`FaultSampling()`.
    seed : int
        Campaign seed; run ``i`` uses ``SeedSequence([seed, i])``.

    Returns
    -------
    list of RunSpec

    Raises
    ------
    ArgumentError
        If a count is not a positive integer, the duration is not a positive number, the
        seed is not an integer >= 0, ``sampling`` is not a :class:`FaultSampling`, or it
        names a robot or actuator that does not exist.
    """
    for name, count in (("n_runs", n_runs), ("n_robots", n_robots),
                        ("n_actuators", n_actuators)):
        check_int(count, name, low=1)
    check_number(duration, "duration", low=0.0, low_open=True)
    check_seed(seed)
    if sampling is not None and not isinstance(sampling, FaultSampling):
        raise ArgumentError(f"sampling: expected a FaultSampling, received "
                            f"{type(sampling).__name__}")
    s = sampling or FaultSampling()
    robots = s.robots if s.robots is not None else tuple(range(n_robots))
    actuators = s.actuators if s.actuators is not None else tuple(range(n_actuators))
    if not robots or any(not 0 <= r < n_robots for r in robots):
        raise ArgumentError(
            f"sampling.robots: expected indices in 0..{n_robots - 1}, received {robots}"
        )
    if not actuators or any(not 0 <= a < n_actuators for a in actuators):
        raise ArgumentError(
            f"sampling.actuators: expected indices in 0..{n_actuators - 1}, received {actuators}"
        )
    specs = []
    for i in range(n_runs):
        ss = np.random.SeedSequence([seed, i])
        rng = np.random.default_rng(ss)
        run_seed = int(ss.generate_state(1, dtype=np.uint32)[0])
        # Draw every variate whatever the branch so the stream layout is fixed.
        u_free, u_rob, u_act, u_mag, u_sign, u_on, u_kind = rng.random(7)
        if u_free < s.fault_free_share:
            specs.append(RunSpec(i, run_seed, None, None, 0.0, math.nan, None))
            continue
        mag = s.magnitude[0] + u_mag * (s.magnitude[1] - s.magnitude[0])
        onset = duration * (
            s.onset_fraction[0] + u_on * (s.onset_fraction[1] - s.onset_fraction[0])
        )
        specs.append(
            RunSpec(
                run_id=i,
                seed=run_seed,
                robot=int(robots[int(u_rob * len(robots))]),
                actuator=int(actuators[int(u_act * len(actuators))]),
                magnitude=float(mag if u_sign < 0.5 else -mag),
                onset=float(onset),
                kind=s.kinds[int(u_kind * len(s.kinds))],
            )
        )
    return specs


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


def campaign_run(
    scenario: Scenario, spec: RunSpec, *, detection_window: float = 1.0
) -> dict[str, Any]:
    """Simulate one run of a campaign and return its row (metrics and residual peaks).

    The scenario's own faults are replaced by the spec's (none for a fault-free run).

    Parameters
    ----------
    scenario : Scenario
        The campaign's base scenario.
    spec : RunSpec
        The run: seed and sampled fault.
    detection_window : float
        Length (s) of the window after onset over which the faulty residual peak (for the
        ROC curve) is taken.

    Returns
    -------
    dict
        The top-level metrics of docs/outputs.md (JSON scalars), ``faulty``, ``fault_magnitude``,
        ``identified_magnitude``, ``residual_peak_fault_free`` (max residual over all
        robots' fault-free time) and ``residual_peak_fault`` (max residual of the faulty
        robot over ``[onset, onset + detection_window]``; None for a fault-free run),
        ``threshold`` (max over robots) and ``wall_time_s``.
    """
    faults: list[dict[str, Any]] = []
    if spec.faulty:
        faults.append(
            {
                "robot": spec.robot,
                "actuator": spec.actuator,
                "kind": spec.kind,
                "magnitude": spec.magnitude,
                "start": spec.onset,
            }
        )
    sc = scenario.with_overrides({"faults": faults})
    result = simulate(sc, seed=spec.seed)
    metrics = result.metrics()
    # the scalars only: the lists (faults, warnings) stay in the runs' own metrics
    row: dict[str, Any] = {k: v for k, v in metrics.items()
                           if k not in ("per_robot", "faults", "warnings")}
    t = result.time
    dcfg = sc.diagnosis
    free = fault_free_mask(t, result.fault_windows(), dcfg.startup, dcfg.recovery_time)
    res = result.residual
    row["residual_peak_fault_free"] = float(np.max(res[free])) if free.any() else None
    row["residual_peak_fault"] = None
    if spec.faulty:
        win = (t >= spec.onset) & (t <= spec.onset + detection_window)
        if win.any():
            row["residual_peak_fault"] = float(np.max(res[win, spec.robot]))
    row["faulty"] = spec.faulty
    row["fault_magnitude"] = spec.magnitude
    row["identified_magnitude"] = metrics.get("identified_fault_size")
    row["threshold"] = float(np.max(result.threshold))
    row["wall_time_s"] = float(result.wall_time_s)
    return row
