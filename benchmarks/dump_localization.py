"""Dump localization results over seeded problems, for a bit-identical refactor check.

Solves a fixed set of seeded problems with every backend (dense numba, dense numpy
reference, sparse, iterative; Gauss–Newton and Levenberg–Marquardt; with and without
sigma; least squares and Huber; ``starts=``; dropouts) and saves every array of every
result to one ``.npz``. Run before and after a change and compare::

    PYTHONPATH=src python benchmarks/dump_localization.py before.npz
    PYTHONPATH=src python benchmarks/dump_localization.py after.npz
    PYTHONPATH=src python benchmarks/dump_localization.py --compare before.npz after.npz

``--compare`` exits 1 unless every array is identical (NaN equal to NaN), naming the
first differences.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Iterator
from typing import Any

import numpy as np

from coopdiag.cooperation.localization import LocalizationProblem


def _ranges(A: np.ndarray, X: np.ndarray, P: np.ndarray) -> np.ndarray:
    lead = X.shape[:-2]
    nodes = np.concatenate([np.broadcast_to(A, (*lead, *A.shape)), X], axis=-2)
    diff = nodes[..., P[:, 0], :] - nodes[..., P[:, 1], :]
    return np.sqrt(np.sum(diff**2, axis=-1))


def _paper() -> tuple[np.ndarray, np.ndarray, int]:
    A = np.array([[0.0, 0.0], [5.0, 8.0], [10.0, 0.0]])
    P = np.array([[3, 4], [3, 5], [4, 5]] + [[b, 3 + r] for b in range(3) for r in range(3)])
    return A, P, 3


def _team(k: int) -> tuple[np.ndarray, np.ndarray, int, np.ndarray]:
    from coopdiag.cooperation import neighbor_pairs
    from coopdiag.simulation.teams import team_layout

    centers, phases, beacons = team_layout(k)
    X = centers + 4.0 * np.column_stack([np.cos(phases), np.sin(phases)])
    X = X + np.random.default_rng(k).normal(0.0, 0.3, X.shape)
    pairs = neighbor_pairs(np.vstack([beacons, X]), 12.0)
    return beacons, pairs[pairs.max(axis=1) >= beacons.shape[0]], k, X


def cases() -> Iterator[tuple[str, dict[str, Any]]]:
    """(name, result fields) for every seeded case."""
    A, P, k = _paper()
    rng = np.random.default_rng(2026)
    X = rng.uniform(0.0, 10.0, (24, k, 2))
    D = _ranges(A, X, P) + 0.05 * rng.standard_normal((24, P.shape[0]))
    D[3, [0, 4]] = np.nan
    D[7, 5] += 2.5  # an outlier
    D[11, [1, 2, 6, 9]] = np.nan  # leaves a robot under-determined
    Ab, Pb, kb, Xb = _team(40)
    rb = np.random.default_rng(7)
    Db = _ranges(Ab, Xb, Pb) + 0.05 * rb.standard_normal((3, Pb.shape[0]))
    Db[1, rb.choice(Pb.shape[0], 20, replace=False)] = np.nan
    Db[2, 3] += 3.0
    x0b = Xb + rb.normal(0.0, 0.2, Xb.shape)
    setups = [
        ("paper", A, P, k, D, [None, np.ones((k, 2))]),
        ("team", Ab, Pb, kb, Db, [None, x0b]),
    ]
    for tag, anchors, pairs, nr, dist, starts0 in setups:
        for solver in ("dense", "sparse", "iterative"):
            for backend in ("numba", "numpy"):
                prob = LocalizationProblem(anchors, pairs, nr, solver=solver,  # type: ignore[arg-type]
                                           backend=backend)  # type: ignore[arg-type]
                for si, x0 in enumerate(starts0):
                    for method in ("gauss-newton", "levenberg-marquardt"):
                        for loss in ("linear", "huber"):
                            for sigma in (None, 0.05):
                                kw: dict[str, Any] = dict(method=method, loss=loss,
                                                          sigma=sigma)
                                if solver == "sparse":
                                    kw["covariance"] = True
                                name = f"{tag}/{solver}/{backend}/x{si}/{method}/{loss}/s{sigma}"
                                yield name, _fields(prob.solve(dist, x0, **kw))
                if tag == "paper":
                    yield (f"{tag}/{solver}/{backend}/starts",
                           _fields(prob.solve(dist, starts=3, seed=5, sigma=0.05)))
                    yield (f"{tag}/{solver}/{backend}/onephase",
                           _fields(prob.solve(dist[:4], X[:4] + 0.1, two_phase=False,
                                              covariance=False)))


def _fields(res: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in dataclasses.fields(res):
        out[f.name] = getattr(res, f.name)
    for name in ("converged", "tolerance_met", "trusted", "message", "robot_message"):
        out[name] = getattr(res, name)
    return out


def dump(path: str) -> int:
    arrays: dict[str, np.ndarray] = {}
    for name, fields in cases():
        for key, val in fields.items():
            if val is None:
                val = np.array("None")
            arrays[f"{name}:{key}"] = np.asarray(val)
    np.savez(path, **arrays)  # a scratch file, not a library output
    print(f"{len(arrays)} arrays -> {path}")
    return 0


def compare(a: str, b: str) -> int:
    A, B = np.load(a), np.load(b)
    bad = sorted(set(A.files) ^ set(B.files))
    for key in sorted(set(A.files) & set(B.files)):
        x, y = A[key], B[key]
        if x.shape != y.shape or x.dtype != y.dtype:
            bad.append(key)
        elif x.dtype.kind == "f":
            if not np.array_equal(x, y, equal_nan=True):
                bad.append(key)
        elif not np.array_equal(x, y):
            bad.append(key)
    print(f"{len(A.files)} vs {len(B.files)} arrays, {len(bad)} differ")
    for key in bad[:20]:
        print("  differs:", key)
    return 1 if bad else 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("paths", nargs="+")
    p.add_argument("--compare", action="store_true")
    ns = p.parse_args(argv)
    if ns.compare:
        return compare(*ns.paths)
    return dump(ns.paths[0])


if __name__ == "__main__":
    sys.exit(main())
