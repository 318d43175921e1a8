"""Observability: matrix, numerical rank, unobservable modes, Kalman decomposition, LPV check.

Section 3 of the paper: a subsystem ``(A_i, C_i)`` with
``O_i = [C_i; C_i A_i; ...; C_i A_i^(n_i - 1)]`` of rank ``r_i < n_i`` is split (5)-(8)
into an observable part of dimension r_i and an unobservable one, the observable
coordinates first (Remark 1).

Tolerances
----------
* **Rank of O.** :func:`observability` counts the singular values of O above ``tol``.
  The default is the forward-error bound of forming O in floating point,
  ``tol = max(O.shape) * eps * ||C||_2 * sum_{k=0}^{n-1} (k + 1) ||A||_2^k``
  (:func:`default_observability_tol`): block ``C A^k`` is computed with an error of order
  ``(k + 1) eps ||C|| ||A||^k``, and rounding in A itself (e.g. after a change of basis)
  makes an unobservable direction look observable at that level. The
  ``numpy.linalg.matrix_rank`` convention ``max(shape) eps sigma_max(O)`` is too tight
  for O: on random systems with a known unobservable part in rotated coordinates the
  dropped singular values reached 200x (and, with ||A|| scaled by 10^±0.5, over 6600x) that
  tolerance, while they stayed below 0.16x the default used here
  (``tests/analysis/test_observability.py`` pins the rank on such systems). The tolerance
  and all singular values are returned, so the gap between ``sigma_r`` and
  ``sigma_(r+1)`` can be judged. O contains ``A^(n-1)``: for badly scaled A
  (``||A|| >> 1``) balance the model first, or pass ``tol`` explicitly.
* **Unobservable subspace.** The right singular vectors of O beyond the rank span
  ``ker O``, the unobservable subspace (A-invariant, inside ``ker C``).
* **Unobservable modes.** The eigenvalues of A restricted to ``ker O``; these are exactly
  the eigenvalues λ of A for which the PBH test ``rank([λI - A; C]) < n`` fails, counted
  with algebraic multiplicity. :func:`pbh_unobservable_modes` runs the PBH rank test
  itself (an independent route) with the per-λ tolerance ``sqrt(eps) * ||[λI - A; C]||_2``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation import as_matrix, svd_rank
from coopdiag.errors import DimensionError
from coopdiag.models.statespace import LinearModel, RobotModel, as_abc, as_ac

__all__ = [
    "DEFAULT_PHIDOT_GRID",
    "KalmanDecomposition",
    "LPVObservabilityReport",
    "ObservabilityReport",
    "default_observability_tol",
    "kalman_decomposition",
    "lpv_observability",
    "observability",
    "observability_matrix",
    "pbh_unobservable_modes",
    "robot_observability",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

_EPS = float(np.finfo(np.float64).eps)


def _ro(a: NDArray[Any]) -> NDArray[Any]:
    a.setflags(write=False)
    return a


def _sorted_modes(ev: NDArray[Any]) -> ComplexArray:
    ev = np.asarray(ev, dtype=np.complex128)
    # Clean signed zeros and rounding-level imaginary parts of real eigenvalues.
    scale = max(1.0, float(np.max(np.abs(ev)))) if ev.size else 1.0
    ev = np.where(np.abs(ev.imag) <= 1e3 * _EPS * scale, ev.real + 0j, ev)
    ev = np.where(np.abs(ev.real) <= 1e3 * _EPS * scale, 1j * ev.imag, ev)
    order = np.lexsort((ev.imag, ev.real))
    return np.asarray(ev[order], dtype=np.complex128)


def observability_matrix(A: ArrayLike | Any, C: ArrayLike | None = None) -> FloatArray:
    """Observability matrix ``O = [C; C A; ...; C A^(n-1)]`` of section 3.1.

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


