"""Localization integrity: are wrong fixes flagged, are right ones trusted, at what cost?

For random well-posed layouts and near-collinear layouts (docs/paper-notes.md,
"Localization integrity"), at range noise sigma = 0.01-0.3 m, from the default start
(trilateration), counts

* of the robot positions more than 10 sigma from the truth, the fraction with
  ``trusted = False`` (target >= 99.9 %);
* of the others (within 10 sigma), the fraction with ``trusted = True`` (target >= 97 %);
* the time of the integrity checks against the time of the solve in the same run
  (target <= 30 %; the solve alone is the time of ``solve(recover=False)`` minus the
  checks' time, measured apart on the same solutions), and the time with recovery.

``--review``: the layouts of the last independent review instead (3-5 anchors, 2-10
robots, the same square and range limit, 50 solves per layout and sigma unless
``--trials``); ``--starts N``: also N random restarts per problem
(``solve(starts=N)``); ``--no-sigma``: solve without sigma (the noise is then estimated
from each batch); ``--dropout F``: each range is missing (NaN) with probability F;
``--hetero``: each pair's sigma is drawn log-uniform over [s/5, 3 s] (a robot is "far"
beyond 10 times the largest sigma of its pairs). The near-beacon column counts accurate
robots within 0.1 m of an anchor and how many of them are ``not_converged``.

Run: ``python benchmarks/bench_integrity.py [--quick] [--review] [--layouts L]
[--trials T] [--starts N] [--no-sigma] [--dropout F] [--hetero] [--seed S]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from coopdiag.analysis.localizability import localizability
from coopdiag.cooperation import integrity
from coopdiag.cooperation.localization import LocalizationProblem, crlb
from coopdiag.errors import CoopdiagError

SIGMAS = (0.01, 0.03, 0.1, 0.3)


def random_layout(
    rng: np.random.Generator, anchors: tuple[int, int] = (4, 6), robots: tuple[int, int] = (3, 7)
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """4-6 anchors and 3-7 robots in a 10 m square, ranges within 7 m (localizable)."""
    while True:
        a = int(rng.integers(anchors[0], anchors[1] + 1))
        k = int(rng.integers(robots[0], robots[1] + 1))
        A = rng.uniform(0, 10, (a, 2))
        X = rng.uniform(0, 10, (k, 2))
        nodes = np.vstack([A, X])
        pairs = [(i, a + r) for r in range(k) for i in range(a + r)]
        P = np.array([p for p in pairs
                      if np.hypot(*(nodes[p[0]] - nodes[p[1]])) <= 7.0], dtype=np.intp)
        try:
            LocalizationProblem(A, P, k)
        except CoopdiagError:
            continue
        return A, P, X


def collinear_layouts() -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The review's mirror layout and robots whose partners are nearly collinear."""
    out = []
    A = np.array([[0.0, 0.0], [5.0, 1e-4], [10.0, 0.0]])
    out.append((A, np.array([[0, 3], [1, 3], [2, 3]]), np.array([[5.0, 4.0]])))
    out.append((A, np.array([[0, 3], [1, 3], [2, 3], [0, 4], [1, 4], [2, 4], [3, 4]]),
                np.array([[3.0, 2.0], [7.0, -3.0]])))
    # robot 1 ranges robot 0 and two anchors, all three nearly on the line y = 0
    A2 = np.array([[0.0, 0.0], [10.0, 0.02], [5.0, 8.0], [0.0, 8.0]])
    P2 = np.array([[0, 4], [1, 4], [2, 4], [3, 4], [0, 5], [1, 5], [4, 5]])
    out.append((A2, P2, np.array([[5.0, -0.05], [6.0, 3.0]])))
    return out


