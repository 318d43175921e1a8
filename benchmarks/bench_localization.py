"""Benchmark: batched cooperative localization vs the Cramér–Rao bound and vs scipy.

Run: ``.venv/bin/python benchmarks/bench_localization.py`` (``--quick`` for a smoke run).

1. **Accuracy** (target: RMSE within 5 % of the CRLB). Monte-Carlo over noisy ranges for
   the paper's geometry (beacons (0, 0), (5, 8), (10, 0), 3 robots, 12 equations) and for
   random geometries (3 robots with the paper's beacons; 10-robot teams with 4 beacons and
   ranges within 14 m). Ratio = RMSE / sqrt(mean CRLB^2) over all robots.
2. **Speed** (target: batched >= 10x faster per solved problem than
   ``scipy.optimize.least_squares`` with the analytic Jacobian). The same problems and the
   same starts (linearized trilateration) are solved by ``LocalizationProblem.solve`` in one
   batch and by ``least_squares(method="lm")`` in a loop; the accuracy of both against the
   truth is printed (equal accuracy check). Also: the batch-of-1 warm-started call the
   engine makes, and one 1000-robot sparse problem vs ``least_squares`` with a sparse
   Jacobian (``trf`` + ``lsmr``).
3. **GTSAM** peer, only if ``import gtsam`` works (the ``[bench]`` extra): the same problems
   and starts as in 2 (paper geometry and the large team) as a factor graph of
   ``gtsam.RangeFactor2`` (range between two ``Point2`` variables, isotropic Gaussian noise
   sigma), anchors as ``Point2`` values pinned by ``NonlinearEqualityPoint2`` (exactly fixed,
   no prior weight), solved by ``LevenbergMarquardtOptimizer`` and ``GaussNewtonOptimizer``
   (relative/absolute error tolerance 1e-12, at most 50 iterations). The per-problem time
   includes building the graph and the initial ``Values`` from numpy (what a caller pays);
   the optimizer-only time is printed too. Printed: us/problem, RMSE against the truth, the
   max difference to coopdiag's solutions and the ratio GTSAM / coopdiag.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.optimize import least_squares

from coopdiag import LocalizationProblem, crlb, neighbors, paper_pairs, range_pairs_from_adjacency

PAPER_ANCHORS = np.array([[0.0, 0.0], [5.0, 8.0], [10.0, 0.0]])
PAPER_ROBOTS = np.array([[4.0, 1.0], [6.5, 3.0], [2.0, 5.0]])


def ranges(anchors: np.ndarray, X: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """True ranges for robots X of shape (..., k, 2)."""
    lead = X.shape[:-2]
    nodes = np.concatenate([np.broadcast_to(anchors, (*lead, *anchors.shape)), X], axis=-2)
    d = nodes[..., pairs[:, 0], :] - nodes[..., pairs[:, 1], :]
    return np.sqrt(np.sum(d**2, axis=-1))


def scipy_solver(anchors: np.ndarray, pairs: np.ndarray, k: int) -> Callable[..., Any]:
    """least_squares on the range residuals with the analytic Jacobian."""
    a = anchors.shape[0]
    m = pairs.shape[0]
    i, j = pairs[:, 0], pairs[:, 1]
    rows = np.arange(m)

    def geom(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nodes = np.vstack([anchors, x.reshape(k, 2)])
        diff = nodes[i] - nodes[j]
        return diff, np.sqrt(np.sum(diff**2, axis=1))

    def solve(d: np.ndarray, x0: np.ndarray, *, sparse: bool = False) -> np.ndarray:
        def fun(x: np.ndarray) -> np.ndarray:
            return geom(x)[1] - d

        def jac(x: np.ndarray) -> Any:
            diff, dist = geom(x)
            u = diff / dist[:, None]
            if sparse:
                r_, c_, v_ = [], [], []
                for e, s in ((i, 1.0), (j, -1.0)):
                    isr = e >= a
                    for ax in (0, 1):
                        r_.append(rows[isr])
                        c_.append(2 * (e[isr] - a) + ax)
                        v_.append(s * u[isr, ax])
                return sp.csr_matrix(
                    (np.concatenate(v_), (np.concatenate(r_), np.concatenate(c_))),
                    shape=(m, 2 * k),
                )
            J = np.zeros((m, k, 2))
            for e, s in ((i, 1.0), (j, -1.0)):
                isr = e >= a
                J[rows[isr], e[isr] - a] += s * u[isr]
            return J.reshape(m, 2 * k)

        if sparse:
            res = least_squares(fun, x0.ravel(), jac=jac, method="trf", tr_solver="lsmr",
                                xtol=1e-10, ftol=1e-12)
        else:
            res = least_squares(fun, x0.ravel(), jac=jac, method="lm", xtol=1e-10, ftol=1e-12)
        return np.asarray(res.x).reshape(k, 2)

    return solve


def gtsam_solver(gtsam: Any, anchors: np.ndarray, pairs: np.ndarray, k: int, sigma: float,
                 method: str = "lm") -> Callable[..., Any]:
    """One range-only factor graph per call: RangeFactor2 between Point2, anchors pinned.

    ``gtsam`` is the imported module (kept optional). The returned ``solve(d, x0)`` gives
    ``(positions (k, 2), optimizer-only seconds)``.
    """
    a = anchors.shape[0]
    noise = gtsam.noiseModel.Isotropic.Sigma(1, sigma)
    ij = [(int(i), int(j)) for i, j in pairs]
    anchor_pts = [np.asarray(p, dtype=float) for p in anchors]
    if method == "lm":
        params = gtsam.LevenbergMarquardtParams()
        optimizer = gtsam.LevenbergMarquardtOptimizer
    elif method == "gn":
        params = gtsam.GaussNewtonParams()
        optimizer = gtsam.GaussNewtonOptimizer
    else:
        raise ValueError(f"method: expected 'lm' or 'gn', received {method!r}")
    params.setRelativeErrorTol(1e-12)
    params.setAbsoluteErrorTol(1e-12)
    params.setMaxIterations(50)

    def solve(d: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, float]:
        graph = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        for key, p in enumerate(anchor_pts):
            values.insert(key, p)
            graph.add(gtsam.NonlinearEqualityPoint2(key, p))
        for r in range(k):
            values.insert(a + r, np.asarray(x0[r], dtype=float))
        for (i, j), dist in zip(ij, np.asarray(d, dtype=float).tolist(), strict=True):
            graph.add(gtsam.RangeFactor2(i, j, dist, noise))
        t0 = time.perf_counter()
        result = optimizer(graph, values, params).optimize()
        t_opt = time.perf_counter() - t0
        return np.array([result.atPoint2(a + r) for r in range(k)]), t_opt

    return solve


def rmse_ratio(prob: LocalizationProblem, X: np.ndarray, sigma: float, n: int,
               rng: np.random.Generator) -> tuple[float, float, float]:
    """Monte-Carlo RMSE, CRLB and their ratio for one geometry."""
    d = ranges(prob.anchors, X, prob.pairs)
    D = np.maximum(d + sigma * rng.standard_normal((n, d.size)), 0.0)  # a range is >= 0
    res = prob.solve(D, None)
    err = res.positions - X
    ok = res.converged
    rmse = float(np.sqrt(np.mean(np.sum(err[ok] ** 2, axis=-1))))
    bound = float(np.sqrt(np.mean(crlb(prob.anchors, X, prob.pairs, sigma) ** 2)))
    return rmse, bound, rmse / bound


def team_geometry(rng: np.random.Generator, k: int, side: float, radius: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random team in a square with 4 corner beacons; pairs from the neighbour graph."""
    anchors = np.array([[0.0, 0.0], [side, 0.0], [0.0, side], [side, side]])
    while True:
        X = rng.uniform(0.05 * side, 0.95 * side, (k, 2))
        nodes = np.vstack([anchors, X])
        pairs = range_pairs_from_adjacency(neighbors(nodes, radius), 4)
        try:
            LocalizationProblem(anchors, pairs, k)
        except ValueError:
            continue
        return anchors, X, pairs


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the tables."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes (smoke run)")
    args = ap.parse_args(argv)
    quick = args.quick
    rng = np.random.default_rng(2017)
    n_mc = 2000 if quick else 20000
    pairs = paper_pairs()
    paper = LocalizationProblem(PAPER_ANCHORS, pairs)

    # ------------------------------------------------------------------ accuracy
    print("\n== Accuracy: Monte-Carlo RMSE vs Cramér–Rao bound (target ratio within 5 %)")
    print(f"{'geometry':44s} {'sigma':>6s} {'trials':>7s} {'RMSE m':>9s} {'CRLB m':>9s} "
          f"{'ratio':>6s}")
    rows: list[tuple[str, float, int, float, float, float]] = []
    for sigma in (0.05, 0.01):
        r = rmse_ratio(paper, PAPER_ROBOTS, sigma, n_mc, rng)
        rows.append(("paper (3 beacons, 3 robots, 12 eq.)", sigma, n_mc, *r))
    n_geo = 5 if quick else 20
    for sigma in (0.05,):
        rm, bd = [], []
        for _ in range(n_geo):
            X = rng.uniform(0.5, 9.5, (3, 2))
            r = rmse_ratio(paper, X, sigma, n_mc // 4, rng)
            rm.append(r[0] ** 2)
            bd.append(r[1] ** 2)
        rows.append((f"random, paper beacons ({n_geo} layouts)", sigma, n_mc // 4 * n_geo,
                     float(np.sqrt(np.mean(rm))), float(np.sqrt(np.mean(bd))),
                     float(np.sqrt(np.mean(rm) / np.mean(bd)))))
        rm, bd = [], []
        for _ in range(max(n_geo // 4, 2)):
            anchors, X, tp = team_geometry(rng, 10, 20.0, 14.0)
            prob = LocalizationProblem(anchors, tp, 10)
            r = rmse_ratio(prob, X, sigma, n_mc // 4, rng)
            rm.append(r[0] ** 2)
            bd.append(r[1] ** 2)
        rows.append((f"random 10-robot teams, 4 beacons ({len(rm)})", sigma,
                     n_mc // 4 * len(rm), float(np.sqrt(np.mean(rm))),
                     float(np.sqrt(np.mean(bd))), float(np.sqrt(np.mean(rm) / np.mean(bd)))))
    for name, sigma, n, rmse, bound, ratio in rows:
        print(f"{name:44s} {sigma:6.3f} {n:7d} {rmse:9.5f} {bound:9.5f} {ratio:6.3f}")

    # ------------------------------------------------------------------ speed
    print("\n== Speed: same problems, same starts (trilateration), paper geometry, sigma 0.05")
    B = 2000 if quick else 10000
    n_scipy = 300 if quick else 1000
    Xs = rng.uniform(0.5, 9.5, (B, 3, 2))
    D = np.maximum(ranges(PAPER_ANCHORS, Xs, pairs) + 0.05 * rng.standard_normal((B, 12)), 0.0)
    X0 = paper.initial_guess(D)
    paper.solve(D[:10], X0[:10])  # warm-up
    t0 = time.perf_counter()
    ours = paper.solve(D, X0)
    t_batch = (time.perf_counter() - t0) / B
    t0 = time.perf_counter()
    ours1 = paper.solve(D, X0, two_phase=False, covariance=False)
    t_batch1 = (time.perf_counter() - t0) / B
    solve_sp = scipy_solver(PAPER_ANCHORS, pairs, 3)
    t0 = time.perf_counter()
    ref = np.stack([solve_sp(D[b], X0[b]) for b in range(n_scipy)])
    t_scipy = (time.perf_counter() - t0) / n_scipy
    # warm-started batch-of-1 calls, as the engine makes them
    n1 = 300 if quick else 2000
    t0 = time.perf_counter()
    for b in range(n1):
        paper.solve(D[b], Xs[b], two_phase=False, covariance=False)
    t_one = (time.perf_counter() - t0) / n1
    t0 = time.perf_counter()
    for b in range(n1 // 4):
        solve_sp(D[b], Xs[b])
    t_one_sp = (time.perf_counter() - t0) / (n1 // 4)

    def acc(P: np.ndarray, X: np.ndarray) -> float:
        return float(np.sqrt(np.nanmean(np.sum((P - X) ** 2, axis=-1))))

    diff = float(np.nanmax(np.abs(ours.positions[:n_scipy] - ref)))
    common = (f"RMSE on the {n_scipy} common problems: coopdiag "
              f"{acc(ours.positions[:n_scipy], Xs[:n_scipy]):.6f} m, scipy "
              f"{acc(ref, Xs[:n_scipy]):.6f} m")
    print(f"{'solver':52s} {'us/problem':>11s} {'RMSE m':>9s} {'converged':>9s}")
    print(f"{'coopdiag batched (two-phase, covariance)':52s} {t_batch * 1e6:11.1f} "
          f"{acc(ours.positions, Xs):9.5f} {ours.converged.mean():9.4f}")
    print(f"{'coopdiag batched (range phase only, no covariance)':52s} {t_batch1 * 1e6:11.1f} "
          f"{acc(ours1.positions, Xs):9.5f} {ours1.converged.mean():9.4f}")
    print(f"{'scipy least_squares lm, analytic J, looped':52s} {t_scipy * 1e6:11.1f} "
          f"{acc(ref, Xs[:n_scipy]):9.5f} {'':>9s}")
    print(f"{'coopdiag batch-of-1, warm start (engine call)':52s} {t_one * 1e6:11.1f}")
    print(f"{'scipy least_squares lm, warm start, one call':52s} {t_one_sp * 1e6:11.1f}")
    print(f"max |coopdiag - scipy| over the {n_scipy} common problems: {diff:.2e} m; {common}")
    print(f"ratio scipy / coopdiag batched: {t_scipy / t_batch:.1f}x (two-phase), "
          f"{t_scipy / t_batch1:.1f}x (range phase only); batch-of-1 warm: "
          f"{t_one_sp / t_one:.1f}x")

    # ------------------------------------------------------------------ large sparse team
    k_big = 300 if quick else 1000
    side = 10.0 * np.sqrt(k_big)
    anchors = np.array([[0.0, 0.0], [side, 0.0], [0.0, side], [side, side],
                        [side / 2, side / 2]])
    Xb = rng.uniform(0.0, side, (k_big, 2))
    nodes = np.vstack([anchors, Xb])
    # robots range to neighbours within 25 m; every robot also ranges to the 5 beacons
    adj = sp.lil_matrix(neighbors(nodes, 25.0, sparse=True))
    adj[:5, 5:] = True
    pb = range_pairs_from_adjacency(adj.tocsr(), 5)
    big = LocalizationProblem(anchors, pb, k_big)
    Db = np.maximum(ranges(anchors, Xb, pb) + 0.05 * rng.standard_normal(pb.shape[0]), 0.0)
    x0b = Xb + rng.normal(0, 0.5, Xb.shape)
    t0 = time.perf_counter()
    rb = big.solve(Db, x0b)
    t_big = time.perf_counter() - t0
    solve_big = scipy_solver(anchors, pb, k_big)
    t0 = time.perf_counter()
    refb = solve_big(Db, x0b, sparse=True)
    t_big_sp = time.perf_counter() - t0
    print(f"\n== Large team: {k_big} robots, {pb.shape[0]} ranges, one problem "
          f"(solver {big.solver})")
    print(f"coopdiag sparse GN: {t_big * 1e3:8.1f} ms, RMSE {acc(rb.positions, Xb):.5f} m, "
          f"converged {bool(rb.converged)}")
    print(f"scipy trf + lsmr  : {t_big_sp * 1e3:8.1f} ms, RMSE {acc(refb, Xb):.5f} m")
    print(f"ratio scipy / coopdiag: {t_big_sp / t_big:.1f}x; max difference "
          f"{np.nanmax(np.abs(rb.positions - refb)):.2e} m")
    big_it = LocalizationProblem(anchors, pb, k_big, solver="iterative")
    big_it.solve(Db, x0b)  # warm-up (compilation)
    t0 = time.perf_counter()
    ri = big_it.solve(Db, x0b)
    t_it = time.perf_counter() - t0
    print(f"coopdiag iterative (PCG GN): {t_it * 1e3:8.1f} ms, RMSE {acc(ri.positions, Xb):.5f} m, "
          f"converged {bool(ri.converged)}, max difference to scipy "
          f"{np.nanmax(np.abs(ri.positions - refb)):.2e} m; ratio scipy / iterative "
          f"{t_big_sp / t_it:.1f}x")

    # ------------------------------------------------------------------ GTSAM
    try:
        import gtsam
    except ImportError:
        print("\n== GTSAM: skipped (import gtsam failed; install the [bench] extra)")
        return 0
    from importlib.metadata import version

    print(f"\n== GTSAM {version('gtsam')}: RangeFactor2 (Point2-Point2), "
          "anchors NonlinearEqualityPoint2, sigma 0.05, same problems and starts")
    n_gt = n_scipy
    print(f"paper geometry, the {n_gt} common problems of the speed section "
          "(time = build graph + optimize; optimizer-only in brackets)")
    print(f"{'solver':44s} {'us/problem':>11s} {'(opt only)':>11s} {'RMSE m':>9s} "
          f"{'max|d| coopdiag':>15s} {'max|d| scipy':>12s} {'ratio':>7s}")
    print("(max|d| coopdiag over the problems coopdiag reports converged; the others below)")
    conv = np.asarray(ours.converged[:n_gt], dtype=bool)
    far_notes: list[str] = []
    print(f"{'coopdiag batched (two-phase, covariance)':44s} {t_batch * 1e6:11.1f} "
          f"{'':>11s} {acc(ours.positions[:n_gt], Xs[:n_gt]):9.5f}")
    for method, label in (("lm", "LevenbergMarquardt"), ("gn", "GaussNewton")):
        solve_gt = gtsam_solver(gtsam, PAPER_ANCHORS, pairs, 3, 0.05, method)
        solve_gt(D[0], X0[0])  # warm-up
        t0 = time.perf_counter()
        outs = [solve_gt(D[b], X0[b]) for b in range(n_gt)]
        t_gt = (time.perf_counter() - t0) / n_gt
        t_gt_opt = sum(o[1] for o in outs) / n_gt
        gt = np.stack([o[0] for o in outs])
        d_each = np.nanmax(np.abs(gt - ours.positions[:n_gt]), axis=(1, 2))
        d_gt = float(np.max(d_each[conv], initial=0.0))
        far = d_each > 1e-6
        far_notes.append(
            f"{label}: {int(far.sum())} of {n_gt} problems differ from coopdiag by > 1e-6 m "
            f"({int((far & ~conv).sum())} of them flagged not converged by coopdiag; "
            f"{int((~conv).sum())} flagged in all, max difference there "
            f"{np.max(d_each[~conv], initial=0.0):.2e} m)")
        d_sp = float(np.nanmax(np.abs(gt - ref)))
        print(f"{'gtsam ' + label + ', trilateration start':44s} {t_gt * 1e6:11.1f} "
              f"{t_gt_opt * 1e6:11.1f} {acc(gt, Xs[:n_gt]):9.5f} {d_gt:15.2e} {d_sp:12.2e} "
              f"{t_gt / t_batch:6.1f}x")
        t0 = time.perf_counter()
        outs = [solve_gt(D[b], Xs[b]) for b in range(n1 // 4)]
        t_gt1 = (time.perf_counter() - t0) / (n1 // 4)
        print(f"{'gtsam ' + label + ', warm start, one call':44s} {t_gt1 * 1e6:11.1f} "
              f"{sum(o[1] for o in outs) / len(outs) * 1e6:11.1f} {'':>9s} {'':>15s} {'':>12s} "
              f"{t_gt1 / t_one:6.1f}x")
    for note in far_notes:
        print(note)
    print("ratio = GTSAM / coopdiag: batched two-phase for the trilateration start, "
          "batch-of-1 warm start for the warm rows")
    print(f"large team ({k_big} robots, {pb.shape[0]} ranges, one problem, same start):")
    for method, label in (("lm", "LevenbergMarquardt"), ("gn", "GaussNewton")):
        solve_gt = gtsam_solver(gtsam, anchors, pb, k_big, 0.05, method)
        t0 = time.perf_counter()
        gtb, t_opt_b = solve_gt(Db, x0b)
        t_gtb = time.perf_counter() - t0
        print(f"gtsam {label:18s}: {t_gtb * 1e3:8.1f} ms (optimize {t_opt_b * 1e3:.1f} ms), "
              f"RMSE {acc(gtb, Xb):.5f} m, max |gtsam - coopdiag| "
              f"{np.nanmax(np.abs(gtb - rb.positions)):.2e} m, ratio GTSAM / coopdiag "
              f"{t_gtb / t_big:.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
