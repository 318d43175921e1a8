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
from LAPACK's ``gebal`` first, which undoes badly chosen state units.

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

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag.analysis.staircase import (
    RELIABLE_FACTOR,
    Staircase,
    coupling_components,
    observability_staircase,
    staircase_tolerances,
)
from coopdiag.errors import ArgumentError, DimensionError, ObservabilityWarning
from coopdiag.models.statespace import LinearModel, as_abc, as_ac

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


@dataclass(frozen=True)
class _Piece:
    """Staircase of one decoupled component: its states and output rows."""

    states: NDArray[np.int64]
    stair: Staircase
    rows: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


@dataclass(frozen=True, eq=False)
class ObservabilityReport:
    """Result of :func:`observability`.

    Attributes
    ----------
    rank : int
        Dimension r of the observable subspace (the rank of O), from the staircase.
    n : int
        Number of states.
    observable : bool
        ``rank == n``.
    tol : float
        The largest step tolerance used (the caller's ``tol`` if given); singular values
        strictly above their step's tolerance count.
    singular_values : ndarray
        Singular values of every staircase step (component by component, step by step,
        each step descending). Not the singular values of O.
    unobservable_modes : ndarray of complex, shape (n - rank,)
        Eigenvalues of A on the unobservable subspace (those failing the PBH test), with
        algebraic multiplicity, sorted by real then imaginary part.
    gap : float
        Smallest ``sigma_r / sigma_(r+1)`` over the steps that kept and dropped singular
        values (``inf`` if none did).
    margin : float
        Smallest factor between a step's singular value and the step's tolerance (>= 1):
        how much the tolerance or the data's scale may change before the rank changes.
    block_sizes : tuple of int
        Observability indices: ``block_sizes[k]`` new observable directions at step
        k + 1, i.e. ``rank O_(k+1) - rank O_k`` with ``O_k = [C; ...; C A^(k-1)]``
        (positive entries, sum = rank).
    n_components : int
        Number of decoupled state groups decided separately (1 for a coupled system).
    method : str
        ``"staircase"`` or ``"staircase, balanced"``.
    reliable : bool
        False when some kept singular value is less than ``RELIABLE_FACTOR`` (1e6) times
        its step's tolerance: rounding of the data, amplified by the conditioning of the
        coordinates the model was written in, can produce such values from an
        unobservable direction (docs/paper-notes.md, O4), so the rank may be too high.
    warning : str
        Empty when reliable; otherwise names the component, the step, the singular value,
        its tolerance, the rank a larger tolerance gives and the tolerance range.
    tol_range : tuple of float
        ``(largest dropped, smallest kept)`` singular value over all steps: absolute
        tolerances inside this interval keep every step's decision of the weakest step
        (a first-order range: later steps may shift with the tolerance).
    """

    rank: int
    n: int
    observable: bool
    tol: float
    singular_values: FloatArray
    unobservable_modes: ComplexArray
    gap: float
    margin: float
    block_sizes: tuple[int, ...]
    n_components: int
    method: str
    reliable: bool
    warning: str
    tol_range: tuple[float, float]
    _pieces: tuple[_Piece, ...] = field(repr=False, compare=False)

    @property
    def n_unobservable(self) -> int:
        """Dimension ``n - rank`` of the unobservable subspace."""
        return self.n - self.rank

    @cached_property
    def unobservable_subspace(self) -> FloatArray:
        """Orthonormal basis, shape (n, n - rank), of the unobservable subspace ``ker O``.

        Assembled on first access (n x (n - rank) floats).
        """
        return _unobservable_basis(self._pieces, self.n, self.rank)

    def __str__(self) -> str:
        modes = ", ".join(f"{complex(m):.4g}" for m in self.unobservable_modes) or "none"
        status = "observable" if self.observable else "not observable"
        text = (
            f"observable dimension {self.rank} of {self.n} ({status}); unobservable modes: "
            f"{modes}; tol = {self.tol:.3g}, margin = {self.margin:.3g}"
        )
        return text if self.reliable else f"{text}; NOT RELIABLE: {self.warning}"


def _check_tol(tol: float | None) -> float | None:
    if tol is None:
        return None
    if isinstance(tol, bool) or not isinstance(tol, int | float | np.floating):
        raise ArgumentError(f"tol: expected a finite non-negative number, received {tol!r}")
    if not (np.isfinite(tol) and tol >= 0):
        raise ArgumentError(f"tol: expected a finite non-negative number, received {tol!r}")
    return float(tol)


def _check_balance(balance: bool) -> bool:
    if not isinstance(balance, bool | np.bool_):
        raise ArgumentError(f"balance: expected True or False, received {balance!r}")
    return bool(balance)


