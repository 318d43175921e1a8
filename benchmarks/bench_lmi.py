"""LMI design cost: design once (scheduled F(phi)) against re-solving per sample (Remark 6).

The paper's Remark 6 warns that, with a model whose matrices change every sample, solving
the LMIs at each sample is slow. coopdiag designs once (common P over a phi grid, F(phi)
scheduled) and then runs the observer with no solver in the loop. This script measures
both in the same run:

* ``design once``: :func:`coopdiag.observers.design_robot_observer` (UIO + FAFE LMI with
  Clarabel, plus the a-posteriori check on the dense grid), wall time and solver time;
* ``per sample``: the frozen-point design (``design_uio`` + ``design_fafe`` at one
  (phi, phidot)) solved at ``--samples`` sampled operating points; the mean cost times
  the number of samples of the paper run (100 s at dt = 0.01 s) is the cost of
  re-solving every sample.

Run: ``.venv/bin/python benchmarks/bench_lmi.py [--samples 20]``.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

import coopdiag as cd
from coopdiag.observers import design_fafe, design_robot_observer, design_uio


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print a table; return 0."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=20, help="frozen-point solves to time")
    ap.add_argument("--quick", action="store_true", help="5 frozen-point solves")
    args = ap.parse_args(argv)
    n = 5 if args.quick else args.samples
    robot = cd.Omni3()
    C = robot.C_full
    print(
        f"machine: {platform.machine()}, {platform.python_implementation()} "
        f"{platform.python_version()}, numpy {np.__version__}"
    )

    rows = []
    for coeffs in ("physical", "paper"):
        model = cd.Omni3(coeffs)
        design_robot_observer(model, C)  # warm-up: cvxpy import and canonicalization caches
        t0 = time.perf_counter()
        d = design_robot_observer(model, C)
        rows.append((coeffs, time.perf_counter() - t0, d.solve_time, d.margin, d.eta))
    print("\ndesign once (C = I6, sigma = 2, 24 phi points, verified on 361 x 11):")
    print(f"{'coefficients':>12} {'wall [s]':>9} {'solver [s]':>10} {'margin':>10} {'eta':>9}")
    for c, wall, solve, margin, eta in rows:
        print(f"{c:>12} {wall:9.3f} {solve:10.3f} {margin:10.3g} {eta:9.2g}")

    rng = np.random.default_rng(0)
    times = []
    for _ in range(n):
        phi, phidot = rng.uniform(-np.pi, np.pi), rng.uniform(-2.0, 2.0)
        t0 = time.perf_counter()
        uio = design_uio(robot.A(phidot), C, robot.Dx, B=robot.B(phi))
        design_fafe(uio, robot.B(phi), sigma=2.0)
        times.append(time.perf_counter() - t0)
    per = float(np.mean(times))
    steps = round(100.0 / 0.01)
    once = rows[0][1]
    print(f"\nper-sample frozen-point design: {per * 1e3:.1f} ms mean over {n} operating points")
    print(
        f"re-solving at each of the paper run's {steps} samples: {per * steps:.0f} s "
        f"(extrapolated) vs design once {once:.2f} s -> ratio {per * steps / once:.0f}x"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
