"""The memory guard of a batched localization solve (docs/operations.md, "Limits").

The estimate is checked against the peak of the numpy allocations measured by
``tracemalloc`` on the paths where they dominate (the dense rank test, the start); the
full peak RSS of every path is measured by ``benchmarks/bench_loc_memory.py``.
"""

from __future__ import annotations

import dataclasses
import re
import tracemalloc
from typing import Any

import numpy as np
import pytest

import coopdiag
from coopdiag.cooperation import _loc_flat
from coopdiag.cooperation._loc_limits import (
    MAX_SOLVE_BYTES,
    estimate_for,
    estimate_solve_bytes,
)
from coopdiag.cooperation._loc_options import SolveOptions
from coopdiag.cooperation.localization import LocalizationProblem, localize
from coopdiag.errors import ArgumentError, ResourceLimitError, is_input_error


def _layout(k: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """4 anchors at a square's corners, k robots inside, every pair ranged."""
    rng = np.random.default_rng(seed)
    side = 10.0 * max(1.0, (k / 5) ** 0.5)
    A = np.array([[0, 0], [side, 0], [0, side], [side, side]], dtype=float)
    X = rng.uniform(0.1 * side, 0.9 * side, (k, 2))
    pairs = [(i, 4 + r) for r in range(k) for i in range(4)]
    pairs += [(4 + r, 4 + q) for r in range(k) for q in range(r + 1, k)]
    P = np.array(pairs)
    nodes = np.vstack([A, X])
    return A, P, np.hypot(*(nodes[P[:, 0]] - nodes[P[:, 1]]).T)


def _ranges(true: np.ndarray, B: int, seed: int = 1) -> np.ndarray:
    return true + np.random.default_rng(seed).normal(0.0, 0.05, (B, true.size))


def _traced_peak(fn: Any) -> int:
    """Peak bytes of the numpy/Python allocations of ``fn()`` above those before it."""
    tracemalloc.start()
    try:
        before, _ = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        fn()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak - before


@pytest.mark.parametrize(("solver", "k", "B", "kw"), [
    # the dense rank test's Jacobians dominate (recover=False: no restart counted)
    ("dense", 12, 80, {"recover": False}),
    # the start's (B, L, 9) arrays dominate the iterative path
    ("iterative", 12, 80, {"recover": False}),
    # sigma 10x below the noise: every problem is restarted, the worst case counted
    ("dense", 6, 300, {"sigma": 0.005}),
    # the sparse covariance: linear in B (was a dense (B 2k, B 2k) array: 115 MB here)
    ("sparse", 6, 300, {"covariance": True, "recover": False}),
])
def test_the_estimate_bounds_the_measured_peak_within_a_factor(
    solver: str, k: int, B: int, kw: dict[str, Any]
) -> None:
    A, P, true = _layout(k)
    prob = LocalizationProblem(A, P, k, solver=solver)
    opts = {"sigma": 0.05, **kw}
    prob.solve(_ranges(true, 2), **opts)  # compile / load the kernels
    D = _ranges(true, B)
    peak = _traced_peak(lambda: prob.solve(D, **opts))
    so = {n: v for n, v in opts.items() if n != "sigma"}
    est = estimate_for(prob, B, SolveOptions(**so), start=True, pooled=False)
    # tracemalloc misses the compiled kernels' arrays and SuperLU's (the benchmark
    # measures RSS), so the estimate may only be larger, and at most 3x
    assert peak <= est <= 3.0 * peak, (peak, est)


def test_the_estimate_is_linear_in_the_batch_and_counts_the_options() -> None:
    one = estimate_solve_bytes(1, 15, 165, n_ends=270)
    # linear up to the rounding up to whole bytes
    assert 1000 * (one - 1) <= estimate_solve_bytes(1000, 15, 165, n_ends=270) <= 1000 * one
    # the dense path's Jacobians make it the largest; restarts and recovery add
    assert estimate_solve_bytes(1, 15, 165, n_ends=270, solver="iterative") < one
    assert estimate_solve_bytes(1, 15, 165, n_ends=270, recover=False) < one
    assert estimate_solve_bytes(1, 15, 165, n_ends=270, starts=3) > one
    # the dense rank test (2.2 m n + 2 n^2) and the kept eigenvectors (n^2 + n), 8 bytes
    # each per problem, against the iterative path's largest term (the checks' 42 per
    # robot): a hand value
    n = 30
    base = estimate_solve_bytes(1, 15, 165, n_ends=0, recover=False, start=False,
                                solver="iterative")
    dense = estimate_solve_bytes(1, 15, 165, n_ends=0, recover=False, start=False)
    # (the iterative path keeps the exact DOP blocks, 3 per robot, and their temporaries
    # are the dense rank test's, counted on both)
    assert dense - base == pytest.approx((n * n + n) * 8 - 42 * 8 * 15 - 3 * 8 * 15, abs=2)


def test_a_batch_over_the_limit_is_refused_before_work_with_the_estimate_and_fixes(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # without sigma the noise is pooled over the batch: no chunks, a refusal
    A, P, true = _layout(5)
    D = _ranges(true, 400)
    prob = LocalizationProblem(A, P, 5)
    est = estimate_for(prob, 400, SolveOptions(), start=True, pooled=True)
    limit = est // 3

    def boom(*_: Any, **__: Any) -> None:  # nothing may run before the refusal
        raise AssertionError("the solve started")

    monkeypatch.setattr(LocalizationProblem, "initial_guess", boom)
    monkeypatch.setattr(_loc_flat, "solve_flat", boom)
    with pytest.raises(ResourceLimitError) as info:
        localize(A, P, D, max_bytes=limit)
    msg = str(info.value)
    fit = int(limit // (est / 400))
    assert "400 problems of 5 robots" in msg
    assert re.search(r"need about [\d.]+ MiB of memory", msg)
    assert re.search(r"the limit max_bytes is [\d.]+ KiB|MiB", msg)
    assert f"solve in batches of at most {fit:,} problems" in msg
    assert "or pass sigma, the range noise: then it is solved in such batches" in msg
    assert "or pass a larger max_bytes" in msg
    assert isinstance(info.value, coopdiag.ResourceLimitError)
    assert is_input_error(info.value)
    monkeypatch.undo()
    # a batch of the size the message gives runs under the same limit; one more does not
    res = prob.solve(D[:fit], max_bytes=limit)
    assert res.positions.shape == (fit, 5, 2)
    with pytest.raises(ResourceLimitError):
        prob.solve(D[: fit + 1], max_bytes=limit)
    # random restarts are drawn for the whole batch, the sparse solver orders the whole
    # system: refused too, even with sigma
    with pytest.raises(ResourceLimitError):
        prob.solve(D, sigma=0.05, starts=1, max_bytes=limit)
    with pytest.raises(ResourceLimitError):
        LocalizationProblem(A, P, 5, solver="sparse").solve(D, sigma=0.05, max_bytes=limit)


def test_one_problem_over_the_limit_names_the_iterative_solver() -> None:
    A, P, true = _layout(5)
    with pytest.raises(ResourceLimitError, match="one problem alone exceeds it"):
        localize(A, P, true, max_bytes=1000)


@pytest.mark.parametrize("value", [0, -1, 0.0, -2.5, True, False, float("nan"), "2GB", None,
                                   [1e9]])
def test_a_bad_max_bytes_is_an_argument_error(value: Any) -> None:
    A, P, true = _layout(3)
    with pytest.raises(ArgumentError, match=r"^max_bytes: expected a number > 0"):
        localize(A, P, true, max_bytes=value)
    with pytest.raises(ArgumentError, match=r"^max_bytes: "):
        SolveOptions(max_bytes=value)


def test_the_default_is_2_gib_and_leaves_a_normal_solve_unchanged() -> None:
    assert MAX_SOLVE_BYTES == 2 * 2**30 == SolveOptions().max_bytes
    A, P, true = _layout(4)
    D = _ranges(true, 50)
    ref = localize(A, P, D, sigma=0.05, max_bytes=float("inf"))
    for res in (localize(A, P, D, sigma=0.05), localize(A, P, D, sigma=0.05, max_bytes=2e9)):
        np.testing.assert_array_equal(res.positions, ref.positions)
        np.testing.assert_array_equal(res.status, ref.status)


def test_the_engine_path_is_not_guarded() -> None:
    """``_solve_checked`` (the engine's one problem per instant) checks nothing again."""
    A, P, true = _layout(3)
    prob = LocalizationProblem(A, P, 3)
    res = prob._solve_checked(true[None], np.ones((1, 3, 2)), np.full(P.shape[0], 0.05),
                              SolveOptions(max_bytes=1), ())
    assert res.positions.shape == (3, 2)


_CHUNKED = [
    ("dense", 4, {"sigma": 0.05}),  # a problem is recovered in this batch
    ("dense", 6, {"sigma": 0.05, "loss": "huber"}),  # the numpy reference solver
    ("dense", 6, {"sigma": "per-pair", "covariance": True}),
    ("iterative", 4, {"sigma": 0.05}),
    ("iterative", 6, {"sigma": "per-pair", "x0": True}),
]


@pytest.mark.parametrize(("solver", "k", "kw"), _CHUNKED)
def test_with_sigma_a_batch_over_the_limit_is_solved_in_chunks_bit_for_bit(
    solver: str, k: int, kw: dict[str, Any]
) -> None:
    A, P, true = _layout(k)
    prob = LocalizationProblem(A, P, k, solver=solver)
    D = _ranges(true, 7 * 11, seed=3).reshape(7, 11, -1)
    D[0, 0, :3] = np.nan  # dropouts, an outlier
    D[1, 2, 0] = np.nan
    D[2, 3, 4] *= 3.0
    opts = dict(kw)
    if opts.get("sigma") == "per-pair":
        opts["sigma"] = np.linspace(0.03, 0.08, P.shape[0])
    if opts.pop("x0", False):
        opts["x0"] = np.ones((k, 2))  # the paper's start, broadcast over the batch
    ref = prob.solve(D, max_bytes=float("inf"), **opts)
    est = estimate_for(prob, 77, SolveOptions(**{n: v for n, v in opts.items()
                                                 if n not in ("sigma", "x0")}),
                       start="x0" not in opts, pooled=False)
    limit = est / 5  # chunks of about 15 problems
    peak = _traced_peak(lambda: prob.solve(D, max_bytes=limit, **opts))
    res = prob.solve(D, max_bytes=limit, **opts)
    assert peak <= limit
    for f in dataclasses.fields(ref):
        a, b = getattr(ref, f.name), getattr(res, f.name)
        if isinstance(a, np.ndarray):
            assert a.shape == b.shape and a.dtype == b.dtype, f.name
            np.testing.assert_array_equal(a, b, err_msg=f.name)  # NaN == NaN here
        else:
            assert a == b, f.name
    if kw == {"sigma": 0.05} and solver == "dense":
        assert ref.recovered.any()  # the recovery ran in a chunk


def test_a_refused_dense_batch_names_its_own_reason() -> None:
    """Review 10f F6: the refusal of a dense batch blamed the sparse solver's ordering."""
    from coopdiag import LocalizationProblem
    from coopdiag.errors import ResourceLimitError

    rng = np.random.default_rng(0)
    k = 20
    A = np.array([[0.0, 0.0], [30.0, 0.0], [0.0, 30.0], [30.0, 30.0]])
    X = rng.uniform(0, 30, (k, 2))
    P = np.array([(i, 4 + j) for j in range(k) for i in range(4)]
                 + [(4 + i, 4 + j) for i in range(k) for j in range(i + 1, k)])
    N = np.vstack([A, X])
    D = np.linalg.norm(N[P[:, 0]] - N[P[:, 1]], axis=1) + rng.normal(0, 0.1, (100, len(P)))
    prob = LocalizationProblem(A, P, k)
    assert prob.solver == "dense"
    with pytest.raises(ResourceLimitError) as info:
        prob.solve(D, sigma=0.1, max_bytes=2e6)
    msg = str(info.value)
    assert "sparse solver" not in msg and "whole batch's results" in msg
