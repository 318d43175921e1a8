"""The live commands (docs/live.md): ``agent``, ``monitor``, ``live``.

Registered on the main app by :func:`register`. Nothing here imports ``zenoh`` at import
time (the ``[live]`` extra): each command imports :mod:`coopdiag.live` when it runs, and a
missing ``zenoh`` is a bad-input error naming the extra.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from coopdiag._cli_guards import MAX_MEMORY, MAX_TIME, BadInputError, check_limits, check_seed

__all__ = ["register"]

_Connect = Annotated[list[str] | None, typer.Option(
    "--connect", help="Zenoh endpoint to connect to (repeatable; default "
    "tcp/127.0.0.1:7447, zenohd's and zenoh-bridge-ros2dds' port).")]
_ZConf = Annotated[Path | None, typer.Option(
    "--zenoh-config", help="Zenoh JSON5 configuration (TLS, access control; docs/live.md).")]
_Layout = Annotated[str, typer.Option(
    "--key-layout", help="Zenoh keys of the ROS 2 topics: bridge (zenoh-bridge-ros2dds, "
    "<robot>/odom) or rmw_zenoh (<domain>/<topic>/<type>/<hash>; docs/live.md).")]
_Domain = Annotated[int, typer.Option(
    "--domain-id", help="ROS_DOMAIN_ID of the rmw_zenoh key layout (0-232).")]


class _StopFlag:
    """Set from a signal handler: a plain attribute, no lock (``threading.Event.set`` takes
    a lock the interrupted main thread may hold inside ``Event.wait``: a deadlock)."""

    def __init__(self) -> None:
        self.flag = False

    def set(self) -> None:
        self.flag = True

    def is_set(self) -> bool:
        return self.flag


def _stop_on_signals() -> _StopFlag:
    """SIGINT and SIGTERM set the returned flag (nothing else happens in the handler)."""
    import signal

    stop = _StopFlag()

    def handler(signum: int, frame: Any) -> None:
        stop.flag = True

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return stop


def _sigterm_interrupts() -> None:
    """SIGTERM raises KeyboardInterrupt, as Ctrl-C does: the command cleans up (its child
    processes stopped, nothing half-written left) and exits with status 130. Signals that
    arrive during the clean-up are ignored, so that it is never cut short."""
    import signal

    def handler(signum: int, frame: Any) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)


def _need_zenoh() -> None:
    try:
        import zenoh  # noqa: F401
    except ImportError as exc:
        raise BadInputError("the live commands need Zenoh: pip install 'coopdiag[live]'"
                            ) from exc


def _session(connect: list[str] | None, zconf: Path | None, layout: str = "bridge",
             domain_id: int = 0) -> Any:
    from coopdiag.live.transport import DEFAULT_ENDPOINT, Session, zenoh_config
    from coopdiag.live.wire import KeyLayout

    if layout not in ("bridge", "rmw_zenoh"):
        raise BadInputError(f"--key-layout {layout}: expected bridge or rmw_zenoh")
    if not 0 <= domain_id <= 232:
        raise BadInputError(f"--domain-id {domain_id}: expected 0-232 (ROS_DOMAIN_ID)")
    key_layout = KeyLayout(layout, domain_id)  # type: ignore[arg-type]

    if zconf is not None and not zconf.is_file():
        raise BadInputError(f"--zenoh-config {zconf}: no such file")
    eps = connect or [DEFAULT_ENDPOINT]
    try:
        return Session(zenoh_config(mode="client", connect=eps, config_file=zconf),
                       key_layout)
    except Exception as exc:
        if type(exc).__name__ != "ZError":
            raise
        why = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise BadInputError(
            f"--connect {' '.join(eps)}: cannot open a Zenoh session there ({why}); start a "
            "router on that endpoint first (`coopdiag router --listen tcp/127.0.0.1:7447`) "
            "or give the right one, e.g. --connect tcp/127.0.0.1:7447") from None


def agent(
    config: Annotated[Path, typer.Option("--config", help="Team file (TOML).")],
    robot: Annotated[str, typer.Option("--robot", help="This agent's robot (team file name).")],
    connect: _Connect = None,
    zenoh_config: _ZConf = None,
    key_layout: _Layout = "bridge",
    domain_id: _Domain = 0,
    state_dir: Annotated[Path | None, typer.Option(
        "--state-dir", help="Save the agent's state here (<robot>.json) and restore it at "
        "start.")] = None,
    loss: Annotated[float, typer.Option("--loss", help="Drop this share of the neighbours' "
                                        "estimates (0-0.3).")] = 0.0,
    delay: Annotated[float, typer.Option("--delay", help="Delay the neighbours' estimates "
                                         "(s, 0-0.2; plus up to half as much jitter).")] = 0.0,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the network faults.")] = 0,
    poll: Annotated[float, typer.Option("--poll", help="Drain the subscriptions every this "
                                        "many seconds (0.001-0.1): the samples that came "
                                        "meanwhile are one batch.")] = 0.01,
) -> int:
    """Run one robot's agent: its streams and its neighbours' estimates in, its estimate
    and diagnostics out, until SIGINT/SIGTERM."""
    _need_zenoh()
    from coopdiag.io.team_file import load_team
    from coopdiag.live.agent_proc import REFUSED_COUNTS, SUMMARY_PREFIX, run_agent, summary_of
    from coopdiag.live.transport import NetworkFaults

    if not config.exists():
        raise BadInputError(f"--config {config}: no such team file")
    if not 0.001 <= poll <= 0.1:
        raise BadInputError(f"--poll {poll}: expected seconds in [0.001, 0.1]")
    team = load_team(config)
    names = [r.name for r in team.robots]
    if robot not in names:
        raise BadInputError(f"--robot {robot}: not in {config} (robots: {', '.join(names)})")
    if state_dir is not None and state_dir.exists() and not state_dir.is_dir():
        raise BadInputError(f"--state-dir {state_dir}: exists and is not a folder; give a "
                            "folder (created if missing) for the agent's <robot>.json")
    faults = NetworkFaults(loss=loss, delay_s=delay, jitter_s=delay / 2, seed=seed)
    with _session(connect, zenoh_config, key_layout, domain_id) as s:
        node = run_agent(team, robot, s, faults=faults, poll_s=poll,
                         state_path=None if state_dir is None else state_dir / f"{robot}.json")
    summ = summary_of(node)
    refused = ", ".join(f"{k} {v}" for k, v in summ["counts"].items() if k in (
        *REFUSED_COUNTS, "relocalizations", "ranges_rejected"))
    print(f"agent {robot}: {node.published} outputs published, "
          f"{summ['received']} samples received, {node.bad} malformed "
          f"skipped, {summ['refused']} refused, {node.inbox.dropped} of the "
          f"{node.inbox.received} estimates dropped by the fault layer"
          + (f"; agent counts: {refused}" if refused else ""), file=sys.stderr)
    print(SUMMARY_PREFIX + json.dumps(summ), file=sys.stderr)
    if node.bad:
        print(f"coopdiag: warning: agent {robot}: {node.bad} malformed messages skipped "
              "(the first 3 are in this log)", file=sys.stderr)
    return 0


def monitor(
    robots: Annotated[str, typer.Option("--robots", help="The team's robots, comma-separated "
                                        "(or give --config).")] = "",
    config: Annotated[Path | None, typer.Option("--config", help="Team file.")] = None,
    connect: _Connect = None,
    zenoh_config: _ZConf = None,
    key_layout: _Layout = "bridge",
    domain_id: _Domain = 0,
    record: Annotated[Path | None, typer.Option(
        "--record", help="Write diagnostics.mcap, metrics.json and report.html here at the "
        "end.")] = None,
    stale_after: Annotated[float, typer.Option("--stale-after", help="A robot silent this "
                                               "long (s) is STALE.")] = 2.0,
    duration: Annotated[float | None, typer.Option("--duration", help="Stop after this many "
                                                   "seconds (default: SIGINT/SIGTERM).")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", help="No live view.")] = False,
) -> int:
    """Show the team's diagnosis live (OK/WARN/ERROR/STALE, f_hat, position sigma) and
    optionally record it."""
    _need_zenoh()
    from rich.console import Console
    from rich.live import Live

    from coopdiag.live.monitor import Monitor, write_recording

    names = [r for r in robots.split(",") if r]
    team_toml = ""
    if config is not None:
        from coopdiag._validation import read_config_text
        from coopdiag.io.team_file import load_team

        if not config.exists():
            raise BadInputError(f"--config {config}: no such team file")
        names = [r.name for r in load_team(config).robots]
        team_toml = read_config_text(config, "team")
    if not names:
        raise BadInputError("monitor: give --robots a,b,c or --config TEAM.toml")
    stop = _stop_on_signals()
    t_end = None if duration is None else time.monotonic() + duration
    with _session(connect, zenoh_config, key_layout, domain_id) as s:
        mon = Monitor(s, names, stale_after_s=stale_after)
        print(f"monitor: watching {', '.join(names)}", file=sys.stderr, flush=True)

        def loop(view: Any = None) -> None:
            while not stop.is_set():
                time.sleep(0.25)  # the handler only sets the flag: seen within 0.25 s
                if stop.is_set():
                    break  # the end (of the run) is not a STALE decision
                mon.update()
                if view is not None:
                    view.update(mon.table())
                if t_end is not None and time.monotonic() >= t_end:
                    break

        if quiet:
            loop()
        else:
            with Live(mon.table(), console=Console(), refresh_per_second=4) as view:
                loop(view)
        mon.stop()
        if record is not None:
            files = write_recording(mon, record, config_toml=team_toml,
                                    title="coopdiag monitor")
            print(f"monitor: wrote {', '.join(files)} into {record}/", file=sys.stderr)
    return 0


def live(
    scenario: Annotated[Path, typer.Argument(help="Scenario TOML file.")],
    out: Annotated[Path, typer.Option("--out", help="Output directory.")],
    speed: Annotated[float, typer.Option("--speed", help="Replay speed (x real time).")] = 1.0,
    loss: Annotated[float, typer.Option("--loss", help="Share of neighbour estimates lost "
                                        "(0-0.3).")] = 0.0,
    delay: Annotated[float, typer.Option("--delay", help="Delay of neighbour estimates "
                                         "(s, 0-0.2).")] = 0.0,
    duration: Annotated[float | None, typer.Option("--duration", help="Simulated time (s; "
                                                   "default the scenario's).")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the run.")] = 0,
    max_memory: Annotated[str, typer.Option("--max-memory", help="Refuse a run estimated "
                                            "to need more memory.")] = MAX_MEMORY,
    max_time: Annotated[str, typer.Option("--max-time", help="Refuse a run estimated to "
                                          "take longer (s, min, h, d).")] = MAX_TIME,
) -> int:
    """Simulate SCENARIO and run it live: a replay publisher, one agent process per robot
    and the monitor on loopback; write diagnostics.mcap, metrics.json, report.html and
    manifest.json, published as a whole at the end (SIGINT/SIGTERM: exit 130, OUT left as
    it was, no process left)."""
    import math

    _need_zenoh()
    _sigterm_interrupts()
    from coopdiag.cli._app import check_out as _check_out
    from coopdiag.cli._app import load_scenario as _load_scenario
    from coopdiag.cli._app import warn as _warn
    from coopdiag.live.orchestrate import LIVE_OUTPUT_FILES, run_live

    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise BadInputError(f"--duration {duration}: expected a positive number of seconds")
    sc = _load_scenario(scenario)
    check_seed(seed)
    _check_out(out, output_set=LIVE_OUTPUT_FILES)
    if duration is not None:
        data = sc.model_dump(mode="python")
        data["simulation"]["duration"] = float(duration)
        sc = type(sc).model_validate(data)
    _warn(check_limits(sc, max_memory=max_memory, max_time=max_time))
    try:
        m = run_live(sc, out, speed=speed, loss=loss, delay_s=delay, seed=seed,
                     say=lambda s: print(f"live: {s}", file=sys.stderr),
                     command=["coopdiag", *sys.argv[1:]])
    except TimeoutError as exc:  # an agent did not start: exit status 2, as before
        raise BadInputError(str(exc)) from exc
    print(f"live: fault_detected={m.get('fault_detected')} "
          f"isolated_actuator={m.get('isolated_actuator')} "
          f"false_alarms={m.get('false_alarms')}; the agents skipped "
          f"{m.get('live_malformed_skipped')} malformed and refused "
          f"{m.get('live_inputs_refused')} inputs; {m.get('live_stale_events')} STALE; "
          f"wrote {out}/", file=sys.stderr)
    if m.get("live_malformed_skipped") or m.get("live_inputs_refused"):
        print(f"coopdiag: warning: live: the agents skipped {m.get('live_malformed_skipped')} "
              f"malformed messages and refused {m.get('live_inputs_refused')} inputs "
              "(per robot in metrics.json, details in logs/agent_<robot>.log)",
              file=sys.stderr)
    return 0


def router(
    listen: Annotated[list[str] | None, typer.Option(
        "--listen", help="Endpoint to listen on (repeatable; default "
        "tcp/127.0.0.1:7447).")] = None,
    zenoh_config: _ZConf = None,
) -> int:
    """Run a Zenoh router for hand-started agents and monitors (instead of zenohd), until
    SIGINT/SIGTERM (exit 0)."""
    _need_zenoh()
    from coopdiag.live.transport import DEFAULT_ENDPOINT, Session
    from coopdiag.live.transport import zenoh_config as zconf

    eps = listen or [DEFAULT_ENDPOINT]
    stop = _stop_on_signals()
    try:
        session = Session(zconf(mode="router", listen=eps, config_file=zenoh_config))
    except Exception as exc:
        if type(exc).__name__ != "ZError":
            raise
        why = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise BadInputError(f"--listen {' '.join(eps)}: cannot listen there ({why}); "
                            "choose a free port, e.g. --listen tcp/127.0.0.1:7448") from None
    print(f"router: listening on {', '.join(eps)}", file=sys.stderr, flush=True)
    try:
        while not stop.is_set():
            time.sleep(0.25)
    finally:
        session.close()
    return 0


def register(app: typer.Typer) -> None:
    """Add ``agent``, ``monitor``, ``live`` and ``router`` to ``app``."""
    for fn in (agent, monitor, live, router):
        app.command()(fn)
