"""The localization solvers: one module each, chosen through one table.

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
``solver=`` of :class:`~coopdiag.cooperation.localization.LocalizationProblem`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from coopdiag.cooperation.solvers import reference, sparse
from coopdiag.cooperation.solvers.rule import Pass

if TYPE_CHECKING:
    from coopdiag.cooperation.localization import LocalizationProblem

__all__ = ["SOLVERS", "Pass", "Solver", "choose", "public_names"]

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
    """

    name: str
    iterate: IterateFn
    compiled: bool
    robust: bool
    dense: bool
    public: bool
    fallback: str | None


#: The solver table (see the module notes).
SOLVERS: dict[str, Solver] = {
    s.name: s
    for s in (
        Solver("dense", _dense, compiled=True, robust=False, dense=True, public=True,
               fallback="reference"),
        Solver("reference", reference.iterate, compiled=False, robust=True, dense=True,
               public=False, fallback=None),
        Solver("sparse", sparse.iterate, compiled=False, robust=True, dense=False,
               public=True, fallback=None),
        Solver("iterative", _iterative, compiled=True, robust=False, dense=False,
               public=True, fallback="sparse"),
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
        if s.fallback is None:  # pragma: no cover - the table always ends in a numpy solver
            raise LookupError(f"solver {s.name!r} has no fallback")
        s = SOLVERS[s.fallback]
    return s
