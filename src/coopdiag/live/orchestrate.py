"""``coopdiag live``: simulate, then replay over Zenoh to one agent process per robot.

Steps: simulate the scenario (``--duration`` shortens it), record its streams
(:func:`coopdiag.simulation.recording.record`) and its team file
(:func:`coopdiag.io.logs.bag_writer.recording_team`, written as ``OUT/team.toml``); check
the load against the machine (:func:`check_load`); open a Zenoh router on a free loopback
port; start the monitor and one ``coopdiag agent`` per robot as child processes, all in
one new process group; wait until every agent has said it is ready; replay the streams
in real time × speed; wait until every agent has diagnosed up to the replay's end (an
agent that lags behind is not cut short; at most 30 s without progress); then stop the
monitor (SIGTERM: it writes ``diagnostics.mcap``, ``metrics.json``, ``report.html``;
stopped first so that the agents' shutdown is not taken for STALE robots), the agents
(SIGTERM, a last snapshot and their end summary in their logs), and
finally kill the group (SIGTERM, then SIGKILL after a grace period) so that nothing is
left running, also on Ctrl-C or an error. ``metrics.json`` and ``report.html`` are then
rewritten (:func:`write_live_summary`) with ``coopdiag run``'s keys
(:func:`coopdiag.live.series.live_metrics` with the simulation and the monitor's STALE
decisions), the agents' counts of malformed and refused inputs, and ``coopdiag run``'s
targets (:func:`coopdiag.report.output.run_targets`).

Everything is written into a staging folder beside ``OUT``
(:class:`coopdiag.io.atomic.OutputTransaction`) and published at the end as a whole, with
its ``manifest.json``; an interrupted or failed run leaves ``OUT`` as it was.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from coopdiag.errors import ArgumentError

if TYPE_CHECKING:
    from coopdiag.simulation.result import SimulationResult
    from coopdiag.simulation.scenario import Scenario

__all__ = ["COST_PER_MESSAGE_S", "LIVE_OUTPUT_FILES", "ProcessGroup", "check_load", "run_live",
           "write_live_summary"]

#: top-level files of live's output set (besides the folders logs/ and state/)
LIVE_OUTPUT_FILES = ("team.toml", "diagnostics.mcap", "metrics.json", "report.html",
                     "manifest.json")

#: CPU seconds one agent spends per message it receives (reception, decode, agent update),
#: measured by benchmarks/bench_live.py on this machine (README, 2026-12-16: 47-84 µs with
#: 20 agents, 103-113 µs with 10; a small team spreads each agent's fixed cost, its 100 Hz
#: ticks, over fewer messages); the load check uses it.
COST_PER_MESSAGE_S = 1.0e-4
#: share of the machine's cores the live run may plan to use
CPU_BUDGET = 0.8


@dataclass(frozen=True)
class LoadEstimate:
    """Messages per second the agents receive, and the cores that needs."""

    messages_per_s: float
    cores_needed: float
    cores_available: float

    @property
    def ok(self) -> bool:
        return self.cores_needed <= self.cores_available


def check_load(n_robots: int, team_rate_hz: float, speed: float, neighbours: int = 0,
               publish_hz: float = 10.0) -> LoadEstimate:
    """Estimate the agents' load (``team_rate_hz``: messages/s of the replay at speed 1).

    Each agent receives its robot's share of the streams plus its neighbours' estimates.
    """
    msgs = (team_rate_hz + n_robots * neighbours * publish_hz) * speed
    cores = msgs * COST_PER_MESSAGE_S
    return LoadEstimate(msgs, cores, CPU_BUDGET * float(os.cpu_count() or 1))


def _prctl() -> Any:
    """libc's ``prctl`` on Linux (looked up in the parent: no ``dlopen`` after ``fork``)."""
    if not sys.platform.startswith("linux"):
        return None
    import ctypes

    try:
        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None


_PRCTL = _prctl()


def _die_with_parent() -> None:  # pragma: no cover (runs in the child, before exec)
    """Linux: the child gets SIGTERM when the process that started it dies (even by
    SIGKILL), so that no agent outlives ``coopdiag live``."""
    if _PRCTL is not None:
        _PRCTL(1, 15)  # PR_SET_PDEATHSIG, SIGTERM


