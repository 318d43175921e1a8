"""An in-process, deterministic team of agents over a recorded log, with a simulated network.

:func:`run_agents` gives each robot of a :class:`~coopdiag.fusion.TeamLog` its own
:class:`~coopdiag.agents.RobotAgent`, feeds every agent only its own robot's records (the
ranges its robot measured) in time order, and carries the agents' shared estimates to their
neighbours through a seeded lossy, delayed channel. It is how the live path is measured
offline (``tests/agents``, ``benchmarks/bench_agents.py``); the live transport
(``coopdiag.live``) runs the same agents over Zenoh.

The loop is one agent call per message and per grid tick: the agents are independent
objects, as they are independent processes live (no vectorization over robots is possible
without merging them).
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from coopdiag.agents.agent import RobotAgent
from coopdiag.agents.types import AgentOptions, AgentStatus, SharedEstimate
from coopdiag.errors import ArgumentError, DimensionError
from coopdiag.fusion.records import TeamLog
from coopdiag.logs.team import TeamConfig

__all__ = ["AgentRunResult", "run_agents"]

FloatArray = NDArray[np.float64]
_CMD, _IMU, _ODOM, _RANGE = 0, 1, 2, 3


@dataclass(frozen=True)
class AgentRunResult:
    """Per-robot time series of a :func:`run_agents` run.

    Attributes
    ----------
    robots : tuple of str
    time : (T,) float
        The grid ticks (``t_first + k [fusion] dt_out``).
    pose : (T, R, 3) float
        Each agent's filter estimate at the ticks (NaN before it is initialized).
    position_sigma : (T, R) float
    trusted : (T, R) bool
    fault_estimate : (T, R, F) float
        ``f_hat`` (NaN where not diagnosed; F the largest number of actuators).
    fault_alarm : (T, R, F) bool
    alarm : (T, R) bool
        The residual alarm.
    status : tuple of tuple of AgentStatus
        Per robot, the published statuses.
    onsets : tuple of tuple of (float, int)
        Per robot, every alarm onset ``(t, actuator)`` (actuator -1: the residual).
    counts : tuple of dict
        Per robot, the agent's message counters.
    network : dict of str to int
        Shared estimates ``sent``, ``lost``, ``silenced``, ``delivered``.
    truth : (T, R, 3) float or None
        The log's ground truth at the ticks.
    timing : dict of str to (int, float)
        With ``run_agents(timing=True)``: per call (``on_odometry``, ``on_command``,
        ``on_imu``, ``on_range``, ``on_neighbour``, ``step``) the number of calls and their
        total time (s), over all agents.
    """

    robots: tuple[str, ...]
    time: FloatArray
    pose: FloatArray
    position_sigma: FloatArray
    trusted: NDArray[np.bool_]
    fault_estimate: FloatArray
    fault_alarm: NDArray[np.bool_]
    alarm: NDArray[np.bool_]
    status: tuple[tuple[AgentStatus, ...], ...]
    onsets: tuple[tuple[tuple[float, int], ...], ...]
    counts: tuple[dict[str, int], ...]
    network: dict[str, int] = field(default_factory=dict)
    truth: FloatArray | None = None
    timing: dict[str, tuple[int, float]] = field(default_factory=dict)

    def first_alarm(self, i: int) -> float | None:
        """Time of robot ``i``'s first alarm (residual or actuator), None if none."""
        return min((t for t, _ in self.onsets[i]), default=None)

    def isolated(self, i: int) -> tuple[int, ...]:
        """Robot ``i``'s actuators that alarmed, in order of their first onset."""
        out: list[int] = []
        for _, j in self.onsets[i]:
            if j >= 0 and j not in out:
                out.append(j)
        return tuple(out)


def _robot_events(log: TeamLog, i: int, names: list[str]) -> tuple[FloatArray, NDArray[np.int64],
                                                                  NDArray[np.int64]]:
    """Sorted ``(t, kind, row)`` of robot ``i``'s records (stable: commands, IMU, odometry,
    ranges at equal times)."""
    s = log.streams[i]
    parts = []
    for kind, rec in ((_CMD, s.commands), (_IMU, s.imu), (_ODOM, s.odometry)):
        if rec is not None and rec.t.size:
            parts.append((rec.t, np.full(rec.t.size, kind), np.arange(rec.t.size)))
    nb = log.n_beacons
    r = log.ranges
    mine = np.flatnonzero(np.where(r.src >= nb, r.src, r.dst) == nb + i)
    parts.append((r.t[mine], np.full(mine.size, _RANGE), mine))
    t = np.concatenate([p[0] for p in parts])
    k = np.concatenate([p[1] for p in parts]).astype(np.int64)
    row = np.concatenate([p[2] for p in parts]).astype(np.int64)
    order = np.lexsort((k, t))
    return t[order], k[order], row[order]


