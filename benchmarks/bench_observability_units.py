"""Rank decisions after a change of units in a rotated basis, x = diag(10^-k..10^k) Q z.

Generic known systems [[A11, 0], [A21, A22]], C = [C1, 0] (random blocks, seed 7, the
construction of the review script); truth n1 from the construction. Each call is
classified: right (rank == n1; split into reliable / flagged), flagged unreliable and
wrong, or wrong and confident (rank != n1 with ``reliable`` True: the target is zero).

A second table: the same systems in state units only, ``x = P diag(d) z`` (P a random
permutation, ``log10 d`` uniform in [-k, k], k = 4, 5, 6; no rotation), the change of
units of review 11a F5, with the wall time of the 80 decisions of each row.

    PYTHONPATH=src python benchmarks/bench_observability_units.py
"""

import time
import warnings

import numpy as np

import coopdiag as cd


def known(rng: np.random.Generator, n1: int, n2: int, p: int) -> tuple[np.ndarray, np.ndarray]:
    A11 = rng.standard_normal((n1, n1))
    C1 = rng.standard_normal((p, n1))
    A22 = rng.standard_normal((n2, n2))
    A21 = rng.standard_normal((n2, n1))
    return np.block([[A11, np.zeros((n1, n2))], [A21, A22]]), np.hstack([C1, np.zeros((p, n2))])


def main() -> None:
    rng = np.random.default_rng(7)
    print("k  balance  right+reliable  right+flagged  wrong+flagged  wrong+confident")
    for k in (1, 2, 3):
        counts = {b: [0, 0, 0, 0] for b in (False, True)}
        for _ in range(40):
            n1, n2, p = int(rng.integers(2, 9)), int(rng.integers(1, 9)), int(rng.integers(1, 4))
            n = n1 + n2
            A0, C0 = known(rng, n1, n2, p)
            Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
            S = np.diag(10.0 ** rng.uniform(-k, k, n)) @ Q
            A = np.linalg.solve(S, A0 @ S)
            C = C0 @ S
            for bal in (False, True):
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", cd.ObservabilityWarning)
                    r = cd.observability(A, C, balance=bal)
                right = r.rank == n1
                counts[bal][(0 if r.reliable else 1) if right else (3 if r.reliable else 2)] += 1
        for bal in (False, True):
            c = counts[bal]
            print(f"{k}  {bal!s:7s}  {c[0]:14d}  {c[1]:13d}  {c[2]:13d}  {c[3]:15d}")


def diagonal_units() -> None:
    rng = np.random.default_rng(8)
    print("\nstate units only, x = P diag(10^-k..10^k) z")
    print("k  balance  right+reliable  right+flagged  wrong+flagged  wrong+confident  [s]")
    for k in (4, 5, 6):
        counts = {b: [0, 0, 0, 0] for b in (False, True)}
        secs = {False: 0.0, True: 0.0}
        for _ in range(40):
            n1, n2, p = int(rng.integers(2, 9)), int(rng.integers(1, 9)), int(rng.integers(1, 4))
            n = n1 + n2
            A0, C0 = known(rng, n1, n2, p)
            d = 10.0 ** rng.uniform(-k, k, n)
            perm = rng.permutation(n)
            A = (d[:, None] * A0 / d[None, :])[np.ix_(perm, perm)]
            C = (C0 / d[None, :])[:, perm]
            for bal in (False, True):
                t0 = time.perf_counter()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", cd.ObservabilityWarning)
                    r = cd.observability(A, C, balance=bal)
                secs[bal] += time.perf_counter() - t0
                right = r.rank == n1
                counts[bal][(0 if r.reliable else 1) if right else (3 if r.reliable else 2)] += 1
        for bal in (False, True):
            c = counts[bal]
            print(f"{k}  {bal!s:7s}  {c[0]:14d}  {c[1]:13d}  {c[2]:13d}  {c[3]:15d}  "
                  f"{secs[bal]:.3f}")


if __name__ == "__main__":
    main()
    diagonal_units()