@dataclass(frozen=True, eq=False)
class ObservabilityReport:
    """Result of :func:`observability`.

    Attributes
    ----------
    rank : int
        Numerical rank r of the observability matrix O.
    n : int
        Number of states.
    observable : bool
        ``rank == n``.
    tol : float
        Singular values of O above ``tol`` counted.
    singular_values : ndarray, shape (n,)
        Singular values of O, descending.
    unobservable_modes : ndarray of complex, shape (n - rank,)
        Eigenvalues of A on the unobservable subspace (those failing the PBH test), with
        algebraic multiplicity, sorted by real then imaginary part.
    unobservable_subspace : ndarray, shape (n, n - rank)
        Orthonormal basis of ``ker O``.
    """

    rank: int
    n: int
    observable: bool
    tol: float
    singular_values: FloatArray
    unobservable_modes: ComplexArray
    unobservable_subspace: FloatArray

    @property
    def n_unobservable(self) -> int:
        """Dimension ``n - rank`` of the unobservable subspace."""
        return self.n - self.rank

    def __str__(self) -> str:
        modes = ", ".join(f"{complex(m):.4g}" for m in self.unobservable_modes) or "none"
        status = "observable" if self.observable else "not observable"
        return (
            f"rank O = {self.rank} of {self.n} ({status}); unobservable modes: {modes}; "
            f"tol = {self.tol:.3g}"
        )


def _check_tol(tol: float | None) -> float | None:
    if tol is None:
        return None
    if isinstance(tol, bool) or not isinstance(tol, int | float | np.floating):
        raise DimensionError(f"tol: expected a finite non-negative number, received {tol!r}")
    if not (np.isfinite(tol) and tol >= 0):
        raise DimensionError(f"tol: expected a finite non-negative number, received {tol!r}")
    return float(tol)


def default_observability_tol(A: ArrayLike, C: ArrayLike) -> float:
    """Default rank tolerance for the observability matrix of ``(A, C)``.

    ``max(n p, n) * eps * ||C||_2 * sum_{k=0}^{n-1} (k + 1) ||A||_2^k``, a bound on the
    rounding error of forming ``O = [C; C A; ...; C A^(n-1)]`` (see the module docstring).

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    C : array_like, shape (p, n)
        Output matrix.

    Returns
    -------
    float
        The tolerance (0.0 for ``C = 0``).

    Raises
    ------
    DimensionError
        Bad shapes or non-finite entries.
    """
    Am, Cm = as_ac(A, C)
    n, p = Am.shape[0], Cm.shape[0]
    nA = float(np.linalg.norm(Am, 2))
    nC = float(np.linalg.norm(Cm, 2))
    growth = sum((k + 1) * nA**k for k in range(n))
    return max(n * p, n) * _EPS * nC * growth


def _observability_core(
    Am: FloatArray, Cm: FloatArray, tol: float | None
) -> tuple[ObservabilityReport, FloatArray]:
    """Return the report and the full right-singular basis V (observable directions first)."""
    n = Am.shape[0]
    O = observability_matrix(Am, Cm)
    t = _check_tol(tol)
    if t is None:
        t = default_observability_tol(Am, Cm)
    rank, s, used_tol = svd_rank(O, t)
    _, _, Vt = np.linalg.svd(O)
    V = Vt.T
    N = V[:, rank:]
    if N.shape[1]:
        modes = _sorted_modes(np.linalg.eigvals(N.T @ Am @ N))
    else:
        modes = np.zeros(0, dtype=np.complex128)
    rep = ObservabilityReport(
        rank=rank,
        n=n,
        observable=rank == n,
        tol=used_tol,
        singular_values=_ro(s[:n].copy()),
        unobservable_modes=_ro(modes),
        unobservable_subspace=_ro(N.copy()),
    )
    return rep, V


