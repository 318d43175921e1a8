"""Benchmark: wall time and peak memory of a team run against the team size (the README's targets).

Run: ``.venv/bin/python benchmarks/bench_scaling.py`` (``--quick`` for a smoke run).

For each size R in 3, 10, 30, 100, 300, 1000 a fresh Python process (so that memory peaks
do not mix) builds ``coopdiag.team_scenario(R)`` (the paper's circles tiled over a beacon
grid, 10 Hz ranging, dt = 0.01 s, stored every 10 steps), runs ``simulate`` once to load
the observer design and the compiled code, then times one full run (``duration`` s,
default 100). Printed per size: the run's wall time (``SimulationResult.wall_time_s``,
without the one-time design), the per robot-step cost, the candidate range pairs, the
snapshot localization RMSE, the process's peak resident memory (``ru_maxrss``) and its
resident memory after the imports and the warm-up run (the difference is what the run
itself needed), and tracemalloc's peak of the run (numpy buffers included; not the
engine's large arrays in base pages, ``simulation/_pages``: memory maps, counted in the
resident memory only). README target: 1000 robots x 100 s in under 2 minutes on this
2-core machine. The plot (log-log wall time and memory against R) goes to
``benchmarks/out/scaling.png``. Last, a table of the localization the engine uses for
large teams (1000 robots, 30 fixes; ``--quick``: 100, 10) against the exact centralized
solve and the Cramér–Rao bound.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
SIZES = (3, 10, 30, 100, 300, 1000)
QUICK_SIZES = (3, 10, 30, 100)

CHILD = r"""
import json, resource, sys, time, tracemalloc
import numpy as np
from coopdiag import simulate, team_scenario

R, duration = int(sys.argv[1]), float(sys.argv[2])
simulate(team_scenario(R, duration=0.2))  # one-time: design, compiled code, first solve
rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
scn = team_scenario(R, duration=duration)
trace = len(sys.argv) > 3
if trace:
    tracemalloc.start()
