"""From a TeamLog to the flat, time-sorted event arrays the compiled loops consume.

Shared by the filter (``estimator.py``) and the CRLB (``crlb.py``), so both see exactly the
same events. Vectorized numpy; no Python work per message.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from coopdiag.errors import DimensionError, MissingMeasurementError
from coopdiag.fusion import _kernel as kern
from coopdiag.fusion.init import MotionInput
from coopdiag.fusion.options import FusionOptions
from coopdiag.fusion.records import TeamLog

__all__ = ["EventStream", "build_events", "calibration_devices", "output_grid", "with_inits"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class EventStream:
    """Sorted events plus the per-robot model facts (see ``_kernel.py``)."""

    t: FloatArray
    kind: IntArray
    a: IntArray
    b: IntArray
    inp: FloatArray
    has_gyro: NDArray[np.bool_]
    source: tuple[str, ...]  # per robot: "odometry", "commands" or "none"
    motion: tuple[MotionInput | None, ...]
    qv: FloatArray
    qw: FloatArray
    prm: FloatArray
    rg_cal: IntArray
    rg_var: FloatArray
    cal_names: tuple[str, ...]


def calibration_devices(log: TeamLog, mode: str) -> tuple[IntArray, tuple[str, ...]]:
    """Calibration device index of every range (-1: none) and the device names."""
    nb = log.n_beacons
    src, dst = log.ranges.src, log.ranges.dst
    if mode == "none":
        return np.full(src.shape, -1, dtype=np.int64), ()
    both = (src < nb) & (dst < nb)  # beacon-beacon ranges carry no robot state: not fused
    if mode == "per_device":
        dev = np.where(both, -1, np.where(src >= nb, src - nb, dst - nb))
        return dev.astype(np.int64), tuple(log.robots)
    dev = np.where(both, -1, np.where(src < nb, src, np.where(dst < nb, dst, nb)))
    names = (*(f"beacon{b}" for b in range(nb)), "robot-robot")
    return dev.astype(np.int64), names


def output_grid(log: TeamLog, dt_out: float) -> FloatArray:
    """Uniform output times on the log's clock: ``t_first + k dt_out`` up to the last stamp."""
    ts = [log.ranges.t]
    for s in log.streams:
        for rec in (s.odometry, s.commands, s.imu):
            if rec is not None:
                ts.append(rec.t)
    allt = np.concatenate(ts)
    if allt.size == 0:
        raise MissingMeasurementError("log: no messages at all; record ranges and odometry")
    t0, t1 = float(allt.min()), float(allt.max())
    n = int(np.floor((t1 - t0) / dt_out + 1e-9)) + 1
    out: FloatArray = t0 + dt_out * np.arange(n, dtype=np.float64)
    return out


