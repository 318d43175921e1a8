"""The localization solvers: one module each, chosen through one table.

The iteration
-------------
One damped Gauss–Newton iteration per step, for every problem of the batch at once:
``(H + lambda * (diag H + eps)) delta = -g`` with ``H = J^T W J``, ``g = J^T W r``.

* ``method="gauss-newton"``: lambda starts at 0 (a pure Gauss–Newton step). A step that
  does not decrease the cost is rejected and lambda is raised (to 1e-3, then x10): the
  safeguard turns the step into a Levenberg–Marquardt step until the cost decreases, after
  which lambda decays back to 0.
* ``method="levenberg-marquardt"``: lambda starts at 1e-3 and is divided by 10 after a
  successful step, multiplied by 10 after a failed one.
* A problem stops when an accepted step satisfies ``||delta||_inf <= tol * (1 + ||x||_inf)``,
  when an accepted step decreased the cost by less than ``1e-10`` of it (converged in
  cost: near a beacon, or with large residuals, the neglected second-order term
  ``r_s (I - u u^T) / d_s`` of the Hessian is not small, Gauss–Newton converges only
  linearly and could not meet the step test in ``max_iter``), when the gradient vanishes,
  or when the predicted decrease of a rejected step is below rounding (``1e-15 * cost``).
  Converged problems are removed from the active set.
* ``loss="huber"``: iteratively reweighted least squares on the Huber cost, weights
  ``min(1, c/|r|)``. ``huber_delta`` c defaults to ``1.345 * 1.4826 * median|r|`` of the
  least-squares solution of each problem (a robust scale estimate), floored at 1e-9 times
  the scene size; the least-squares solution is the start.

**Coincident nodes** (e.g. the paper's start ``x0 = ones``, all robots at (1, 1)): the unit
vector ``u = (p_i - p_j)/||p_i - p_j||`` of the Jacobian is undefined at distance 0. We use,
for a pair closer than 1e-12 times the scene size, a fixed direction at angle
``s * golden_angle`` (``s`` the pair index): the one-sided directional derivative of the
range along that direction. It is deterministic, finite, and the first step separates the
coincident robots; no NaN can arise.

**Dense or sparse.** For ``k <= DENSE_MAX_ROBOTS`` robots (``solver="dense"``) the
normal equations are dense ``(2k, 2k)`` systems (compiled per problem, or one batched
``numpy.linalg.solve`` on ``(B, 2k, 2k)`` with ``backend="numpy"`` and for the Huber
loss). Above (``solver="sparse"``), the batch is one block-diagonal ``scipy.sparse``
system (``B * 2k`` unknowns, a few non-zeros per row), solved with SuperLU (``spsolve``).

**Iterative (large teams).** ``solver="iterative"`` keeps the same damped Gauss–Newton
iteration and rules but solves its normal equations matrix-free by the conjugate gradient
method preconditioned with the robots' 2x2 diagonal blocks (block Jacobi), compiled with
numba (:mod:`~coopdiag.cooperation.solvers.iterative`): a product with ``H`` is one pass
over the equations, so one iteration costs O(m) per CG iteration and the memory is
O(m + k) — no factorization, no ``(2k x 2k)`` matrix (and no eigendecomposition: of the
rank tests only the local one, a robot whose measured range directions are all parallel,
flags robots, as on the sparse path). CG stops at a relative preconditioned residual
``cg_rtol`` (default 1e-8: the steps are those of the exact solve to ~1e-8) or after
``cg_max_iter`` iterations. With a beacon grid every robot is anchored nearby, the
preconditioned matrix is well conditioned and CG needs a few tens of iterations whatever
the team size (the team engine uses this solver above
:data:`~coopdiag.cooperation.localization.DENSE_MAX_ROBOTS` robots;
measured accuracy and cost in ``docs/paper-notes.md``, L8). The Huber loss and
``backend="numpy"`` fall back to the exact sparse solve.

The solvers
-----------
Every solver iterates the same damped Gauss–Newton / Levenberg–Marquardt passes
(:class:`~coopdiag.cooperation.solvers.rule.Pass`) with the same step/accept rule
(:func:`~coopdiag.cooperation.solvers.rule.accept`); they differ in how the normal
equations are built and solved:

=============  ===========  ======  ==========================================================
name           compiled     Huber   module / normal equations
=============  ===========  ======  ==========================================================
``dense``      numba        no      :mod:`.dense`: per problem, ``(2k x 2k)`` LU
``reference``  numpy        yes     :mod:`.reference`: batched ``numpy.linalg.solve``
``sparse``     numpy        yes     :mod:`.sparse`: block-diagonal ``scipy.sparse`` LU
``iterative``  numba        no      :mod:`.iterative`: matrix-free block-Jacobi PCG
=============  ===========  ======  ==========================================================

A solver that cannot run a pass (compiled under ``backend="numpy"``, or the Huber loss
on a least-squares-only solver) hands it to its ``fallback``. :func:`choose` walks that
chain. **Adding a solver** is a module with an ``iterate(problem, X, Dz, W, run)``
function and one entry in :data:`SOLVERS` (``public=True`` makes its name a valid
``solver=`` of :class:`~coopdiag.cooperation.localization.LocalizationProblem`; its
``workspace``, ``chunk_exact`` and ``counts_cg`` tell the memory estimate, the chunking
and the result what it needs: nothing else reads a solver's name).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from coopdiag.cooperation.solvers import reference, sparse
from coopdiag.cooperation.solvers.rule import Pass
from coopdiag.errors import ArgumentError

if TYPE_CHECKING:
    from coopdiag.cooperation.localization import LocalizationProblem

__all__ = ["SOLVERS", "WORKSPACES", "Pass", "Solver", "choose", "public_names"]

IterateFn = Callable[
    ["LocalizationProblem", NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
     Pass],
    tuple[NDArray[np.float64], NDArray[np.int_], NDArray[np.bool_]],
]


def _dense(problem: LocalizationProblem, X: NDArray[np.float64], Dz: NDArray[np.float64],
           W: NDArray[np.float64], run: Pass
           ) -> tuple[NDArray[np.float64], NDArray[np.int_], NDArray[np.bool_]]:
    from coopdiag.cooperation.solvers import dense  # numba: imported on first use

    return dense.iterate(problem, X, Dz, W, run)


def _iterative(problem: LocalizationProblem, X: NDArray[np.float64], Dz: NDArray[np.float64],
               W: NDArray[np.float64], run: Pass
               ) -> tuple[NDArray[np.float64], NDArray[np.int_], NDArray[np.bool_]]:
    from coopdiag.cooperation.solvers import iterative  # numba: imported on first use

    return iterative.iterate(problem, X, Dz, W, run)


@dataclass(frozen=True)
class Solver:
    """One entry of the solver table.

    Attributes
    ----------
    name : str
    iterate : callable
        ``iterate(problem, X, Dz, W, run) -> (X, iterations, done)`` over a batch.
    compiled : bool
        Needs numba (``backend="numba"``).
    robust : bool
        Runs the Huber loss (``run.delta`` not None).
    dense : bool
        Uses the problem's dense incidence (``(m, k)`` geometry, the null-space test and
        the covariance by eigendecomposition); else the gather geometry and the local
        2x2-block test.
    public : bool
        A valid ``solver=`` name.
    fallback : str or None
        The solver a pass goes to when this one cannot run it.
    workspace : {"none", "batched-dense", "per-equation", "sparse-lu"}
        The memory model of its temporaries beyond the flat solve's
        (:func:`coopdiag.cooperation._loc_limits.estimate_solve_bytes`): none (a compiled
        per-problem solve), the batch's ``(2k x 2k)`` systems, two floats per equation
        (matrix-free), or a sparse LU of the batch's block-diagonal system.
    chunk_exact : bool
        A batch solved in chunks gives the same numbers bit for bit (False when the
        solve couples the batch's problems, e.g. SuperLU's ordering of the whole system).
    counts_cg : bool
        Counts conjugate-gradient iterations (``LocalizationResult.cg_iterations``).
    """

    name: str
    iterate: IterateFn
    compiled: bool
    robust: bool
    dense: bool
    public: bool
    fallback: str | None
    workspace: Literal["none", "batched-dense", "per-equation", "sparse-lu"]
    chunk_exact: bool = True
    counts_cg: bool = False

    def __post_init__(self) -> None:
        if self.workspace not in WORKSPACES:
            raise ArgumentError(f"Solver {self.name!r}: workspace {self.workspace!r} is not "
                                f"one of {WORKSPACES}")


#: The memory models of :attr:`Solver.workspace`.
WORKSPACES = ("none", "batched-dense", "per-equation", "sparse-lu")


#: The solver table (see the module notes).
SOLVERS: dict[str, Solver] = {
    s.name: s
    for s in (
        Solver("dense", _dense, compiled=True, robust=False, dense=True, public=True,
               fallback="reference", workspace="none"),
        Solver("reference", reference.iterate, compiled=False, robust=True, dense=True,
               public=False, fallback=None, workspace="batched-dense"),
        Solver("sparse", sparse.iterate, compiled=False, robust=True, dense=False,
               public=True, fallback=None, workspace="sparse-lu", chunk_exact=False),
        Solver("iterative", _iterative, compiled=True, robust=False, dense=False,
               public=True, fallback="sparse", workspace="per-equation", counts_cg=True),
    )
}


def public_names() -> tuple[str, ...]:
    """The ``solver=`` names (besides ``"auto"``)."""
    return tuple(n for n, s in SOLVERS.items() if s.public)


def choose(name: str, backend: str, robust: bool) -> Solver:
    """The solver that runs a pass of solver ``name`` (follows the fallbacks).

    Parameters
    ----------
    name : str
        A key of :data:`SOLVERS`.
    backend : {"numba", "numpy"}
    robust : bool
        The pass uses the Huber loss.
    """
    s = SOLVERS[name]
    while (s.compiled and backend != "numba") or (robust and not s.robust):
        if s.fallback is None:  # the built-in table always ends in a robust numpy solver
            why = "the Huber loss" if robust and not s.robust else f"backend={backend!r}"
            raise ArgumentError(
                f"solver {name!r}: its table entry {s.name!r} cannot run {why} and has no "
                "fallback; give the entry a fallback solver that can (e.g. 'sparse')")
        s = SOLVERS[s.fallback]
    return s