def default_observability_tol(A: ArrayLike, C: ArrayLike) -> float:
    """Default staircase tolerance of ``(A, C)``: ``max(tol_C, tol_A)``.

    ``tol_C = 10 max(n, p)^2 eps ||C||_F`` (step 1, on C) and
    ``tol_A = 10 max(n, p)^2 eps ||A||_F`` (steps on blocks of A), see the module docstring;
    :func:`observability` uses each at its own step, per decoupled component.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    C : array_like, shape (p, n)
        Output matrix.

    Returns
    -------
    float
        The tolerance (0.0 for ``A = 0, C = 0``).

    Raises
    ------
    DimensionError
        Bad shapes or non-finite entries.
    """
    Am, Cm = as_ac(A, C)
    return max(staircase_tolerances(Am, Cm))


def _decide(Am: FloatArray, Cm: FloatArray, tol: float | None, balance: bool) -> list[_Piece]:
    """Staircase per connected component of the coupling graph.

    Components with identical ``(A_S, C_S)`` (e.g. the members of a team of equal robots
    at the same operating point) share one staircase: the same matrices give the same
    decision.
    """
    out: list[_Piece] = []
    seen: dict[tuple[tuple[int, ...], bytes, bytes], Staircase] = {}
    for S, rows in coupling_components(Am, Cm):
        A_s = Am[np.ix_(S, S)]
        C_s = Cm[np.ix_(rows, S)]
        key = ((*A_s.shape, *C_s.shape), A_s.tobytes(), C_s.tobytes())
        if key not in seen:
            seen[key] = observability_staircase(A_s, C_s, tol, balance=balance)
        out.append(_Piece(S, seen[key], rows))
    return out


def _unobservable_basis(pieces: Sequence[_Piece], n: int, r: int) -> FloatArray:
    N = np.zeros((n, n - r))
    u = 0
    for pc in pieces:
        st, S = pc.stair, pc.states
        m = S.size - st.rank
        Nb = st.Q[:, st.rank :]
        if m and not np.all(st.scaling == 1.0):
            Nb = np.linalg.qr(st.scaling[:, None] * Nb)[0]  # x = D x_b: re-orthonormalize
        N[S, u : u + m] = Nb
        u += m
    N.setflags(write=False)
    return N


def _reliability(
    pieces: list[_Piece], tol: float | None, balance: bool, A: FloatArray, C: FloatArray
) -> tuple[bool, str]:
    """Reliability of the decision and, if unreliable, the warning text."""
    weak = [pc for pc in pieces if not pc.stair.reliable]
    if not weak:
        return True, ""
    pc = min(weak, key=lambda q: q.stair.keep_margin)
    st = pc.stair
    step, sig, t = st.weakest_kept
    f = 1.01 * sig / t
    S = pc.states
    rows = np.flatnonzero(np.any(C[:, S] != 0, axis=1))
    alt = observability_staircase(
        A[np.ix_(S, S)], C[np.ix_(rows, S)], tol, balance=balance, tol_factor=f
    ).rank
    lo = st.largest_dropped
    where = f"component of state {int(S[0])}, " if len(pieces) > 1 else ""
    return False, (
        f"{where}staircase step {step} kept a singular value {sig:.3g} only {sig / t:.3g} "
        f"times its tolerance {t:.3g} (reliable above {RELIABLE_FACTOR:.0e} times): it may "
        f"be rounding of an unobservable direction amplified by badly conditioned state "
        f"coordinates; tolerances {f:.3g} times larger give observable dimension "
        f"{st.rank} -> {alt} for this component; the decision holds only for absolute "
        f"tol in [{lo:.3g}, {sig:.3g})"
    )