def observability(
    A: ArrayLike | Any, C: ArrayLike | None = None, tol: float | None = None
) -> ObservabilityReport:
    """Rank of the observability matrix, unobservable subspace and modes.

    Parameters
    ----------
    A : array_like, shape (n, n), or control.StateSpace or LinearModel
        State matrix, or a system (then ``C`` is omitted).
    C : array_like, shape (p, n), optional
        Output matrix.
    tol : float, optional
        Rank tolerance on the singular values of O; default
        :func:`default_observability_tol` (see the module docstring).

    Returns
    -------
    ObservabilityReport

    Raises
    ------
    DimensionError
        Bad shapes, non-finite entries, or a negative / non-finite ``tol``.
    """
    Am, Cm = as_ac(A, C)
    return _observability_core(Am, Cm, tol)[0]


def pbh_unobservable_modes(
    A: ArrayLike | Any, C: ArrayLike | None = None, tol: float | None = None
) -> ComplexArray:
    """Eigenvalues of A that fail the PBH test ``rank([λI - A; C]) < n``.

    Eigenvalues closer than ``sqrt(eps) * max(1, ||A||_2)`` are grouped and tested once, at
    their mean; each failing group contributes its eigenvalue ``min(n - rank, size)``
    times (the geometric multiplicity of the unobservable mode, which equals the algebraic
    one for a non-defective A).

    Parameters
    ----------
    A : array_like, shape (n, n), or control.StateSpace or LinearModel
        State matrix, or a system (then ``C`` is omitted).
    C : array_like, shape (p, n), optional
        Output matrix.
    tol : float, optional
        Absolute tolerance on the singular values of ``[λI - A; C]``. Default, per λ:
        ``sqrt(eps) * ||[λI - A; C]||_2``. Computed eigenvalues carry errors of order
        ``eps ||A|| kappa``, so an eps-level tolerance would miss genuine unobservable
        modes; modes observable only to a relative margin below ``sqrt(eps)`` are reported
        as unobservable. For eigenvalues of a Jordan block (defective A) the computed
        values spread by ``eps^(1/k)``: prefer :func:`observability`'s modes there.

    Returns
    -------
    ndarray of complex
        The unobservable eigenvalues, sorted by real then imaginary part (empty if
        observable).

    Raises
    ------
    DimensionError
        Bad shapes, non-finite entries, or a negative / non-finite ``tol``.
    """
    Am, Cm = as_ac(A, C)
    t = _check_tol(tol)
    n = Am.shape[0]
    ev = np.linalg.eigvals(Am)
    ctol = np.sqrt(_EPS) * max(1.0, float(np.linalg.norm(Am, 2)))
    groups: list[list[complex]] = []
    for lam in ev[np.lexsort((ev.imag, ev.real))]:
        for g in groups:
            if abs(lam - np.mean(g)) <= ctol:
                g.append(complex(lam))
                break
        else:
            groups.append([complex(lam)])
    out: list[complex] = []
    for g in groups:
        lam = complex(np.mean(g))
        P = np.vstack([lam * np.eye(n) - Am, Cm.astype(np.complex128)])
        s = np.linalg.svd(P, compute_uv=False)
        tl = np.sqrt(_EPS) * float(s[0]) if t is None else t
        deficiency = n - int(np.sum(s > tl))
        out.extend([lam] * min(deficiency, len(g)))
    return _sorted_modes(np.asarray(out, dtype=np.complex128))


