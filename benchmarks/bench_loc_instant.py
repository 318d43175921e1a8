"""Benchmark: CPU time of one ranging instant of the engine's localization (issue 13).

Run (from a checkout; ``--baseline`` is the ``src`` folder of another checkout, e.g. the
code before a change, whose figures are measured in the same run, alternating)::

    PYTHONPATH=src .venv/bin/python benchmarks/bench_loc_instant.py \
        [--sizes 100 1000] [--duration 5] [--rounds 2] [--baseline /path/to/other/src]

For each size R a fresh process (one per code tree and round, the trees alternating)
builds ``team_scenario(R)`` (the beacon grid, 10 Hz ranging, two-way ranges with
sigma 0.05 m), places the robots on their reference paths plus a seeded 0.05 m tracking
error at each ranging instant of ``duration`` seconds, and calls the engine's
``simulation._ranging.localize_step`` at each instant (range drawing on the candidate pairs
in range, the warm-started solve — the iterative CG solver above 32 robots — and every
integrity check), as ``simulate`` does, without the robots' kernel. A first pass loads
the compiled code; the second pass is timed, per instant, in CPU seconds of the process
(``time.process_time``: the machine is shared, wall time would measure the other
processes). Printed per size and tree: the median and mean ms per instant, the mean
number of candidate pairs in range (measured), and a digest
of every output (positions, accepted flags, ranges, statuses, and the random stream
after the run): equal digests mean the trees gave the same results bit for bit.
``--helper-cost`` only times one pass over the equations with a per-equation helper that
takes arrays against the same loop inline (:func:`helper_cost`).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

CHILD = r"""
import hashlib, json, sys, time
import numpy as np
from coopdiag import EngineOptions, team_scenario
from coopdiag.simulation import _ranging
from coopdiag.simulation.trajectories import reference_arrays

R, duration = int(sys.argv[1]), float(sys.argv[2])
scn = team_scenario(R, duration=duration)
t = np.arange(0.0, duration + 1e-9, 1.0 / scn.ranging.rate)
ref, _ = reference_arrays([rc.reference for rc in scn.robots], t)
track = np.random.default_rng(7).normal(0.0, 0.05, (t.size, R, 2))
true = ref[:, :, :2] + track
options = EngineOptions(parallel=True)


def run():
    rg = _ranging.setup_ranging(scn, ref[0], options)
    rng = np.random.default_rng(11)
    h = hashlib.sha256()
    cpu = []
    in_range = []
    for k in range(t.size):
        c0 = time.process_time()
        pos, ok, ranges = _ranging.localize_step(scn, rg, true[k].copy(), float(t[k]), rng)
        cpu.append(time.process_time() - c0)
        in_range.append(int(np.isfinite(ranges).sum()))
        for arr in (pos, ok, ranges, rg.status):
            h.update(np.ascontiguousarray(arr).tobytes())
    h.update(rng.random(4).tobytes())
    return np.array(cpu), h.hexdigest()[:16], int(rg.pairs.shape[0]), float(np.mean(in_range))


run()  # compiled code, first solves
cpu, digest, m, in_range = run()
print(json.dumps({"robots": R, "instants": int(t.size), "pairs": m, "in_range": in_range,
                  "median_ms": float(np.median(cpu[1:]) * 1e3),
                  "mean_ms": float(np.mean(cpu[1:]) * 1e3),
                  "first_ms": float(cpu[0] * 1e3), "digest": digest}))
