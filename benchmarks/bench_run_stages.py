"""Benchmark: where a large team's run spends its time, against another checkout (issue 13).

Run (from a checkout; ``--baseline`` is the ``src`` folder of another checkout, measured
in the same run, the trees alternating)::

    PYTHONPATH=src .venv/bin/python benchmarks/bench_run_stages.py \
        [--robots 1000] [--duration 20] [--serial] [--rounds 2] [--baseline /other/src]
        [--quick]

For each round and tree a fresh process runs ``simulate(team_scenario(R))`` once after a
0.2 s warm-up (designs, compiled code), with the engine's stages wrapped: the ranging and
localization of each instant (``_ranging.localize_step``), the input blocks
(``_inputs.make_block``, on the run's thread) and the kernel (``engine._advance``). Per
stage and for the whole call: the CPU seconds of the run's thread
(``time.thread_time``: what the run waits for when the other core is free), of the
process (all threads: the kernel's, the input worker's and the numba threads' spinning
included) and the wall seconds (``simulate``: the call, its one-time observer design
included; ``SimulationResult.wall_time_s`` without it, as ``bench_parallel.py``).
Printed: each round, then the best of the rounds per tree and the ratios baseline /
this. A digest of the run's arrays says whether the trees gave
the same run bit for bit. The machine is shared: compare the ratios of one run (CPU
first), not wall figures across runs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

CHILD = r"""
import dataclasses, hashlib, json, sys, time
import numpy as np
from coopdiag import EngineOptions, simulate, team_scenario
from coopdiag.simulation import engine

R, dur, par = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3] == "1"
acc = {}


def wrap(mod, name, key):
    f = getattr(mod, name)

    def timed(*a, **k):
        t0, c0, w0 = time.thread_time(), time.process_time(), time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            r = acc.setdefault(key, [0.0, 0.0, 0.0])
            r[0] += time.thread_time() - t0
            r[1] += time.process_time() - c0
            r[2] += time.perf_counter() - w0

    setattr(mod, name, timed)


wrap(engine._ranging, "localize_step", "localize")
wrap(engine._inputs, "make_block", "inputs")
wrap(engine, "_advance", "kernel")
simulate(team_scenario(R, duration=0.2), options=EngineOptions(parallel=par))
acc.clear()
scn = team_scenario(R, duration=dur)
t0, c0, w0 = time.thread_time(), time.process_time(), time.perf_counter()
res = simulate(scn, options=EngineOptions(parallel=par))
acc["simulate"] = [time.thread_time() - t0, time.process_time() - c0, time.perf_counter() - w0]
h = hashlib.sha256()
for f in dataclasses.fields(res):
    v = getattr(res, f.name)
    if isinstance(v, np.ndarray):
        h.update(f.name.encode())
        h.update(np.ascontiguousarray(v).tobytes())
print(json.dumps({"stages": acc, "digest": h.hexdigest()[:16], "run_wall": res.wall_time_s}))
"""

STAGES = ("localize", "inputs", "kernel", "simulate")


def run_child(src: str, R: int, duration: float, parallel: bool) -> dict[str, object]:
    """One run on one code tree (``src`` first on the path) in a fresh interpreter."""
    env = dict(os.environ, PYTHONPATH=src)
    out = subprocess.run([sys.executable, "-c", CHILD, str(R), str(duration),
                          "1" if parallel else "0"],
                         capture_output=True, text=True, check=False, env=env)
    if out.returncode != 0:
        raise SystemExit(f"{src} failed:\n{out.stderr}")
    rec: dict[str, object] = json.loads(out.stdout.strip().splitlines()[-1])
    return rec


def main(argv: list[str] | None = None) -> int:
    """Run the rounds and print the table; return 0."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--robots", type=int, default=None, help="default 1000")
    p.add_argument("--duration", type=float, default=None, help="default 20 s")
    p.add_argument("--quick", action="store_true", help="200 robots x 2 s, one round")
    p.add_argument("--serial", action="store_true", help="EngineOptions(parallel=False)")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--baseline", help="src folder of the code to compare with")
    ns = p.parse_args(argv)
    ns.robots = ns.robots or (200 if ns.quick else 1000)
    ns.duration = ns.duration or (2.0 if ns.quick else 20.0)
    if ns.quick:
        ns.rounds = 1
    here = str(Path(__file__).resolve().parents[1] / "src")
    trees = ([("baseline", ns.baseline)] if ns.baseline else []) + [("this", here)]
    print(f"team_scenario({ns.robots}), {ns.duration:g} s, parallel={not ns.serial}; "
          f"load average at start: {os.getloadavg()[0]:.1f}")
    best: dict[tuple[str, str], list[float]] = {}
    digests: dict[str, set[str]] = {}
    run_wall: dict[str, float] = {}
    for rnd in range(ns.rounds):
        for name, src in trees:  # alternating: the trees share the machine's state
            rec = run_child(src, ns.robots, ns.duration, not ns.serial)
            stages: dict[str, list[float]] = rec["stages"]  # type: ignore[assignment]
            digests.setdefault(name, set()).add(str(rec["digest"]))
            run_wall[name] = min(run_wall.get(name, float("inf")), float(rec["run_wall"]))  # type: ignore[arg-type]
            print(f"round {rnd + 1} {name:8s} (load {os.getloadavg()[0]:.1f}): " + ", ".join(
                f"{k} {v[0]:.2f}/{v[1]:.2f}/{v[2]:.2f}" for k, v in stages.items())
                + f"  digest {rec['digest']}")
            for k, v in stages.items():
                b = best.setdefault((name, k), [float("inf")] * 3)
                best[(name, k)] = [min(x, y) for x, y in zip(b, v, strict=True)]
    print(f"load average at end: {os.getloadavg()[0]:.1f}")
    print("\nbest round per tree, seconds: run thread CPU / process CPU / wall")
    print("| stage | " + " | ".join(n for n, _ in trees)
          + (" | baseline / this (thread CPU, process CPU, wall) |" if ns.baseline else " |"))
    print("|---" * (len(trees) + 1 + bool(ns.baseline)) + "|")
    for k in STAGES:
        cells = [best.get((n, k)) for n, _ in trees]
        row = f"| {k} | " + " | ".join(
            "-" if c is None else f"{c[0]:.2f} / {c[1]:.2f} / {c[2]:.2f}" for c in cells)
        first, last = cells[0], cells[-1]
        if ns.baseline and first is not None and last is not None:
            row += " | " + ", ".join(f"{x / y:.2f}x" for x, y in zip(first, last, strict=True))
        print(row + " |")
    print("SimulationResult.wall_time_s (the run without the one-time design and kernel "
          "load), best: " + ", ".join(f"{n} {v:.2f} s" for n, v in run_wall.items()))
    if ns.baseline:
        same = digests["baseline"] == digests["this"] and len(digests["this"]) == 1
        print(f"runs identical (digest of every array): {same}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