@dataclass(frozen=True, eq=False)
class KalmanDecomposition:
    """Observable/unobservable (Kalman) decomposition, observable coordinates first.

    With ``x = T z`` (T orthogonal, so ``z = T^T x``), ``A = T^T A_x T``,
    ``B = T^T B_x``, ``C = C_x T`` and r = ``n_observable``:

    ``A = [[A11, 0], [A21, A22]]``, ``C = [C1, 0]``, ``(A11, C1)`` observable — the
    paper's (5)-(8) with the rows permuted as Remark 1 asks.

    Attributes
    ----------
    T : ndarray, shape (n, n)
        Orthogonal change of basis, ``x = T z``.
    A, B, C : ndarray
        The model in z coordinates. The blocks ``A[:r, r:]`` and ``C[:, r:]`` are set to
        exactly zero; their values before that are in ``coupling_residual``.
    n_observable : int
        r, the rank of the observability matrix.
    permutation : tuple of int or None
        When the unobservable subspace is spanned by coordinate axes, T is the permutation
        matrix with ``z = x[permutation]`` (original order kept within each part; e.g.
        ``(2, 3, 4, 5, 0, 1)`` for the paper's robot); otherwise None (T from the SVD).
    coupling_residual : float
        ``max(|A[:r, r:]|, |C[:, r:]|)`` computed before zeroing (rounding level).
    report : ObservabilityReport
        The observability analysis the decomposition was built from.
    """

    T: FloatArray
    A: FloatArray
    B: FloatArray
    C: FloatArray
    n_observable: int
    permutation: tuple[int, ...] | None
    coupling_residual: float
    report: ObservabilityReport

    @property
    def n(self) -> int:
        """Number of states."""
        return int(self.A.shape[0])

    @property
    def A11(self) -> FloatArray:
        """Observable block (r, r)."""
        return self.A[: self.n_observable, : self.n_observable]

    @property
    def A21(self) -> FloatArray:
        """Coupling of the observable into the unobservable part (n - r, r)."""
        return self.A[self.n_observable :, : self.n_observable]

    @property
    def A22(self) -> FloatArray:
        """Unobservable block (n - r, n - r); its eigenvalues are the unobservable modes."""
        return self.A[self.n_observable :, self.n_observable :]

    @property
    def B1(self) -> FloatArray:
        """Input matrix of the observable part (r, m)."""
        return self.B[: self.n_observable]

    @property
    def B2(self) -> FloatArray:
        """Input matrix of the unobservable part (n - r, m)."""
        return self.B[self.n_observable :]

    @property
    def C1(self) -> FloatArray:
        """Output matrix of the observable part (p, r)."""
        return self.C[:, : self.n_observable]

    def observable_part(self) -> LinearModel:
        """The observable subsystem ``(A11, B1, C1)`` (the paper's (S_i1), (7)).

        Returns
        -------
        LinearModel
            Continuous-time; same input/output behaviour as the original model.

        Raises
        ------
        DimensionError
            If nothing is observable (r = 0).
        """
        if self.n_observable == 0:
            raise DimensionError(
                "observable_part: the observable subspace is empty (rank O = 0); nothing to "
                "return"
            )
        return LinearModel(self.A11.copy(), self.B1.copy(), self.C1.copy())


def _coordinate_permutation(N: FloatArray, n: int) -> tuple[int, ...] | None:
    """Permutation (observable axes first) if span(N) is spanned by coordinate axes."""
    k = N.shape[1]
    if k == 0:
        return tuple(range(n))
    diag = np.sum(N * N, axis=1)  # diagonal of the projector N N^T
    unobs = np.flatnonzero(diag > 0.5)
    if unobs.size != k:
        return None
    P = N @ N.T
    E = np.zeros((n, n))
    E[unobs, unobs] = 1.0
    if float(np.max(np.abs(P - E))) > 100.0 * n * _EPS:
        return None
    obs = [i for i in range(n) if i not in set(unobs.tolist())]
    return (*obs, *unobs.tolist())


