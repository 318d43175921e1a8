"""``coopdiag monitor``: the team's diagnosis, live, and its recording.

It subscribes to ``diagnostics``, keeps every robot's last status, and shows a table (rich):
level OK / WARN / ERROR from the agent, **STALE** when a robot has sent nothing for
``stale_after_s`` wall seconds (or never), ``f_hat`` per actuator, the isolated actuators,
the position sigma and the neighbours used / stale. With a record directory it writes,
at the end, ``diagnostics.mcap`` (``/diagnostics``: the CDR payloads as received;
``/coopdiag/<robot>/pose`` and ``/coopdiag/<robot>/fault_estimate``: the JSON channels of
:mod:`coopdiag.io.diagnostics_mcap`; ``/coopdiag/<robot>/monitor_level``: the monitor's own
STALE decisions, :class:`LevelEvent`), ``metrics.json``
(:func:`coopdiag.live.series.live_metrics`) and ``report.html``.

A robot that has been heard goes STALE (an event) when it has been silent for more than
``stale_after_s`` wall seconds, seen at :meth:`Monitor.update` (the monitor's loop calls it
every 0.25 s, and :meth:`Monitor.state` does); it is back (an event with its level) at its
next diagnosis. An event is stamped with the team's clock: the latest diagnosis time the
monitor has received from any robot. Nothing is decided after the monitor's loop has
stopped (docs/live.md "STALE").
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from coopdiag.live import wire
from coopdiag.live.series import live_metrics, series_of
from coopdiag.live.transport import Session

if TYPE_CHECKING:
    from coopdiag.simulation.result import SimulationResult

__all__ = ["LevelEvent", "Monitor", "read_level_events", "read_recording", "write_recording",
           "write_summary"]

#: JSON channel of the monitor's level decisions, per robot
LEVEL_TOPIC = "/coopdiag/{robot}/monitor_level"


@dataclass(frozen=True)
class LevelEvent:
    """A robot's transition to STALE, or back, as the monitor decided it.

    Attributes
    ----------
    robot : str
    t : float
        Team time (s): the latest diagnosis time received from any robot then (for a
        return: the returning diagnosis' own time).
    level : str
        ``"STALE"``, or the level the robot came back with (OK / WARN / ERROR).
    silent_s : float
        Wall seconds since the robot's previous diagnosis.
    """

    robot: str
    t: float
    level: str
    silent_s: float


class Monitor:
    """Collects the diagnoses received on ``diagnostics`` (thread-safe).

    Parameters
    ----------
    session : Session
    robots : sequence of str
        The team (a robot never heard of is STALE).
    stale_after_s : float
        Wall seconds of silence after which a robot is STALE.
    clock : callable, optional
        Wall clock (s), default :func:`time.monotonic`.
    """

    def __init__(self, session: Session, robots: Sequence[str], stale_after_s: float = 2.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.robots = tuple(robots)
        self.stale_after_s = stale_after_s
        self._clock = clock
        self._lock = threading.Lock()
        self.last: dict[str, tuple[float, wire.Diagnosis]] = {}
        self.received: list[tuple[float, bytes, list[wire.Diagnosis]]] = []
        self.events: list[LevelEvent] = []
        self._stale: set[str] = set()
        self._t_team = 0.0
        self.stopped = False
        self.errors = 0
        session.subscribe(wire.DIAGNOSTICS_KEY, self._on, msgtype=wire.DIAG_ARRAY)

    def _on(self, key: str, payload: bytes) -> None:
        now = self._clock()
        try:
            ds = wire.decode_diagnostics(payload)
        except ValueError:
            with self._lock:
                self.errors += 1
            return
        with self._lock:
            self.received.append((now, payload, ds))
            for d in ds:
                prev = self.last.get(d.robot)
                if d.robot in self._stale and not self.stopped:
                    self._stale.discard(d.robot)
                    self.events.append(LevelEvent(d.robot, d.t, d.level,
                                                  now - prev[0] if prev else math.inf))
                self.last[d.robot] = (now, d)
                if math.isfinite(d.t):
                    self._t_team = max(self._t_team, d.t)

    def update(self, now: float | None = None) -> None:
        """Record the robots that have become STALE by ``now`` (module docstring)."""
        now = self._clock() if now is None else now
        with self._lock:
            if self.stopped:
                return
            for r in self.robots:
                got = self.last.get(r)
                if got is not None and r not in self._stale and \
                        now - got[0] > self.stale_after_s:
                    self._stale.add(r)
                    self.events.append(LevelEvent(r, self._t_team, "STALE", now - got[0]))

    def stop(self) -> None:
        """No more level decisions (the run is over: its shutdown is not STALE)."""
        with self._lock:
            self.stopped = True

    def state(self, now: float | None = None) -> dict[str, tuple[str, wire.Diagnosis | None]]:
        """Robot -> (level with STALE applied, last diagnosis or None)."""
        now = self._clock() if now is None else now
        self.update(now)
        with self._lock:
            out: dict[str, tuple[str, wire.Diagnosis | None]] = {}
            for r in self.robots:
                got = self.last.get(r)
                if got is None or now - got[0] > self.stale_after_s:
                    out[r] = ("STALE", None if got is None else got[1])
                else:
                    out[r] = (got[1].level, got[1])
            return out

    def diagnoses(self) -> list[wire.Diagnosis]:
        with self._lock:
            return [d for _, _, ds in self.received for d in ds]

    def table(self) -> Any:
        """A rich table of :meth:`state`."""
        from rich.table import Table

        colour = {"OK": "green", "WARN": "yellow", "ERROR": "bold red", "STALE": "dim"}
        tab = Table(title="coopdiag live diagnosis")
        for col in ("robot", "state", "t", "f_hat", "isolated", "sigma (m)", "neighbours",
                    "stale", "message"):
            tab.add_column(col)
        for r, (lv, d) in self.state().items():
            if d is None:
                tab.add_row(r, f"[{colour[lv]}]{lv}[/]", *["-"] * 7)
                continue
            tab.add_row(r, f"[{colour[lv]}]{lv}[/]", f"{d.t:.2f}",
                        " ".join(f"{v:+.3g}" for v in d.fault_estimate),
                        ",".join(map(str, d.isolated)) or "-", f"{d.position_sigma:.3f}",
                        ",".join(d.neighbours_used) or "-", ",".join(d.neighbours_stale) or "-",
                        d.message)
        return tab


def _json(x: float) -> float | None:
    return x if math.isfinite(x) else None


def write_recording(monitor: Monitor, out: Path, *, result: SimulationResult | None = None,
                    title: str = "coopdiag live", config_toml: str = "",
                    version: str = "") -> list[str]:
    """Write ``diagnostics.mcap``, ``metrics.json`` and ``report.html`` into ``out``.

    Stops the monitor's level decisions first (:meth:`Monitor.stop`): the recording holds
    those made until then.

    Returns
    -------
    list of str
        The file names written.
    """
    from mcap.writer import CompressionType, Writer

    from coopdiag.io.atomic import atomic_path
    from coopdiag.io.diagnostics_mcap import _POSE_SCHEMA, DIAGNOSTICS_TOPIC, _typestore

    out.mkdir(parents=True, exist_ok=True)
    ts = _typestore()
    msgdef, _ = ts.generate_msgdef(wire.DIAG_ARRAY, ros_version=2)
    monitor.stop()
    with monitor._lock:
        received = list(monitor.received)
        events = list(monitor.events)
    with atomic_path(out / "diagnostics.mcap") as tmp, open(tmp, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="coopdiag live")
        sid = w.register_schema(wire.DIAG_ARRAY, "ros2msg", msgdef.encode())
        cid = w.register_channel(DIAGNOSTICS_TOPIC, "cdr", sid)
        pose_sid = w.register_schema("foxglove.PoseInFrame", "jsonschema",
                                     json.dumps(_POSE_SCHEMA).encode())
        fe_sid = w.register_schema("coopdiag.FaultEstimate", "jsonschema", json.dumps(
            {"title": "coopdiag.FaultEstimate", "type": "object"}).encode())
        lv_sid = w.register_schema("coopdiag.MonitorLevel", "jsonschema", json.dumps(
            {"title": "coopdiag.MonitorLevel", "type": "object"}).encode())
        chans: dict[tuple[str, str], int] = {}
        for r in monitor.robots:
            chans[(r, "pose")] = w.register_channel(f"/coopdiag/{r}/pose", "json", pose_sid)
            chans[(r, "f")] = w.register_channel(f"/coopdiag/{r}/fault_estimate", "json", fe_sid)
            chans[(r, "lv")] = w.register_channel(LEVEL_TOPIC.format(robot=r), "json", lv_sid)
        seq = 0
        for _, payload, ds in received:
            t_ns = round(max((d.t for d in ds), default=0.0) * 1e9)
            seq += 1
            w.add_message(cid, log_time=t_ns, publish_time=t_ns, data=payload, sequence=seq)
            for d in ds:
                if d.robot not in monitor.robots:
                    continue
                dn = round(d.t * 1e9)
                sec, nsec = divmod(dn, 1_000_000_000)
                yaw = float(d.pose[2])
                if all(math.isfinite(v) for v in d.pose):
                    w.add_message(chans[(d.robot, "pose")], log_time=dn, publish_time=dn,
                                  data=json.dumps({
                                      "timestamp": {"sec": sec, "nsec": nsec}, "frame_id": "map",
                                      "pose": {"position": {"x": float(d.pose[0]),
                                                            "y": float(d.pose[1]), "z": 0.0},
                                               "orientation": {"x": 0.0, "y": 0.0,
                                                               "z": math.sin(yaw / 2),
                                                               "w": math.cos(yaw / 2)}}}
                                  ).encode())
                w.add_message(chans[(d.robot, "f")], log_time=dn, publish_time=dn,
                              data=json.dumps({"t": d.t, **{
                                  f"actuator{j}": _json(float(v))
                                  for j, v in enumerate(d.fault_estimate)}}).encode())
        for ev in events:
            seq += 1
            en = round(ev.t * 1e9)
            w.add_message(chans[(ev.robot, "lv")], log_time=en, publish_time=en, sequence=seq,
                          data=json.dumps({**asdict(ev), "silent_s": _json(ev.silent_s)}
                                          ).encode())
        w.finish()
    series = series_of([d for _, _, ds in received for d in ds], monitor.robots, events)
    write_summary(out, live_metrics(series, result), title=title, config_toml=config_toml,
                  version=version, seed=None if result is None else int(result.seed),
                  notes=[f"{len(received)} diagnostics messages recorded, "
                         f"{sum(e.level == 'STALE' for e in events)} STALE decisions"])
    return ["diagnostics.mcap", "metrics.json", "report.html"]


def write_summary(out: Path, metrics: dict[str, Any], *, title: str, config_toml: str,
                  version: str = "", seed: int | None = None, notes: Sequence[str] = (),
                  targets: Sequence[Any] = ()) -> None:
    """Write ``metrics.json`` and ``report.html`` (atomically) into ``out``; ``targets``
    those of :func:`coopdiag.report.output.run_targets` when the run's simulation is known."""
    from coopdiag.io.atomic import atomic_write_text
    from coopdiag.io.metrics import write_metrics
    from coopdiag.report.html import render_report

    write_metrics(metrics, out / "metrics.json")
    html = render_report(title=title, metrics=metrics, figures=(), scenario_toml=config_toml,
                         seed=seed, version=version, targets=tuple(targets), notes=list(notes),
                         config_title="Scenario" if seed is not None else "Team file")
    atomic_write_text(out / "report.html", html)


def read_recording(path: Path) -> list[wire.Diagnosis]:
    """The diagnoses in a recorded ``diagnostics.mcap`` (its ``/diagnostics`` channel)."""
    from mcap.reader import make_reader

    from coopdiag.io.diagnostics_mcap import DIAGNOSTICS_TOPIC

    out: list[wire.Diagnosis] = []
    with open(path, "rb") as fh:
        for _, _, msg in make_reader(fh).iter_messages(topics=[DIAGNOSTICS_TOPIC]):
            out.extend(wire.decode_diagnostics(msg.data))
    return out


def read_level_events(path: Path) -> list[LevelEvent]:
    """The monitor's level decisions in a recorded ``diagnostics.mcap``, in recorded order."""
    from mcap.reader import make_reader

    out: list[LevelEvent] = []
    with open(path, "rb") as fh:
        for _, ch, msg in make_reader(fh).iter_messages(log_time_order=False):
            if ch.topic.endswith("/monitor_level"):
                d = json.loads(msg.data)
                silent = d["silent_s"]
                out.append(LevelEvent(str(d["robot"]), float(d["t"]), str(d["level"]),
                                      math.inf if silent is None else float(silent)))
    return out
