"""``coopdiag agent``: one robot's agent process on Zenoh.

It subscribes to its own robot's streams (the team file's topics, docs/live.md) and to its
neighbours' ``<n>/coopdiag/estimate`` with Zenoh FIFOs, drains them every ``poll_s`` and
applies each batch in stamp order (docs/live.md, "Cost per message"), feeds a
:class:`coopdiag.agents.RobotAgent`, and
publishes ``<robot>/coopdiag/estimate`` and ``diagnostics`` whenever the agent returns an
output. Its clock is the team's: the latest header stamp of its own robot's streams (a
robot that stops publishing stops its agent's clock: its diagnosis goes STALE at the
monitor, its neighbours drop it). Network faults (:class:`~coopdiag.live.transport.
NetworkFaults`) act on the neighbours' estimates only (the inter-robot links; a robot's
own sensors are on board).

The agent's state is saved every ``snapshot_period_s`` (wall clock) as JSON, atomically
(:func:`coopdiag.io.atomic.atomic_write_text`), and restored at start when the file exists
(a restarted agent continues where it was). SIGINT/SIGTERM end the loop cleanly (a last
snapshot, the session closed).
"""

from __future__ import annotations

import base64
import json
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from coopdiag.io.atomic import atomic_write_text
from coopdiag.live import wire
from coopdiag.live.transport import Inbox, NetworkFaults, Session
from coopdiag.logs.team import TeamConfig
from coopdiag.models.registry import robot_kind

__all__ = ["REFUSED_COUNTS", "SUMMARY_PREFIX", "AgentNode", "node_names", "read_summary",
           "run_agent", "summary_of"]

#: the agent's counts of well-formed inputs it refused (bad stamp, non-finite, too late)
REFUSED_COUNTS = ("late", "nonfinite", "implausible_stamp", "clock_rewound",
                  "neighbour_future")
#: start of the agent's machine-readable end-summary line (stderr, one JSON object)
SUMMARY_PREFIX = "coopdiag-agent-summary "

#: a decoded sample: (stamp or None, the handler to apply, its arguments)
_Decoded = tuple[float | None, Callable[..., None], tuple[Any, ...]]


def node_names(team: TeamConfig) -> dict[str, str]:
    """Ranging node id (as text) -> the name ``RobotAgent.on_range`` takes (robot or beacon)."""
    names = {str(b.id): str(b.id) for b in team.beacons}
    names.update({str(r.id): r.name for r in team.robots})
    return names