def _report(
    pieces: list[_Piece],
    n: int,
    tol: float | None,
    balance: bool,
    A: FloatArray,
    C: FloatArray,
    *,
    warn: bool = True,
) -> ObservabilityReport:
    r = sum(pc.stair.rank for pc in pieces)
    modes = [np.linalg.eigvals(pc.stair.A[pc.stair.rank :, pc.stair.rank :]) for pc in pieces]
    ev = np.concatenate(modes) if modes else np.zeros(0)
    steps = max((len(pc.stair.block_sizes) for pc in pieces), default=0)
    sizes = np.zeros(steps, dtype=np.int64)
    for pc in pieces:
        sizes[: len(pc.stair.block_sizes)] += pc.stair.block_sizes
    blocks = tuple(int(b) for b in sizes if b > 0)
    svals = [s for pc in pieces for s in pc.stair.step_singular_values]
    used = tol if tol is not None else max(
        (t for pc in pieces for t in pc.stair.step_tols), default=0.0
    )
    ok, text = _reliability(pieces, tol, balance, A, C)
    if not ok and warn:
        warnings.warn(ObservabilityWarning(f"observability: {text}"), stacklevel=3)
    kept = min((pc.stair.weakest_kept[1] for pc in pieces), default=np.inf)
    dropped = max((pc.stair.largest_dropped for pc in pieces), default=0.0)
    gap = float(kept / dropped) if dropped > 0 and np.isfinite(kept) else np.inf
    return ObservabilityReport(
        rank=r,
        n=n,
        observable=r == n,
        tol=float(used),
        singular_values=_ro(np.concatenate(svals) if svals else np.zeros(0)),
        unobservable_modes=_ro(_sorted_modes(ev)),
        gap=gap,
        margin=min((pc.stair.margin for pc in pieces), default=np.inf),
        block_sizes=blocks,
        n_components=len(pieces),
        method="staircase, balanced" if balance else "staircase",
        reliable=ok,
        warning=text,
        tol_range=(float(dropped), float(kept)),
        _pieces=tuple(pieces),
    )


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
        models whose state units differ by orders of magnitude.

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


def _pbh_deficiency(Am: FloatArray, Cm: FloatArray, lam: complex, tol: float | None) -> int:
    n = Am.shape[0]
    P = np.vstack([lam * np.eye(n) - Am, Cm.astype(np.complex128)])
    sv = np.linalg.svd(P, compute_uv=False)
    tl = np.sqrt(_EPS) * float(sv[0]) if tol is None else tol
    return int(n - int(np.sum(sv > tl)))


def pbh_unobservable_modes(
    A: ArrayLike | Any, C: ArrayLike | None = None, tol: float | None = None
) -> ComplexArray:
    """Unobservable modes, each checked by the PBH test ``rank([λI - A; C]) < n``.

    Two routes, so that the answer agrees with :func:`observability` and
    :func:`kalman_decomposition` and any disagreement is reported:

    * *which* eigenvalues: the PBH rank test, run at every eigenvalue of the staircase's
      unobservable block ``A22`` and at every eigenvalue of A (grouped when closer than
      ``sqrt(eps) * max(1, ||A||_2)``). Testing at the ``A22`` eigenvalues finds defective
      modes whose computed eigenvalues of A spread by ``eps^(1/k)`` (a Jordan block of size
      k), where ``[λI - A; C]`` at the spread values is not numerically singular.
    * *how many*: algebraic multiplicity, the number of ``A22`` eigenvalues the PBH test
      confirms (the geometric multiplicity, ``n - rank``, undercounts Jordan blocks).

    When an eigenvalue of A fails the PBH test but is no ``A22`` eigenvalue, or an ``A22``
    eigenvalue passes it, an :class:`~coopdiag.errors.ObservabilityWarning` names them; the
    PBH-failing eigenvalues are returned (the former with their geometric multiplicity).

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
        as unobservable. The staircase runs with its default tolerance.

    Returns
    -------
    ndarray of complex
        The unobservable eigenvalues with multiplicity, sorted by real then imaginary part
        (empty if observable).

    Raises
    ------
    DimensionError
        Bad shapes, non-finite entries, or a negative / non-finite ``tol``.
    """
    Am, Cm = as_ac(A, C)
    t = _check_tol(tol)
    n = Am.shape[0]
    if n == 0:
        return _sorted_modes(np.zeros(0))
    pieces = _decide(Am, Cm, None, False)
    stair = _report(pieces, n, None, False, Am, Cm, warn=False).unobservable_modes
    out: list[complex] = []
    disagree: list[str] = []
    for lam in stair:
        if _pbh_deficiency(Am, Cm, complex(lam), t) > 0:
            out.append(complex(lam))
        else:
            disagree.append(f"{complex(lam):.4g} (staircase: unobservable, PBH: observable)")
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
    for g in groups:
        lam = complex(np.mean(g))
        near = stair.size and float(np.min(np.abs(stair - lam))) <= max(
            ctol, np.sqrt(_EPS) * max(1.0, abs(lam))
        ) * 1e4
        if near:
            continue
        d = _pbh_deficiency(Am, Cm, lam, t)
        if d > 0:
            out.extend([lam] * min(d, len(g)))
            disagree.append(f"{lam:.4g} (PBH: unobservable, staircase: observable)")
    if disagree:
        warnings.warn(
            ObservabilityWarning(
                "pbh_unobservable_modes: the PBH test and the observability staircase "
                f"disagree on {', '.join(disagree)}; the decision is within rounding of the "
                "data (see observability(A, C).warning), PBH answer returned"
            ),
            stacklevel=2,
        )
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
        r, the dimension of the observable subspace (``report.rank``).
    permutation : tuple of int or None
        When the unobservable subspace is spanned by coordinate axes, T is the permutation
        matrix with ``z = x[permutation]`` (original order kept within each part; e.g.
        ``(2, 3, 4, 5, 0, 1)`` for the paper's robot); otherwise None (T from the
        staircase).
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