def kalman_decomposition(
    A: ArrayLike | Any,
    B: ArrayLike | None = None,
    C: ArrayLike | None = None,
    tol: float | None = None,
    *,
    prefer_permutation: bool = True,
) -> KalmanDecomposition:
    """Observable/unobservable decomposition with the observable coordinates first.

    T's first r columns are an orthonormal basis of the observable subspace (row space of
    O), the last ``n - r`` one of ``ker O`` (right singular vectors of O). ``ker O`` is
    A-invariant and inside ``ker C``, hence ``A[:r, r:] = 0`` and ``C[:, r:] = 0``.

    Parameters
    ----------
    A : array_like, shape (n, n), or control.StateSpace or LinearModel
        State matrix, or a system (then ``B`` and ``C`` are omitted).
    B : array_like, shape (n, m), optional
        Input matrix.
    C : array_like, shape (p, n), optional
        Output matrix.
    tol : float, optional
        Rank tolerance, as in :func:`observability`.
    prefer_permutation : bool
        If the unobservable subspace is spanned by coordinate axes (to ``100 n eps``), use
        the permutation matrix of Remark 1 for T, so that z keeps the physical states
        (default True).

    Returns
    -------
    KalmanDecomposition

    Raises
    ------
    DimensionError
        Bad shapes, non-finite entries, or a bad ``tol``.
    """
    Am, Bm, Cm = as_abc(A, B, C)
    n = Am.shape[0]
    rep, V = _observability_core(Am, Cm, tol)
    r = rep.rank
    perm = _coordinate_permutation(rep.unobservable_subspace, n) if prefer_permutation else None
    T = np.eye(n)[:, list(perm)] if perm is not None else V.copy()
    Az = T.T @ Am @ T
    Bz = T.T @ Bm
    Cz = Cm @ T
    resid = 0.0
    if r < n:
        resid = float(
            max(np.max(np.abs(Az[:r, r:]), initial=0.0), np.max(np.abs(Cz[:, r:])))
        )
        Az[:r, r:] = 0.0
        Cz[:, r:] = 0.0
    return KalmanDecomposition(
        T=_ro(T),
        A=_ro(Az),
        B=_ro(Bz),
        C=_ro(Cz),
        n_observable=r,
        permutation=perm,
        coupling_residual=resid,
        report=rep,
    )


@dataclass(frozen=True, eq=False)
class LPVObservabilityReport:
    """Result of :func:`lpv_observability`: observability over a scheduling grid.

    Attributes
    ----------
    values : tuple
        The grid points, in the order given.
    ranks : ndarray of int, shape (len(values),)
        Rank of O at each point.
    relative_margin : ndarray, shape (len(values),)
        ``sigma_r / sigma_1`` of O at each point, r the rank there (how far the weakest
        retained direction is from being lost).
    n : int
        Number of states.
    min_rank : int
        The worst (smallest) rank over the grid.
    worst_index : int
        Index of the worst point: smallest rank, then smallest relative margin.
    worst_value : object
        ``values[worst_index]``.
    worst : ObservabilityReport
        Full report at the worst point.
    observable_everywhere : bool
        ``min_rank == n``.
    """

    values: tuple[Any, ...]
    ranks: NDArray[np.int64]
    relative_margin: FloatArray
    n: int
    min_rank: int
    worst_index: int
    worst_value: Any
    worst: ObservabilityReport
    observable_everywhere: bool

    def __str__(self) -> str:
        return (
            f"rank O over {len(self.values)} scheduling values: min {self.min_rank} of "
            f"{self.n} at {self.worst_value!r}; observable everywhere: "
            f"{self.observable_everywhere}"
        )


