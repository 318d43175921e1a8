"""The observability staircase's decision and its report, per decoupled component.

The machinery behind :func:`coopdiag.analysis.observability.observability` (that module's
docstring says how the rank is decided), shared by the PBH test
(:mod:`coopdiag.analysis.pbh`) and the Kalman decomposition
(:mod:`coopdiag.analysis.kalman`).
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
    balancing,
    coupling_components,
    observability_staircase,
    scaled_frobenius,
    staircase_tolerances,
    unit_rows,
)
from coopdiag.errors import ArgumentError, ObservabilityWarning
from coopdiag.models.statespace import as_ac

__all__ = ["ObservabilityReport", "default_observability_tol"]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

_EPS = float(np.finfo(np.float64).eps)


def _ro(a: NDArray[Any]) -> NDArray[Any]:
    a.setflags(write=False)
    return a


def _sorted_modes(ev: NDArray[Any], scale: float | None = None) -> ComplexArray:
    """Eigenvalues sorted by real then imaginary part, rounding-level parts cleaned.

    A real or imaginary part below ``1e3 eps scale`` is rounding (``scale``: the system's
    ``||A||_F``, so the cleaning does not depend on the unit of time; default
    ``max(1, max |ev|)``).
    """
    ev = np.asarray(ev, dtype=np.complex128)
    # Clean signed zeros and rounding-level imaginary parts of real eigenvalues.
    if scale is None:
        scale = max(1.0, float(np.max(np.abs(ev)))) if ev.size else 1.0
    ev = np.where(np.abs(ev.imag) <= 1e3 * _EPS * scale, ev.real + 0j, ev)
    ev = np.where(np.abs(ev.real) <= 1e3 * _EPS * scale, 1j * ev.imag, ev)
    order = np.lexsort((ev.imag, ev.real))
    return np.asarray(ev[order], dtype=np.complex128)



@dataclass(frozen=True)
class _Piece:
    """Staircase of one decoupled component: its states and output rows.

    ``balanced_rank`` is the rank the same staircase gives in gebal's balanced coordinates
    (the cross-check of an unbalanced decision with the default tolerance), ``None`` when
    not checked (``balance=True``, a caller's ``tol``, or gebal's scaling is uniform, so
    the balanced staircase is the same one); ``spread`` is ``max d / min d`` of that
    scaling.
    """

    states: NDArray[np.int64]
    stair: Staircase
    rows: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    balanced_rank: int | None = None
    spread: float = 1.0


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
        Also False when, unbalanced with the default tolerance, a component's decision
        differs from the same staircase's in gebal's balanced coordinates (state units
        spread over orders of magnitude: the tolerance, relative to ``||A||_F``, is set by
        the largest entries and can drop a genuine direction; docs/paper-notes.md, O8).
    warning : str
        Empty when reliable; otherwise names the component, the step, the singular value,
        its tolerance, the rank a larger tolerance gives and the tolerance range, or (unit
        dependence) both ranks and the rank ``balance=True`` gives.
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

    ``tol_C = 10 max(n, p)^2 eps ||C'||_F`` (step 1, on C' = C with each row divided by
    its largest entry: the outputs' units do not matter) and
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
    return max(staircase_tolerances(Am, unit_rows(Cm)))


def _decide(Am: FloatArray, Cm: FloatArray, tol: float | None, balance: bool) -> list[_Piece]:
    """Staircase per connected component of the coupling graph.

    Components with identical ``(A_S, C_S)`` (e.g. the members of a team of equal robots
    at the same operating point) share one staircase: the same matrices give the same
    decision.

    With ``balance=False`` and the default tolerance each component is also decided in
    gebal's balanced coordinates when gebal's scaling is not uniform (the same staircase
    on ``D^-1 A D, C D``): ``balanced_rank`` of the piece, read by :func:`_reliability`.
    """
    out: list[_Piece] = []
    seen: dict[tuple[tuple[int, ...], bytes, bytes], _Piece] = {}
    for S, rows in coupling_components(Am, Cm):
        A_s = Am[np.ix_(S, S)]
        C_s = Cm[np.ix_(rows, S)]
        key = ((*A_s.shape, *C_s.shape), A_s.tobytes(), C_s.tobytes())
        if key not in seen:
            st = observability_staircase(A_s, C_s, tol, balance=balance)
            alt: int | None = None
            spread = 1.0
            if not balance and tol is None:
                d = balancing(A_s, unit_rows(C_s))
                spread = float(np.max(d) / np.min(d))
                if spread > 1.0:
                    alt = observability_staircase(A_s, C_s, None, balance=True).rank
            seen[key] = _Piece(S, st, balanced_rank=alt, spread=spread)
        pc = seen[key]
        out.append(_Piece(S, pc.stair, rows, pc.balanced_rank, pc.spread))
    return out


def _unit_dependence(pieces: Sequence[_Piece]) -> str:
    """Warning text when some component's rank differs in balanced coordinates, else ""."""
    bad = [pc for pc in pieces if pc.balanced_rank not in (None, pc.stair.rank)]
    if not bad:
        return ""
    pc = bad[0]
    r, rb = pc.stair.rank, pc.balanced_rank
    n = sum(q.states.size for q in pieces)
    total = sum(q.stair.rank for q in pieces)
    total_b = sum(q.stair.rank if q.balanced_rank is None else q.balanced_rank for q in pieces)
    where = (f" in {len(bad)} of {len(pieces)} components (first: the one of state "
             f"{int(pc.states[0])}, {pc.states.size} states)" if len(pieces) > 1 else "")
    return (
        f"the decision depends on the state units{where}: the staircase gives observable "
        f"dimension {r} in the given coordinates and {rb} in balanced ones (gebal's diagonal "
        f"similarity, scaling spread {pc.spread:.3g}); the default tolerance is relative to "
        "||A||_F, set by the largest entries, so state units that differ by orders of "
        "magnitude can hide or create a direction, and neither decision alone can be "
        "trusted. observability(A, C, balance=True) decides in the balanced coordinates "
        f"(observable dimension {total_b} of {n}, here {total}) and says whether that "
        "decision is reliable; on the systems of docs/paper-notes.md O8 it was right, or "
        "flagged, in every such case"
    )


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
    units = _unit_dependence(pieces)
    if units:
        return False, units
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
    larger = (f"tolerances {f:.3g} times larger give observable dimension {st.rank} -> "
              f"{alt} for this component" if alt != st.rank else
              f"tolerances {f:.3g} times larger still give {st.rank} here (the weak value "
              "recurs along the staircase), so no tolerance settles it")
    return False, (
        f"{where}staircase step {step} kept a singular value {sig:.3g} only {sig / t:.3g} "
        f"times its tolerance {t:.3g} (reliable above {RELIABLE_FACTOR:.0e} times): either "
        f"a genuinely weak direction (e.g. the far end of a long chain of couplings) or "
        f"rounding of an unobservable one amplified by badly scaled state coordinates "
        f"(balance=True removes the latter); {larger}; the decision holds only for "
        f"absolute tol in [{lo:.3g}, {sig:.3g})"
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
        unobservable_modes=_ro(_sorted_modes(ev, scaled_frobenius(A))),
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

