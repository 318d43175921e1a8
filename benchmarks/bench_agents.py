"""Benchmark: the per-robot online agents (issue 11) against the centralized path.

Run: ``.venv/bin/python benchmarks/bench_agents.py`` (``--quick``: 30 s, fault at 20 s).

The paper scenario (``scenarios/paper.toml``: three Omni3 robots, three beacons, 10 Hz
ranging, 100 Hz sensors and control, the fault 5 N m on robot 0's actuator 0 at 40 s,
100 s) is simulated and recorded (:func:`coopdiag.simulation.recording.record`, the
streams ``run --record`` writes), with its team file
(:func:`coopdiag.io.logs.bag_writer.recording_team`). Then, in the same process, on one
core (numba/BLAS threads set to 1), after a warm-up on 3 s of the same log:

1. the centralized path: ``fuse`` (team EKF) + ``diagnose_log``;
2. :func:`coopdiag.agents.run_agents` without network faults, with 20 % loss and 100 ms
   delay, and on a fault-free run of the same length with 20 % loss and 100 ms delay.

Printed: detection time and isolated actuator of both paths, the position error (RMS over
robots and time after start-up, where the centralized estimator is localized) of the
centralized causal and smoothed estimates and of the agents, false alarms, and the cost
per message: microseconds per agent call of each kind and per step, and the whole
centralized path per message (total time / number of messages of the log).
"""

from __future__ import annotations

import os

for _v in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import time  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from coopdiag.agents import AgentRunResult, run_agents  # noqa: E402
from coopdiag.fusion import fuse  # noqa: E402
from coopdiag.fusion.records import TeamLog  # noqa: E402
from coopdiag.io.logs.bag_writer import recording_team  # noqa: E402
from coopdiag.logs.pipeline import diagnose_log  # noqa: E402
from coopdiag.simulation.engine import simulate  # noqa: E402
from coopdiag.simulation.recording import record  # noqa: E402
from coopdiag.simulation.scenario import Scenario  # noqa: E402


def _log(duration: float, fault_at: float | None, seed: int) -> tuple[TeamLog, Any]:
    over: dict[str, Any] = {"simulation.duration": duration}
    if fault_at is None:
        over["faults"] = []
    else:
        over["faults"] = [{"robot": 0, "actuator": 0, "kind": "abrupt", "magnitude": 5.0,
                           "start": fault_at}]
    sc = Scenario.paper().with_overrides(over)
    return record(simulate(sc, seed=seed)), recording_team(sc)


def _messages(log: TeamLog) -> int:
    n = len(log.ranges)
    for s in log.streams:
        for rec in (s.odometry, s.commands, s.imu):
            if rec is not None:
                n += int(rec.t.size)
    return n


def _rms(pose: np.ndarray, truth: np.ndarray, sel: np.ndarray) -> float:
    e = np.hypot(pose[..., 0] - truth[..., 0], pose[..., 1] - truth[..., 1])
    return float(np.sqrt(np.mean(e[sel] ** 2)))


def _agents_line(name: str, res: AgentRunResult, wall: float, pose_rms: float | None) -> None:
    alarms = [res.first_alarm(i) for i in range(len(res.robots))]
    iso = [res.isolated(i) for i in range(len(res.robots))]
    fa = sum(len(o) for i, o in enumerate(res.onsets) if i != 0)
    rms = "" if pose_rms is None else f", position RMS {pose_rms * 100:.2f} cm"
    print(f"  {name}: first alarm per robot {alarms}, isolated {iso}, alarm onsets on the "
          f"fault-free robots {fa}{rms}, network {res.network}, wall {wall:.2f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="30 s run, fault at 20 s")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    duration, fault_at = (30.0, 20.0) if args.quick else (100.0, 40.0)
    t = time.perf_counter()
    log, team = _log(duration, fault_at, args.seed)
    clean, _ = _log(duration, None, args.seed + 1)
    print(f"paper scenario {duration:g} s, fault at {fault_at:g} s: simulated and recorded "
          f"in {time.perf_counter() - t:.1f} s; {_messages(log)} messages")
    warm, _ = _log(3.0, None, args.seed)
    diagnose_log(warm, team)
    run_agents(warm, team)

    t = time.perf_counter()
    fu = fuse(log, team)
    dg = diagnose_log(log, team, fu)
    central_s = time.perf_counter() - t
    f = dg.findings[0]
    sel = fu.localized & (fu.time[:, None] >= fu.time[0] + team.diagnosis.startup)
    c_causal = _rms(fu.pose_causal, dg.truth, sel)
    c_smooth = _rms(fu.pose, dg.truth, sel)
    others = sum(int(g.detected) for g in dg.findings[1:])
    print(f"centralized (fuse + diagnose_log): first alarm {f.first_alarm}, actuators "
          f"{[a.actuator for a in f.faults]}, fault-free robots detected {others}, position "
          f"RMS causal {c_causal * 100:.2f} cm / smoothed {c_smooth * 100:.2f} cm, "
          f"wall {central_s:.2f} s")

    print("agents:")
    t = time.perf_counter()
    res = run_agents(log, team, timing=True)
    wall = time.perf_counter() - t
    k = np.searchsorted(res.time, fu.time - 1e-9)
    ours = _rms(res.pose[k], res.truth[k], sel)
    _agents_line("no loss, no delay", res, wall, ours)
    dt0 = res.first_alarm(0)
    print(f"    detection vs centralized: {None if dt0 is None else dt0 - f.first_alarm:+.3f}"
          f" s; position RMS ratio agents / centralized causal {ours / c_causal:.3f}")
    t = time.perf_counter()
    lossy = run_agents(log, team, loss=0.2, delay_s=0.1, seed=args.seed)
    wall2 = time.perf_counter() - t
    ours2 = _rms(lossy.pose[k], lossy.truth[k], sel)
    _agents_line("20 % loss, 100 ms delay", lossy, wall2, ours2)
    t = time.perf_counter()
    ff = run_agents(clean, team, loss=0.2, delay_s=0.1, seed=args.seed)
    wall3 = time.perf_counter() - t
    print(f"  fault-free run, 20 % loss, 100 ms delay: alarm onsets "
          f"{sum(len(o) for o in ff.onsets)}, wall {wall3:.2f} s")

    print("cost per call (us), all agents, no loss run:")
    total_calls, total_s = 0, 0.0
    for name, (n, s) in res.timing.items():
        total_calls += n if name != "step" else 0
        total_s += s
        print(f"  {name:13s} {n:8d} calls  {1e6 * s / max(n, 1):8.1f} us/call")
    n_msg = _messages(log)
    R = len(res.robots)
    print(f"  agents: {1e6 * total_s / n_msg:.1f} us per log message (all calls incl. step / "
          f"messages); centralized fuse + diagnose_log {1e6 * central_s / n_msg:.1f} us per "
          f"message; ratio {total_s / central_s:.2f}")
    print(f"  one agent's CPU share at real time: {100 * total_s / R / duration:.2f} % of a "
          f"core ({R} agents, {duration:g} s log)")


if __name__ == "__main__":
    main()