class ProcessGroup:
    """Child processes in one new process group; :meth:`stop` leaves none running (and on
    Linux each child is sent SIGTERM should this process die first)."""

    def __init__(self) -> None:
        self.procs: list[subprocess.Popen[bytes]] = []
        self.pgid: int | None = None

    def start(self, args: Sequence[str], log: Path | None = None) -> subprocess.Popen[bytes]:
        out = open(log, "wb") if log is not None else subprocess.DEVNULL  # noqa: SIM115
        kw: dict[str, Any] = {"process_group": 0} if self.pgid is None else \
            {"process_group": self.pgid}
        try:
            p = subprocess.Popen(list(args), stdin=subprocess.DEVNULL, stdout=out,
                                 stderr=subprocess.STDOUT, preexec_fn=_die_with_parent, **kw)
        finally:
            if log is not None and hasattr(out, "close"):
                out.close()
        if self.pgid is None:
            self.pgid = p.pid
        self.procs.append(p)
        return p

    def terminate(self, procs: Sequence[subprocess.Popen[bytes]], timeout: float) -> None:
        """SIGTERM ``procs``, wait up to ``timeout`` s, SIGKILL what is left."""
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + timeout
        for p in procs:
            try:
                p.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(5.0)

    def stop(self, timeout: float = 5.0) -> None:
        """Terminate every child, then the whole group (SIGTERM, SIGKILL after ``timeout``)."""
        self.terminate(self.procs, timeout)
        if self.pgid is not None:
            for sig in (signal.SIGTERM, signal.SIGKILL):
                try:
                    os.killpg(self.pgid, sig)
                except ProcessLookupError:
                    break
                time.sleep(0.05)

    def alive(self) -> list[int]:
        """PIDs of children still running."""
        return [p.pid for p in self.procs if p.poll() is None]


def _drain(last_t: dict[str, float], cv: threading.Condition, names: Sequence[str],
           t_end: float, stall_s: float = 30.0) -> None:
    """Wait until every agent has diagnosed up to the replay's end (minus 0.5 s), or none
    has made progress for ``stall_s`` wall seconds (an agent that lags is not cut short)."""
    progress = time.monotonic()
    seen = -math.inf
    with cv:
        while True:
            lag = [n for n in names if last_t.get(n, -math.inf) < t_end - 0.5]
            if not lag:
                return
            total = sum(last_t.get(n, 0.0) for n in names)
            if total > seen:
                seen, progress = total, time.monotonic()
            elif time.monotonic() - progress > stall_s:
                return
            cv.wait(0.2)


def write_live_summary(out: Path, names: Sequence[str], result: SimulationResult, *,
                       config_toml: str, seed: int, note: str) -> dict[str, Any]:
    """Rewrite ``out/metrics.json`` and ``out/report.html`` of a live run; return the metrics.

    From the monitor's ``out/diagnostics.mcap`` (its diagnoses and STALE decisions) and the
    simulation ``result``: :func:`~coopdiag.live.series.live_metrics`, plus per robot
    ``malformed_skipped`` and ``inputs_refused`` from the agents' end summaries in
    ``out/logs/agent_<robot>.log`` (null when an agent wrote none, e.g. killed) and their
    totals ``live_malformed_skipped`` and ``live_inputs_refused``. The report has
    ``coopdiag run``'s targets for the same scenario
    (:func:`~coopdiag.report.output.run_targets`) and its warnings.
    """
    from coopdiag.live.agent_proc import read_summary
    from coopdiag.live.monitor import read_level_events, read_recording, write_summary
    from coopdiag.live.series import live_metrics, series_of
    from coopdiag.report.output import run_targets, run_warnings

    diags = read_recording(out / "diagnostics.mcap")
    events = read_level_events(out / "diagnostics.mcap")
    metrics = live_metrics(series_of(diags, names, events), result)
    summ = [read_summary(out / "logs" / f"agent_{n}.log") for n in names]
    bad = [None if s is None else int(s.get("malformed", 0)) for s in summ]
    refused = [None if s is None else int(s.get("refused", 0)) for s in summ]
    per = metrics.pop("per_robot")
    metrics["live_malformed_skipped"] = sum(v for v in bad if v is not None)
    metrics["live_inputs_refused"] = sum(v for v in refused if v is not None)
    metrics["per_robot"] = {**per, "malformed_skipped": bad, "inputs_refused": refused}
    write_summary(out, metrics, title="coopdiag live", config_toml=config_toml, seed=seed,
                  targets=run_targets(result, demo=False),
                  notes=[f"{len(diags)} diagnoses recorded, {metrics['live_stale_events']} "
                         f"STALE decisions of the monitor; {note}",
                         *run_warnings(metrics, "live")])
    return metrics


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "coopdiag", *args]


