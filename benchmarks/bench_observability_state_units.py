"""Rank decisions on known systems after a change of state, output and time units.

The construction (and seed 11) of review 11a's ``obs_scaled.py``: ``A = [[A11, 0], [A21,
A22]]``, ``C = [C1, 0]`` with ``(A11, C1)`` generic and ``eig(A22)`` in [1, 3], so the
observable dimension r is exact; then ``x' = P diag(D) x`` with ``log10 D`` uniform in
[-s, s], outputs ``diag(E)``, a time scale 10^U(-3, 3). Per s, counts for
``observability`` unbalanced (``u_``) and ``balance=True`` (``b_``): wrong, wrong with
``reliable=True`` (silent: the target is zero), flagged as depending on the state units
(and of those, how many had the true unbalanced rank / the true balanced rank); the PBH
count against ``n - rank`` (and without any warning); ``kalman_decomposition``'s
``n_observable`` against the rank (docs/paper-notes.md O8).

    PYTHONPATH=src python benchmarks/bench_observability_state_units.py [trials]
"""

from __future__ import annotations

import sys
import warnings

import numpy as np

import coopdiag as cd


def main(trials: int) -> None:
    rng = np.random.default_rng(11)
    stats: dict[int, dict[str, int]] = {}
    for _ in range(trials):
        n = int(rng.integers(2, 12))
        r = int(rng.integers(0, n + 1))
        p = int(rng.integers(1, 4))
        A11 = rng.normal(size=(r, r)) - 2 * np.eye(r)
        A22 = np.diag(rng.uniform(1.0, 3.0, n - r)) + 0.3 * np.triu(
            rng.normal(size=(n - r, n - r)), 1
        )
        A21 = rng.normal(size=(n - r, r))
        A = np.block([[A11, np.zeros((r, n - r))], [A21, A22]])
        C = np.hstack([rng.normal(size=(p, r)), np.zeros((p, n - r))])
        s = float(rng.choice([0, 2, 3, 4, 5, 6]))
        D = 10 ** rng.uniform(-s, s, n)
        E = 10 ** rng.uniform(-s, s, p)
        tscale = 10 ** float(rng.uniform(-3, 3))
        T = np.eye(n)[rng.permutation(n)] @ np.diag(D)
        Ti = np.linalg.inv(T)
        A2 = tscale * (T @ A @ Ti)
        C2 = np.diag(E) @ C @ Ti
        B2 = T @ rng.normal(size=(n, 1))
        c = stats.setdefault(int(s), dict.fromkeys(
            ("n", "u_wrong", "u_silent", "b_wrong", "b_silent", "unit_flags",
             "flag_u_right", "flag_b_right", "pbh_dis", "pbh_dis_silent", "kal_dis"), 0))
        c["n"] += 1
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", cd.ObservabilityWarning)
            u = cd.observability(A2, C2)
            b = cd.observability(A2, C2, balance=True)
            kd = cd.kalman_decomposition(A2, B2, C2)
        flag = "depends on the state units" in u.warning
        c["u_wrong"] += u.rank != r
        c["u_silent"] += u.rank != r and u.reliable
        c["b_wrong"] += b.rank != r
        c["b_silent"] += b.rank != r and b.reliable
        c["unit_flags"] += flag
        c["flag_u_right"] += flag and u.rank == r
        c["flag_b_right"] += flag and b.rank == r
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            modes = cd.pbh_unobservable_modes(A2, C2)
        if len(modes) != n - u.rank:
            c["pbh_dis"] += 1
            c["pbh_dis_silent"] += not w
        c["kal_dis"] += kd.n_observable != u.rank
    for k in sorted(stats):
        print(f"s={k}", stats[k])


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 600)
