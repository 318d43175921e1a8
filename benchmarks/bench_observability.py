"""Observability rank decisions: the orthogonal staircase against the old rank of O.

Run: ``.venv/bin/python benchmarks/bench_observability.py`` (``--quick`` for a smoke run).

Two tables, each row timed in this run for both methods:

* **Teams**: ``LargeScaleSystem.from_team`` of k Omni3 robots at phi_dot = 0 with the
  paper's outputs (truth 4 per robot) and all six states (truth 6 per robot), and with
  the paper's outputs at phi_dot spread over [-2, 2] rad/s (``paper*``: every member
  different, so no staircase is shared), k = 1, 10, 100, 1000 (``--quick``: up to
  100). ``new``: ``global_observability()`` (staircase per decoupled component), its
  wall time and tracemalloc peak. ``old``: the previous method, the SVD rank of
  ``O = [C; C A; ...; C A^(n-1)]`` with the tolerance
  ``max(n p, n) eps ||C|| sum (k+1) ||A||^k``, run only while O fits in 100 MB (100
  robots, paper outputs: O is 864 MB; on a loaded 2-core machine its SVD took 77 s and
  gave rank 0, truth 400).
* **Random systems**: a known system ``[[A11, 0], [A21, A22]]``, ``[C1, 0]`` with
  observable dimension r (pivots in [0.5, 1.5], chains of <= 6 steps), rotated by a random
  orthogonal Q and then put in other units, ``x = diag(10^-2 .. 10^2) Q z``; n = 10 ... 400
  (``--quick``: up to 100), 3 seeds each. ``new`` without and with balancing, ``old``.

Truth comes from the construction; "ok" counts the rows whose rank equals it.
"""

from __future__ import annotations

import argparse
import functools
import platform
import time
import tracemalloc
import warnings
from collections.abc import Callable

import numpy as np
import scipy.linalg

import coopdiag as cd

EPS = float(np.finfo(float).eps)


def old_rank(A: np.ndarray, C: np.ndarray) -> str:
    """Rank of O with the previous default tolerance; 'overflow' / 'skipped' if it fails."""
    n, p = A.shape[0], C.shape[0]
    if n * p * n * 8 > 1e8:
        return "skipped"
    try:
        with np.errstate(over="raise", invalid="raise"):
            O = cd.observability_matrix(A, C)
            nA, nC = float(np.linalg.norm(A, 2)), float(np.linalg.norm(C, 2))
            tol = max(n * p, n) * EPS * nC * sum((k + 1) * nA**k for k in range(n))
            s = np.linalg.svd(O, compute_uv=False)
    except (OverflowError, FloatingPointError):
        return "overflow"
    if not np.isfinite(tol):
        return "overflow"
    return str(int(np.sum(s > tol)))


def timed(f: Callable[[], object]) -> tuple[object, float, float]:
    """Result, wall time [s] of f() and tracemalloc peak [MB] of a second, traced call."""
    t0 = time.perf_counter()
    out = f()
    dt = time.perf_counter() - t0
    tracemalloc.start()
    f()
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    return out, dt, peak


def teams(sizes: tuple[int, ...]) -> None:
    """Table 1: Omni3 teams."""
    print("\nteams of Omni3 robots, phi_dot = 0 (paper*: phi_dot spread over [-2, 2], no two "
          "members alike): rank vs truth;\npeak MB: tracemalloc peak of global_observability() "
          "(its validated copies of A and C included, the team's own matrices not)")
    print(f"{'robots':>7} {'outputs':>7} {'states':>7} {'truth':>6} {'new':>6} {'comps':>6} "
          f"{'new [s]':>8} {'peak MB':>8} {'old':>9} {'old [s]':>8}")
    for k in sizes:
        varied = list(np.linspace(-2.0, 2.0, k))
        for label, outputs, per, w in (
            ("paper", "paper", 4, 0.0),
            ("full", "full", 6, 0.0),
            ("paper*", "paper", 4, varied),
        ):
            lss = cd.LargeScaleSystem.from_team([cd.Omni3()] * k, outputs=outputs, phidot=w)
            rep, dt, peak = timed(functools.partial(cd.global_observability, lss))
            assert isinstance(rep, cd.ObservabilityReport)
            t0 = time.perf_counter()
            old = old_rank(lss.A, lss.C)
            dto = time.perf_counter() - t0
            dto_s = f"{dto:8.3f}" if old not in ("skipped", "overflow") else f"{'-':>8}"
            print(f"{k:>7} {label:>7} {6 * k:>7} {per * k:>6} {rep.rank:>6} "
                  f"{rep.n_components:>6} {dt:8.3f} {peak:8.1f} {old:>9} {dto_s}")