def run(n_layouts: int, n_trials: int, seed: int, review: bool = False, starts: int = 0,
        use_sigma: bool = True, dropout: float = 0.0, hetero: bool = False) -> None:
    rng = np.random.default_rng(seed)
    layouts = []
    for _ in range(n_layouts):
        A, P, X = random_layout(rng, (3, 5), (2, 10)) if review else random_layout(rng)
        # well posed: generically globally rigid and every robot's CRLB within max_dop
        good = bool(localizability(A, X.shape[0], P).globally_unique) and bool(
            np.all(crlb(A, X, P, 1.0) <= integrity.MAX_DOP))
        layouts.append(("random" if good else "ill-posed", (A, P, X)))
    if not review:
        layouts += [("collinear", lay) for lay in collinear_layouts()]
    # load the compiled code before timing
    A, P, X = layouts[0][1]
    LocalizationProblem(A, P, X.shape[0]).solve(np.ones((1, P.shape[0])), sigma=0.1)
    tot: dict[tuple[str, float], np.ndarray] = {}
    t_solve = t_check = t_rec = 0.0
    n_rec = n_prob = 0
    for kind, (A, P, X) in layouts:
        k = X.shape[0]
        prob = LocalizationProblem(A, P, k)
        nodes = np.vstack([A, X])
        true_d = np.hypot(*(nodes[P[:, 0]] - nodes[P[:, 1]]).T)
        for s in SIGMAS:
            sig = (np.exp(rng.uniform(np.log(s / 5), np.log(3 * s), P.shape[0])) if hetero
                   else np.full(P.shape[0], s))
            D = np.abs(true_d + sig * rng.standard_normal((n_trials, P.shape[0])))
            if dropout:
                D[rng.random(D.shape) < dropout] = np.nan
            # a robot's reference sigma: the largest of its pairs' (s without --hetero)
            s_ref = np.array([sig[(A.shape[0] + r == P).any(axis=1)].max(initial=0.0)
                              for r in range(k)])
            s_arg = sig if hetero else s
            t0 = time.perf_counter()
            res0 = prob.solve(D, sigma=s_arg, recover=False)  # solve + checks
            t1 = time.perf_counter()
            # the checks alone, on the same solutions (timed apart from the solve)
            Xs = np.where(res0.unlocalizable[..., None], 0.0, res0.positions)
            W = (~np.isnan(D)).astype(np.float64)  # dropouts weigh 0
            Dc = np.where(W > 0.0, D, 0.0)
            t2 = time.perf_counter()
            integrity.check(prob, Xs, Dc, W, res0.unlocalizable, res0.tolerance_met,
                            sig, integrity.FALSE_ALARM, integrity.MAX_DOP,
                            1e-10, None)
            t3 = time.perf_counter()
            more = {"starts": starts, "seed": seed} if starts else {}  # older code: none
            res = prob.solve(D, sigma=s_arg if use_sigma else None, **more)
            t4 = time.perf_counter()
            t_solve += (t1 - t0) - (t3 - t2)  # the solve alone
            t_check += t3 - t2
            t_rec += t4 - t3
            n_rec += int(res.recovered.sum())
            n_prob += n_trials
            err = np.hypot(*(res.positions - X).transpose(2, 0, 1))
            far = ~(err <= 10 * s_ref)  # NaN (unlocalizable) counts as far
            nb = (~far) & (np.hypot(*(X[:, None] - A[None]).transpose(2, 0, 1)).min(1)
                           < 0.1)[None, :]
            c = np.array([np.sum(far), np.sum(far & ~res.trusted), np.sum(~far),
                          np.sum(~far & res.trusted),
                          *(np.bincount(res.status.ravel(), minlength=5)),
                          np.sum(nb), np.sum(nb & (res.status == integrity.NOT_CONVERGED))])
            tot[(kind, s)] = tot.get((kind, s), 0) + c
    print(f"{'layouts':>10} {'sigma':>6} {'far':>7} {'far untrusted':>14} {'near':>8} "
          f"{'near trusted':>13}  status counts {integrity.STATUS_NAMES}")
    for (kind, s), c in sorted(tot.items()):
        fu = c[1] / c[0] if c[0] else float("nan")
        nt = c[3] / c[2] if c[2] else float("nan")
        print(f"{kind:>10} {s:6.2f} {c[0]:7d} {fu:14.4%} {c[2]:8d} {nt:13.4%}  "
              f"{c[4:9].tolist()}  near-beacon {c[10]}/{c[9]} not_converged")
    allc = sum(c for (kind, _), c in tot.items() if kind == "random")
    print("well-posed random layouts:", end=" ")
    print(f"all: far untrusted {allc[1] / max(allc[0], 1):.4%} of {allc[0]}, near trusted "
          f"{allc[3] / max(allc[2], 1):.4%} of {allc[2]}, near-beacon not_converged "
          f"{allc[10]} of {allc[9]}")
    print(f"solve {t_solve:.3f} s, checks {t_check:.3f} s ({t_check / t_solve:.1%} of the "
          f"solve); solve + checks + recovery {t_rec:.3f} s; {n_rec} of {n_prob} problems "
          "recovered")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="few layouts and trials")
    ap.add_argument("--review", action="store_true", help="the review's layouts")
    ap.add_argument("--layouts", type=int, help="number of random layouts")
    ap.add_argument("--trials", type=int, help="solves per layout and sigma")
    ap.add_argument("--starts", type=int, default=0, help="random restarts per problem")
    ap.add_argument("--no-sigma", action="store_true", help="solve without sigma")
    ap.add_argument("--dropout", type=float, default=0.0, help="probability of a NaN range")
    ap.add_argument("--hetero", action="store_true", help="per-pair sigma in [s/5, 3 s]")
    ap.add_argument("--seed", type=int, default=20261216)
    args = ap.parse_args()
    n_lay, n_tr = (8, 400) if args.quick else (40, 2000)
    if args.review:
        n_lay, n_tr = (100, 50)
    run(args.layouts or n_lay, args.trials or n_tr, args.seed, args.review, args.starts,
        not args.no_sigma, args.dropout, args.hetero)


if __name__ == "__main__":
    main()
