"""Benchmark: calibrate and check the run-time estimate of ``coopdiag.simulation.limits``.

Run: ``.venv/bin/python benchmarks/bench_limits.py`` (``--quick``: the smaller shapes only).

The estimate's time model (per run, without the observer design) is

    seconds = N R c_step + 4 m (2R)^2 c_flop + K (c_fix + m c_pair + R c_robot_fix)
              + V K c_vertex

(N steps, R robots, K ranging instants, m candidate range pairs, V obstacle vertices; the
``c_flop`` term is the localization problem's set-up rank check, an SVD, for R <= 200).

For teams of different shapes -- few robots, many sparse pairs (``team_scenario``, 12 m
range), many dense pairs (every robot in range of every other) -- this times two runs (the
better is kept; ``SimulationResult.wall_time_s``, after a warm-up run that loads the design and the
compiled code), fits ``c_step``, ``c_pair`` and ``c_robot_fix`` by non-negative least
squares on the relative error, and prints each shape's estimate (with the constants in
``limits``) against the measured time. The constants in ``limits`` are the fitted ones
(2026-12-16, 7 shapes on the shared 2-core machine: every estimate 0.47-1.32x measured);
the test checks the model against this formula (tests/simulation/test_limits.py), not a
timing.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
from scipy.optimize import nnls

from coopdiag import simulate, team_scenario
from coopdiag.simulation import limits
from coopdiag.simulation.scenario import Scenario


def shapes(quick: bool) -> list[tuple[str, Scenario]]:
    out = [
        ("paper 3 robots", Scenario.paper().with_overrides({"simulation.duration": 10.0})),
        ("30 sparse", team_scenario(30, duration=10.0)),
        ("30 dense", team_scenario(30, duration=10.0, comm_range=200.0)),
        ("100 sparse", team_scenario(100, duration=5.0)),
        ("100 dense", team_scenario(100, duration=5.0, comm_range=500.0)),
    ]
    if not quick:
        out += [("300 sparse", team_scenario(300, duration=3.0)),
                ("300 dense", team_scenario(300, duration=2.0, comm_range=1000.0))]
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {platform.python_version()}")
    rows = []
    for name, sc in shapes(args.quick):
        simulate(sc.with_overrides({"simulation.duration": 0.2}))  # design, compiled code
        walls = []
        for _ in range(2):  # the better of two: the machine is shared
            t0 = time.perf_counter()
            r = simulate(sc)
            walls.append(r.wall_time_s if r.wall_time_s else time.perf_counter() - t0)
        wall = min(walls)
        est = limits.estimate_run(sc)
        m = limits.range_pair_count(sc)
        rows.append((name, est.steps, est.robots, est.ranging_instants, m, wall,
                     est.run_seconds))
        print(f"{name:16s} N={est.steps:6d} R={est.robots:4d} K={est.ranging_instants:4d} "
              f"m={m:7d}  measured {wall:8.2f} s  estimate {est.run_seconds:8.2f} s  "
              f"ratio {est.run_seconds / wall:5.2f}", flush=True)
    # fit: wall = N R c_step + K m c_pair + K R c_rfix + K c_fix + svd flops c_flop,
    # relative least squares
    X = np.array([[N * R, K * m, K * R, K, 4.0 * m * (2 * R) ** 2 if R <= 200 else 0.0]
                  for _, N, R, K, m, _, _ in rows], dtype=float)
    y = np.array([w for *_, w, _ in rows])
    c, _ = nnls(X / y[:, None], np.ones(len(y)))
    names = ("c_step", "c_pair", "c_robot_fix", "c_fix", "c_flop")
    print("fitted: " + ", ".join(f"{n} = {v:.3g} s" for n, v in zip(names, c, strict=True)))
    fit = X @ c
    for (name, *_), w, f in zip(rows, y, fit, strict=True):
        print(f"  {name:16s} fit/measured {f / w:5.2f}")


if __name__ == "__main__":
    main()
