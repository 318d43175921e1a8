"""Benchmark: the asynchronous team filter vs its posterior CRLB, real time, and GTSAM iSAM2.

Run: ``.venv/bin/python benchmarks/bench_fusion.py`` (``--quick`` for a smoke run).

Logs come from :func:`coopdiag.fusion.synthetic_team_log` (seeded): robots on circles, the
paper's beacons (0, 0), (5, 8), (10, 0), TDMA ranging (one pair per slot, robot-beacon and
robot-robot), range model ``1.05 * true + offset`` per robot radio, sigma = 0.1 m, odometry
at 50 Hz with white noise, a 2 % velocity scale error and a drifting yaw-rate bias.

1. **Accuracy** (target: position RMSE within 10 % of the CRLB, scale to 0.5 %): the filter
   with the generator's true noise densities, RMSE over t > 20 s and all robots against
   ``sqrt(mean CRLB^2)`` of :func:`coopdiag.fusion.fusion_crlb` on the same log, for the
   Huber loss (default) and no robust loss; 3 robots (30 slots/s) and 10 robots
   (100 slots/s).
2. **Speed** (target: >= 20x real time): a 10-robot log, 10 Hz ranging per robot, 50 Hz
   odometry, 100 Hz IMU; time of ``fuse`` after a warm-up (compilation excluded, it is
   cached on disk).
3. **GTSAM** (only if ``import gtsam`` works, the ``[bench]`` extra): iSAM2 on the same
   logs: one ``Pose2`` per robot per range it takes part in, ``BetweenFactorPose2`` from the
   logged odometry pose (noise from the same densities), ``RangeFactor2D`` to beacons
   (``Point2`` pinned by a 1e-6 m prior) and ``RangeFactorPose2`` between robots, Huber
   noise model (k = 2, as the filter), the first pose of each robot from the filter's own
   initialization (same start). One ``ISAM2.update`` per range; the causal estimate is the
   new pose right after its update, the smoothed one the final estimate. Two runs: raw
   ranges (GTSAM has no scale/offset state) and ranges corrected with the true calibration
   (an oracle). Printed: RMSE and microseconds per range update (graph building included),
   vs the filter's total time per range (odometry propagation included).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from typing import Any

import numpy as np

from coopdiag.fusion import (
    FusionOptions,
    TeamLog,
    fuse,
    fusion_crlb,
    synthetic_team_log,
    truth_on_grid,
)
from coopdiag.fusion.estimator import _inits
from coopdiag.fusion.events import build_events, output_grid

DT_ODOM = 1.0 / 50.0
TRUE = FusionOptions(
    odom_velocity_noise=0.02 * np.sqrt(DT_ODOM),
    odom_yaw_rate_noise=0.02 * np.sqrt(DT_ODOM),
    yaw_rate_bias_walk=0.0005,
    velocity_scale_walk=1e-6,
)
T_SKIP = 20.0


def _rmse_filter(log: TeamLog, res: Any, smoothed: bool = False) -> float:
    truth = truth_on_grid(log, res.time)
    sel = res.time > T_SKIP
    e = (res.pose if smoothed else res.pose_causal)[sel, :, :2] - truth[sel, :, :2]
    return float(np.sqrt(np.nanmean(np.sum(e**2, axis=-1))))


def accuracy(n_robots: int, seeds: int, duration: float) -> None:
    slot = 10.0 * n_robots
    print(f"\n== accuracy: {n_robots} robots, {duration:.0f} s, {slot:.0f} slots/s, {seeds} seeds")
    rows: dict[str, list[float]] = {"huber": [], "none": [], "crlb": [], "scale": [], "sm": []}
    for seed in range(seeds):
        log, tr = synthetic_team_log(n_robots, duration, seed=seed, slot_rate=slot)
        cr = fusion_crlb(
            log,
            TRUE,
            scale=tr.scale,
            offset=tr.offset,
            velocity_scale=tr.velocity_scale,
            yaw_rate_bias=tr.yaw_rate_bias.mean(axis=0),
        )
        sel = cr.time > T_SKIP
        rows["crlb"].append(float(np.mean(cr.position[sel] ** 2)))
        for loss in ("huber", "none"):
            res = fuse(log, replace(TRUE, loss=loss))
            rows[loss].append(_rmse_filter(log, res) ** 2)
            if loss == "huber":
                rows["sm"].append(_rmse_filter(log, res, smoothed=True) ** 2)
                sc = [c.value for c in res.calibration if c.name.startswith("scale/")]
                rows["scale"].append(float(np.max(np.abs(np.array(sc) - 1.05))))
    bound = np.sqrt(np.mean(rows["crlb"]))
    for loss in ("huber", "none"):
        rm = np.sqrt(np.mean(rows[loss]))
        print(f"  loss={loss:5s}: RMSE {rm:.4f} m, CRLB {bound:.4f} m, ratio {rm / bound:.3f}")
    sm = np.sqrt(np.mean(rows["sm"]))
    print(f"  fixed-lag smoother (2 s, Huber): RMSE {sm:.4f} m (below the causal bound)")
    print(f"  scale error: max over robots and seeds {max(rows['scale']) * 100:.2f} %")


def speed(duration: float) -> None:
    print(f"\n== speed: 10 robots, {duration:.0f} s, 10 Hz ranging/robot, 50 Hz odom, 100 Hz IMU")
    fuse(synthetic_team_log(2, 10.0, seed=0, imu_rate=100.0)[0])  # warm-up (cached compile)
    t0 = time.perf_counter()
    log, _ = synthetic_team_log(10, duration, seed=1, slot_rate=100.0, imu_rate=100.0)
    t_gen = time.perf_counter() - t0
    n_msg = len(log.ranges) + sum(
        s.odometry.t.size + s.imu.t.size for s in log.streams if s.odometry and s.imu
    )
    print(f"  messages {n_msg}, generation {t_gen:.2f} s")
    for lag in (0.0, 2.0):
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            res = fuse(log, FusionOptions(smoother_lag=lag))
            best = min(best, time.perf_counter() - t0)
        print(
            f"  smoother_lag={lag:.0f} s: fuse {best:.3f} s (best of 3), "
            f"{duration / best:.0f}x real time, {best / n_msg * 1e6:.2f} us/message, "
            f"{best / len(log.ranges) * 1e6:.1f} us/range (all work included); "
            f"RMSE {res.consistency['position_rmse']:.3f} m"
        )


def _gtsam(log: TeamLog, opt: FusionOptions, ranges: np.ndarray) -> tuple[float, float, float]:
    """iSAM2 on the log (see the module notes): causal RMSE, smoothed RMSE, us/update."""
    import gtsam

    nb, R = log.n_beacons, log.n_robots
    ev, _ = build_events(log, opt, output_grid(log, 0.1))
    inits, _ = _inits(log, ev, opt)
    odo = []
    for s in log.streams:
        assert s.odometry is not None
        o = s.odometry
        odo.append((o.t, o.pose[:, 0], o.pose[:, 1], np.unwrap(o.pose[:, 2])))

    def odom_pose(r: int, t: float) -> Any:
        tt, x, y, th = odo[r]
        return gtsam.Pose2(np.interp(t, tt, x), np.interp(t, tt, y), np.interp(t, tt, th))

    huber = gtsam.noiseModel.mEstimator.Huber.Create(opt.huber_threshold)
    rnoise = gtsam.noiseModel.Robust.Create(huber, gtsam.noiseModel.Isotropic.Sigma(1, opt.sigma))
    isam = gtsam.ISAM2(gtsam.ISAM2Params())
    g = gtsam.NonlinearFactorGraph()
    v = gtsam.Values()
    pin = gtsam.noiseModel.Isotropic.Sigma(2, 1e-6)
    for b in range(nb):
        key = gtsam.symbol("l", b)
        g.add(gtsam.PriorFactorPoint2(key, log.beacons[b], pin))
        v.insert(key, log.beacons[b])
    isam.update(g, v)
    last_key: list[int | None] = [None] * R
    last_t = np.zeros(R)
    count = np.zeros(R, dtype=int)
    est_now: list[Any] = [None] * R
    causal: list[tuple[int, float, float, float]] = []
    keys: list[tuple[int, float, int]] = []
    rg = log.ranges
    n_upd = 0
    t_total = 0.0
    for k in range(len(rg)):
        t = float(rg.t[k])
        ends = [e - nb for e in (int(rg.src[k]), int(rg.dst[k])) if e >= nb]
        if any(inits[r] is None or t <= inits[r].t_init for r in ends):  # type: ignore[union-attr]
            continue
        t0 = time.perf_counter()
        g = gtsam.NonlinearFactorGraph()
        v = gtsam.Values()
        new = {}
        for r in ends:
            key = gtsam.symbol(chr(ord("a") + r), int(count[r]))
            count[r] += 1
            if last_key[r] is None:
                ini = inits[r]
                assert ini is not None
                # the init pose (at t_init) moved to t by odometry, its covariance grown
                rel = odom_pose(r, ini.t_init).between(odom_pose(r, t))
                grow = (t - ini.t_init) * np.diag(
                    [opt.odom_velocity_noise**2] * 2 + [opt.odom_yaw_rate_noise**2]
                )
                P = ini.P[:3, :3] + grow + 1e-6 * np.eye(3)
                pose0 = gtsam.Pose2(*ini.x[:3]).compose(rel)
                g.add(gtsam.PriorFactorPose2(key, pose0, gtsam.noiseModel.Gaussian.Covariance(P)))
                v.insert(key, pose0)
            else:
                dt = t - last_t[r]
                rel = odom_pose(r, last_t[r]).between(odom_pose(r, t))
                sx = opt.odom_velocity_noise * np.sqrt(max(dt, 1e-4))
                sth = opt.odom_yaw_rate_noise * np.sqrt(max(dt, 1e-4)) + 0.01 * dt
                noise = gtsam.noiseModel.Diagonal.Sigmas(np.array([sx, sx, sth]))
                g.add(gtsam.BetweenFactorPose2(last_key[r], key, rel, noise))
                v.insert(key, est_now[r].compose(rel))
            new[r] = key
        a, b = int(rg.src[k]), int(rg.dst[k])
        z = float(ranges[k])
        if a >= nb and b >= nb:
            g.add(gtsam.RangeFactorPose2(new[a - nb], new[b - nb], z, rnoise))
        else:
            rob, bea = (a, b) if a >= nb else (b, a)
            g.add(gtsam.RangeFactor2D(new[rob - nb], gtsam.symbol("l", bea), z, rnoise))
        isam.update(g, v)
        for r, key in new.items():
            est_now[r] = isam.calculateEstimatePose2(key)
            last_key[r], last_t[r] = key, t
        t_total += time.perf_counter() - t0
        n_upd += 1
        for r, key in new.items():
            p = est_now[r]
            causal.append((r, t, p.x(), p.y()))
            keys.append((r, t, key))
    final = isam.calculateEstimate()

    def rmse(rows: list[tuple[int, float, float, float]]) -> float:
        arr = np.array(rows)
        errs = []
        for r in range(R):
            m = (arr[:, 0] == r) & (arr[:, 1] > T_SKIP)
            tr = log.streams[r].truth
            assert tr is not None
            tx = np.interp(arr[m, 1], tr.t, tr.pose[:, 0])
            ty = np.interp(arr[m, 1], tr.t, tr.pose[:, 1])
            errs.append((arr[m, 2] - tx) ** 2 + (arr[m, 3] - ty) ** 2)
        return float(np.sqrt(np.mean(np.concatenate(errs))))

    smooth = []
    for r, t, key in keys:
        p = final.atPose2(key)
        smooth.append((r, t, p.x(), p.y()))
    return rmse(causal), rmse(smooth), t_total / max(n_upd, 1) * 1e6


def gtsam_peer(seeds: int, duration: float) -> None:
    try:
        import gtsam  # noqa: F401
    except ImportError:
        print("\n== GTSAM: not installed (pip install gtsam, the [bench] extra); skipped")
        return
    print(f"\n== GTSAM iSAM2 vs the filter: 3 robots, {duration:.0f} s, {seeds} seeds")
    keys = ("ours", "ours_s", "g_raw", "g_raw_s", "g_or", "g_or_s")
    acc: dict[str, list[float]] = {k: [] for k in keys}
    us: dict[str, list[float]] = {"ours": [], "gtsam": []}
    opt = replace(TRUE, calibration="per_device")
    for seed in range(seeds):
        log, tr = synthetic_team_log(3, duration, seed=100 + seed)
        t0 = time.perf_counter()
        res = fuse(log, opt)
        us["ours"].append((time.perf_counter() - t0) / len(log.ranges) * 1e6)
        acc["ours"].append(_rmse_filter(log, res) ** 2)
        acc["ours_s"].append(_rmse_filter(log, res, smoothed=True) ** 2)
        dev = np.where(log.ranges.src >= 3, log.ranges.src - 3, log.ranges.dst - 3)
        corrected = (log.ranges.range - tr.offset[dev]) / tr.scale[dev]
        for name, z in (("g_raw", log.ranges.range), ("g_or", corrected)):
            c, s, u = _gtsam(log, opt, z)
            acc[name].append(c**2)
            acc[name + "_s"].append(s**2)
            us["gtsam"].append(u)
    r = {k: float(np.sqrt(np.mean(v))) for k, v in acc.items()}
    u_o, u_g = float(np.mean(us["ours"])), float(np.mean(us["gtsam"]))
    print(
        f"  filter (self-calibrating): causal {r['ours']:.4f} m, smoothed (2 s lag) "
        f"{r['ours_s']:.4f} m, {u_o:.1f} us/range"
    )
    print(f"  iSAM2 raw ranges:      causal {r['g_raw']:.4f} m, smoothed {r['g_raw_s']:.4f} m")
    print(f"  iSAM2 oracle-corrected: causal {r['g_or']:.4f} m, smoothed {r['g_or_s']:.4f} m")
    print(f"  iSAM2 {u_g:.0f} us/range update; ratio GTSAM / filter = {u_g / u_o:.0f}x")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small smoke run")
    a = ap.parse_args()
    if a.quick:
        accuracy(3, 4, 120.0)
        accuracy(10, 1, 60.0)
        speed(120.0)
        gtsam_peer(1, 60.0)
    else:
        accuracy(3, 12, 300.0)
        accuracy(10, 3, 300.0)
        speed(600.0)
        gtsam_peer(3, 120.0)


if __name__ == "__main__":
    main()
