"""Localization integrity on the wide layout family of the third independent review.

3-6 anchors anywhere in a field of side L (5, 50 or 500 m), 2-12 robots uniform over the
field grown by a tenth on every side (some outside the anchors' hull), a range only
between nodes within 0.7 L of each other, sigma = 0.01-0.3 m absolute with sigma at most
0.02 L, 100 solves per layout and sigma from the default start (docs/paper-notes.md L17).
Layouts the problem refuses (collinear anchors, not localizable) are counted and skipped.
Counts, as ``bench_integrity.py``: of the robot positions more than 10 sigma off, the
fraction ``trusted = False`` (target >= 99.9 %); of those within 3 sigma, the fraction
``trusted = True`` (target >= 97 %); and the time of the solves.

Run: ``python benchmarks/bench_integrity_wide.py [--seeds 1-6] [--layouts 60]``.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from coopdiag.cooperation.localization import LocalizationProblem
from coopdiag.errors import CoopdiagError, LocalizabilityWarning

SIGMAS = (0.01, 0.03, 0.1, 0.3)
TRIALS = 100


def layout(seed: int, index: int) -> tuple[np.random.Generator, float, np.ndarray,
                                             np.ndarray, np.ndarray]:
    """Layout ``index`` of seed ``seed``: the generator (for the noise), L, A, X, pairs."""
    rng = np.random.default_rng(1000 * seed + index)
    L = (5.0, 50.0, 500.0)[index % 3]
    a = int(rng.integers(3, 7))
    k = int(rng.integers(2, 13))
    A = rng.uniform(0, L, (a, 2))
    X = rng.uniform(-0.1 * L, 1.1 * L, (k, 2))
    nodes = np.vstack([A, X])
    n = a + k
    P = np.array([(i, j) for i in range(n) for j in range(max(i + 1, a), n)
                  if np.hypot(*(nodes[i] - nodes[j])) <= 0.7 * L], dtype=np.intp)
    return rng, L, A, X, P


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1-6", help="seed range, e.g. 1-6")
    ap.add_argument("--layouts", type=int, default=60, help="layouts per seed")
    args = ap.parse_args()
    lo, _, hi = args.seeds.partition("-")
    seeds = range(int(lo), int(hi or lo) + 1)
    warnings.simplefilter("ignore", LocalizabilityWarning)
    by_sigma: dict[float, np.ndarray] = {s: np.zeros(4, dtype=np.int64) for s in SIGMAS}
    refused = 0
    t_solve = 0.0
    for seed in seeds:
        for index in range(args.layouts):
            rng, L, A, X, P = layout(seed, index)
            nodes = np.vstack([A, X])
            try:
                prob = LocalizationProblem(A, P, X.shape[0])
            except CoopdiagError:
                refused += 1
                continue
            d = np.hypot(*(nodes[P[:, 0]] - nodes[P[:, 1]]).T)
            for s in SIGMAS:
                if s > 0.02 * L:
                    continue
                D = np.abs(d + s * rng.standard_normal((TRIALS, P.shape[0])))
                t0 = time.perf_counter()
                res = prob.solve(D, sigma=s)
                t_solve += time.perf_counter() - t0
                err = np.hypot(*(res.positions - X).transpose(2, 0, 1))
                far = ~(err <= 10 * s)  # NaN (unlocalizable) counts as far
                near = err <= 3 * s
                by_sigma[s] += [far.sum(), (far & ~res.trusted).sum(), near.sum(),
                                (near & res.trusted).sum()]
    print(f"seeds {args.seeds}, {args.layouts} layouts each ({refused} refused), "
          f"{TRIALS} solves per layout and sigma")
    for s, c in by_sigma.items():
        print(f"  sigma {s:4.2f}: far untrusted {c[1]} / {c[0]} = {c[1] / max(c[0], 1):.3%}, "
              f"accurate trusted {c[3]} / {c[2]} = {c[3] / max(c[2], 1):.2%}")
    c = sum(by_sigma.values())
    print(f"all: far untrusted {c[1]} / {c[0]} = {c[1] / max(c[0], 1):.3%} (target 99.9 %), "
          f"accurate trusted {c[3] / max(c[2], 1):.2%} (target 97 %); solves {t_solve:.1f} s")


if __name__ == "__main__":
    main()
