"""``coopdiag agent``: one robot's agent process on Zenoh.

It subscribes to its own robot's streams (the team file's topics, docs/live.md) and to its
neighbours' ``<n>/coopdiag/estimate``, feeds a :class:`coopdiag.agents.RobotAgent`, and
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

import json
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

__all__ = ["AgentNode", "node_names", "run_agent"]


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
    """

    def __init__(self, team: TeamConfig, robot: str, session: Session, *,
                 faults: NetworkFaults | None = None, state_path: Path | None = None,
                 snapshot_period_s: float = 1.0, options: Any = None,
                 agent: Any = None) -> None:
        self.team, self.robot, self.session = team, robot, session
        entries = {r.name: r for r in team.robots}
        if robot not in entries:
            from coopdiag.errors import ArgumentError

            raise ArgumentError(f"--robot {robot!r}: not in the team file (robots: "
                                f"{', '.join(entries)})")
        self.entry = entries[robot]
        self.state_path = state_path
        self.snapshot_period_s = snapshot_period_s
        self.restored = bool(state_path and state_path.is_file())
        if agent is not None:  # given (tests drive the wiring with a recording stub)
            self.agent = agent
        else:
            from coopdiag.agents import RobotAgent

            if self.restored and state_path is not None:
                snap = json.loads(state_path.read_text("utf-8"))
                self.agent = RobotAgent.restore(team, robot, snap, options)
            else:
                self.agent = RobotAgent(team, robot, options)
        self.inbox = Inbox(faults)
        self.now = -np.inf
        self.published = 0
        self.bad = 0
        self._ids = node_names(team)
        self._own_id = str(self.entry.id)
        keys = wire.robot_keys(self.entry)
        self._handlers: dict[str, Callable[[str, bytes], None]] = {
            keys["odom"]: self._odom, keys["cmd"]: self._cmd, keys["imu"]: self._imu,
            keys["ranges"]: self._range}
        self._cmd_type: dict[str, str] = {}
        for k in keys.values():
            session.subscribe(k, self._own)
        for n in self.agent.neighbours:
            key = wire.estimate_key(n)
            self._handlers[key] = self._neighbour
            session.subscribe(key, self._faulty)

    # zenoh's thread: queue only
    def _own(self, key: str, payload: bytes) -> None:
        self.inbox.put(key, payload, faulty=False)

    def _faulty(self, key: str, payload: bytes) -> None:
        self.inbox.put(key, payload, faulty=True)

    def _advance(self, t: float | None) -> None:
        if t is not None and t > self.now:
            self.now = t

    def _odom(self, key: str, payload: bytes) -> None:
        t, pose, twist = wire.decode_odometry(payload)
        self.agent.on_odometry(t, pose, twist)
        self._advance(t)

    def _cmd(self, key: str, payload: bytes) -> None:
        msgtype = wire.command_type(payload, self.entry.model)
        t, u = wire.decode_command(payload, msgtype)
        t = self.now if t is None else t
        self.agent.on_command(t, u)
        self._advance(t)

    def _imu(self, key: str, payload: bytes) -> None:
        t, g, ax, ay = wire.decode_imu(payload)
        self.agent.on_imu(t, g, ax, ay)
        self._advance(t)

    def _range(self, key: str, payload: bytes) -> None:
        t, a, b, d, var = wire.decode_range(payload)
        if self._own_id not in (a, b):
            return
        other = self._ids.get(b if a == self._own_id else a)
        if other is None:
            return
        self.agent.on_range(t, other, d, var if var > 0 else self.team.ranging.sigma ** 2)
        self._advance(t)

    def _neighbour(self, key: str, payload: bytes) -> None:
        from coopdiag.agents import SharedEstimate

        e = wire.decode_estimate(payload, key.split("/", 1)[0])
        self.agent.on_neighbour(SharedEstimate(robot=e.robot, t=e.t, seq=e.seq, pose=e.pose,
                                               cov=e.cov, trusted=e.trusted,
                                               velocity=e.velocity))

    def process(self) -> int:
        """Handle the samples due, step the agent, publish its output; return samples handled."""
        items = self.inbox.pop_due()
        for key, payload in items:
            try:
                self._handlers[key](key, payload)
            except ValueError as exc:  # a malformed message (LogFormatError, DimensionError)
                self.bad += 1
                if self.bad <= 3:
                    print(f"agent {self.robot}: {key}: message skipped: {exc}", file=sys.stderr)
        if items and np.isfinite(self.now):
            out = self.agent.step(self.now)
            if out is not None:
                self.session.put(wire.estimate_key(self.robot), wire.encode_estimate(out.estimate))
                self.session.put(wire.DIAGNOSTICS_KEY, wire.encode_diagnostics(
                    [(out.status, np.asarray(out.estimate.pose))],
                    trusted=bool(out.estimate.trusted)))
                self.published += 1
        return len(items)

    def save(self) -> None:
        """Write the snapshot (atomic) when a state path is set."""
        if self.state_path is not None:
            self.state_path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(self.state_path, json.dumps(self.agent.snapshot()))

    def run(self, stop: threading.Event, duration_s: float | None = None) -> None:
        """Loop until ``stop`` is set (or ``duration_s`` wall seconds pass), saving snapshots."""
        t0 = last = time.monotonic()
        while not stop.is_set():
            self.inbox.wait(0.05)
            self.process()
            now = time.monotonic()
            if now - last >= self.snapshot_period_s:
                self.save()
                last = now
            if duration_s is not None and now - t0 >= duration_s:
                break
        self.save()


def run_agent(team: TeamConfig, robot: str, session: Session, **kw: Any) -> AgentNode:
    """Run an agent until SIGINT/SIGTERM (installs the handlers); returns the node."""
    stop = threading.Event()

    def handler(signum: int, frame: Any) -> None:
        stop.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    duration = kw.pop("duration_s", None)
    node = AgentNode(team, robot, session, **kw)
    session.put(f"coopdiag/ready/{robot}", b"restored" if node.restored else b"new")
    node.run(stop, duration)
    return node
