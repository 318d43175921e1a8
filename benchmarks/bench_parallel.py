"""Benchmark: the engine on one core and on all cores, against a measured machine limit.

Run: ``.venv/bin/python benchmarks/bench_parallel.py`` (``--quick``: 200 robots x 5 s).

Measured in this process, one after the other, for ``team_scenario(R)`` (default 1000
robots, 100 s at dt = 0.01 s, 10 Hz ranging, stored every 10 steps):

1. **machine limit**: a compiled loop of the same arithmetic per robot-step as the kernel
   (the kernel's own compiled pieces: scheduled matrices, observer outputs, computed
   torque, four plant and four observer RK4 stages, the updates) on each robot's data
   held in small work arrays, without reading inputs or writing series — one core
   (``range``) and all cores (``prange``);
2. **kernel**: ``run_steps`` / ``run_steps_parallel`` in one call (inputs generated
   beforehand, no localization: the per-robot work of a step); 1 and 2 over the first
   2 s of the run (their inputs are one block in memory), the fastest of 3 each;
3. **simulate**: the whole run, ``EngineOptions(parallel=False)`` and ``parallel=True``
   (localization, inputs, storage and result assembly included; the one-time observer
   design and kernel load excluded, as in ``SimulationResult.wall_time_s``).

Printed: wall seconds and µs per robot-step of each, and the ratios kernel / machine limit
(target within 3x) and serial / parallel. The machine is shared: compare the ratios of
one run, not absolute figures across runs.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np
from numba import njit, prange

from coopdiag import EngineOptions, simulate, team_scenario
from coopdiag.simulation import _inputs
from coopdiag.simulation._kernels import (
    _control,
    _observer_out,
    _observer_stages,
    _plant_rhs,
    _schedule,
    run_steps,
    run_steps_parallel,
)
from coopdiag.simulation._numpy_path import initialize
from coopdiag.simulation._setup import prepare
from coopdiag.simulation._state import Block, Series, TeamState


@njit(cache=True)
def _limit_robot(i, steps, dt, pl, ob, cp, x, z, xi, y, integ, ref_x, ref_a):  # pragma: no cover
    """The kernel's arithmetic per step for robot ``i``: its state, its reference, no I/O."""
    n = x.shape[0]
    p = y.shape[0]
    r = xi.shape[0]
    half = 0.5 * dt
    A0, A1, B0, Bc, Bs, Dx = pl.A0[0], pl.A1[0], pl.B0[0], pl.Bc[0], pl.Bs[0], pl.Dx[0]
    xh = np.empty(n)
    ey = np.empty(p)
    fh = np.empty(r)
    gw = np.empty(r)
    u = np.zeros(r)
    f = np.zeros(r)
    d = np.zeros(Dx.shape[1])
    kx = np.empty((4, n))
    xs = np.empty(n)
    dz = np.empty((4, n))
    dx = np.empty((4, r))
    zs = np.empty(n)
    xis = np.empty(r)
    xh_s = np.empty(n)
    ey_s = np.empty(p)
    fh_s = np.empty(r)
    Pym = np.empty((n, p))
    EBm = np.empty((n, r))
    Fm = np.empty((r, p))
    Fdm = np.empty((r, p))
    acmd = np.empty(3)
    rhs = np.empty(3)
    Bv = np.empty((3, r))
    BtB = np.empty((r, r))
    Btr = np.empty(r)
    resid = 0.0
    for k in range(steps):
        xr = ref_x[k, i]
        ar = ref_a[k, i]
        for j in range(p):
            y[j] = x[j]
        _schedule(y[ob.phi_out], y[ob.phidot_out] if ob.phidot_out >= 0 else 0.0,
                  ob.Py0[0], ob.Py1[0], ob.EB0[0], ob.EBc[0], ob.EBs[0], ob.F0[0], ob.F1[0],
                  ob.F2[0], Pym, EBm, Fm, Fdm)
        _observer_out(z, xi, y, ob.Ly[0], ob.C, Fm, ob.Psi[0], xh, ey, fh, gw)
        nrm = 0.0
        for j in range(p):
            nrm += ey[j] * ey[j]
        resid += 0.1 * (math.sqrt(nrm) - resid)
        _control(xh, xr, ar, integ, cp.kp, cp.ki, cp.kd, A0, A1, B0, Bc, Bs, pl.phi_i,
                 pl.phidot_i, half, cp.wrap_heading, cp.lookahead, u, acmd, rhs, Bv, BtB, Btr)
        _plant_rhs(x, u, f, d, A0, A1, B0, Bc, Bs, Dx, pl.phi_i, pl.phidot_i, kx[0])
        for s in range(1, 4):
            h = dt if s == 3 else half
            for j in range(n):
                xs[j] = x[j] + h * kx[s - 1, j]
            _plant_rhs(xs, u, f, d, A0, A1, B0, Bc, Bs, Dx, pl.phi_i, pl.phidot_i, kx[s])
        _observer_stages(z, xi, y, u, ob.M[0], ob.Ly[0], ob.C, Pym, EBm, Fm, Fdm, ob.Psi[0],
                         ob.sigma[0], dt, zs, xis, dz[0], dx[0], dz[1], dx[1], dz[2], dx[2],
                         dz[3], dx[3], xh_s, ey_s, fh_s, gw)
        for j in range(n):
            x[j] += dt / 6.0 * (kx[0, j] + 2.0 * kx[1, j] + 2.0 * kx[2, j] + kx[3, j])
            z[j] += dt / 6.0 * (dz[0, j] + 2.0 * dz[1, j] + 2.0 * dz[2, j] + dz[3, j])
        for j in range(r):
            xi[j] += dt / 6.0 * (dx[0, j] + 2.0 * dx[1, j] + 2.0 * dx[2, j] + dx[3, j])
    return resid