def run_agents(
    log: TeamLog,
    team: TeamConfig,
    options: AgentOptions | None = None,
    *,
    loss: float = 0.0,
    delay_s: float = 0.0,
    seed: int = 0,
    silent: Mapping[str, tuple[float, float]] | None = None,
    restart: Mapping[str, float | tuple[float, float]] | None = None,
    timing: bool = False,
) -> AgentRunResult:
    """Run one agent per robot over ``log`` with a simulated network (module docstring).

    Parameters
    ----------
    log : TeamLog
    team : TeamConfig
        Robot names in the log's order.
    options : AgentOptions, optional
    loss : float
        Probability in [0, 1) that a shared estimate is lost on its way to one neighbour
        (each neighbour drawn independently).
    delay_s : float
        Transport delay (s) of every shared estimate, >= 0.
    seed : int
        Seed of the losses.
    silent : mapping of str to (float, float), optional
        Robots that share nothing between ``t_from`` and ``t_to`` (a robot that stops
        publishing); their agents still run.
    restart : mapping of str to float or (float, float), optional
        Robots whose agent process is killed and restarted: ``t`` restarts it at once,
        ``(t_down, t_up)`` kills it at the first tick at or after ``t_down`` (its
        ``snapshot`` is saved, through ``json``) and restores it with
        ``RobotAgent.restore`` at ``t_up``; in between it receives and publishes nothing
        (its robot's messages of that time are lost). An instant restart does not change
        the run (tested).
    timing : bool
        Time every agent call (``time.perf_counter_ns``) into ``AgentRunResult.timing``.

    Returns
    -------
    AgentRunResult

    Raises
    ------
    DimensionError
        Robot names of log and team differ.
    ArgumentError
        A bad loss, delay, silent or restart entry.
    """
    names = [r.name for r in team.robots]
    if list(log.robots) != names:
        raise DimensionError(f"robots: the team file lists {names}, the log has "
                             f"{list(log.robots)}; read the log with the same team file")
    if not 0.0 <= float(loss) < 1.0:
        raise ArgumentError(f"loss: expected a probability in [0, 1), received {loss!r}")
    if not (np.isfinite(delay_s) and delay_s >= 0.0):
        raise ArgumentError(f"delay_s: expected a finite delay >= 0, received {delay_s!r}")
    silent = dict(silent or {})
    for who, v in silent.items():
        if who not in names or len(v) != 2 or not v[0] <= v[1]:
            raise ArgumentError(f"silent: {who!r}: expected a robot of the team and "
                                f"(t_from, t_to) with t_from <= t_to, received {v!r}")
    downtime: dict[str, tuple[float, float]] = {}
    for who, when in dict(restart or {}).items():
        w = (float(when), float(when)) if isinstance(when, (int, float)) else (
            float(when[0]), float(when[1]))
        if who not in names or not w[0] <= w[1]:
            raise ArgumentError(f"restart: {who!r}: expected a robot of the team ({names}) "
                                f"and t or (t_down, t_up) with t_down <= t_up, received "
                                f"{when!r}")
        downtime[who] = w
    saved: dict[str, dict[str, object]] = {}
    rng = np.random.default_rng([int(seed), 0xA6E])
    agents = [RobotAgent(team, n, options) for n in names]
    R = len(names)
    events = [_robot_events(log, i, names) for i in range(R)]
    all_t = np.concatenate([e[0] for e in events])
    if all_t.size == 0:
        raise DimensionError("log: no record of any robot; nothing to run")
    dt = float(team.fusion.dt_out)
    t0, t1 = float(all_t.min()), float(all_t.max())
    ticks: FloatArray = t0 + dt * np.arange(int(np.floor((t1 - t0) / dt + 1e-9)) + 1,
                                             dtype=np.float64)
    T = ticks.size
    F = max(a.diagnoser.n_act for a in agents)
    pose = np.full((T, R, 3), np.nan)
    sig = np.full((T, R), np.nan)
    trusted = np.zeros((T, R), dtype=bool)
    fh = np.full((T, R, F), np.nan)
    fal = np.zeros((T, R, F), dtype=bool)
    al = np.zeros((T, R), dtype=bool)
    statuses: list[list[AgentStatus]] = [[] for _ in range(R)]
    ptr = [0] * R
    nb = log.n_beacons
    other_name = [str(b.id) for b in team.beacons] if team.beacons else \
        [f"beacon{k}" for k in range(nb)]
    if len(other_name) != nb:
        raise DimensionError(f"beacons: the team file lists {len(other_name)}, the log has "
                             f"{nb}; read the log with the same team file")
    other_name += names
    rr = log.ranges
    # in flight: (arrival, order, receiver, estimate)
    queue: list[tuple[float, int, int, SharedEstimate]] = []
    net = {"sent": 0, "lost": 0, "silenced": 0, "delivered": 0}
    order = 0
    clock = time.perf_counter_ns
    spent = {n: [0, 0] for n in ("on_odometry", "on_command", "on_imu", "on_range",
                                 "on_neighbour", "step")}
    _KIND = ("on_command", "on_imu", "on_odometry", "on_range")
    for k in range(T):
        tk = float(ticks[k])
        if queue:
            due = [q for q in queue if q[0] <= tk + 1e-12]
            if due:
                queue = [q for q in queue if q[0] > tk + 1e-12]
                for q in sorted(due, key=lambda q: (q[0], q[1])):
                    c0 = clock() if timing else 0
                    agents[q[2]].on_neighbour(q[3])
                    if timing:
                        spent["on_neighbour"][0] += 1
                        spent["on_neighbour"][1] += clock() - c0
                    net["delivered"] += 1
        for i in range(R):
            t_ev, kind, row = events[i]
            who = names[i]
            if who in downtime and who not in saved and tk >= downtime[who][0] - 1e-12:
                saved[who] = json.loads(json.dumps(agents[i].snapshot()))
            if who in saved:
                if tk < downtime[who][1] - 1e-12:  # down: its messages are lost
                    while ptr[i] < t_ev.size and t_ev[ptr[i]] <= tk + 1e-12:
                        ptr[i] += 1
                    continue
                agents[i] = RobotAgent.restore(team, who, saved.pop(who), options)
                del downtime[who]
            a = agents[i]
            s = log.streams[i]
            p = ptr[i]
            while p < t_ev.size and t_ev[p] <= tk + 1e-12:
                kd, j, te = int(kind[p]), int(row[p]), float(t_ev[p])
                c0 = clock() if timing else 0
                if kd == _CMD:
                    assert s.commands is not None
                    a.on_command(te, s.commands.values[j])
                elif kd == _IMU:
                    assert s.imu is not None
                    a.on_imu(te, float(s.imu.gyro_z[j]), float(s.imu.accel[j, 0]),
                             float(s.imu.accel[j, 1]))
                elif kd == _ODOM:
                    assert s.odometry is not None
                    a.on_odometry(te, s.odometry.pose[j], s.odometry.twist[j])
                else:
                    far = int(rr.dst[j]) if int(rr.src[j]) == nb + i else int(rr.src[j])
                    a.on_range(te, other_name[far], float(rr.range[j]), float(rr.variance[j]))
                if timing:
                    spent[_KIND[kd]][0] += 1
                    spent[_KIND[kd]][1] += clock() - c0
                p += 1
            ptr[i] = p
            c0 = clock() if timing else 0
            out = a.step(tk)
            if timing:
                spent["step"][0] += 1
                spent["step"][1] += clock() - c0
            if a.initialized:
                pose[k, i] = a.x
                sig[k, i] = a.position_sigma
            d = a.diagnoser
            fh[k, i, :d.n_act] = d.f_hat
            fal[k, i, :d.n_act] = d.fault_alarm
            al[k, i] = d.alarm
            if out is None:
                continue
            trusted[k, i] = out.estimate.trusted
            statuses[i].append(out.status)
            win = silent.get(names[i])
            for jn in range(R):
                if jn == i:
                    continue
                net["sent"] += 1
                if win is not None and win[0] <= tk <= win[1]:
                    net["silenced"] += 1
                    continue
                if loss > 0.0 and rng.random() < loss:
                    net["lost"] += 1
                    continue
                queue.append((tk + float(delay_s), order, jn, out.estimate))
                order += 1
    # trusted between publications: hold the last published value
    for i in range(R):
        pub = np.zeros(T, dtype=bool)
        idx = np.searchsorted(ticks, [st.t for st in statuses[i]])
        pub[idx] = True
        last = np.maximum.accumulate(np.where(pub, np.arange(T), 0))
        trusted[:, i] = trusted[last, i] & pub[last]
    truth = None
    if all(st.truth is not None for st in log.streams):
        from coopdiag.logs.signals import interpolate

        truth = np.full((T, R, 3), np.nan)
        for i, st in enumerate(log.streams):
            assert st.truth is not None
            tp = st.truth.pose.copy()
            tp[:, 2] = np.unwrap(tp[:, 2])
            truth[:, i] = interpolate(st.truth.t, tp, ticks)
    return AgentRunResult(
        tuple(names), ticks, pose, sig, trusted, fh, fal, al,
        tuple(tuple(s) for s in statuses), tuple(tuple(a.diagnoser.onsets) for a in agents),
        tuple(dict(a.counts) for a in agents), net, truth,
        {n: (c, ns * 1e-9) for n, (c, ns) in spent.items()} if timing else {})
