"""Benchmark: the engine on one core and on all cores, against a measured machine limit.

Run: ``.venv/bin/python benchmarks/bench_parallel.py`` (``--quick``: 200 robots x 5 s).

Measured in this process, one after the other, for ``team_scenario(R)`` (default 1000
robots, 100 s at dt = 0.01 s, 10 Hz ranging, stored every 10 steps):

1. **machine limit**: a compiled loop of the same arithmetic per robot-step as the kernel
   (the kernel's own compiled pieces on the same chunks of robots: scheduled matrices,
   observer outputs, computed torque, four plant and four observer RK4 stages with their
   finiteness marks, the updates) on each chunk's state held in structure-of-arrays work
   arrays, without reading inputs (measurement = state, no fault, no disturbance, held
   reference) or writing series — one core (``range``) and all cores (``prange``);
2. **kernel**: ``run_steps`` / ``run_steps_parallel`` in one call (inputs generated
   beforehand, no localization: the per-robot work of a step), and the same two of the
   kernel at ``--baseline`` (default: the last one-robot kernel, loaded with
   ``git show``) on the same inputs, their series and state compared bit for bit; 1 and
   2 over the first 2 s of the run (their inputs are one block in memory), the fastest
   of 3 each;
3. **simulate**: the whole run, ``EngineOptions(parallel=False)`` and ``parallel=True``
   (localization, inputs, storage and result assembly included; the one-time observer
   design and kernel load excluded, as in ``SimulationResult.wall_time_s``).

Printed: wall seconds and µs per robot-step of each (for 1 and 2 also the CPU µs of all
threads: on one core the cost with less of the other load's noise), and the ratios
kernel / machine limit (target within 3x), baseline / kernel and serial / parallel
(``--kernel-only``: 1 and 2 only). The machine is shared: compare the ratios of one run,
not absolute figures across runs.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType

import numpy as np
from numba import njit, prange

from coopdiag import EngineOptions, simulate, team_scenario
from coopdiag.simulation import _inputs, _soa, _soa_control
from coopdiag.simulation._kernels import (
    LANES,
    chunks,
    parallel_lanes,
    patterns,
    run_steps,
    run_steps_parallel,
)
from coopdiag.simulation._numpy_path import initialize
from coopdiag.simulation._setup import prepare
from coopdiag.simulation._state import Series, TeamState

BASELINE = "9f30284"  #: the last commit with the one-robot kernel (robots outside, steps inside)


@njit(cache=True)
def _limit_chunk(rob, steps, dt, pl, ob, cp, pat, g, x0, z0, xi0, ref_x, ref_a):  # pragma: no cover
    """The kernel's arithmetic per step for the chunk ``rob``: its state, no I/O.

    The same compiled pieces as ``_kernels._chunk_steps`` (scheduled matrices, observer
    outputs and residual, computed torque, four plant and four observer RK4 stages with
    their finiteness marks, the updates) on structure-of-arrays work arrays; the
    measurement is the state, fault and disturbance are zero, the reference is held
    (no inputs read, no series written).
    """
    pa, ca, pb, cb, pd, cd, pc, cc = pat
    L = rob.shape[0]
    n = x0.shape[1]
    r = ob.F0.shape[1]
    p = ob.F0.shape[2]
    q = pl.Dx.shape[2]
    half = 0.5 * dt
    X = np.empty((n, L))
    XR = np.empty((n, L))
    AR = np.empty((3, L))
    Z = np.empty((n, L))
    XI = np.empty((r, L))
    for b in range(L):
        for j in range(n):
            X[j, b] = x0[rob[b], j]
            Z[j, b] = z0[rob[b], j]
            XR[j, b] = ref_x[rob[b], j]
        for j in range(r):
            XI[j, b] = xi0[rob[b], j]
        for j in range(3):
            AR[j, b] = ref_a[rob[b], j]
    Y = np.empty((p, L))
    INTEG = np.zeros((3, L))
    RES = np.zeros(L)
    XH = np.empty((n, L))
    EY = np.empty((p, L))
    FH = np.empty((r, L))
    GW = np.empty((r, L))
    U = np.empty((r, L))
    UF = np.empty((r, L))
    DV = np.zeros((q, L))
    KX = np.empty((4, n, L))
    XS = np.empty((n, L))
    DZ = np.empty((4, n, L))
    DXI = np.empty((4, r, L))
    ZS = np.empty((n, L))
    XIS = np.empty((r, L))
    XHs = np.empty((n, L))
    EYs = np.empty((p, L))
    FHs = np.empty((r, L))
    Pym = np.empty((n, p, L))
    EBm = np.empty((n, r, L))
    Fm = np.empty((r, p, L))
    Gm = np.empty((r, p, L))
    EP = np.empty((3, L))
    ACMD = np.empty((3, L))
    RHS = np.empty((3, L))
    BV = np.empty((3, r, L))
    BTB = np.empty((r, r, L))
    BTR = np.empty((r, L))
    cs = np.empty(L)
    sn = np.empty(L)
    pdv = np.empty(L)
    cr = np.empty(L)
    sr = np.empty(L)
    chk = np.zeros(L)
    piv = np.empty(L, dtype=np.int64)
    for _ in range(steps):
        for j in range(p):
            for b in range(L):
                Y[j, b] = X[j, b]
        _soa.schedule(Y, g, ob.phi_out, ob.phidot_out, ob.sigma[g], ob.Py0, ob.Py1, ob.EB0,
                      ob.EBc, ob.EBs, ob.F0, ob.F1, ob.F2, Pym, EBm, Fm, Gm, cs, sn, pdv)
        _soa.observer_out(Z, XI, Y, g, ob.Ly, ob.C, pc, cc, Fm, ob.Psi, XH, EY, FH, GW)
        _soa.mark_nonfinite(XH, chk)
        for b in range(L):
            nrm = 0.0
            for j in range(p):
                nrm += EY[j, b] * EY[j, b]
            RES[b] += 0.1 * (math.sqrt(nrm) - RES[b])
        XF = Y if cp.feedback_y else XH
        _soa_control.control(XF, XR, AR, INTEG, cp.kp, cp.ki, cp.kd, g, pl.A0, pl.A1, pl.B0,
                             pl.Bc, pl.Bs, pa, ca, pl.phi_i, pl.phidot_i, half,
                             cp.wrap_heading, cp.lookahead, U, EP, ACMD, RHS, BV, BTB, BTR,
                             cs, sn, cr, sr, piv)
        for j in range(r):
            for b in range(L):
                UF[j, b] = U[j, b]
        _soa.mark_nonfinite(UF, chk)
        _soa.plant_rhs(X, UF, DV, g, pl.A0, pl.A1, pl.B0, pl.Bc, pl.Bs, pl.Dx, pa, ca, pb,
                       cb, pd, cd, pl.phi_i, pl.phidot_i, cs, sn, KX[0])
        for s in range(1, 4):
            _soa._stage_state(XS, X, dt if s == 3 else half, KX[s - 1])
            _soa.mark_nonfinite(XS, chk)
            _soa.plant_rhs(XS, UF, DV, g, pl.A0, pl.A1, pl.B0, pl.Bc, pl.Bs, pl.Dx, pa, ca,
                           pb, cb, pd, cd, pl.phi_i, pl.phidot_i, cs, sn, KX[s])
        _soa.observer_stages(Z, XI, Y, U, g, ob.M, ob.Ly, ob.C, pc, cc, Pym, EBm, Fm, Gm,
                             ob.Psi, dt, ZS, XIS, DZ, DXI, XHs, EYs, FHs, GW, UF, chk)
        _soa.rk4_update(X, KX, dt)
        _soa.rk4_update(Z, DZ, dt)
        _soa.rk4_update(XI, DXI, dt)
        _soa.mark_nonfinite(X, chk)
    acc = 0.0
    for b in range(L):
        acc += RES[b] + chk[b]
    return acc


@njit(cache=True)
def limit_serial(steps, dt, pl, ob, cp, gid, x0, z0, xi0, ref_x, ref_a):  # pragma: no cover
    """The machine limit on one core (the kernel's chunks, one after the other)."""
    order, starts = chunks(gid, LANES)
    pat = patterns(pl, ob)
    acc = 0.0
    for c in range(starts.shape[0] - 1):
        rob = order[starts[c]:starts[c + 1]]
        acc += _limit_chunk(rob, steps, dt, pl, ob, cp, pat, gid[rob[0]], x0, z0, xi0,
                            ref_x, ref_a)
    return acc


@njit(cache=True, parallel=True)
def limit_parallel(steps, dt, pl, ob, cp, gid, x0, z0, xi0, ref_x, ref_a):  # pragma: no cover
    """The machine limit on all cores (``prange`` over the kernel's parallel chunks)."""
    order, starts = chunks(gid, parallel_lanes(gid.shape[0]))
    pat = patterns(pl, ob)
    nc = starts.shape[0] - 1
    out = np.empty(nc)
    for c in prange(nc):
        rob = order[starts[c]:starts[c + 1]]
        out[c] = _limit_chunk(rob, steps, dt, pl, ob, cp, pat, gid[rob[0]], x0, z0, xi0, ref_x,
                              ref_a)
    return out.sum()


def _baseline_kernel(commit: str) -> ModuleType | None:
    """The kernel module at ``commit`` (``git show``), loaded from a temporary folder."""
    root = Path(__file__).resolve().parents[1]
    try:
        text = subprocess.run(
            ["git", "show", f"{commit}:src/coopdiag/simulation/_kernels.py"], cwd=root,
            check=True, capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    folder = Path(tempfile.gettempdir()) / f"coopdiag-bench-{commit}"  # numba cache kept
    folder.mkdir(exist_ok=True)
    name = f"baseline_kernels_{commit}"
    path = folder / f"{name}.py"
    if not path.exists() or path.read_text() != text:
        path.write_text(text)
    sys.path.insert(0, str(folder))
    return importlib.import_module(name)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its table; return 0."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="200 robots x 5 s (smoke run)")
    ap.add_argument("--robots", type=int, default=None)
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--baseline", default=BASELINE,
                    help="git commit of a kernel to time on the same inputs (default: the "
                         "one-robot loop before the chunks); 'none' to skip")
    ap.add_argument("--kernel-only", action="store_true", help="skip the whole runs (3.)")
    args = ap.parse_args(argv)
    R = args.robots or (200 if args.quick else 1000)
    duration = args.duration or (5.0 if args.quick else 100.0)
    scn = team_scenario(R, duration=duration)
    N = scn.n_steps
    steps = R * N
    # one-time: designs, compiled code, first solve
    for par in (False, True):
        simulate(team_scenario(R, duration=0.2), options=EngineOptions(parallel=par))
    if args.kernel_only:
        duration = min(duration, 2.0)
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
    cpu_best: dict[str, float] = {}  # CPU s of all threads (less sensitive to other load)

    # 1. machine limit
    st0 = TeamState.initial(x0.copy(), S.p, S.r)
    initialize(S, st0, blk.noise)
    lim_args = (S.dt, S.plant, S.observer, S.control, S.gid, st0.x, st0.z, st0.xi,
                blk.ref_x[0].copy(), blk.ref_a[0].copy())
    for name, fn in (("machine limit, 1 core", limit_serial),
                     ("machine limit, all cores", limit_parallel)):
        fn(2, *lim_args)  # compile / load
        best = math.inf
        for _ in range(3):
            c0, t0 = time.process_time(), time.perf_counter()
            check = fn(Nk, *lim_args)
            best = min(best, time.perf_counter() - t0)
            cpu_best[name] = min(cpu_best.get(name, math.inf), time.process_time() - c0)
            if not np.isfinite(check):
                raise SystemExit(f"{name}: the loop diverged (not a meaningful limit)")
        rows[name] = (best, k_steps)

    # 2. the kernel alone (no localization), and the baseline kernel on the same inputs
    kernels = [("kernel run_steps, 1 core", run_steps),
               ("kernel run_steps_parallel", run_steps_parallel)]
    base = None if args.baseline == "none" else _baseline_kernel(args.baseline)
    if base is not None:
        kernels += [(f"{args.baseline} run_steps, 1 core", base.run_steps),
                    (f"{args.baseline} run_steps_parallel", base.run_steps_parallel)]
    series = {}
    for name, kern in kernels:
        best = math.inf
        for _ in range(3):
            st = TeamState.initial(x0.copy(), S.p, S.r)
            initialize(S, st, blk.noise)
            out = Series.empty(Nk // S.store_every + 1, R, S.n, S.p, S.r)
            args_k = (S.timing, S.plant, S.observer, S.outputs, S.control, S.gid, blk, st,
                      out)
            kern(0, 0, *args_k)
            c0, t0 = time.process_time(), time.perf_counter()
            kern(0, Nk + 1, *args_k)
            best = min(best, time.perf_counter() - t0)
            cpu_best[name] = min(cpu_best.get(name, math.inf), time.process_time() - c0)
        rows[name] = (best, k_steps)
        series[name] = (out, st)
    ref_out, ref_st = series["kernel run_steps, 1 core"]
    kernels_same = {
        name: all(np.array_equal(a, b, equal_nan=True) for a, b in zip(ref_out, o, strict=True))
        and all(np.array_equal(a, b) for a, b in zip(ref_st, s_, strict=True))
        for name, (o, s_) in series.items()}

    # 3. the whole run
    results = {}
    cpu: dict[str, float] = {}
    runs = () if args.kernel_only else (("simulate, parallel=False", False),
                                        ("simulate, parallel=True", True))
    for name, par in runs:
        c0 = time.process_time()
        res = simulate(scn, options=EngineOptions(parallel=par))
        cpu[name] = time.process_time() - c0
        rows[name] = (res.wall_time_s, steps)
        results[par] = res
    same = bool(results) and all(
        np.array_equal(getattr(results[False], a), getattr(results[True], a), equal_nan=True)
        for a in ("state", "estimate", "residual"))

    del blk
    print(f"team_scenario({R}), {duration:g} s at dt = {S.dt} s ({N} steps; machine limit "
          f"and kernel alone: the first {Nk} steps), "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the end")
    print(f"{'path':<30}{'wall s':>9}{'us/robot-step':>15}{'CPU us/robot-step':>19}")
    for name, (wall, n_steps) in rows.items():
        c = f"{1e6 * cpu_best[name] / n_steps:>19.3f}" if name in cpu_best else ""
        print(f"{name:<30}{wall:>9.2f}{1e6 * wall / n_steps:>15.3f}{c}")
    w = {k: v[0] for k, v in rows.items()}
    k1 = w["kernel run_steps, 1 core"] / w["machine limit, 1 core"]
    kp = w["kernel run_steps_parallel"] / w["machine limit, all cores"]
    print(f"kernel / machine limit: 1 core {k1:.2f}x, all cores {kp:.2f}x (target <= 3x)")
    print(f"serial / parallel: machine limit "
          f"{w['machine limit, 1 core'] / w['machine limit, all cores']:.2f}x, kernel "
          f"{w['kernel run_steps, 1 core'] / w['kernel run_steps_parallel']:.2f}x"
          + ("" if not results else ", simulate "
             f"{w['simulate, parallel=False'] / w['simulate, parallel=True']:.2f}x"))
    if results:
        print("CPU s of the process (all threads, design and kernel load included): "
              + ", ".join(f"{k} {v:.1f}" for k, v in cpu.items()))
        print(f"parallel run == serial run (state, estimate, residual, bit for bit): {same}")
    if base is not None:
        b1 = w[f"{args.baseline} run_steps, 1 core"] / w["kernel run_steps, 1 core"]
        bp = w[f"{args.baseline} run_steps_parallel"] / w["kernel run_steps_parallel"]
        print(f"kernel {args.baseline} / this kernel: 1 core {b1:.2f}x, all cores {bp:.2f}x")
    print("kernel series and state == run_steps's (bit for bit): "
          + ", ".join(f"{k} {v}" for k, v in kernels_same.items()
                      if k != "kernel run_steps, 1 core"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
