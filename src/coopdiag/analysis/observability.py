"""Observability: staircase rank, unobservable modes, Kalman decomposition (section 3).

Section 3 of the paper: a subsystem ``(A_i, C_i)`` with
``O_i = [C_i; C_i A_i; ...; C_i A_i^(n_i - 1)]`` of rank ``r_i < n_i`` is split (5)-(8)
into an observable part of dimension r_i and an unobservable one, the observable
coordinates first (Remark 1).

How the rank is decided
-----------------------
Never from O: its blocks ``C A^k`` grow like ``||A||^k`` (overflow at a few hundred
states, a tolerance that depends on units and size). :func:`observability` runs the
orthogonal observability staircase of :mod:`coopdiag.analysis.staircase` (the algorithm
of SLICOT's TB01UD / TB01PD): a sequence of SVD rank decisions on blocks of C and of
orthogonally transformed A, each against a tolerance relative to its own matrix,

* step 1 (on C): ``tol_C = 10 max(n, p)^2 * eps * ||C||_F``;
* steps >= 2 (on blocks of A): ``tol_A = 10 max(n, p)^2 * eps * ||A||_F``

(ten times SLICOT's default ``N^2 eps``, times the norm). The report returns the tolerance, all step
singular values, the observability indices (``block_sizes``: new directions per step),
``gap`` (smallest ``sigma_r / sigma_(r+1)`` of a step) and ``margin`` (smallest factor
between a singular value and its step's tolerance) so a user sees how close the call was.
A caller's ``tol`` is an absolute tolerance for every staircase step.

Before the staircase the states are split into the connected components of the coupling
graph (i ~ j when ``A[i, j] != 0`` or ``A[j, i] != 0`` or an output row sees both): over
such components the system is a direct sum, the ranks add, and each component is decided
at its own scale. A team of decoupled robots is therefore decided robot by robot (exact,
linear in the team size). ``balance=True`` applies a diagonal (power-of-two) similarity
from LAPACK's ``gebal`` first, which undoes badly chosen state units. Without it (the
default), with the default tolerance, each component whose gebal scaling is not uniform
is decided a second time in the balanced coordinates; when the two ranks differ the
report is ``reliable=False`` and its warning names both ranks and the one
``balance=True`` gives (docs/paper-notes.md, O8): the relative tolerance is set by the
largest entries of A, and state units spread over 10^5 or more can hide a genuine
direction with a large gap and margin.

* **Unobservable subspace.** The last ``n - r`` columns of the staircase transform
  (A-invariant, inside ``ker C``).
* **Unobservable modes.** The eigenvalues of the unobservable block ``A22`` of the
  staircase form, with algebraic multiplicity: exactly the eigenvalues λ of A failing the
  PBH test ``rank([λI - A; C]) < n``. :func:`pbh_unobservable_modes` runs the PBH rank
  test itself (an independent route) with the per-λ tolerance
  ``sqrt(eps) * ||[λI - A; C]||_2``.
* :func:`observability_matrix` still builds O (for display and cross-checks); it is not
  used for any rank decision.
"""


from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag.analysis._obs_report import (
    ObservabilityReport,
    _check_balance,
    _check_tol,
    _decide,
    _report,
    default_observability_tol,
)
from coopdiag.analysis.kalman import KalmanDecomposition, kalman_decomposition
from coopdiag.analysis.pbh import pbh_unobservable_modes
from coopdiag.models.statespace import as_ac

__all__ = [
    "KalmanDecomposition",
    "ObservabilityReport",
    "default_observability_tol",
    "kalman_decomposition",
    "observability",
    "observability_matrix",
    "pbh_unobservable_modes",
]

FloatArray = NDArray[np.float64]


def observability_matrix(A: ArrayLike | Any, C: ArrayLike | None = None) -> FloatArray:
    """Observability matrix ``O = [C; C A; ...; C A^(n-1)]`` of section 3.1.

    For display and cross-checks only: :func:`observability` never forms O (its blocks
    grow like ``||A||^k``; see the module docstring).

    Parameters
    ----------
    A : array_like, shape (n, n), or control.StateSpace or LinearModel
        State matrix, or a system (then ``C`` is omitted).
    C : array_like, shape (p, n), optional
        Output matrix.

    Returns
    -------
    ndarray, shape (n * p, n)

    Raises
    ------
    DimensionError
        Non-square A, mismatched C, non-finite entries.
    """
    Am, Cm = as_ac(A, C)
    n = Am.shape[0]
    blocks = [Cm]
    for _ in range(n - 1):
        blocks.append(blocks[-1] @ Am)
    return np.vstack(blocks)



def observability(
    A: ArrayLike | Any,
    C: ArrayLike | None = None,
    tol: float | None = None,
    *,
    balance: bool = False,
) -> ObservabilityReport:
    """Dimension of the observable subspace, unobservable subspace and modes.

    Decided by the orthogonal observability staircase per decoupled component (module
    docstring), never from the powers of A: exact for block-diagonal teams of any size,
    independent of the units of time and outputs and of orthogonal changes of basis.

    Parameters
    ----------
    A : array_like, shape (n, n), or control.StateSpace or LinearModel
        State matrix, or a system (then ``C`` is omitted).
    C : array_like, shape (p, n), optional
        Output matrix.
    tol : float, optional
        Absolute tolerance for the singular values of every staircase step; default per
        step ``10 max(n, p)^2 eps ||C||_F`` (on C) and ``10 max(n, p)^2 eps ||A||_F`` (on A),
        n, p, A and C of each decoupled component.
    balance : bool
        Balance each component by a diagonal similarity first (default False): for
        models whose state units differ by orders of magnitude. Unbalanced with the
        default tolerance, the decision is cross-checked in balanced coordinates and
        flagged ``reliable=False`` (with an :class:`~coopdiag.errors.ObservabilityWarning`
        naming both ranks) when they differ.

    Returns
    -------
    ObservabilityReport

    Raises
    ------
    DimensionError
        Bad shapes, non-finite entries, a negative / non-finite ``tol`` or a non-bool
        ``balance``.
    """
    Am, Cm = as_ac(A, C)
    t = _check_tol(tol)
    b = _check_balance(balance)
    return _report(_decide(Am, Cm, t, b), Am.shape[0], t, b, Am, Cm)

