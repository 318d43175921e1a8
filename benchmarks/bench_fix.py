"""Cost of one warm-started 3-robot fix (the engine's call: a batch of 1, with sigma).

Prints the best of 9 repeats of 300 calls (CPU time). Run it against two checkouts to
compare (``PYTHONPATH=<checkout>/src python benchmarks/bench_fix.py``); without
``sigma`` support (code before the integrity checks) it times the plain solve.
"""

from __future__ import annotations

import time
import timeit

import numpy as np

from coopdiag.cooperation.localization import LocalizationProblem


def main() -> None:
    A = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]])
    R = 3
    pairs = [(i, 4 + r) for i in range(4) for r in range(R)]
    pairs += [(4 + r, 4 + q) for r in range(R) for q in range(r + 1, R)]
    P = np.array(pairs)
    prob = LocalizationProblem(A, P, R)
    X = np.array([[3.0, 4.0], [6.0, 2.0], [5.0, 7.0]])
    nodes = np.vstack([A, X])
    rng = np.random.default_rng(0)
    d = np.hypot(*(nodes[P[:, 0]] - nodes[P[:, 1]]).T) + rng.normal(0, 0.03, len(P))
    kw: dict[str, object] = {"covariance": False}
    if "sigma" in LocalizationProblem.solve.__code__.co_varnames:
        kw["sigma"] = 0.03
    prob.solve(d, X + 0.01, **kw)  # type: ignore[arg-type]
    t = min(timeit.repeat(lambda: prob.solve(d, X + 0.01, **kw),  # type: ignore[arg-type]
                          number=300, repeat=9, timer=time.process_time)) / 300
    print(f"{t * 1e3:.3f} ms per fix")


if __name__ == "__main__":
    main()
