"""The memory a batched localization solve needs, estimated before it starts.

:func:`estimate_solve_bytes` is a pure function of the batch size and the problem's sizes:
it counts the arrays :meth:`coopdiag.LocalizationProblem.solve` allocates per problem of
the batch, stage by stage, with per-item constants read off the code and fitted to the
measured peak resident memory. :func:`check_solve_memory` compares it with ``max_bytes``
(default :data:`MAX_SOLVE_BYTES`) before anything is allocated: above it, a batch whose
problems are independent (``sigma`` given, no random restarts, no sparse pass:
:func:`exact_in_chunks`) is solved in chunks within the limit, bit for bit the same
result; any other is refused with a :class:`~coopdiag.errors.ResourceLimitError`.

What dominates, per problem of ``k`` robots (``n = 2k`` unknowns), ``m`` range
equations and ``L`` robot ends of equations (2 per robot-robot equation, 1 per
anchor-robot one), 8-byte floats:

* the dense path's rank test (``_loc_structure.localizability_at``): the range Jacobian
  ``(B, m, n)`` and its weighted copy, then ``J^T W J`` and its eigendecomposition
  (``(B, n, n)`` eigenvectors, kept for the integrity checks' dilution of precision):
  ``(2.2 m n + 2 n^2) 8`` bytes, the peak of a dense solve; the numpy (``backend="numpy"``)
  and Huber passes form the same Jacobians at every iteration;
* the start (``x0=None``, :func:`coopdiag.cooperation.starts.multilateration`): the
  ``(B, L, 9)`` terms of the normal equations and their copies, ``240 L`` bytes, the
  peak of the sparse and iterative paths;
* the flat solve's ``(B, m)`` arrays (ranges, weights, residuals, directions), ``64 m``;
  the sparse solver's block-diagonal system (``scipy.sparse``, SuperLU), ``128 L`` plus
  ``64`` per non-zero of ``J^T W J``; the integrity checks' per-robot arrays (``(B, k)``,
  ``(B, G, k, 2)`` for ``G`` robot groups); the covariance ``(B, n, n)``; on the sparse
  and iterative paths up to ``EXACT_DOP_MAX_ROBOTS`` robots the exact DOP blocks' dense
  temporaries (as the dense rank test's, chunked: at most twice ``EXACT_CHUNK_BYTES``);
* the recovery (``recover=True``) restarts the problems that fail a check, two candidate
  solves of three and two times their number: counted for *every* problem (the worst case, e.g. a
  ``sigma`` far below the real noise; measured 1.3-3 times the peak of a batch whose
  problems pass); ``starts=s`` solves ``s`` copies of the batch at once.

Measured (``python benchmarks/bench_loc_memory.py``; peak RSS of a fresh process above
its resident memory just before the solve; 4 anchors, every robot-robot range; the
development machine; 26 configurations, k = 5 to 1000): the table and the commands are
in docs/operations.md, "Limits". The estimate is 2.3-5 times the measured peak of a
batch whose problems pass their checks (the recovery counted for every problem), 1.2-2.1
times when every problem is restarted, and 0.95-1.5 times with ``recover=False``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from coopdiag.cooperation._loc_structure import EXACT_CHUNK_BYTES, EXACT_DOP_MAX_ROBOTS
from coopdiag.cooperation.solvers import SOLVERS, choose
from coopdiag.errors import ResourceLimitError

if TYPE_CHECKING:
    from coopdiag.cooperation._loc_options import SolveOptions
    from coopdiag.cooperation.localization import LocalizationProblem

__all__ = ["MAX_SOLVE_BYTES", "check_solve_memory", "estimate_for", "estimate_solve_bytes",
           "exact_in_chunks", "result_bytes"]

#: Default ``max_bytes`` of a solve: 2 GiB (docs/operations.md, "Limits").
MAX_SOLVE_BYTES = 2 * 2**30

_F = 8  # bytes per float64
#: The dense rank test's Jacobians per ``m n`` entry, and ``J^T W J`` with its
#: eigendecomposition per ``n^2`` entry (fitted: 2.2-2.6 and ~2 measured by tracemalloc
#: at k = 3, 15, 30).
_JAC = 2.2
_GRAM = 2.0
#: The start's ``(B, L, 9)`` normal-equation terms, their transposed copies and the
#: ``(B, L, 3)`` ones (tracemalloc: 212-228 bytes per end; RSS: ~236).
_START_PER_END = 30 * _F
#: The flat solve's ``(B, m)`` arrays alive through the solve (8 measured).
_FLAT_PER_EQ = 8 * _F
#: The sparse solver's system per robot end (COO/CSR Jacobian, ``J^T W J``) and per
#: non-zero of ``J^T W J`` (SuperLU's factors and their fill; 4k + 8 per robot-robot
#: equation non-zeros, at most n^2): fitted at k = 15 (every pair) and k = 1000 (~22
#: robot-robot ranges per robot).
_SPARSE_PER_END = 16 * _F
_SPARSE_LU = 8 * _F
#: The integrity checks' per-robot arrays (``_flip_numba.flips`` / ``_check_numba.check_all``).
_CHECK_PER_ROBOT = 42 * _F
#: Fixed bytes per problem (the (B,) arrays of the passes, the result).
_PER_PROBLEM = 64 * _F


def estimate_solve_bytes(
    batch: int,
    n_robots: int,
    n_equations: int,
    *,
    n_ends: int | None = None,
    n_groups: int = 0,
    solver: str = "dense",
    covariance: bool = False,
    start: bool = True,
    robust: bool = False,
    pooled: bool = False,
    recover: bool = True,
    starts: int = 0,
) -> int:
    """Peak memory (bytes) a batched solve allocates besides its input ranges.

    Parameters
    ----------
    batch : int
        Problems in the batch (``B``, the product of the leading shape of ``distances``).
    n_robots, n_equations : int
        Robots ``k`` and range equations ``m`` of the problem.
    n_ends : int, optional
        Robot ends of the equations ``L`` (default ``2 m``, every equation robot-robot).
    n_groups : int
        Robot groups of the integrity checks' group flips (``G``).
    solver : {"dense", "reference", "sparse", "iterative"}
        The solver that runs the passes (``"reference"``: the numpy dense loop of
        ``backend="numpy"``).
    covariance : bool
        The ``(2k, 2k)`` covariance is computed.
    start : bool
        No ``x0``: the multilateration start runs.
    robust : bool
        ``loss="huber"``: an extra pass on the reference (dense path) or sparse solver.
    pooled : bool
        ``sigma=None``: the checks run a second time at the pooled noise.
    recover : bool
        The recovery may restart problems (counted for every problem: the worst case).
    starts : int
        Random restarts (``starts=s``: ``s`` copies of the batch solved at once).

    Returns
    -------
    int
        Estimated peak bytes (see the module notes for what is counted and the
        measurement behind the constants).
    """
    B, k, m = int(batch), int(n_robots), int(n_equations)
    L = 2 * m if n_ends is None else int(n_ends)
    n = 2 * k
    entry = SOLVERS[solver]
    dense = entry.dense
    # what one solved problem keeps (the flat solve's arrays, eigenvectors, covariance,
    # the checks' results) and the flat solve's peak above it
    keep = _FLAT_PER_EQ * m + _CHECK_PER_ROBOT * k + _PER_PROBLEM
    keep += (n * n + n) * _F if dense else 0
    if not dense and k <= EXACT_DOP_MAX_ROBOTS:  # the exact DOP blocks (docs/paper-notes.md L19)
        keep += 3 * k * _F
    keep += n * n * _F if covariance else 0
    rank = (_JAC * m * n + _GRAM * n * n) * _F if dense else 0.0
    cov_tmp = 2 * n * n * _F if covariance else 0
    if not dense and covariance:
        cov_tmp += _SPARSE_PER_END * L
    nnz_h = min(4 * k + 8 * max(L - m, 0), n * n)  # robot-robot equations: L - m
    sparse = _SPARSE_PER_END * L + _SPARSE_LU * nnz_h
    temp = {"none": 0.0, "per-equation": 2.0 * m * _F, "sparse-lu": sparse,
            "batched-dense": rank}[entry.workspace]
    if robust:  # the Huber pass: on the reference (dense path) or the sparse solver
        temp = max(temp, rank if dense else sparse)
    checks = (_CHECK_PER_ROBOT + 2 * n_groups * _F) * k
    flat = keep + max(temp, rank + cov_tmp, checks) + (checks if pooled else 0)
    begin = _START_PER_END * L if start else 0
    per = max(flat, begin)
    if recover:  # every problem restarted: candidate solves of 3 B (kept) and 2 B
        per = max(per, keep + 3 * max(flat, begin), keep + 3 * keep + 2 * max(flat, begin))
    if starts:
        per = max(per, keep + starts * (flat + (m + n) * _F))  # + the tiled ranges, starts
    exact = 0.0
    if not dense and k <= EXACT_DOP_MAX_ROBOTS:  # the exact DOP blocks' chunked temporaries
        exact = min(B * (_JAC * m * n + _GRAM * n * n) * _F, 2.0 * EXACT_CHUNK_BYTES)
    return math.ceil(B * per + exact)


def estimate_for(
    problem: LocalizationProblem, batch: int, opts: SolveOptions, *, start: bool,
    pooled: bool,
) -> int:
    """:func:`estimate_solve_bytes` for ``problem`` solved with options ``opts``."""
    solver = choose(problem.solver, problem._backend, False).name
    dense = SOLVERS[solver].dense
    want_cov = dense if opts.covariance is None else bool(opts.covariance)
    return estimate_solve_bytes(
        batch, problem.n_robots, problem.n_equations, n_ends=int(problem._idx["end_s"].size),
        n_groups=int(problem._flip_index["member"].shape[0]), solver=solver,
        covariance=want_cov, start=start, robust=opts.loss == "huber", pooled=pooled,
        recover=bool(opts.recover), starts=int(opts.starts))


def exact_in_chunks(problem: LocalizationProblem, opts: SolveOptions, pooled: bool) -> bool:
    """Whether solving a batch in chunks gives the same results, bit for bit.

    With ``sigma`` given, no random restarts and no pass on the sparse solver (SuperLU
    orders the whole block-diagonal system of a batch), every problem of a batch is
    solved, checked and recovered on its own; without ``sigma`` the noise is pooled over
    the batch (:func:`~coopdiag.cooperation.integrity.pooled_sigma`), and the random
    starts are drawn for the whole batch.
    """
    if pooled or opts.starts:
        return False
    return all(choose(problem.solver, problem._backend, robust).chunk_exact
               for robust in (False, opts.loss == "huber"))


def result_bytes(problem: LocalizationProblem, opts: SolveOptions) -> int:
    """Bytes per problem of a :class:`LocalizationResult` (the chunks' results are kept)."""
    k = problem.n_robots
    dense = choose(problem.solver, problem._backend, False).dense
    cov = dense if opts.covariance is None else bool(opts.covariance)
    return (4 * k * k if cov else 0) * _F + 8 * k * _F + _PER_PROBLEM


def check_solve_memory(
    problem: LocalizationProblem, batch: int, opts: SolveOptions, *, start: bool,
    pooled: bool,
) -> int:
    """The problems to solve at once: ``batch`` within ``opts.max_bytes``, else a chunk.

    A batch whose estimate exceeds ``opts.max_bytes`` is solved in chunks of the largest
    size within it when that is exact (:func:`exact_in_chunks`; the results of the chunks
    done are counted too); otherwise it is refused.

    Raises
    ------
    ResourceLimitError
        The estimate, the limit, the largest batch within the limit and the fixes.
    """
    est = estimate_for(problem, batch, opts, start=start, pooled=pooled)
    limit = opts.max_bytes
    if est <= limit:
        return batch
    per = est / batch
    fit = int(limit // per) if per > 0 else batch
    if exact_in_chunks(problem, opts, pooled):
        chunk = int(max(limit - batch * result_bytes(problem, opts), 0) // per)
        if chunk >= 1:
            return chunk
    what = (f"{batch:,} problems of {problem.n_robots} robots and {problem.n_equations} "
            f"range equations ({problem.solver} solver)")
    if fit >= 1:
        fix = f"solve in batches of at most {fit:,} problems"
        if exact_in_chunks(problem, opts, pooled):
            fix += (f" (not split here: the whole batch's results, about "
                    f"{_size(batch * result_bytes(problem, opts))}, leave no room within the "
                    f"limit for one problem's solve, about {_size(per)})")
        elif pooled and exact_in_chunks(problem, opts, False):
            fix += " (or pass sigma, the range noise: then it is solved in such batches)"
        elif not pooled and opts.starts:
            fix += (" (not split here: the random restarts are drawn for the whole batch, "
                    "so batches give other restarts than one call)")
        elif not pooled:
            fix += (" (not split here: the sparse solver orders the whole batch's system, "
                    "so batches may differ in the last digits)")
        else:
            fix += " (not split here: without sigma the noise is estimated over the batch)"
    else:
        fix = "one problem alone exceeds it: use solver='iterative' (no (2k x 2k) matrices)"
    raise ResourceLimitError(
        f"localization: {what} need about {_size(est)} of memory (estimated before "
        f"starting, docs/operations.md \"Limits\"); the limit max_bytes is {_size(limit)}: "
        f"{fix}, or pass a larger max_bytes (max_bytes=float('inf') for no limit)"
    )


def _size(n: float) -> str:
    """Bytes as a short text in powers of 1024 (``"2 GiB"``, ``"1.37 TiB"``)."""
    if n == math.inf:
        return "inf"
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} B"
