"""Benchmark: N live agents (one ``coopdiag agent`` process each) at real time over Zenoh.

Run: ``.venv/bin/python benchmarks/bench_live.py`` (default 20 robots, 20 s at real time;
``--robots``, ``--duration``, ``--speed``).

The team: the paper scenario with N Omni3 robots spread on its circle, 3 beacons, 10 Hz
ranging (every robot to every beacon and robot, two-way), 100 Hz control (JointState
efforts) and 100 Hz odometry and IMU, its fault (5 N m on robot 0, actuator 0) at half the
duration. It is simulated and recorded once (not timed); this process is the Zenoh router
(loopback, a free port) and replays every robot's streams in real time; N agent processes
connect to it. Measured while replaying:

* **latency** of every diagnosis this process receives on ``diagnostics``: its reception
  time minus the publication time of the measurement it used: the last message of that
  robot's own streams published with a stamp at or before the diagnosis time (the agent's
  clock is its streams' latest stamp, so that message is the one that let it step);
  p50 / p99 / max in ms;
* **CPU per agent**: user + system CPU time of each agent process during the replay
  (``psutil``) over the replay's wall time, in % of one core (mean, max);
* the per-message CPU cost (all agents' CPU time / messages they received), which
  ``coopdiag live``'s load check uses (``COST_PER_MESSAGE_S``).

The target (issue 11): p99 latency <= 50 ms with 20 agents on this 2-core machine.
"""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time
from typing import Any

import numpy as np
import psutil

from coopdiag.io.atomic import atomic_write_text
from coopdiag.io.logs.bag_writer import recording_team, team_to_toml
from coopdiag.live import wire
from coopdiag.live.orchestrate import ProcessGroup
from coopdiag.live.replay import publish, replay_schedule
from coopdiag.live.transport import Session, free_port, loopback_endpoint, zenoh_config
from coopdiag.simulation.engine import simulate
from coopdiag.simulation.recording import record
from coopdiag.simulation.scenario import Scenario

WARM_UP_S = 1.0