def _component_permutation(pieces: Sequence[_Piece], n: int) -> tuple[int, ...] | None:
    """Permutation (observable axes first) if every component's ker O is axis-spanned."""
    unobs: list[int] = []
    for pc in pieces:
        st, S = pc.stair, pc.states
        N = st.Q[:, st.rank :]
        if N.shape[1] == 0:
            continue
        diag = np.sum(N * N, axis=1)  # diagonal of the projector N N^T
        ax = np.flatnonzero(diag > 0.5)
        if ax.size != N.shape[1]:
            return None
        E = np.zeros((S.size, S.size))
        E[ax, ax] = 1.0
        if float(np.max(np.abs(N @ N.T - E))) > 100.0 * S.size * _EPS:
            return None
        unobs.extend(int(i) for i in S[ax])
    u = set(unobs)
    obs = [i for i in range(n) if i not in u]
    return (*obs, *sorted(unobs))


def kalman_decomposition(
    A: ArrayLike | Any,
    B: ArrayLike | None = None,
    C: ArrayLike | None = None,
    tol: float | None = None,
    *,
    prefer_permutation: bool = True,
) -> KalmanDecomposition:
    """Observable/unobservable decomposition with the observable coordinates first.

    T is the orthogonal transform of the observability staircase that
    :func:`observability` decides the rank with (per decoupled component, the components'
    observable columns first): its first r columns span the observable subspace (row
    space of O), the last ``n - r`` the unobservable one ``ker O``. ``ker O`` is
    A-invariant and inside ``ker C``, hence ``A[:r, r:] = 0`` and ``C[:, r:] = 0``, and
    ``eig(A22)`` are the report's unobservable modes. The staircase runs without
    balancing (so that T stays orthogonal): it agrees with ``observability(A, C, tol)``,
    not necessarily with ``observability(..., balance=True)`` on badly scaled models.

    Parameters
    ----------
    A : array_like, shape (n, n), or control.StateSpace or LinearModel
        State matrix, or a system (then ``B`` and ``C`` are omitted).
    B : array_like, shape (n, m), optional
        Input matrix.
    C : array_like, shape (p, n), optional
        Output matrix.
    tol : float, optional
        Staircase tolerance, as in :func:`~coopdiag.analysis.observability.observability`.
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
    t = _check_tol(tol)
    pieces = _decide(Am, Cm, t, False)
    rep = _report(pieces, n, t, False, Am, Cm)
    r = rep.rank
    # Built component by component from each staircase (no dense n x n products): the
    # components are decoupled, so T is block structured and so are T^T A T and C T.
    perm = _component_permutation(pieces, n) if prefer_permutation else None
    # z position of each state axis in the permutation case (Remark 1's global order)
    newpos = np.argsort(np.asarray(perm, dtype=np.int64)) if perm is not None else None
    Az = np.zeros((n, n))
    Cz = np.zeros(Cm.shape)  # calloc: untouched pages stay free
    Bz = np.zeros(Bm.shape)
    T = np.zeros((n, n))
    o, u = 0, r
    resid = 0.0
    for pc in pieces:
        st, S = pc.stair, pc.states
        k = st.rank
        m = S.size - k
        if newpos is not None:
            # within the component: observable axes first, each part in original order
            mask = np.abs(st.Q[:, k:]).sum(axis=1) > 0.5 if m else np.zeros(S.size, bool)
            loc = np.concatenate([np.flatnonzero(~mask), np.flatnonzero(mask)])
            Qc = np.eye(S.size)[:, loc]
            pos = newpos[S[loc]]
        else:
            Qc = st.Q
            pos = np.concatenate([np.arange(o, o + k), np.arange(u, u + m)]).astype(np.int64)
        T[np.ix_(S, pos)] = Qc
        Ac = Qc.T @ Am[np.ix_(S, S)] @ Qc
        rows = pc.rows
        Cc = Cm[np.ix_(rows, S)] @ Qc
        if m:
            resid = max(resid, float(np.max(np.abs(Ac[:k, k:]), initial=0.0)))
            resid = max(resid, float(np.max(np.abs(Cc[:, k:]), initial=0.0)))
            Ac[:k, k:] = 0.0
            Cc[:, k:] = 0.0
        Az[np.ix_(pos, pos)] = Ac
        Cz[np.ix_(rows, pos)] = Cc
        Bz[pos] = Qc.T @ Bm[S]
        o, u = o + k, u + m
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