def build_events(
    log: TeamLog, opt: FusionOptions, grid: FloatArray
) -> tuple[EventStream, list[str]]:
    """Events of every motion input, range and output time; init events come later."""
    R = log.n_robots
    warnings: list[str] = []
    ts: list[FloatArray] = []
    kinds: list[IntArray] = []
    aa: list[IntArray] = []
    bb: list[IntArray] = []
    inps: list[FloatArray] = []
    n_inp = 0
    has_gyro = np.zeros(R, dtype=bool)
    source: list[str] = []
    motion: list[MotionInput | None] = []
    qv = np.zeros(R)
    qw = np.zeros(R)
    for r, s in enumerate(log.streams):
        tv: FloatArray | None = None
        vel: FloatArray | None = None
        if s.odometry is not None and s.odometry.t.size:
            tv, vel = s.odometry.t, s.odometry.twist
            source.append("odometry")
            qv[r], qw[r] = opt.odom_velocity_noise, opt.odom_yaw_rate_noise
        elif s.commands is not None and s.commands.t.size and s.commands.kind == "twist":
            if s.commands.values.shape[1] != 3:
                raise DimensionError(
                    f"robot {log.robots[r]}: twist commands need 3 columns (vx, vy, wz), "
                    f"received {s.commands.values.shape[1]}"
                )
            tv, vel = s.commands.t, s.commands.values
            source.append("commands")
            qv[r], qw[r] = opt.command_velocity_noise, opt.command_yaw_rate_noise
        else:
            source.append("none")
            qv[r], qw[r] = opt.no_input_velocity_noise, opt.no_input_velocity_noise
            why = (
                "effort commands need a dynamic model (not fused)"
                if s.commands is not None and s.commands.kind == "effort"
                else "no odometry or twist commands"
            )
            warnings.append(
                f"robot {log.robots[r]}: {why}; propagated as a random walk "
                f"({opt.no_input_velocity_noise} m/√s), heading not observable"
            )
        if tv is not None and vel is not None:
            if not np.all(np.isfinite(vel)):
                raise DimensionError(f"robot {log.robots[r]}: non-finite twist values")
            ts.append(tv)
            kinds.append(np.full(tv.size, kern.K_VEL, dtype=np.int64))
            aa.append(np.full(tv.size, r, dtype=np.int64))
            bb.append(n_inp + np.arange(tv.size, dtype=np.int64))
            inps.append(np.asarray(vel, dtype=np.float64))
            n_inp += tv.size
        tg = gz = None
        if s.imu is not None and s.imu.t.size and tv is not None:
            has_gyro[r] = True
            tg, gz = s.imu.t, s.imu.gyro_z
            if not np.all(np.isfinite(gz)):
                raise DimensionError(f"robot {log.robots[r]}: non-finite gyro values")
            ts.append(tg)
            kinds.append(np.full(tg.size, kern.K_GYRO, dtype=np.int64))
            aa.append(np.full(tg.size, r, dtype=np.int64))
            bb.append(n_inp + np.arange(tg.size, dtype=np.int64))
            g3 = np.zeros((tg.size, 3))
            g3[:, 2] = gz
            inps.append(g3)
            n_inp += tg.size
        motion.append(None if tv is None or vel is None else MotionInput(tv, vel, tg, gz))
    m = len(log.ranges)
    ts.append(log.ranges.t)
    kinds.append(np.full(m, kern.K_RANGE, dtype=np.int64))
    aa.append(np.arange(m, dtype=np.int64))
    bb.append(np.zeros(m, dtype=np.int64))
    ts.append(grid)
    kinds.append(np.full(grid.size, kern.K_OUT, dtype=np.int64))
    aa.append(np.arange(grid.size, dtype=np.int64))
    bb.append(np.zeros(grid.size, dtype=np.int64))
    t = np.concatenate(ts)
    kind = np.concatenate(kinds)
    order = np.lexsort((kind, t))
    rg_cal, cal_names = calibration_devices(log, opt.calibration)
    var = np.where(np.isfinite(log.ranges.variance), log.ranges.variance, opt.sigma**2)
    if np.any(var <= 0):
        raise DimensionError("ranges.variance: expected positive variances or NaN")
    prm = np.array(
        [
            opt.no_input_velocity_noise,
            opt.yaw_rate_bias_walk,
            opt.velocity_scale_walk,
            opt.input_timeout,
            opt.max_step,
        ]
    )
    ev = EventStream(
        t=t[order],
        kind=kind[order],
        a=np.concatenate(aa)[order],
        b=np.concatenate(bb)[order],
        inp=np.concatenate(inps) if inps else np.zeros((0, 3)),
        has_gyro=has_gyro,
        source=tuple(source),
        motion=tuple(motion),
        qv=qv,
        qw=qw,
        prm=prm,
        rg_cal=rg_cal,
        rg_var=var.astype(np.float64),
        cal_names=cal_names,
    )
    return ev, warnings


def with_inits(ev: EventStream, t_init: FloatArray, robots: IntArray) -> EventStream:
    """Insert INIT events (just after ``t_init``, so the ranges used to initialize are not
    fused twice)."""
    t = np.concatenate([ev.t, t_init + 1e-9])
    kind = np.concatenate([ev.kind, np.full(t_init.size, kern.K_INIT, dtype=np.int64)])
    a = np.concatenate([ev.a, robots.astype(np.int64)])
    b = np.concatenate([ev.b, np.zeros(t_init.size, dtype=np.int64)])
    order = np.lexsort((kind, t))
    return replace(ev, t=t[order], kind=kind[order], a=a[order], b=b[order])
