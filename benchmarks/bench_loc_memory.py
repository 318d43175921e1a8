"""Peak memory of a batched localization solve against the batch, the team and the options.

Each configuration runs in a fresh child process: it builds a random layout (4 anchors at
the corners of a square, k robots inside, every anchor-robot range and the robot-robot
ranges within ``--reach`` of the square's side), solves a batch of 2 to load the compiled
kernels, then draws the batch's noisy ranges and solves it once. Printed per
configuration (``--variants``: sigma = the noise, 0.05 m; none: sigma=None; cov:
covariance=True; huber; starts1: starts=1; norecover: recover=False; worst: sigma ten
times below the noise, so that every problem fails its test and the recovery restarts
all of them): the peak resident memory the solve added (``ru_maxrss`` after the solve
minus the resident memory just before it, ``/proc/self/statm``), the estimate of
:func:`coopdiag.cooperation._loc_limits.estimate_solve_bytes` and their ratio, and the
wall time of the solve (informative only).

Run: ``python benchmarks/bench_loc_memory.py [--quick] [--B 2000 ...] [--k 15 ...]``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from typing import Any

CHILD = r"""
import json, resource, sys, time
import numpy as np
from coopdiag.cooperation.localization import LocalizationProblem
from coopdiag.cooperation._loc_limits import estimate_for
from coopdiag.cooperation._loc_options import SolveOptions

cfg = json.loads(sys.argv[1])
rng = np.random.default_rng(cfg["seed"])
k, B = cfg["k"], cfg["B"]
side = 10.0 * max(1.0, (k / 5) ** 0.5)
A = np.array([[0, 0], [side, 0], [0, side], [side, side]], dtype=float)
X = rng.uniform(0.1 * side, 0.9 * side, (k, 2))
nodes = np.vstack([A, X])
pairs = [(i, 4 + r) for r in range(k) for i in range(4)]
pairs += [(4 + r, 4 + q) for r in range(k) for q in range(r + 1, k)
          if np.hypot(*(X[r] - X[q])) <= cfg["reach"] * side]
P = np.array(pairs)
prob = LocalizationProblem(A, P, k, solver=cfg["solver"], backend=cfg["backend"])
true = np.hypot(*(nodes[P[:, 0]] - nodes[P[:, 1]]).T)
opt = dict(covariance=cfg["covariance"], loss=cfg["loss"], starts=cfg["starts"],
           recover=cfg["recover"], max_bytes=float("inf"))
kw = dict(sigma=cfg["sigma"], **opt)
noise = rng.normal(0, 0.05, (2, P.shape[0]))
prob.solve(true + noise, **kw)
D = true + rng.normal(0, 0.05, (B, P.shape[0]))
page = resource.getpagesize()
with open("/proc/self/statm") as f:
    rss0 = int(f.read().split()[1]) * page
t0 = time.perf_counter()
prob.solve(D, **kw)
wall = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
est = estimate_for(prob, B, SolveOptions(**opt), start=True, pooled=cfg["sigma"] is None)
print(json.dumps({"m": int(P.shape[0]), "measured": peak - rss0, "estimate": est,
                  "wall": wall, "solver": prob.solver}))
"""


def run(cfg: dict[str, Any]) -> dict[str, Any]:
    """One configuration in a fresh process: its measured and estimated bytes."""
    out = subprocess.run([sys.executable, "-c", CHILD, json.dumps(cfg)], check=True,
                         capture_output=True, text=True)
    res: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="a few small configurations")
    ap.add_argument("--B", type=int, nargs="+", default=[2000, 8000])
    ap.add_argument("--k", type=int, nargs="+", default=[3, 15, 30])
    ap.add_argument("--solver", nargs="+", default=["dense", "sparse", "iterative"])
    ap.add_argument("--reach", type=float, default=2.0,
                    help="robot-robot ranges within this fraction of the side (2: all)")
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--variants", nargs="+",
                    default=["sigma", "none", "cov", "huber", "starts1", "norecover", "worst"])
    args = ap.parse_args()
    if args.quick:
        args.B, args.k, args.variants = [2000], [5, 15], ["sigma", "none"]
    variants = {
        "sigma": {"sigma": 0.05}, "none": {"sigma": None},
        "cov": {"sigma": 0.05, "covariance": True}, "huber": {"sigma": 0.05, "loss": "huber"},
        "starts1": {"sigma": 0.05, "starts": 1}, "norecover": {"sigma": 0.05, "recover": False},
        # sigma 10x below the noise: every problem fails its test and is restarted
        "worst": {"sigma": 0.005},
    }
    print(f"{'solver':>9} {'k':>4} {'m':>5} {'B':>6} {'variant':>9} {'measured':>10} "
          f"{'estimate':>10} {'est/meas':>8} {'wall s':>7}")
    for solver in args.solver:
        for k in args.k:
            for B in args.B:
                for v in args.variants:
                    cfg = {"k": k, "B": B, "seed": 0, "solver": solver, "reach": args.reach,
                           "backend": args.backend, "covariance": None, "loss": "linear",
                           "starts": 0, "recover": True, **variants[v]}
                    r = run(cfg)
                    print(f"{r['solver']:>9} {k:>4} {r['m']:>5} {B:>6} {v:>9} "
                          f"{r['measured'] / 1e6:>8.1f}MB {r['estimate'] / 1e6:>8.1f}MB "
                          f"{r['estimate'] / max(r['measured'], 1):>8.2f} {r['wall']:>7.2f}",
                          flush=True)


if __name__ == "__main__":
    main()