class AgentNode:
    """One agent wired to a session (handlers, clock, snapshot); :meth:`run` is its loop.

    Parameters
    ----------
    team : TeamConfig
    robot : str
    session : Session
    faults : NetworkFaults, optional
        Applied to the neighbours' estimates.
    state_path : Path, optional
        Snapshot file (restored from when it exists).
    snapshot_period_s : float
        Wall seconds between snapshots.
    options : coopdiag.agents.AgentOptions, optional
    agent : RobotAgent, optional
        The agent to drive (default: a new one, or the snapshot's).
    poll_s : float
        Period (wall s) at which :meth:`run` drains the FIFOs: the samples that arrived
        meanwhile are handled as one batch (adds at most ``poll_s`` of latency).
    """

    def __init__(self, team: TeamConfig, robot: str, session: Session, *,
                 faults: NetworkFaults | None = None, state_path: Path | None = None,
                 snapshot_period_s: float = 1.0, options: Any = None,
                 agent: Any = None, poll_s: float = 0.01) -> None:
        self.team, self.robot, self.session = team, robot, session
        entries = {r.name: r for r in team.robots}
        if robot not in entries:
            from coopdiag.errors import ArgumentError

            raise ArgumentError(f"--robot {robot!r}: not in the team file (robots: "
                                f"{', '.join(entries)})")
        self.entry = entries[robot]
        self.state_path = state_path
        self.snapshot_period_s = snapshot_period_s
        self.poll_s = float(poll_s)
        self.restored = bool(state_path and state_path.is_file())
        if agent is not None:  # given (tests drive the wiring with a recording stub)
            self.agent = agent
        else:
            from coopdiag.agents import RobotAgent
            from coopdiag.live.design_cache import load_or_build
            from coopdiag.logs.signals import model_for

            design = load_or_build(model_for(self.entry.model), team)
            if self.restored and state_path is not None:
                snap = json.loads(state_path.read_text("utf-8"))
                self.agent = RobotAgent.restore(team, robot, snap, options, design=design)
            else:
                self.agent = RobotAgent(team, robot, options, design=design)
        self.inbox = Inbox(faults)
        # debugging: every batch handled, as JSON lines (wall time, [key, base64 payload]),
        # to replay an agent process offline exactly (docs/live.md, "Ordering and bursts")
        trace = os.environ.get("COOPDIAG_AGENT_TRACE")
        self._trace = open(Path(trace) / f"{robot}.jsonl", "w") if trace else None  # noqa: SIM115
        self.now = -np.inf
        self.published = 0
        self.bad = 0
        self.received = 0
        self._ids = node_names(team)
        self._own_id = str(self.entry.id)
        keys = wire.robot_keys(self.entry)
        # key -> decoder giving (stamp or None, apply, args), or None to skip the sample
        self._decoders: dict[str, Callable[[bytes, str], _Decoded | None]] = {
            keys["odom"]: self._dec_odom, keys["imu"]: self._dec_imu,
            keys["cmd"]: self._dec_cmd, keys["ranges"]: self._dec_range}
        self._neighbour_set = frozenset(self.agent.neighbours)
        self._estimate_suffix = wire.estimate_key("x")[1:]  # "/coopdiag/estimate"
        self._wanted: set[str] = set()
        for n in self.agent.neighbours:
            key = wire.estimate_key(n)
            self._decoders[key] = self._dec_neighbour
            self._wanted.add(key)
        # own streams: one FIFO per key (exact keys); neighbours' estimates: one FIFO on
        # "**/coopdiag/estimate" (the node's own publications excluded); docs/live.md "Cost"
        # (msgtype "*": any type, the decoders check the payloads; the keys are the bridge's
        # whatever the session's layout, Session maps them)
        self._own = [(k, session.subscribe_fifo(k, msgtype="*"))
                     for k in dict.fromkeys(keys.values())]
        self._estimates = session.subscribe_fifo(f"**{self._estimate_suffix}",
                                                 remote_only=True, msgtype=wire.POSE_COV)

    def _drain(self) -> list[tuple[str, bytes]]:
        """The samples waiting in the FIFOs: own streams now, estimates through the fault
        layer (:class:`Inbox`, which releases them when due)."""
        items: list[tuple[str, bytes]] = []
        for key, fifo in self._own:
            fifo.drain(items, key)
        est: list[tuple[str, bytes]] = []
        if self._estimates.drain(est):
            wanted = self._wanted
            for k, p in est:
                if k in wanted:
                    self.inbox.put(k, p, faulty=True)
        self.received += len(items)
        return items

    def _advance(self, t: float | None) -> None:
        # a stamp far ahead of the agent's clock is not adopted (RobotAgent.plausible_time)
        if t is not None and t > self.now and self.agent.plausible_time(t):
            self.now = t

    def _before(self, t: float | None) -> None:
        """Step (and publish) at the current clock before a sample newer than it is applied,
        when a publish time has passed: a long batch (a stall, a burst) is then diagnosed
        and shared at the team times it covers, as ``run_agents`` does, not once at its end."""
        if t is not None and t > self.now and np.isfinite(self.now) and \
                self.now >= getattr(self.agent, "t_next_publish", np.inf) - 1e-9:
            self._step()

    def _step(self) -> None:
        out = self.agent.step(self.now)
        if out is not None:
            self.session.put(wire.estimate_key(self.robot), wire.encode_estimate(out.estimate),
                             wire.POSE_COV)
            self.session.put(wire.DIAGNOSTICS_KEY, wire.encode_diagnostics(
                [(out.status, np.asarray(out.estimate.pose))],
                trusted=bool(out.estimate.trusted)), wire.DIAG_ARRAY)
            self.published += 1

    # decoders: (stamp, apply, args); stamp None = "now" (a plain Twist has none)
    def _dec_odom(self, payload: bytes, key: str) -> _Decoded:
        t, pose, twist = wire.decode_odometry(payload)
        return t, self._odom, (t, pose, twist)

    def _dec_cmd(self, payload: bytes, key: str) -> _Decoded:
        t, u = wire.decode_command(payload, wire.command_type(payload, self.entry.model))
        return t, self._cmd, (t, u)

    def _dec_imu(self, payload: bytes, key: str) -> _Decoded:
        t, g, ax, ay = wire.decode_imu(payload)
        return t, self._imu, (t, g, ax, ay)

    def _dec_range(self, payload: bytes, key: str) -> _Decoded | None:
        t, a, b, d, var = wire.decode_range(payload)
        if self._own_id not in (a, b):
            return None
        other = self._ids.get(b if a == self._own_id else a)
        if other is None:
            return None
        return t, self._range, (t, other, d, var if var > 0 else self.team.ranging.sigma ** 2)

    def _dec_neighbour(self, payload: bytes, key: str) -> _Decoded:
        from coopdiag.agents import SharedEstimate

        e = wire.decode_estimate(payload, key[:-len(self._estimate_suffix)])
        est = SharedEstimate(robot=e.robot, t=e.t, seq=e.seq, pose=e.pose, cov=e.cov,
                             trusted=e.trusted, velocity=e.velocity)
        return e.t, self.agent.on_neighbour, (est,)

    def _odom(self, t: float, pose: Any, twist: Any) -> None:
        self._before(t)
        self.agent.on_odometry(t, pose, twist)
        self._advance(t)

    def _cmd(self, t: float | None, u: Any) -> None:
        t = self.now if t is None else t
        self._before(t)
        self.agent.on_command(t, u)
        self._advance(t)

    def _imu(self, t: float, g: float, ax: float, ay: float) -> None:
        self._before(t)
        self.agent.on_imu(t, g, ax, ay)
        self._advance(t)

    def _range(self, t: float, other: str, d: float, var: float) -> None:
        self._before(t)
        self.agent.on_range(t, other, d, var)
        self._advance(t)

    def _skip(self, key: str, exc: Exception) -> None:
        self.bad += 1
        if self.bad <= 3:
            print(f"agent {self.robot}: {key}: message skipped: {exc}", file=sys.stderr)

    def warm_up(self) -> float:
        """Run every handler and ``step`` on a throwaway copy of the agent; return seconds.

        The first grid sample loads the observer's compiled (numba) code and the first
        decodes build the CDR readers: 2 s on an idle core, 15 s measured with three agents
        starting together on the loaded machine. Done before the agent says it is ready,
        so that the replay never waits behind it (a 15 s backlog processed as one batch left
        the neighbours without its estimates). The agent itself and the clock are untouched.
        """
        import copy
        import time as _time

        c0 = _time.perf_counter()
        real, now, bad, published = self.agent, self.now, self.bad, self.published
        put, trace, self._trace = self.session.put, self._trace, None
        self.agent = copy.deepcopy(real)
        self.session.put = lambda key, payload, msgtype=None: None  # type: ignore[method-assign]
        try:
            t0 = float(getattr(real, "t_filter", 0.0))
            t0 = t0 + 1.0 if np.isfinite(t0) else 0.0
            keys = wire.robot_keys(self.entry)
            n_u = int(getattr(getattr(real, "_model", None), "n_inputs", 3))
            # a dynamic kind is commanded by wheel efforts, a kinematic one by a twist
            kind = "effort" if robot_kind(self.entry.model).simulated else "twist"
            pose = np.asarray(getattr(real, "x", np.zeros(3)), dtype=np.float64)
            beacon = str(self.team.beacons[0].id) if self.team.beacons else None
            dt = float(self.team.fusion.dt_out)
            for k in range(25):
                t = t0 + k * dt
                cmd, _ = wire.encode_command(self.robot, t, np.zeros(n_u if kind == "effort"
                                                                     else 3), kind)
                batch = [(keys["cmd"], cmd),
                         (keys["imu"], wire.encode_imu(self.robot, t, 0.0, 0.0, 0.0)),
                         (keys["odom"], wire.encode_odometry(self.robot, t, pose,
                                                             np.zeros(3)))]
                if beacon is not None and k % 10 == 0:
                    batch.append((keys["ranges"], wire.encode_range(
                        self.robot, t, self._own_id, beacon, 1.0, 0.01)))
                self.process(batch)
        except ValueError:
            pass  # a warm-up is best effort: the real samples are checked as they come
        finally:
            self.session.put = put  # type: ignore[method-assign]
            self._trace = trace
            self.agent, self.now, self.bad, self.published = real, now, bad, published
        return _time.perf_counter() - c0

    def process(self, items: list[tuple[str, bytes]] | None = None) -> int:
        """Handle the samples due (or ``items``), step the agent, publish its output; return
        the number of samples handled.

        The samples are decoded, then applied in the order of their stamps (ties: arrival
        order; a stamp-less plain Twist keeps its place): the FIFOs of the node's keys are
        drained one after the other, so a batch holds each key's samples together.
        """
        if items is None:
            items = self._drain() + self.inbox.pop_due()
        if self._trace is not None and items:
            self._trace.write(json.dumps([time.monotonic(), [
                [k, base64.b64encode(p).decode()] for k, p in items]]) + "\n")
        msgs: list[tuple[float, int, Callable[..., None], tuple[Any, ...], str]] = []
        t_prev = -np.inf
        for i, (key, payload) in enumerate(items):
            dec = self._decoders.get(key)
            if dec is None:
                continue
            try:
                m = dec(payload, key)
            except ValueError as exc:  # a malformed message (LogFormatError, DimensionError)
                self._skip(key, exc)
                continue
            if m is None:
                continue
            t = t_prev if m[0] is None else m[0]
            t_prev = t
            msgs.append((t, i, m[1], m[2], key))
        msgs.sort(key=_order)
        for _, _, apply, args, key in msgs:
            try:
                apply(*args)
            except ValueError as exc:
                self._skip(key, exc)
        if items and np.isfinite(self.now):
            self._step()
        return len(items)

    def save(self) -> None:
        """Write the snapshot (atomic) when a state path is set."""
        if self._trace is not None:
            self._trace.flush()
        if self.state_path is not None:
            self.state_path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(self.state_path, json.dumps(self.agent.snapshot()))

    def run(self, stop: threading.Event, duration_s: float | None = None) -> None:
        """Loop until ``stop`` is set (or ``duration_s`` wall seconds pass), saving snapshots."""
        t0 = last = time.monotonic()
        while not stop.is_set():
            w0 = time.monotonic()
            self.process()
            now = time.monotonic()
            if now - w0 < self.poll_s:  # batch what arrives meanwhile (docs/live.md "Cost")
                time.sleep(self.poll_s - (now - w0))
                now = time.monotonic()
            if now - last >= self.snapshot_period_s:
                self.save()
                last = now
            if duration_s is not None and now - t0 >= duration_s:
                break
        self.save()