def lpv_observability(
    A_of: Callable[[Any], ArrayLike],
    C: ArrayLike,
    grid: Iterable[Any],
    tol: float | None = None,
) -> LPVObservabilityReport:
    """Check observability of ``(A(theta), C)`` at every scheduling value of a grid.

    A grid check is necessary, not sufficient, for the LPV model (frozen-parameter
    observability at every point; nothing is claimed between points).

    Parameters
    ----------
    A_of : callable
        ``A_of(theta) -> (n, n)`` state matrix at scheduling value theta (e.g.
        ``Omni3().A`` with theta = phi_dot).
    C : array_like, shape (p, n)
        Output matrix (constant).
    grid : iterable
        Scheduling values (scalars or tuples, passed to ``A_of`` as given); not empty.
    tol : float, optional
        Rank tolerance, as in :func:`observability`.

    Returns
    -------
    LPVObservabilityReport

    Raises
    ------
    DimensionError
        ``A_of`` not callable, an empty grid, A of inconsistent size over the grid, or
        bad shapes / non-finite entries.
    """
    if not callable(A_of):
        raise DimensionError(
            f"A_of: expected a callable theta -> A(theta), received {type(A_of).__name__}"
        )
    if isinstance(grid, np.ndarray):
        values: tuple[Any, ...] = tuple(grid.tolist()) if grid.ndim == 1 else tuple(
            tuple(row) for row in grid.tolist()
        )
    else:
        values = tuple(grid)
    if not values:
        raise DimensionError("grid: expected at least one scheduling value, received none")
    Cm = as_matrix(C, "C")
    ranks: list[int] = []
    margins: list[float] = []
    reports: list[ObservabilityReport] = []
    for k, v in enumerate(values):
        Am = as_matrix(A_of(v), f"A_of({v!r})", square=True, rows=Cm.shape[1])
        if k and Am.shape[0] != reports[0].n:
            raise DimensionError(
                f"A_of({v!r}): expected shape {(reports[0].n,) * 2}, received {Am.shape}"
            )
        rep = observability(Am, Cm, tol=tol)
        reports.append(rep)
        ranks.append(rep.rank)
        s = rep.singular_values
        margins.append(float(s[rep.rank - 1] / s[0]) if rep.rank else 0.0)
    r_arr = np.asarray(ranks, dtype=np.int64)
    m_arr = np.asarray(margins, dtype=np.float64)
    worst = int(np.lexsort((m_arr, r_arr))[0])
    n = reports[0].n
    return LPVObservabilityReport(
        values=values,
        ranks=_ro(r_arr),
        relative_margin=_ro(m_arr),
        n=n,
        min_rank=int(r_arr.min()),
        worst_index=worst,
        worst_value=values[worst],
        worst=reports[worst],
        observable_everywhere=bool(r_arr.min() == n),
    )


#: Default phi_dot grid (rad/s) of :func:`robot_observability`.
DEFAULT_PHIDOT_GRID: tuple[float, ...] = tuple(float(w) for w in np.linspace(-2.0, 2.0, 9))


def robot_observability(
    model: RobotModel,
    C: Literal["paper", "full"] | ArrayLike = "paper",
    phidot_grid: Sequence[float] | FloatArray | None = None,
    tol: float | None = None,
) -> LPVObservabilityReport:
    """Observability of a robot's ``(A(phi_dot), C)`` over a grid of angular rates.

    Parameters
    ----------
    model : Omni3 or Unicycle (any :class:`~coopdiag.models.statespace.RobotModel`)
        The robot.
    C : {"paper", "full"} or array_like
        ``"paper"``: ``model.C_paper`` (default); ``"full"``: ``model.C_full``; or a
        (p, 6) output matrix.
    phidot_grid : sequence of float, optional
        Angular rates (rad/s); default nine points from -2 to 2 (``DEFAULT_PHIDOT_GRID``).
    tol : float, optional
        Rank tolerance, as in :func:`observability`.

    Returns
    -------
    LPVObservabilityReport

    Raises
    ------
    DimensionError
        Unknown output name, bad shapes, non-finite grid values.
    """
    if isinstance(C, str):
        if C == "paper":
            Cm = model.C_paper
        elif C == "full":
            Cm = model.C_full
        else:
            raise DimensionError(
                f"C: expected 'paper', 'full' or a (p, {model.n_states}) matrix, received {C!r}"
            )
    else:
        Cm = as_matrix(C, "C", cols=model.n_states)
    grid = DEFAULT_PHIDOT_GRID if phidot_grid is None else phidot_grid
    g = np.asarray(grid, dtype=np.float64)
    if g.ndim != 1 or g.size == 0 or not np.all(np.isfinite(g)):
        raise DimensionError(
            f"phidot_grid: expected a non-empty 1-D sequence of finite rates, received "
            f"shape {g.shape}"
        )
    return lpv_observability(model.A, Cm, g, tol=tol)
