"""Benchmark: ``coopdiag diagnose``'s work on a recorded team log, read + fuse + diagnose.

Run: ``.venv/bin/python benchmarks/bench_diagnose.py`` (``--quick``: a 1-minute log).

The log: :func:`coopdiag.fusion.synthetic_team_log` (the generator of
``benchmarks/bench_fusion.py``) with 10 robots (``kinematic-omni``, twist commands) for 10
minutes: odometry at 50 Hz, IMU at 100 Hz, twist commands at 50 Hz, TDMA ranging at 100
slots/s for the team (10 Hz per robot), written once as a rosbag2 (MCAP) with
:func:`coopdiag.io.logs.bag_writer.write_team_bag` (the writer of ``bench_logs.py``; not
timed). On one core (the process is pinned to one CPU, numba/BLAS threads set to 1), after a
warm-up on a small log (kernel compilation or cache load, the observer design, which is
cached per process and reported separately), the three stages are timed, best of
``--repeats``:

1. ``read_log`` (bag -> TeamLog);
2. ``fuse`` (the team EKF with the 2 s fixed-lag smoother, 0.1 s grid);
3. ``diagnose_log`` (observers of all robots on the 0.1 s grid, residuals, thresholds,
   per-actuator alarms, findings).

The target (issue 9) is a realtime factor (log duration / total) of at least 20.
"""

from __future__ import annotations

import os

for _v in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import shutil  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

from coopdiag.fusion import fuse, synthetic_team_log  # noqa: E402
from coopdiag.fusion.records import TeamLog  # noqa: E402
from coopdiag.io.logs import read_log  # noqa: E402
from coopdiag.io.logs.bag_writer import write_team_bag  # noqa: E402
from coopdiag.logs.pipeline import diagnose_log  # noqa: E402
from coopdiag.logs.team import TeamConfig  # noqa: E402

N_ROBOTS = 10


def _team(n: int, beacons: object) -> TeamConfig:
    robots = [{"name": f"r{k}", "model": "kinematic-omni", "id": k + 1,
               "topics": {"odom": f"/r{k}/odom", "cmd": f"/r{k}/cmd", "imu": f"/r{k}/imu",
                          "ranges": f"/r{k}/uwb", "truth": f"/r{k}/truth"}}
              for k in range(n)]
    bs = [{"id": 101 + i, "x": float(x), "y": float(y)}
          for i, (x, y) in enumerate(beacons)]  # type: ignore[attr-defined]
    return TeamConfig.model_validate({"robots": robots, "beacons": bs,
                                      "ranging": {"sigma": 0.1}})


def _log(n: int, duration: float, seed: int) -> TeamLog:
    log, _ = synthetic_team_log(n, duration, seed=seed, slot_rate=10.0 * n, odom_rate=50.0,
                                imu_rate=100.0, cmd_rate=50.0)
    return log


def _stages(bag: Path, team: TeamConfig) -> tuple[float, float, float, object]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        log = read_log(bag, team)
        t1 = time.perf_counter()
        fusion = fuse(log, team)
        t2 = time.perf_counter()
        diag = diagnose_log(log, team, fusion)
        t3 = time.perf_counter()
    return t1 - t0, t2 - t1, t3 - t2, diag


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a 1-minute log")
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    duration = 60.0 if args.quick else 600.0
    tmp = Path(tempfile.mkdtemp(prefix="bench_diagnose_"))
    try:
        t0 = time.perf_counter()
        log = _log(N_ROBOTS, duration, seed=1)
        team = _team(N_ROBOTS, log.beacons)
        bag = write_team_bag(tmp / "team", log, team)
        n_msg = len(log.ranges) + sum(
            (s.odometry.t.size if s.odometry else 0) + (s.imu.t.size if s.imu else 0)
            + (s.commands.t.size if s.commands else 0) for s in log.streams)
        size = sum(p.stat().st_size for p in bag.iterdir()) / 1e6
        print(f"log: {N_ROBOTS} robots, {duration:g} s, {n_msg} messages, {size:.0f} MB "
              f"(generated and written in {time.perf_counter() - t0:.1f} s)")
        # warm-up: compile / load the kernels and design the observer (cached per process)
        small = _log(2, 30.0, seed=2)
        wbag = write_team_bag(tmp / "warm", small, _team(2, small.beacons))
        t0 = time.perf_counter()
        _stages(wbag, _team(2, small.beacons))
        print(f"warm-up (kernels + observer design, once per process): "
              f"{time.perf_counter() - t0:.2f} s")
        best = None
        for _ in range(args.repeats):
            r, f, d, diag = _stages(bag, team)
            if best is None or r + f + d < sum(best[:3]):
                best = (r, f, d, diag)
        assert best is not None
        r, f, d, diag = best
        total = r + f + d
        m = diag.metrics()  # type: ignore[attr-defined]
        print(f"one core, best of {args.repeats}: read {r:.2f} s + fuse {f:.2f} s + "
              f"diagnose {d:.2f} s = {total:.2f} s -> realtime factor {duration / total:.0f}x "
              f"(target >= 20x); read {duration / r:.0f}x, fuse {duration / f:.0f}x, "
              f"diagnose {duration / d:.0f}x")
        print(f"  diagnosed {m['diagnosed_robots']} robots, findings {len(m['findings'])}, "
              f"fused position RMSE {m['position_estimate_rmse_m']}")
        for e in m["findings"]:  # the log is nominal: a finding is a false alarm
            print(f"  finding (false alarm): {e}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