def known(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Known system in units-changed rotated coordinates; returns A_x, C_x, r."""
    r = int(rng.integers(1, n))
    p = -(-r // 6)
    sizes: list[int] = []
    while sum(sizes) < r:
        sizes.append(min(p, r - sum(sizes)))
    off = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    Az = np.zeros((n, n))
    A11 = 0.3 * rng.normal(size=(r, r)) / np.sqrt(r) - np.eye(r)
    for i in range(len(sizes)):
        A11[off[i] : off[i + 1], off[i + 1] :] = 0.0
        if i + 1 < len(sizes):
            b = sizes[i + 1]
            A11[off[i] : off[i] + b, off[i + 1] : off[i + 2]] = np.diag(rng.uniform(0.5, 1.5, b))
    Az[:r, :r] = A11
    Az[r:, :r] = rng.normal(size=(n - r, r)) / np.sqrt(n)
    Az[r:, r:] = 0.3 * rng.normal(size=(n - r, n - r)) / np.sqrt(n - r) + 2 * np.eye(n - r)
    Cz = np.zeros((p, n))
    Cz[: sizes[0], : sizes[0]] = np.diag(rng.uniform(0.5, 1.5, sizes[0]))
    Q, R = np.linalg.qr(rng.normal(size=(n, n)))
    Q = Q * np.sign(np.diag(R))
    d = 10.0 ** rng.uniform(-2.0, 2.0, n)
    S, Si = d[:, None] * Q, Q.T / d[None, :]
    return S @ Az @ Si, Cz @ Si, r


def random_systems(sizes: tuple[int, ...], seeds: int) -> None:
    """Table 2: random known systems after a change of units."""
    print("\nrandom known systems, x = diag(10^-2..10^2) Q z: rows with rank = truth")
    print(f"{'n':>5} {'cases':>5} {'new ok':>7} {'bal ok':>7} {'old ok':>7} {'old fails as':>14} "
          f"{'new [s]':>8} {'bal [s]':>8} {'old [s]':>8} {'min margin':>10}")
    for n in sizes:
        ok = [0, 0, 0]
        t = [0.0, 0.0, 0.0]
        fails: set[str] = set()
        margin = np.inf
        for seed in range(seeds):
            A, C, r = known(np.random.default_rng(1000 * n + seed), n)
            for j, bal in enumerate((False, True)):
                t0 = time.perf_counter()
                rep = cd.observability(A, C, balance=bal)
                t[j] += time.perf_counter() - t0
                ok[j] += rep.rank == r
                margin = min(margin, rep.margin)
            t0 = time.perf_counter()
            old = old_rank(A, C)
            t[2] += time.perf_counter() - t0
            if old == str(r):
                ok[2] += 1
            else:
                fails.add(old if not old.isdigit() else f"rank {old}")
        fs = ",".join(sorted(fails)) or "-"
        if len(fs) > 14:
            fs = fs[:11] + "..."
        print(f"{n:>5} {seeds:>5} {ok[0]:>7} {ok[1]:>7} {ok[2]:>7} {fs:>14} "
              f"{t[0] / seeds:8.3f} {t[1] / seeds:8.3f} {t[2] / seeds:8.3f} {margin:10.3g}")


def kalman(sizes: tuple[int, ...]) -> None:
    """Table 3: kalman_decomposition against global_observability, same team, same run."""
    print("\nkalman_decomposition vs global_observability, Omni3 teams, paper outputs, "
          "phi_dot spread over [-2, 2]")
    print(f"{'robots':>7} {'obs [s]':>8} {'kalman [s]':>10} {'ratio':>6} {'kalman peak MB':>15}")
    for k in sizes:
        lss = cd.LargeScaleSystem.from_team(
            [cd.Omni3()] * k, outputs="paper", phidot=list(np.linspace(-2.0, 2.0, k))
        )
        _, dto, _ = timed(functools.partial(cd.global_observability, lss))
        kd, dtk, peak = timed(functools.partial(cd.kalman_decomposition, lss.A, lss.B, lss.C))
        assert isinstance(kd, cd.KalmanDecomposition) and kd.n_observable == 4 * k
        print(f"{k:>7} {dto:8.3f} {dtk:10.3f} {dtk / dto:6.1f} {peak:15.1f}")


def units_team(k: int) -> None:
    """Table 4: k distinct random 6-state members, each in its own state units (10^+-3).

    Every component's gebal scaling is non-uniform, so every unbalanced default decision is
    also run in balanced coordinates (the cross-check of docs/paper-notes.md O8): the
    worst case of its cost. Omni3 teams (table 1) have uniform scaling: no second run.
    """
    rng = np.random.default_rng(3)
    As, Cs = [], []
    for _ in range(k):
        A = rng.normal(size=(6, 6))
        A[:4, 4:] = 0.0
        C = np.hstack([rng.normal(size=(2, 4)), np.zeros((2, 2))])
        d = 10.0 ** rng.uniform(-3.0, 3.0, 6)
        As.append(d[:, None] * A / d[None, :])
        Cs.append(C / d[None, :])
    A = scipy.linalg.block_diag(*As)
    C = scipy.linalg.block_diag(*Cs)
    print(f"\n{k} distinct 6-state members in their own state units (10^+-3), truth {4 * k}: "
          "best of 3 [s]")
    print(f"{'option':>14} {'rank':>6} {'reliable':>8} {'[s]':>8}")
    for label, kw in (("default", {}), ("balance=True", {"balance": True})):
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", cd.ObservabilityWarning)
                rep = cd.observability(A, C, **kw)
            best = min(best, time.perf_counter() - t0)
        print(f"{label:>14} {rep.rank:>6} {rep.reliable!s:>8} {best:8.3f}")


def cross_check_cost(k: int) -> None:
    """Table 5: the balanced cross-check's added work on a team of k distinct Omni3 robots.

    gebal on every component's ``(A, C)`` (the check itself; Omni3's scaling is uniform,
    so no second staircase runs) against the staircases the decision runs anyway.
    """
    from coopdiag.analysis.staircase import (
        balancing,
        coupling_components,
        observability_staircase,
        unit_rows,
    )

    lss = cd.LargeScaleSystem.from_team(
        [cd.Omni3()] * k, outputs="paper", phidot=list(np.linspace(-2.0, 2.0, k))
    )
    A, C = np.asarray(lss.A), np.asarray(lss.C)
    comps = [(A[np.ix_(S, S)], C[np.ix_(R, S)]) for S, R in coupling_components(A, C)]
    g = s = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for a, c in comps:
            balancing(a, unit_rows(c))
        t1 = time.perf_counter()
        for a, c in comps:
            observability_staircase(a, c)
        g, s = min(g, t1 - t0), min(s, time.perf_counter() - t1)
    print(f"\npaper* team of {k}: {len(comps)} components; gebal (the cross-check) {g:.3f} s, "
          f"the staircases {s:.3f} s (best of 3)")


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the tables; return 0."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="teams up to 100, n up to 100")
    ap.add_argument("--teams", action="store_true", help="only the team tables (1000 members)")
    args = ap.parse_args(argv)
    print(
        f"machine: {platform.machine()}, {platform.python_implementation()} "
        f"{platform.python_version()}, numpy {np.__version__}"
    )
    if args.teams:
        teams((1000,))
        units_team(1000)
        cross_check_cost(1000)
        return 0
    teams((1, 10, 100) if args.quick else (1, 10, 100, 1000))
    units_team(100 if args.quick else 1000)
    cross_check_cost(100 if args.quick else 1000)
    random_systems((10, 30, 100) if args.quick else (10, 30, 100, 200, 400), 3)
    kalman((10, 100) if args.quick else (10, 100, 1000))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