def run_live(scenario: Scenario, out: Path, *, speed: float = 1.0, loss: float = 0.0,
             delay_s: float = 0.0, duration_s: float | None = None, seed: int = 0,
             stale_after_s: float | None = None, ready_timeout_s: float | None = None,
             say: Any = print, command: Sequence[str] = ()) -> dict[str, Any]:
    """Run ``coopdiag live`` (module docstring); returns the metrics written.

    Raises
    ------
    ArgumentError
        The load is above what the machine can do (with the estimate), or bad options.
    TimeoutError
        An agent did not report ready in time (its log in ``out/logs/`` says why).
    """
    from coopdiag._version import __version__
    from coopdiag.io.atomic import OutputTransaction, atomic_write_text
    from coopdiag.io.logs.bag_writer import recording_team, team_to_toml
    from coopdiag.io.scenario_file import dumps_toml
    from coopdiag.live import wire
    from coopdiag.live.replay import publish, replay_schedule
    from coopdiag.live.transport import NetworkFaults, Session, free_port, loopback_endpoint
    from coopdiag.live.transport import zenoh_config as zconf
    from coopdiag.simulation.engine import simulate
    from coopdiag.simulation.recording import record, robot_names
    from coopdiag.simulation.scenario import Scenario

    if not (speed > 0 and speed <= 100):
        raise ArgumentError(f"--speed {speed}: expected a number in (0, 100]")
    NetworkFaults(loss=loss, delay_s=delay_s, jitter_s=delay_s / 2)  # validates
    if duration_s is not None:
        data = scenario.model_dump(mode="python")
        data["simulation"]["duration"] = float(duration_s)
        scenario = Scenario.model_validate(data)
    def scenario_toml(sc: Scenario) -> str:
        return dumps_toml(sc.model_dump(mode="python"))

    final = out
    names = robot_names(len(scenario.robots))
    R = len(names)
    team = recording_team(scenario)
    team_rate = R * (scenario.control.rate + 2 * scenario.sensors.rate) + \
        scenario.ranging.rate * R * (len(scenario.beacons) + R - 1)
    est = check_load(R, team_rate, speed, neighbours=R - 1)
    if not est.ok:
        raise ArgumentError(
            f"live: {R} robots at speed {speed:g} need about {est.messages_per_s:.0f} "
            f"messages/s, {est.cores_needed:.1f} cores at {COST_PER_MESSAGE_S * 1e6:.0f} us "
            f"per message (benchmarks/bench_live.py); this machine offers "
            f"{est.cores_available:.1f}; lower --speed or use fewer robots")
    say(f"simulating {R} robots for {scenario.simulation.duration:g} s ...")
    result = simulate(scenario, seed=seed)
    log = record(result)
    schedule = replay_schedule(log, team)
    from coopdiag.live.design_cache import prepare

    with OutputTransaction(final, command=list(command), version=__version__,
                           replaceable=LIVE_OUTPUT_FILES) as tx:
        out = tx.staging  # the run writes here; published as a whole at the end
        prepare(team, say=say)  # each model designed once here, not in every agent
        team_path = out / "team.toml"
        atomic_write_text(team_path, team_to_toml(team))
        port = free_port()
        ep = loopback_endpoint(port)
        stale_wall = stale_after_s if stale_after_s is not None else max(2.0, 3.0 / speed)
        group = ProcessGroup()
        ready: set[str] = set()
        ready_cv = threading.Condition()

        def on_ready(key: str, payload: bytes) -> None:
            with ready_cv:
                ready.add(key.rsplit("/", 1)[-1])
                ready_cv.notify_all()

        last_t: dict[str, float] = {}

        def on_diag(key: str, payload: bytes) -> None:
            try:
                ds = wire.decode_diagnostics(payload)
            except ValueError:
                return
            with ready_cv:
                for d in ds:
                    last_t[d.robot] = max(d.t, last_t.get(d.robot, -math.inf))

        logs = out / "logs"
        logs.mkdir(exist_ok=True)
        session = Session(zconf(mode="router", listen=[ep]))
        stopped = threading.Event()
        try:
            session.subscribe("coopdiag/ready/*", on_ready)
            session.subscribe(wire.DIAGNOSTICS_KEY, on_diag)
            monitor = group.start(_cli("monitor", "--connect", ep, "--robots", ",".join(names),
                                       "--record", str(out), "--stale-after", str(stale_wall),
                                       "--quiet"), logs / "monitor.log")
            agents = [group.start(_cli("agent", "--config", str(team_path), "--robot", n,
                                       "--connect", ep, "--state-dir", str(out / "state"),
                                       "--loss", str(loss), "--delay", str(delay_s),
                                       "--seed", str(seed + k)), logs / f"agent_{n}.log")
                      for k, n in enumerate(names)]
            # each agent imports coopdiag and designs its observer first (~10 s of CPU)
            wait_s = ready_timeout_s if ready_timeout_s is not None else 120.0 + 30.0 * R
            deadline = time.monotonic() + wait_s
            with ready_cv:
                while len(ready) < R and time.monotonic() < deadline:
                    if any(p.poll() is not None for p in agents):
                        break
                    ready_cv.wait(0.2)
            if len(ready) < R:
                late = sorted(set(names) - ready)
                tail = (logs / f"agent_{late[0]}.log").read_text(errors="replace")
                last = (tail.strip().splitlines() or ["(its log is empty)"])[-1]
                raise TimeoutError(f"live: agents {late} did not start; agent {late[0]}'s "
                                   f"log ends: {last}")
            say(f"{R} agents ready on {ep}; replaying {schedule.t.size} messages at x{speed:g}")
            sent = publish(schedule, session, speed=speed, stop=stopped)
            say(f"published {sent} messages; waiting for the agents to finish")
            _drain(last_t, ready_cv, names, float(schedule.t[-1]) if sent else 0.0)
            say("stopping")
            group.terminate([monitor], 20.0)  # first: the agents' shutdown is not STALE
            group.terminate(agents, 10.0)
        finally:
            group.stop()
            session.close()
        return write_live_summary(
            out, names, result, config_toml=scenario_toml(scenario), seed=seed,
            note=f"speed x{speed:g}, loss {loss:g}, delay {delay_s:g} s on the neighbours' "
            "estimates")
