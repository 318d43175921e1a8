"""Synthesize the sensor streams a real team would have logged, from a simulation run.

:func:`record` turns a :class:`~coopdiag.simulation.result.SimulationResult` into a
:class:`~coopdiag.fusion.TeamLog` (what ``coopdiag run --record`` writes as a ROS bag):

* **odometry** at ``[sensors] rate``: body twist ``R(phi)^T [xQ', yQ']`` and ``phi'``, the
  rates of the true pose (not the velocity states, which differ from them when the
  disturbance drives the kinematic rows, as the paper's Dx does), with the scenario's
  noises (``velocity_std``, ``phidot_std``), heading ``phi + N(0, phi_std)``, position
  dead-reckoned from the noisy twist (trapezoidal rule) from the true initial pose, so it
  drifts like wheel odometry;
* **commands**: the torques applied to the plant (the fault excluded), zero-order hold at
  ``[control] rate`` (kind ``"effort"``);
* **IMU** at ``[sensors] rate``: gyro ``phi' + N(0, phidot_std)``, body acceleration
  ``R(phi)^T d/dt [xQ_dot, yQ_dot]`` (noise-free: the scenario has no accelerometer noise);
* **ranges**, one-way, measured by a robot to a beacon or another robot (both directions
  for robot pairs when ``two_way``), ``scale d + bias + sigma n`` (+ NLOS excess, dropout
  and ``[communication] loss`` drop the measurement), pairs beyond the communication range
  not measured (obstacles are not checked); ``[ranging] schedule = "snapshot"``: every pair
  at ``rate``; ``"tdma"``: one pair per ``slot``, the pairs in turn;
* **truth**: the true pose at ``[sensors] rate``.

States between stored samples are interpolated linearly. Every draw comes from
``numpy.random.default_rng([seed, 0x10C])``: the same run and seed give the same log.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from coopdiag.cooperation.ranging import measure_ranges
from coopdiag.fusion.records import (
    CommandRecords,
    ImuRecords,
    OdometryRecords,
    RangeRecords,
    RobotStreams,
    TeamLog,
    TruthRecords,
)
from coopdiag.simulation.result import SimulationResult

__all__ = ["record", "robot_names"]

FloatArray = NDArray[np.float64]
_STREAM_TAG = 0x10C


def robot_names(n: int) -> tuple[str, ...]:
    """The names recorded robots get: ``r0, r1, ...``."""
    return tuple(f"r{k}" for k in range(n))


def _grid(t_end: float, rate: float) -> FloatArray:
    period = 1.0 / rate
    return np.arange(int(np.floor(t_end / period + 1e-9)) + 1, dtype=np.float64) * period


def _interp(time: FloatArray, values: FloatArray, t: FloatArray) -> FloatArray:
    """Linear interpolation of ``values`` (T, ...) at ``t``, along axis 0."""
    k = np.clip(np.searchsorted(time, t, side="right") - 1, 0, max(time.size - 2, 0))
    if time.size < 2:
        return np.repeat(values[:1], t.size, axis=0)
    w = ((t - time[k]) / (time[k + 1] - time[k])).reshape(-1, *([1] * (values.ndim - 1)))
    out: FloatArray = values[k] * (1.0 - w) + values[k + 1] * w
    return out


def _body(phi: FloatArray, vx: FloatArray, vy: FloatArray) -> tuple[FloatArray, FloatArray]:
    c, s = np.cos(phi), np.sin(phi)
    return c * vx + s * vy, -s * vx + c * vy


def _pose_rates(time: FloatArray, state: FloatArray) -> FloatArray:
    """Time derivative of the true pose ``[xQ, yQ, phi]`` (T, R, 3), heading unwrapped.

    Second-order central differences on the stored samples (one-sided at the ends); a
    single sample gives the velocity states.
    """
    if time.size < 2:
        out0: FloatArray = state[:, :, 3:6].copy()
        return out0
    pose = state[:, :, :3].copy()
    pose[:, :, 2] = np.unwrap(pose[:, :, 2], axis=0)
    out: FloatArray = np.gradient(pose, time, axis=0, edge_order=2 if time.size > 2 else 1)
    return out


def _ranges(result: SimulationResult, rng: np.random.Generator) -> RangeRecords:
    sc = result.scenario
    rc = sc.ranging
    a, R = result.beacons.shape[0], result.n_robots
    pairs = [(a + r, b) for r in range(R) for b in range(a)]
    for i in range(R):
        for j in range(i + 1, R):
            pairs.append((a + i, a + j))
            if rc.two_way:
                pairs.append((a + j, a + i))
    P = np.asarray(pairs, dtype=np.intp).reshape(-1, 2)
    t_end = float(result.time[-1])
    # one-way ranges (a log stores each direction); two_way_anchors is moot without two_way
    cfg = rc.measurement_model(sc.communication.loss, two_way=False)
    if rc.schedule == "tdma":
        times = _grid(t_end, 1.0 / rc.slot)
        which = np.arange(times.size) % max(P.shape[0], 1)
    else:
        instants = _grid(t_end, rc.rate)
        times = np.repeat(instants, P.shape[0])
        which = np.tile(np.arange(P.shape[0]), instants.size)
    if P.shape[0] == 0 or times.size == 0:
        e = np.zeros(0)
        return RangeRecords(e, e.astype(np.int64), e.astype(np.int64), e, e)
    robots = _interp(result.time, result.state[:, :, :2], times)  # (K, R, 2)
    nodes = np.concatenate([np.broadcast_to(result.beacons, (times.size, a, 2)), robots], 1)
    ends = nodes[np.arange(times.size)[:, None], P[which]]  # (K, 2, 2)
    linked = np.hypot(*(ends[:, 0] - ends[:, 1]).T) <= sc.communication.range
    d = np.full(times.size, np.nan)
    for p in np.unique(which[linked]):  # one draw per pair, over all its instants
        m = linked & (which == p)
        d[m] = measure_ranges(ends[m], np.array([[0, 1]]), cfg, rng)[:, 0]
    ok = np.isfinite(d)
    src, dst = P[which[ok], 0].astype(np.int64), P[which[ok], 1].astype(np.int64)
    return RangeRecords(times[ok], src, dst, d[ok], np.full(int(ok.sum()), rc.sigma**2))


def record(result: SimulationResult, seed: int | None = None) -> TeamLog:
    """The streams a real team would have logged during ``result``.

    Parameters
    ----------
    result : SimulationResult
        A run (its scenario gives rates and noises).
    seed : int, optional
        Seed of the sensor noise; default the run's seed.

    Returns
    -------
    TeamLog
        Robots ``r0, r1, ...``; every robot has odometry, commands (``"effort"``), IMU
        and truth; times start at 0 (the simulation clock).
    """
    sc = result.scenario
    rng = np.random.default_rng([int(result.seed if seed is None else seed), _STREAM_TAG])
    time, state = result.time, result.state
    t_end = float(time[-1])
    R = result.n_robots
    s = sc.sensors
    ts = _grid(t_end, s.rate)
    X = _interp(time, state, ts)  # (K, R, 6)
    acc_world = np.gradient(state[:, :, 3:5], time, axis=0) if time.size > 1 else \
        np.zeros_like(state[:, :, 3:5])
    A = _interp(time, acc_world, ts)
    # The pose's own rates (the motion odometry and a gyro measure). They differ from the
    # velocity states when the disturbance drives the kinematic rows (the paper's Dx has
    # non-zero x, y, phi rows): recording the states would give streams that do not
    # integrate to the truth (docs/paper-notes.md, "Recording: sensor streams of the motion").
    rates = _pose_rates(time, state)
    V = _interp(time, rates, ts)  # (K, R, 3): xQ', yQ', phi'
    tc = _grid(t_end, sc.control.rate)
    kc = np.clip(np.searchsorted(time, tc + 1e-12, side="right") - 1, 0, time.size - 1)
    streams = []
    for r in range(R):  # once per robot at set-up, vectorized over time
        x, y, phi = (X[:, r, i] for i in range(3))
        vx, vy, w = (V[:, r, i] for i in range(3))
        bvx, bvy = _body(phi, vx, vy)
        n = ts.size
        twist = np.column_stack([bvx + s.velocity_std * rng.standard_normal(n),
                                 bvy + s.velocity_std * rng.standard_normal(n),
                                 w + s.phidot_std * rng.standard_normal(n)])
        yaw = phi + s.phi_std * rng.standard_normal(n)
        # dead reckoning: trapezoidal rule on the world-frame velocity of the noisy twist
        c, sn = np.cos(yaw), np.sin(yaw)
        wx, wy = c * twist[:, 0] - sn * twist[:, 1], sn * twist[:, 0] + c * twist[:, 1]
        dt = np.diff(ts)
        px = x[0] + np.concatenate([[0.0], np.cumsum(0.5 * dt * (wx[1:] + wx[:-1]))])
        py = y[0] + np.concatenate([[0.0], np.cumsum(0.5 * dt * (wy[1:] + wy[:-1]))])
        ax, ay = _body(phi, A[:, r, 0], A[:, r, 1])
        streams.append(RobotStreams(
            odometry=OdometryRecords(ts, np.column_stack([px, py, yaw]), twist),
            commands=CommandRecords(tc, result.input[kc, r, :].astype(np.float64), "effort"),
            imu=ImuRecords(ts, w + s.phidot_std * rng.standard_normal(n),
                           np.column_stack([ax, ay])),
            truth=TruthRecords(ts, np.column_stack([x, y, phi])),
        ))
    return TeamLog(
        robots=robot_names(R),
        beacons=np.asarray(result.beacons, dtype=np.float64).reshape(-1, 2),
        ranges=_ranges(result, rng),
        streams=tuple(streams),
        source=f"simulation (seed {result.seed}, noise seed "
               f"{result.seed if seed is None else seed})",
    )