def team_scenario(n: int, duration: float) -> Any:
    d = Scenario.paper().model_dump(mode="python")
    proto = d["robots"][0]
    d["robots"] = []
    for k in range(n):
        r = {**proto, "reference": {**proto["reference"], "phase": 2 * math.pi * k / n}}
        d["robots"].append(r)
    d["simulation"]["duration"] = duration
    d["faults"][0]["start"] = duration / 2
    return Scenario.model_validate(d)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=20)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--speed", type=float, default=1.0)
    ap.add_argument("--out", default="out/bench_live")
    ap.add_argument("--poll", type=float, default=None,
                    help="agents' FIFO poll period (s; default: coopdiag agent's)")
    args = ap.parse_args()
    from pathlib import Path

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sc = team_scenario(args.robots, args.duration)
    t0 = time.perf_counter()
    result = simulate(sc, seed=0)
    log = record(result)
    team = recording_team(sc)
    sched = replay_schedule(log, team)
    print(f"simulated and recorded {args.robots} robots x {args.duration:g} s in "
          f"{time.perf_counter() - t0:.1f} s: {sched.t.size} messages "
          f"({sched.rate():.0f}/s of team time)")
    team_path = out / "team.toml"
    atomic_write_text(team_path, team_to_toml(team))
    from coopdiag.live.design_cache import prepare

    prepare(team)  # as coopdiag live: the agents load their design from the cache
    ep = loopback_endpoint(free_port())
    names = [r.name for r in team.robots]
    ready: set[str] = set()
    lock = threading.Lock()

    def on_ready(key: str, payload: bytes) -> None:
        with lock:
            ready.add(key.rsplit("/", 1)[-1])

    raw: list[tuple[float, bytes]] = []

    def on_diag(key: str, payload: bytes) -> None:
        # this callback runs in the router's network thread: only timestamp and keep the
        # payload (decoding it here, ~0.2 ms each, held up the routing); decoded at the end
        raw.append((time.monotonic(), payload))

    group = ProcessGroup()
    session = Session(zenoh_config(mode="router", listen=[ep]))
    try:
        session.subscribe("coopdiag/ready/*", on_ready)
        session.subscribe(wire.DIAGNOSTICS_KEY, on_diag)
        t0 = time.perf_counter()
        poll = [] if args.poll is None else ["--poll", str(args.poll)]
        load0 = psutil.getloadavg()[0]
        procs = [group.start([sys.executable, "-m", "coopdiag", "agent", "--config",
                              str(team_path), "--robot", n, "--connect", ep, *poll],
                             out / f"agent_{n}.log") for n in names]
        ev = threading.Event()
        while len(ready) < len(names) and time.perf_counter() - t0 < 900:
            if any(p.poll() is not None for p in procs):
                raise SystemExit("an agent exited; see " + str(out))
            ev.wait(0.5)
        print(f"{len(ready)} agents ready after {time.perf_counter() - t0:.1f} s")
        ps = [psutil.Process(p.pid) for p in procs]
        cpu0 = [sum(p.cpu_times()[:2]) for p in ps]
        me = psutil.Process()
        me0 = sum(me.cpu_times()[:2])
        load1 = psutil.getloadavg()[0]
        pub_times: list[float] = []
        w0 = time.monotonic()
        sent = publish(sched, session, speed=args.speed, published=pub_times)
        ev.wait(0.5)  # the last diagnoses in flight
        wall = time.monotonic() - w0
        cpu = np.array([sum(p.cpu_times()[:2]) for p in ps]) - np.array(cpu0)
        me_cpu = sum(me.cpu_times()[:2]) - me0
        load2 = psutil.getloadavg()[0]
        group.terminate(procs, 10.0)
    finally:
        group.stop()
        session.close()
    assert not group.alive()
    got = [(now, d.robot, d.t) for now, payload in raw
           for d in wire.decode_diagnostics(payload)]
    # latency: per robot, the last own message published with stamp <= the diagnosis time
    pub = np.asarray(pub_times)
    lat = []
    n_sent = pub.size
    t_sent, rob_sent = sched.t[:n_sent], sched.robot[:n_sent]
    idx = {n: i for i, n in enumerate(names)}
    per_robot = {i: np.flatnonzero(rob_sent == i) for i in range(len(names))}
    t_diag = []
    for recv, robot, t in got:
        rows = per_robot[idx[robot]]
        k = np.searchsorted(t_sent[rows], t + 1e-9, side="right") - 1
        if k >= 0:
            lat.append(recv - pub[rows[k]])
            t_diag.append(t - float(sched.t[0]))
    lat_ms = 1e3 * np.asarray(lat)
    warm = np.asarray(t_diag) >= WARM_UP_S
    per_agent = 100.0 * cpu / wall
    received = sent / len(names) + (len(names) - 1) * 10.0 * wall  # own share + neighbours
    cost = float(cpu.sum()) / (received * len(names))
    print(f"replayed {sent} messages in {wall:.1f} s wall ({args.speed:g}x); "
          f"{len(got)} diagnoses received")
    print(f"latency measurement -> diagnosis: p50 {np.percentile(lat_ms, 50):.1f} ms, "
          f"p99 {np.percentile(lat_ms, 99):.1f} ms, max {lat_ms.max():.1f} ms "
          f"(target p99 <= 50 ms)")
    lw = lat_ms[warm]
    print(f"  after the first {WARM_UP_S:g} s of team time (first diagnoses: lazy "
          f"compilation): p50 {np.percentile(lw, 50):.1f} ms, p99 {np.percentile(lw, 99):.1f} "
          f"ms, max {lw.max():.1f} ms")
    print(f"CPU per agent: mean {per_agent.mean():.1f} %, max {per_agent.max():.1f} % of a "
          f"core; {cost * 1e6:.0f} us CPU per received message; all agents "
          f"{cpu.sum() / wall:.2f} cores, this replaying router process {me_cpu / wall:.2f} "
          f"cores; machine: {psutil.cpu_count()} cores, load average (1 min) "
          f"{load0:.1f} before the agents started, {load1:.1f} at the replay's start, "
          f"{load2:.1f} at its end")


if __name__ == "__main__":
    main()
