"""LMI problems of the observer designs; the only module of coopdiag that imports cvxpy.

Two problems are solved here, both with Clarabel by default:

* :func:`solve_decay_gain` — a common Lyapunov matrix for the UIO gain over the vertices of
  an LPV model: find ``P ⪰ I`` and ``Y = P K1`` with
  ``(E A_i)ᵀP + P E A_i − CᵀYᵀ − Y C + 2·decay·P ⪯ −offset·I`` at every vertex.
* :func:`solve_fafe` — the FAFE conditions (docs/paper-notes.md F1, F2, F3): the symmetric Lyapunov
  matrix ``Ξ`` of Theorem 2 negative definite and the equality ``(E F_x)ᵀ P = F C`` relaxed
  as (23), on a grid of scheduling points with one common ``P`` and ``G``, ``P ⪰ I``,
  minimize ``η``.

Strictness. An LMI ``X ≺ 0`` is imposed as ``X ⪯ −offset·I``; ``offset`` (default 1e-3) is
a *solver* strictness offset, not the reported margin (the margin is computed a posteriori
from the solution by the callers, in numpy).

Statuses. ``optimal`` is accepted; ``infeasible``/``infeasible_inaccurate`` raise
:class:`~coopdiag.errors.InfeasibleLMIError`; every other status (``optimal_inaccurate``,
``unbounded``, ``user_limit``, a solver crash) raises :class:`~coopdiag.errors.SolverError`.
An ``optimal_inaccurate`` answer is never accepted: SCS returns such points that violate the
LMI (docs/paper-notes.md F3).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np
from numpy.typing import NDArray

from coopdiag.errors import ArgumentError, DimensionError, InfeasibleLMIError, SolverError

__all__ = [
    "DEFAULT_OFFSET",
    "DEFAULT_SOLVER",
    "DecayGainSolution",
    "FAFESolution",
    "solve_decay_gain",
    "solve_fafe",
]

FloatArray = NDArray[np.float64]

#: Solver used unless the caller names another (cvxpy's name).
DEFAULT_SOLVER = "CLARABEL"
#: Strictness offset: ``X ≺ 0`` is imposed as ``X ⪯ -offset I``.
DEFAULT_OFFSET = 1e-3


@dataclass(frozen=True)
class DecayGainSolution:
    """Solution of the common-Lyapunov UIO gain LMI.

    Attributes
    ----------
    P : ndarray, shape (n, n)
        Common Lyapunov matrix, ``P ⪰ I``.
    K1 : ndarray, shape (n, p)
        Gain ``K1 = P⁻¹ Y``.
    status, solver : str
        cvxpy status and the solver's name as reported by cvxpy.
    solve_time, wall_time : float
        Solver time reported by the solver (s) and wall time including cvxpy's compilation.
    """

    P: FloatArray
    K1: FloatArray
    status: str
    solver: str
    solve_time: float
    wall_time: float


@dataclass(frozen=True)
class FAFESolution:
    """Solution of the FAFE LMI problem.

    Attributes
    ----------
    P : ndarray, shape (n, n)
        Common Lyapunov matrix, ``P ⪰ I``.
    G : ndarray, shape (r, r)
        The matrix G of Theorem 2, ``G ⪰ offset·I``.
    F_parts : tuple of ndarray, each (r, p)
        The coefficients of ``F = Σ_j w_j F_j`` (one part for an LTI design).
    eta : float
        Optimal ``η`` of (23) as returned by the solver.
    status, solver : str
        cvxpy status and solver name.
    solve_time, wall_time : float
        Solver time (s) and wall time with cvxpy's compilation (s).
    """

    P: FloatArray
    G: FloatArray
    F_parts: tuple[FloatArray, ...]
    eta: float
    status: str
    solver: str
    solve_time: float
    wall_time: float


def _check_offset(offset: float) -> None:
    if not (np.isfinite(offset) and offset >= 0):
        raise ArgumentError(f"offset: expected a finite number >= 0, received {offset!r}")


def _bmat(blocks: list[list[Any]]) -> cp.Expression:
    """``cvxpy.bmat`` (typed: the cvxpy stubs do not declare it)."""
    out: cp.Expression = cp.bmat(blocks)  # type: ignore[attr-defined]
    return out


def _sym(X: cp.Expression) -> cp.Expression:
    out: cp.Expression = (X + X.T) / 2
    return out


def _solve(problem: cp.Problem, solver: str, what: str) -> tuple[str, str, float, float]:
    """Solve ``problem`` and map its status to exceptions; return (status, name, t, wall)."""
    t0 = time.perf_counter()
    try:
        problem.solve(solver=solver)
    except cp.error.SolverError as exc:
        raise SolverError(
            f"{what}: solver {solver} failed ({exc}); try another installed solver "
            f"(installed: {', '.join(cp.installed_solvers())}) or rescale the model"
        ) from None
    wall = time.perf_counter() - t0
    status = str(problem.status)
    stats = problem.solver_stats
    name = str(stats.solver_name) if stats is not None and stats.solver_name else solver
    solve_time = (
        float(stats.solve_time) if stats is not None and stats.solve_time is not None else wall
    )
    if status == cp.OPTIMAL:
        return status, name, solve_time, wall
    if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        verdict = (
            "no solution satisfies the LMIs"
            if status == cp.INFEASIBLE
            else "the LMIs are likely infeasible (inaccurate certificate)"
        )
        raise InfeasibleLMIError(
            f"{what}: the solver {name} reports status {status!r}: {verdict} "
            "(with the strictness offset)"
        )
    raise SolverError(
        f"{what}: the solver {name} returned status {status!r}, expected 'optimal'; an "
        "inaccurate or unbounded answer is not accepted (it may violate the LMI). Try "
        "CLARABEL, a smaller grid, or a rescaled model"
    )


def solve_decay_gain(
    EA_vertices: Sequence[FloatArray],
    C: FloatArray,
    decay: float,
    *,
    offset: float = DEFAULT_OFFSET,
    solver: str = DEFAULT_SOLVER,
) -> DecayGainSolution:
    """Common-Lyapunov gain ``K1`` with decay rate for ``M_i = E A_i − K1 C``.

    Finds ``P ⪰ I`` and ``Y`` with ``(E A_i)ᵀP + P E A_i − CᵀYᵀ − Y C + 2·decay·P ⪯
    −offset·I`` for every vertex and ``K1 = P⁻¹Y``; minimizes ``t`` with ``P ⪯ t I`` and
    ``‖Y‖₂ ≤ t`` to keep the gain moderate. Then ``V = eᵀPe`` decays at least as
    ``exp(−2·decay·t)`` for any convex combination of the vertices.

    Parameters
    ----------
    EA_vertices : sequence of ndarray, shape (n, n)
        The matrices ``E A_i``.
    C : ndarray, shape (p, n)
        Output matrix.
    decay : float
        Required decay rate (>= 0).
    offset : float
        Strictness offset.
    solver : str
        cvxpy solver name (default Clarabel).

    Returns
    -------
    DecayGainSolution

    Raises
    ------
    InfeasibleLMIError
        Certified infeasible.
    SolverError
        Any other non-optimal status.
    """
    _check_offset(offset)
    n = C.shape[1]
    p = C.shape[0]
    P = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((n, p))
    t = cp.Variable()
    I_n = np.eye(n)
    cons = [P >> I_n, P << t * I_n, _bmat([[t * I_n, Y], [Y.T, t * np.eye(p)]]) >> 0]
    for EA in EA_vertices:
        L = EA.T @ P + P @ EA - C.T @ Y.T - Y @ C + 2.0 * decay * P
        cons.append(_sym(L) << -offset * I_n)
    prob = cp.Problem(cp.Minimize(t), cons)
    status, name, st, wall = _solve(prob, solver, "UIO gain LMI (common P over the vertices)")
    Pv = np.asarray(P.value, dtype=np.float64)
    Pv = (Pv + Pv.T) / 2
    K1 = np.asarray(np.linalg.solve(Pv, np.asarray(Y.value, dtype=np.float64)), dtype=np.float64)
    return DecayGainSolution(Pv, K1, status, name, st, wall)


def solve_fafe(
    M_list: Sequence[FloatArray],
    N_list: Sequence[FloatArray],
    weights: FloatArray,
    C: FloatArray,
    *,
    sigma: float,
    mu: float,
    offset: float = DEFAULT_OFFSET,
    solver: str = DEFAULT_SOLVER,
) -> FAFESolution:
    """Solve the FAFE LMIs of Theorem 2 (symmetric form, docs/paper-notes.md F1) on a grid.

    At grid point ``k`` with ``M_k`` and ``N_k = E F_x`` the constraints are

    ``Ξ_k = [[M_kᵀP + P M_k, −(1/σ) M_kᵀ P N_k], [·, −(2/σ) N_kᵀ P N_k + G/(σμ)]]
    ⪯ −offset·I`` and (23) ``[[η I_r, N_kᵀP − F_k C], [·, η I_n]] ⪰ 0`` (that is
    ``‖N_kᵀP − F_k C‖₂ ≤ η``),

    with ``F_k = Σ_j weights[k, j] F_j``, ``P ⪰ I``, ``G ⪰ offset·I``; minimize ``η``.

    Parameters
    ----------
    M_list, N_list : sequence of ndarray, shapes (n, n) and (n, r)
        Grid of ``M`` and ``E F_x``; equal lengths K.
    weights : ndarray, shape (K, b)
        Basis weights of the scheduled ``F`` at each grid point (``[[1.0]]`` for LTI).
    C : ndarray, shape (p, n)
        Output matrix.
    sigma, mu : float
        The positive scalars of Theorem 2.
    offset : float
        Strictness offset.
    solver : str
        cvxpy solver name (default Clarabel).

    Returns
    -------
    FAFESolution

    Raises
    ------
    InfeasibleLMIError
        Certified infeasible.
    SolverError
        Any other non-optimal status.
    """
    _check_offset(offset)
    if len(M_list) != len(N_list) or len(M_list) != weights.shape[0]:
        raise DimensionError(
            f"grid: expected equal numbers of M, N and weight rows, received "
            f"{len(M_list)}, {len(N_list)}, {weights.shape[0]}"
        )
    p, n = C.shape
    r = N_list[0].shape[1]
    b = weights.shape[1]
    P = cp.Variable((n, n), symmetric=True)
    G = cp.Variable((r, r), symmetric=True)
    Fs = [cp.Variable((r, p)) for _ in range(b)]
    eta = cp.Variable(nonneg=True)
    cons = [P >> np.eye(n), G >> offset * np.eye(r)]
    I_all = np.eye(n + r)
    for M, N, w in zip(M_list, N_list, weights, strict=True):
        PN = P @ N
        top_left = M.T @ P + P @ M
        top_right = -(1.0 / sigma) * (M.T @ PN)
        bottom = -(2.0 / sigma) * (N.T @ PN) + G / (sigma * mu)
        Xi = _bmat([[top_left, top_right], [top_right.T, bottom]])
        cons.append(_sym(Xi) << -offset * I_all)
        Fk = sum((float(wj) * Fj for wj, Fj in zip(w, Fs, strict=True)), start=0 * Fs[0])
        R = N.T @ P - Fk @ C
        cons.append(_bmat([[eta * np.eye(r), R], [R.T, eta * np.eye(n)]]) >> 0)
    prob = cp.Problem(cp.Minimize(eta), cons)
    status, name, st, wall = _solve(prob, solver, "FAFE LMI (Xi < 0 with (23))")
    Pv = np.asarray(P.value, dtype=np.float64)
    Gv = np.asarray(G.value, dtype=np.float64)
    return FAFESolution(
        (Pv + Pv.T) / 2,
        (Gv + Gv.T) / 2,
        tuple(np.asarray(F.value, dtype=np.float64) for F in Fs),
        float(np.asarray(eta.value, dtype=np.float64)),
        status,
        name,
        st,
        wall,
    )