"""


def helper_cost(m: int = 10743, k: int = 1000) -> None:
    """A cost pass over ``m`` equations: a per-equation helper taking arrays vs inline.

    The two compute the same numbers (``hypot`` of each pair vector, summed); the helper
    (``inline="always"``, as the solvers' kernels had it) pays reference counting on its
    array arguments at every call. Best of 7 x 50 passes, CPU time.
    """
    import math
    import time
    import timeit

    import numpy as np
    from numba import njit

    @njit(inline="always")
    def offset(X, c, ri0, ri1, s):  # pragma: no cover
        dx, dy = c[s, 0], c[s, 1]
        if ri0[s] >= 0:
            dx += X[ri0[s], 0]
            dy += X[ri0[s], 1]
        if ri1[s] >= 0:
            dx -= X[ri1[s], 0]
            dy -= X[ri1[s], 1]
        return dx, dy

    @njit
    def with_helper(X, c, ri0, ri1):  # pragma: no cover
        total = 0.0
        for s in range(c.shape[0]):
            dx, dy = offset(X, c, ri0, ri1, s)
            total += math.hypot(dx, dy)
        return total

    @njit
    def inline(X, c, ri0, ri1):  # pragma: no cover
        total = 0.0
        for s in range(c.shape[0]):
            dx, dy = c[s, 0], c[s, 1]
            if ri0[s] >= 0:
                dx += X[ri0[s], 0]
                dy += X[ri0[s], 1]
            if ri1[s] >= 0:
                dx -= X[ri1[s], 0]
                dy -= X[ri1[s], 1]
            total += math.hypot(dx, dy)
        return total

    rng = np.random.default_rng(0)
    X = rng.uniform(0.0, 300.0, (k, 2))
    c = np.zeros((m, 2))
    ri0 = rng.integers(-1, k, m)
    ri1 = rng.integers(0, k, m)
    assert with_helper(X, c, ri0, ri1) == inline(X, c, ri0, ri1)
    for name, f in (("helper", with_helper), ("inline", inline)):
        t = min(timeit.repeat(lambda f=f: f(X, c, ri0, ri1), number=50, repeat=7,
                              timer=time.process_time)) / 50
        print(f"cost pass over {m} equations, {name}: {t * 1e3:.3f} ms")


def run_child(src: str, R: int, duration: float) -> dict[str, object]:
    """One size on one code tree (``src`` first on the path) in a fresh interpreter."""
    env = dict(os.environ, PYTHONPATH=src)
    out = subprocess.run([sys.executable, "-c", CHILD, str(R), str(duration)],
                         capture_output=True, text=True, check=False, env=env)
    if out.returncode != 0:
        raise SystemExit(f"{src}, {R} robots failed:\n{out.stderr}")
    rec: dict[str, object] = json.loads(out.stdout.strip().splitlines()[-1])
    return rec


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[100, 1000])
    p.add_argument("--duration", type=float, default=5.0)
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--baseline", help="src folder of the code to compare with")
    p.add_argument("--helper-cost", action="store_true",
                   help="only time a pass with a per-equation helper against inline code")
    ns = p.parse_args(argv)
    if ns.helper_cost:
        helper_cost()
        return 0
    here = str(HERE.parent / "src")
    trees = ([("baseline", ns.baseline)] if ns.baseline else []) + [("this", here)]
    print(f"load average at start: {os.getloadavg()}")
    best: dict[tuple[str, int], dict[str, object]] = {}
    for rnd in range(ns.rounds):
        for R in ns.sizes:
            for name, src in trees:  # alternating: the trees share the machine's state
                rec = run_child(src, R, ns.duration)
                key = (name, R)
                print(f"round {rnd + 1} {name:8s} R={R:5d}: median {rec['median_ms']:.2f} ms "
                      f"mean {rec['mean_ms']:.2f} ms per instant, digest {rec['digest']}, "
                      f"{rec['in_range']:.0f} of {rec['pairs']} pairs in range on average")
                if key not in best or rec["median_ms"] < best[key]["median_ms"]:  # type: ignore[operator]
                    best[key] = rec
    print(f"load average at end: {os.getloadavg()}")
    print("\nbest round per tree (CPU ms per ranging instant):")
    print("| robots | range pairs | tree | median | mean | digest |")
    print("|---|---|---|---|---|---|")
    for R in ns.sizes:
        for name, _ in trees:
            r = best[(name, R)]
            print(f"| {R} | {r['pairs']} | {name} | {r['median_ms']:.2f} ms | "
                  f"{r['mean_ms']:.2f} ms | {r['digest']} |")
        if ns.baseline:
            b, t = best[("baseline", R)], best[("this", R)]
            same = "identical" if b["digest"] == t["digest"] else "DIFFERENT"
            print(f"| {R} | | baseline / this | {b['median_ms'] / t['median_ms']:.2f}x | "  # type: ignore[operator]
                  f"{b['mean_ms'] / t['mean_ms']:.2f}x | {same} |")  # type: ignore[operator]
    return 0


if __name__ == "__main__":
    sys.exit(main())