def summary_of(node: AgentNode) -> dict[str, Any]:
    """The agent's end summary: ``robot``, ``published``, ``received``, ``malformed``
    (payloads that did not decode), ``refused`` (sum of :data:`REFUSED_COUNTS`) and
    ``counts`` (the agent's counts that are not zero)."""
    counts = {k: int(v) for k, v in sorted(getattr(node.agent, "counts", {}).items()) if v}
    return {"robot": node.robot, "published": node.published,
            "received": node.received + node.inbox.received, "malformed": node.bad,
            "refused": sum(counts.get(k, 0) for k in REFUSED_COUNTS), "counts": counts}


def read_summary(log: Path) -> dict[str, Any] | None:
    """The last end summary (:func:`summary_of`) in an agent's log, None if it has none."""
    try:
        lines = log.read_text(errors="replace").splitlines()
    except OSError:
        return None
    for line in reversed(lines):
        if line.startswith(SUMMARY_PREFIX):
            try:
                got = json.loads(line[len(SUMMARY_PREFIX):])
            except ValueError:
                return None
            return got if isinstance(got, dict) else None
    return None


def _order(m: tuple[float, int, Any, Any, str]) -> tuple[float, int]:
    return m[0], m[1]


def run_agent(team: TeamConfig, robot: str, session: Session, **kw: Any) -> AgentNode:
    """Run an agent until SIGINT/SIGTERM (installs the handlers); returns the node."""
    stop = threading.Event()

    def handler(signum: int, frame: Any) -> None:
        stop.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    duration = kw.pop("duration_s", None)
    node = AgentNode(team, robot, session, **kw)
    node.warm_up()
    session.put(f"coopdiag/ready/{robot}", b"restored" if node.restored else b"new")
    node.run(stop, duration)
    return node
