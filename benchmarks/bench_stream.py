"""Benchmark: a team run streamed to disk in chunks against the same run in memory.

Run: ``nice .venv/bin/python benchmarks/bench_stream.py`` (default: 1000 robots x 100 s
in memory and streamed, then 10 000 robots x 100 s streamed; ``--quick``: 2000 robots x
10 s both ways; ``--robots R --duration D --modes stream`` for one case).

Each case runs in a fresh Python process (so that memory peaks do not mix): it builds
``coopdiag.team_scenario(R, duration=D)`` (the paper's circles tiled over a beacon grid,
10 Hz ranging, dt = 0.01 s, stored every 10 steps: the team of bench_scaling.py), runs a
0.2 s warm-up (observer design, compiled code), then the run, in memory
(``simulate(scn)``) or streamed (``simulate(scn, stream=OutputTransaction(dir))``, the
folder published when the run and its metrics are done), and computes ``metrics()``.
Printed per case: the run's wall time (``wall_time_s``), the process's CPU time after
the warm-up (run, metrics and publishing; a fairer comparison than wall time on a shared
machine), the time of the metrics, the
process's peak resident memory (``ru_maxrss``) and after the warm-up, the bytes written
(streamed) and the localization RMSE; then the ratio of the peak memory (streamed / in
memory, the same team) when both ran. The folders go to a temporary directory (removed).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile

CHILD = r"""
import json, resource, sys, time
from pathlib import Path
import numpy as np
from coopdiag import simulate, team_scenario
from coopdiag.io.atomic import OutputTransaction

R, duration, mode, where = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3], sys.argv[4]
simulate(team_scenario(R, duration=0.2))  # one-time: design, compiled code, first solve
rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
ru0 = resource.getrusage(resource.RUSAGE_SELF)
cpu0 = ru0.ru_utime + ru0.ru_stime
scn = team_scenario(R, duration=duration)
t0 = time.perf_counter()
written = 0
if mode == "stream":
    with OutputTransaction(Path(where) / "run") as tx:
        res = simulate(scn, stream=tx)
        t1 = time.perf_counter()
        m = res.metrics()
        t2 = time.perf_counter()
    written = sum(p.stat().st_size for p in (Path(where) / "run").iterdir())
else:
    res = simulate(scn)
    t1 = time.perf_counter()
    m = res.metrics()
    t2 = time.perf_counter()
ru = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({
    "robots": R, "duration": duration, "mode": mode, "wall": res.wall_time_s,
    "cpu_s": ru.ru_utime + ru.ru_stime - cpu0,
    "total": t1 - t0, "metrics_s": t2 - t1,
    "rmse": m["localization_rmse_m"], "samples": int(res.time.size),
    "rss_peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    "rss_warm_mb": rss0 / 1024, "written_mb": written / 1e6,
}))
"""


def run_case(R: int, duration: float, mode: str) -> dict[str, object]:
    """One case in a fresh interpreter; returns its JSON record."""
    with tempfile.TemporaryDirectory(prefix="bench-stream-") as where:
        cmd = [sys.executable, "-c", CHILD, str(R), str(duration), mode, where]
        out = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"{R} robots {mode} failed:\n{out.stderr}")
    rec: dict[str, object] = json.loads(out.stdout.strip().splitlines()[-1])
    return rec


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2000 robots x 10 s, both ways")
    ap.add_argument("--robots", type=int, default=None)
    ap.add_argument("--duration", type=float, default=100.0)
    ap.add_argument("--modes", default="memory,stream")
    a = ap.parse_args()
    if a.robots is not None:
        cases = [(a.robots, a.duration, m) for m in a.modes.split(",")]
    elif a.quick:
        cases = [(2000, 10.0, "memory"), (2000, 10.0, "stream")]
    else:
        cases = [(1000, 100.0, "memory"), (1000, 100.0, "stream"), (10_000, 100.0, "stream")]
    print(f"{'robots':>7}{'sim s':>7}{'mode':>8}{'run s':>9}{'CPU s':>8}{'metrics s':>10}"
          f"{'peak RSS MB':>13}{'warm MB':>9}{'written MB':>12}{'RMSE m':>9}", flush=True)
    peaks: dict[tuple[int, float, str], float] = {}
    for R, dur, mode in cases:
        r = run_case(R, dur, mode)
        peaks[(R, dur, mode)] = float(r["rss_peak_mb"])  # type: ignore[arg-type]
        print(f"{R:>7}{dur:>7g}{mode:>8}{float(r['wall']):>9.1f}"  # type: ignore[arg-type]
              f"{float(r['cpu_s']):>8.1f}"  # type: ignore[arg-type]
              f"{float(r['metrics_s']):>10.1f}{float(r['rss_peak_mb']):>13.0f}"  # type: ignore[arg-type]
              f"{float(r['rss_warm_mb']):>9.0f}{float(r['written_mb']):>12.0f}"  # type: ignore[arg-type]
              f"{float(r['rmse']):>9.4f}", flush=True)  # type: ignore[arg-type]
    for (R, dur, mode), peak in peaks.items():
        if mode == "stream" and (R, dur, "memory") in peaks:
            print(f"{R} robots x {dur:g} s: peak RSS streamed / in memory = "
                  f"{peak / peaks[(R, dur, 'memory')]:.2f}")


if __name__ == "__main__":
    main()