@njit(cache=True)
def limit_serial(steps, dt, pl, ob, cp, X, Z, XI, Y, INTEG, XR, AR):  # pragma: no cover
    """The machine limit on one core."""
    acc = 0.0
    for i in range(X.shape[0]):
        acc += _limit_robot(i, steps, dt, pl, ob, cp, X[i], Z[i], XI[i], Y[i], INTEG[i], XR,
                            AR)
    return acc


@njit(cache=True, parallel=True)
def limit_parallel(steps, dt, pl, ob, cp, X, Z, XI, Y, INTEG, XR, AR):  # pragma: no cover
    """The machine limit on all cores."""
    out = np.empty(X.shape[0])
    for i in prange(X.shape[0]):
        out[i] = _limit_robot(i, steps, dt, pl, ob, cp, X[i], Z[i], XI[i], Y[i], INTEG[i],
                              XR, AR)
    return out.sum()


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its table; return 0."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="200 robots x 5 s (smoke run)")
    ap.add_argument("--robots", type=int, default=None)
    ap.add_argument("--duration", type=float, default=None)
    args = ap.parse_args(argv)
    R = args.robots or (200 if args.quick else 1000)
    duration = args.duration or (5.0 if args.quick else 100.0)
    scn = team_scenario(R, duration=duration)
    N = scn.n_steps
    steps = R * N
    # one-time: designs, compiled code, first solve
    for par in (False, True):
        simulate(team_scenario(R, duration=0.2), options=EngineOptions(parallel=par))
    # the machine limit and the kernel alone: over at most 2 s of the run (their inputs
    # are generated in one block; per robot-step costs do not depend on the length),
    # the fastest of 3 (the least disturbed by other work on the shared machine)
    short = team_scenario(R, duration=min(duration, 2.0))
    S = prepare(short)
    Nk = short.n_steps
    k_steps = R * Nk
    rng = np.random.default_rng(0)
    blk = _inputs.make_block(short, S, 0, Nk + 1, rng, {})
    x0 = np.ascontiguousarray(blk.ref_x[0])
    rows: dict[str, tuple[float, int]] = {}

    # 1. machine limit
    def limit_inputs(b: Block) -> tuple[np.ndarray, ...]:
        st = TeamState.initial(x0.copy(), S.p, S.r)
        initialize(S, st, b.noise)
        return st.x, st.z, st.xi, st.y, st.integ, b.ref_x, b.ref_a

    for name, fn in (("machine limit, 1 core", limit_serial),
                     ("machine limit, all cores", limit_parallel)):
        fn(2, S.dt, S.plant, S.observer, S.control, *limit_inputs(blk))  # compile / load
        best = math.inf
        for _ in range(3):
            inputs = limit_inputs(blk)
            t0 = time.perf_counter()
            check = fn(Nk, S.dt, S.plant, S.observer, S.control, *inputs)
            best = min(best, time.perf_counter() - t0)
            if not np.isfinite(check):
                raise SystemExit(f"{name}: the loop diverged (not a meaningful limit)")
        rows[name] = (best, k_steps)

    # 2. the kernel over the whole run (no localization)
    for name, kern in (("kernel run_steps, 1 core", run_steps),
                       ("kernel run_steps_parallel", run_steps_parallel)):
        best = math.inf
        for _ in range(3):
            st = TeamState.initial(x0.copy(), S.p, S.r)
            initialize(S, st, blk.noise)
            out = Series.empty(Nk // S.store_every + 1, R, S.n, S.p, S.r)
            args_k = (S.timing, S.plant, S.observer, S.outputs, S.control, S.gid, blk, st,
                      out)
            kern(0, 0, *args_k)
            t0 = time.perf_counter()
            kern(0, Nk + 1, *args_k)
            best = min(best, time.perf_counter() - t0)
        rows[name] = (best, k_steps)

    # 3. the whole run
    results = {}
    cpu: dict[str, float] = {}
    for name, par in (("simulate, parallel=False", False), ("simulate, parallel=True", True)):
        c0 = time.process_time()
        res = simulate(scn, options=EngineOptions(parallel=par))
        cpu[name] = time.process_time() - c0
        rows[name] = (res.wall_time_s, steps)
        results[par] = res
    same = all(np.array_equal(getattr(results[False], a), getattr(results[True], a),
                              equal_nan=True) for a in ("state", "estimate", "residual"))

    del blk
    print(f"team_scenario({R}), {duration:g} s at dt = {S.dt} s ({N} steps; machine limit "
          f"and kernel alone: the first {Nk} steps), "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the end")
    print(f"{'path':<30}{'wall s':>9}{'us/robot-step':>15}")
    for name, (wall, n_steps) in rows.items():
        print(f"{name:<30}{wall:>9.2f}{1e6 * wall / n_steps:>15.3f}")
    w = {k: v[0] for k, v in rows.items()}
    k1 = w["kernel run_steps, 1 core"] / w["machine limit, 1 core"]
    kp = w["kernel run_steps_parallel"] / w["machine limit, all cores"]
    print(f"kernel / machine limit: 1 core {k1:.2f}x, all cores {kp:.2f}x (target <= 3x)")
    print(f"serial / parallel: machine limit "
          f"{w['machine limit, 1 core'] / w['machine limit, all cores']:.2f}x, kernel "
          f"{w['kernel run_steps, 1 core'] / w['kernel run_steps_parallel']:.2f}x, simulate "
          f"{w['simulate, parallel=False'] / w['simulate, parallel=True']:.2f}x")
    print("CPU s of the process (all threads, design and kernel load included): "
          + ", ".join(f"{k} {v:.1f}" for k, v in cpu.items()))
    print(f"parallel run == serial run (state, estimate, residual, bit for bit): {same}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