t0 = time.perf_counter()
res = simulate(scn)
total = time.perf_counter() - t0
peak_traced = tracemalloc.get_traced_memory()[1] if trace else None
err = np.linalg.norm(res.fix_position - res.fix_true, axis=2)
print(json.dumps({
    "robots": R, "duration": duration, "steps": scn.n_steps, "wall": res.wall_time_s,
    "total": total,
    "notes": list(res.notes), "rmse": float(np.sqrt(np.nanmean(err ** 2))),
    "converged": float(res.fix_converged.mean()),
    "rss_peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    "rss_warm_mb": rss0 / 1024,
    "traced_peak_mb": None if peak_traced is None else peak_traced / 2**20,
}))
"""


def run_size(R: int, duration: float, traced: bool) -> dict[str, object]:
    """One size in a fresh interpreter; returns its JSON record."""
    cmd = [sys.executable, "-c", CHILD, str(R), str(duration)] + (["trace"] if traced else [])
    out = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"size {R} failed:\n{out.stderr}")
    rec: dict[str, object] = json.loads(out.stdout.strip().splitlines()[-1])
    return rec


def candidate_pairs(R: int) -> int:
    """Candidate range pairs of the engine for a team of R (the same set-up code)."""
    import numpy as np

    from coopdiag import team_scenario
    from coopdiag.simulation import _ranging as eng
    from coopdiag.simulation.options import EngineOptions
    from coopdiag.simulation.trajectories import reference_arrays

    s = team_scenario(R, duration=0.01)
    x0, _ = reference_arrays([rc.reference for rc in s.robots], np.zeros(1))
    beacons = np.array([b.position for b in s.beacons])
    centers, radii = eng.reach_disks(s, x0[0, :, :2])
    return int(eng.range_pairs(beacons, centers, radii + EngineOptions().pair_margin,
                                s.communication.range).shape[0])


def localization_table(R: int, n_fixes: int) -> None:
    """The engine's iterative localization against the exact centralized solve and the CRLB.

    ``n_fixes`` consecutive fixes (10 Hz) of ``team_scenario(R)`` along the reference
    paths, ranges drawn as the engine does (candidate pairs in range, two-way, sigma 0.05
    m), each solve warm-started from the previous one: the exact sparse Gauss–Newton
    (``spsolve``, tol 1e-12) and the iterative solver at several tolerances (the engine's:
    ``EngineOptions.iterative_tol``, ``iterative_cg_rtol``).
    """
    import time

    import numpy as np

    from coopdiag import LocalizationProblem, RangingConfig, crlb, measure_ranges, team_scenario
    from coopdiag.simulation import _ranging as eng
    from coopdiag.simulation.options import EngineOptions
    from coopdiag.simulation.trajectories import reference_arrays

    s = team_scenario(R)
    t = np.arange(n_fixes) * 0.1
    ref, _ = reference_arrays([rc.reference for rc in s.robots], t)
    X = ref[:, :, :2]
    beacons = np.array([b.position for b in s.beacons])
    a = beacons.shape[0]
    centers, radii = eng.reach_disks(s, X[0])
    pairs = eng.range_pairs(beacons, centers, radii + EngineOptions().pair_margin,
                            s.communication.range)
    cfg = RangingConfig(sigma=s.ranging.sigma, two_way=True, two_way_anchors=True)
    rng = np.random.default_rng(1)
    D = np.full((n_fixes, pairs.shape[0]), np.nan)
    for k in range(n_fixes):
        nodes = np.vstack([beacons, X[k]])
        gap = nodes[pairs[:, 0]] - nodes[pairs[:, 1]]
        linked = np.hypot(gap[:, 0], gap[:, 1]) <= s.communication.range
        D[k, linked] = measure_ranges(nodes, pairs[linked], cfg, rng, n_anchors=a)
    bound2 = []
    for k in range(n_fixes):
        ok = np.isfinite(D[k])
        bound2.append(crlb(beacons, X[k], pairs[ok], cfg.pair_sigma(pairs[ok], a)) ** 2)
    bound = float(np.sqrt(np.mean(bound2)))

    def run(prob: object, **kw: float) -> tuple[float, np.ndarray, float, float]:
        last = X[0].copy()
        out, its, cgs = [], [], []
        t0 = time.perf_counter()
        for k in range(n_fixes):
            res = prob.solve(D[k], last, two_phase=False, covariance=False, **kw)  # type: ignore[attr-defined]
            last = res.positions
            out.append(last)
            its.append(int(res.iterations))
            cgs.append(0 if res.cg_iterations is None else int(res.cg_iterations))
        return (time.perf_counter() - t0) / n_fixes, np.array(out), float(np.mean(its)), \
            float(np.mean(cgs))

    exact_p = LocalizationProblem(beacons, pairs, R, solver="sparse")
    it_p = LocalizationProblem(beacons, pairs, R, solver="iterative")
    it_p.solve(D[0], X[0], two_phase=False)  # load the compiled code
    te, xe, ge, _ = run(exact_p, tol=1e-12)

    def rmse(P: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.sum((P - X) ** 2, axis=-1))))

    print(f"\nlocalization, {R} robots, {n_fixes} consecutive fixes, "
          f"{int(np.isfinite(D).sum(axis=1).mean())} measured ranges per fix of "
          f"{pairs.shape[0]} candidates; CRLB (rms over robots and fixes) {bound:.4f} m")
    print(f"{'solver':<44}{'ms/fix':>8}{'GN it':>7}{'CG it':>7}{'max|x-exact| m':>16}"
          f"{'RMSE m':>9}{'RMSE/CRLB':>10}")
    print(f"{'exact sparse Gauss-Newton (spsolve, 1e-12)':<44}{1e3 * te:>8.1f}{ge:>7.1f}"
          f"{'':>7}{0.0:>16.1e}{rmse(xe):>9.4f}{rmse(xe) / bound:>10.3f}")
    engine_setting = (EngineOptions().iterative_tol, EngineOptions().iterative_cg_rtol)
    t_engine = float("nan")
    for tol, cg in [(1e-10, 1e-8), engine_setting, (1e-4, 1e-2)]:
        ti, xi, gi, ci = run(it_p, tol=tol, cg_rtol=cg)
        name = f"iterative tol {tol:g}, CG {cg:g}"
        if (tol, cg) == engine_setting:
            name += " (engine)"
            t_engine = ti
        print(f"{name:<44}{1e3 * ti:>8.2f}{gi:>7.1f}{ci:>7.0f}"
              f"{float(np.abs(xi - xe).max()):>16.1e}{rmse(xi):>9.4f}{rmse(xi) / bound:>10.3f}")
    print(f"ratio exact / iterative (engine settings): {te / t_engine:.0f}x per fix")


def plot(records: list[dict[str, object]], path: Path) -> None:
    """Log-log wall time and memory against R."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    R = [float(r["robots"]) for r in records]  # type: ignore[arg-type]
    wall = [float(r["wall"]) for r in records]  # type: ignore[arg-type]
    mem = [float(r["rss_peak_mb"]) - float(r["rss_warm_mb"]) for r in records]  # type: ignore[arg-type]
    peak = [float(r["rss_peak_mb"]) for r in records]  # type: ignore[arg-type]
    dur = float(records[0]["duration"])  # type: ignore[arg-type]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4.2))
    a1.loglog(R, wall, "o-", label="wall time of the run")
    ref = wall[-1] / R[-1]
    a1.loglog(R, [ref * x for x in R], "--", color="0.6", label="linear in R")
    if dur == 100.0:
        a1.axhline(120.0, color="tab:red", lw=1, label="target: 1000 robots < 120 s")
    a1.set_xlabel("robots")
    a1.set_ylabel("seconds")
    a1.set_title(f"Wall time, {dur:g} s simulated (dt = 0.01 s, 10 Hz ranging)")
    a1.grid(True, which="both", alpha=0.3)
    a1.legend()
    a2.loglog(R, peak, "o-", label="peak resident (process)")
    a2.loglog(R, [max(m, 1e-1) for m in mem], "s-", label="peak - after warm-up (the run)")
    a2.set_xlabel("robots")
    a2.set_ylabel("MB")
    a2.set_title("Peak memory (stored every 10 steps)")
    a2.grid(True, which="both", alpha=0.3)
    a2.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Run every size, print the table, write the plot; return 0."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="sizes up to 100, 10 s runs")
    ap.add_argument("--duration", type=float, default=None, help="simulated seconds")
    ap.add_argument("--tracemalloc", action="store_true",
                    help="also trace Python allocations (slower runs)")
    ap.add_argument("--out", type=Path, default=HERE / "out" / "scaling.png")
    args = ap.parse_args(argv)
    sizes = QUICK_SIZES if args.quick else SIZES
    duration = args.duration if args.duration is not None else (10.0 if args.quick else 100.0)
    print(f"machine: {platform.processor() or platform.machine()}, {platform.system()}, "
          f"python {platform.python_version()}; team_scenario(R), {duration:g} s simulated, "
          "dt = 0.01 s, ranging 10 Hz, store_every 10; one fresh process per size")
    hdr = (f"{'robots':>7}{'pairs':>8}{'wall s':>9}{'us/robot-step':>15}{'rmse m':>9}"
           f"{'peak MB':>9}{'run MB':>8}" + (f"{'traced MB':>10}" if args.tracemalloc else ""))
    print(hdr)
    records = []
    for R in sizes:
        rec = run_size(R, duration, args.tracemalloc)
        rec["pairs"] = candidate_pairs(R)
        records.append(rec)
        per = 1e6 * float(rec["wall"]) / (R * int(rec["steps"]))  # type: ignore[arg-type]
        run_mb = float(rec["rss_peak_mb"]) - float(rec["rss_warm_mb"])  # type: ignore[arg-type]
        line = (f"{R:>7}{rec['pairs']:>8}{float(rec['wall']):>9.2f}{per:>15.2f}"  # type: ignore[arg-type]
                f"{float(rec['rmse']):>9.4f}{float(rec['rss_peak_mb']):>9.0f}{run_mb:>8.0f}")  # type: ignore[arg-type]
        if args.tracemalloc:
            line += f"{float(rec['traced_peak_mb']):>10.0f}"  # type: ignore[arg-type]
        print(line, flush=True)
    last = records[-1]
    if int(last["robots"]) == 1000 and duration == 100.0:  # type: ignore[arg-type]
        w = float(last["wall"])  # type: ignore[arg-type]
        print(f"1000 robots x 100 s: {w:.1f} s wall (target < 120 s: "
              f"{'met' if w < 120 else 'NOT met'}, {120 / w:.1f}x margin)")
    plot(records, args.out)
    print(f"plot: {args.out}")
    localization_table(100 if args.quick else 1000, 10 if args.quick else 30)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
