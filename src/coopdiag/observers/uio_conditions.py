"""The existence conditions of the unknown-input observer (16)–(17) and its invariant zeros.

What :func:`coopdiag.observers.uio.design_uio` checks before any gain is computed (that
module's docstring: the four conditions, how the invariant zeros are computed, the
tolerances); importable from :mod:`coopdiag.observers.uio` too.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg as sla
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation import as_matrix, svd_rank
from coopdiag.errors import ArgumentError, DimensionError

__all__ = ["UIOConditions", "invariant_zeros", "uio_conditions"]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

_NULL_RTOL = 1e-10
_ZERO_RTOL = 1e-8


# ---------------------------------------------------------------------------- linear algebra
def _null_space(X: FloatArray, tol: float) -> FloatArray:
    """Orthonormal basis of the null space of ``X`` (singular values <= tol are zero)."""
    k = X.shape[1]
    if X.shape[0] == 0:
        return np.eye(k)
    _, s, vt = np.linalg.svd(X, full_matrices=True)
    rank = int(np.sum(s > tol))
    return np.asarray(vt[rank:].T.conj(), dtype=X.dtype)


def _orth_complement(V: FloatArray, n: int) -> FloatArray:
    """Orthonormal basis of the orthogonal complement of span(V) in R^n (V orthonormal)."""
    if V.shape[1] == 0:
        return np.eye(n)
    q, _ = np.linalg.qr(V, mode="complete")
    return np.asarray(q[:, V.shape[1] :])


def _pencil_tol(A: FloatArray, D: FloatArray, C: FloatArray) -> float:
    p, q = C.shape[0], D.shape[1]
    big = np.block([[A, D], [C, np.zeros((p, q))]])
    return _NULL_RTOL * max(1.0, float(np.linalg.norm(big, 2)))


def invariant_zeros(A: ArrayLike, D: ArrayLike, C: ArrayLike) -> ComplexArray:
    """Finite invariant zeros of ``(A, D, C)`` from the Rosenbrock pencil.

    The zeros are the values ``s`` where ``[[A − sI, D], [C, 0]]`` loses column rank. The
    pencil's constant rows are deflated until every row carries ``s``; ``scipy.linalg``'s
    generalized eigenvalues of the remaining square pencil are the zeros.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    D : array_like, shape (n, q)
        Unknown-input (disturbance) matrix.
    C : array_like, shape (p, n)
        Output matrix.

    Returns
    -------
    ndarray of complex
        The finite zeros, sorted by real part. ``[nan]`` if the pencil loses rank for every
        ``s`` (degenerate: more unknown inputs than independent outputs can separate).

    Raises
    ------
    DimensionError
        Inconsistent shapes or non-finite entries.
    """
    A_ = as_matrix(A, "A", square=True)
    n = A_.shape[0]
    D_ = as_matrix(D, "D", rows=n)
    C_ = as_matrix(C, "C", cols=n)
    tol = _pencil_tol(A_, D_, C_)
    p, q = C_.shape[0], D_.shape[1]
    Ap = np.block([[A_, D_], [C_, np.zeros((p, q))]])
    Bp = np.zeros_like(Ap)
    Bp[:n, :n] = np.eye(n)
    for _ in range(n + p + q + 2):
        m, k = Ap.shape
        if k == 0:
            return np.zeros(0, dtype=np.complex128)
        u, s, _ = np.linalg.svd(Bp, full_matrices=True)
        b = int(np.sum(s > tol))
        if b == m:
            if m < k:
                return np.array([np.nan + 0j])  # wide pencil: a null vector for every s
            # square with invertible B: an ordinary generalized eigenproblem, all finite
            z = np.asarray(sla.eigvals(Ap, Bp), dtype=np.complex128)
            return np.asarray(z[np.argsort(z.real, kind="stable")], dtype=np.complex128)
        # rows with s: U1ᵀ; constant rows: U2ᵀ (U2ᵀ Bp = 0); restrict to their null space
        U1, U2 = u[:, :b], u[:, b:]
        Q = _null_space(U2.T @ Ap, tol)
        Ap = U1.T @ Ap @ Q
        Bp = U1.T @ Bp @ Q
    raise DimensionError("invariant_zeros: deflation did not terminate (internal error)")


def _unobservable_subspace(A: FloatArray, C: FloatArray, tol: float) -> FloatArray:
    """Orthonormal basis of the unobservable subspace of ``(C, A)``.

    The largest A-invariant subspace in ker C, by the iteration V <- V ∩ A⁻¹V from V = ker C.
    """
    n = A.shape[0]
    V = _null_space(C, tol)
    for _ in range(n + 1):
        if V.shape[1] == 0:
            return V
        resid = A @ V - V @ (V.T @ (A @ V))  # component of A V outside span V
        W = _null_space(resid, tol)
        if W.shape[1] == V.shape[1]:
            return V
        V, _ = np.linalg.qr(V @ W)
    return V


# ---------------------------------------------------------------------------- conditions
@dataclass(frozen=True)
class UIOConditions:
    """The existence conditions of the UIO (16)–(17) for one model.

    Attributes
    ----------
    holds : dict
        Condition name -> whether it holds.
    values : dict
        Named numbers behind the conditions (ranks, zeros, largest real parts, tolerance).
    reasons : tuple of str
        One sentence per failed condition: what failed, the numbers, what would fix it.
    E, Ly : ndarray or None
        ``E`` and ``L_y`` when ``rank(C D_x) = rank(D_x)`` (else None).
    """

    holds: dict[str, bool]
    values: dict[str, Any]
    reasons: tuple[str, ...]
    E: FloatArray | None = field(default=None, repr=False)
    Ly: FloatArray | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        """True when every condition holds."""
        return all(self.holds.values())


def _fmt_complex(z: ComplexArray, tol: float = 0.0) -> str:
    """Format zeros/modes; values within ``tol`` of the origin print as 0."""
    if z.size == 0:
        return "none"
    parts = []
    for v in z:
        if not np.isfinite(v):
            parts.append("every s")
        elif abs(v) <= tol:
            parts.append("0")
        elif abs(v.imag) <= 1e-12 * max(1.0, abs(v)):
            parts.append(f"{v.real:.6g}")
        else:
            parts.append(f"{v.real:.6g}{v.imag:+.6g}j")
    return "[" + ", ".join(parts) + "]"


def _measured_states(C: FloatArray) -> set[int]:
    """States measured directly: a row of C with a single non-zero entry."""
    out = set()
    for row in C:
        nz = np.flatnonzero(row)
        if nz.size == 1:
            out.add(int(nz[0]))
    return out


def _n_unstable_zeros(A: FloatArray, Dx: FloatArray, C: FloatArray, tol: float) -> int:
    z = invariant_zeros(A, Dx, C)
    if np.any(~np.isfinite(z)):
        return int(A.shape[0] + 1)
    return int(np.sum(z.real >= -tol))


def _fix_hint_for_zero(A: FloatArray, C: FloatArray, Dx: FloatArray, tol: float) -> str:
    """Greedy choice of unmeasured states whose measurement removes the unstable zeros."""
    n = A.shape[0]
    missing = [i for i in range(n) if i not in _measured_states(C)]
    chosen: list[int] = []
    Ccur = C
    count = _n_unstable_zeros(A, Dx, Ccur, tol)
    while count > 0 and missing:
        trials = [
            (_n_unstable_zeros(A, Dx, np.vstack([Ccur, np.eye(n)[i]]), tol), i) for i in missing
        ]
        best, i = min(trials)
        if best >= count:
            break
        chosen.append(i)
        missing.remove(i)
        Ccur = np.vstack([Ccur, np.eye(n)[i]])
        count = best
    if chosen and count == 0:
        return "measuring " + " and ".join(f"x[{i}]" for i in chosen) + " removes them"
    return "add outputs (rows of C) that see the zero directions, or change Dx"


def uio_conditions(
    A: ArrayLike,
    C: ArrayLike,
    Dx: ArrayLike,
    *,
    tol: float | None = None,
    state_names: Sequence[str] | None = None,
) -> UIOConditions:
    """Evaluate the UIO existence conditions (module docstring) without designing a gain.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix (for an LPV model: one frozen value).
    C : array_like, shape (p, n)
        Output matrix.
    Dx : array_like, shape (n, q)
        Disturbance matrix.
    tol : float, optional
        Stability tolerance for zeros/modes (default ``1e-8·max(1, ‖A‖₂)``).
    state_names : sequence of str, optional
        Names used in the messages (default ``x[i]``).

    Returns
    -------
    UIOConditions

    Raises
    ------
    DimensionError
        Inconsistent shapes, non-finite entries, or a negative tolerance.
    ArgumentError
        A negative tolerance.
    """
    A_ = as_matrix(A, "A", square=True)
    n = A_.shape[0]
    C_ = as_matrix(C, "C", cols=n)
    D_ = as_matrix(Dx, "Dx", rows=n)
    if tol is None:
        tol = _ZERO_RTOL * max(1.0, float(np.linalg.norm(A_, 2)))
    elif not (np.isfinite(tol) and tol >= 0):
        raise ArgumentError(f"tol: expected a finite number >= 0, received {tol!r}")
    names = list(state_names) if state_names is not None else [f"x[{i}]" for i in range(n)]
    holds: dict[str, bool] = {}
    values: dict[str, Any] = {"tol": float(tol), "n": n, "p": C_.shape[0]}
    reasons: list[str] = []

    q = D_.shape[1]
    rank_D, _, _ = svd_rank(D_)
    values["q"] = q
    values["rank(Dx)"] = rank_D
    holds["Dx full column rank"] = rank_D == q
    if rank_D < q:
        dep = _dependent_columns(D_)
        reasons.append(
            f"Dx: rank {rank_D} < {q} columns; column(s) {dep} depend on the others "
            f"(docs/paper-notes.md M3: the printed Dx has an all-zero column); keep only "
            f"independent disturbance directions"
        )
    rank_CD = svd_rank(C_ @ D_)[0]
    values["rank(C Dx)"] = rank_CD
    holds["rank(C Dx) = rank(Dx)"] = rank_CD == rank_D
    if rank_CD != rank_D:
        reasons.append(
            f"Assumption 1 fails: rank(C Dx) = {rank_CD} < rank(Dx) = {rank_D}: a "
            "disturbance direction is invisible in y; measure the states Dx acts on"
        )

    E: FloatArray | None = None
    Ly: FloatArray | None = None
    if rank_CD == rank_D and rank_D == q:
        Ly = -D_ @ np.linalg.pinv(C_ @ D_)
        E = np.eye(n) + Ly @ C_
        zeros = invariant_zeros(A_, D_, C_)
        values["invariant_zeros"] = _fmt_complex(zeros, tol)
        values["n_invariant_zeros"] = int(zeros.size)
        degenerate = bool(np.any(~np.isfinite(zeros)))
        max_re = float(np.max(zeros.real)) if zeros.size and not degenerate else -np.inf
        if degenerate:
            max_re = np.inf
        values["max_re_invariant_zero"] = max_re
        zeros_ok = max_re < -tol
        holds["invariant zeros stable"] = zeros_ok
        if not zeros_ok:
            bad = zeros[~(zeros.real < -tol)] if not degenerate else zeros
            at_zero = bool(np.any(np.abs(bad) <= tol)) if not degenerate else False
            hint = _fix_hint_for_zero(A_, C_, D_, tol) if not degenerate else ""
            msg = (
                f"invariant zero(s) of (A, Dx, C) at s = {_fmt_complex(bad, tol)} with Re >= "
                f"-{tol:.3g}: they are eigenvalues of M = E A - K1 C for every K1, so no "
                "Hurwitz M exists"
            )
            if at_zero:
                msg += " (a zero at s = 0: an unmeasured integrator, e.g. a position)"
            if hint:
                msg += "; " + _rename(hint, names)
            reasons.append(msg)
        EA = E @ A_
        V = _unobservable_subspace(EA, C_, _pencil_tol(A_, D_, C_))
        modes: ComplexArray = np.asarray(
            np.linalg.eigvals(V.T @ EA @ V) if V.shape[1] else np.zeros(0), dtype=np.complex128
        )
        values["unobservable_modes(C, E A)"] = _fmt_complex(np.sort_complex(modes), tol)
        max_re_u = float(np.max(modes.real)) if modes.size else -np.inf
        values["max_re_unobservable_mode"] = max_re_u
        holds["(C, E A) detectable"] = max_re_u < -tol
        if not max_re_u < -tol:
            reasons.append(
                f"(C, E A) is not detectable: unobservable mode(s) "
                f"{_fmt_complex(modes[modes.real >= -tol], tol)} (they are the invariant zeros)"
            )
    else:
        holds["invariant zeros stable"] = False
        holds["(C, E A) detectable"] = False
        values["invariant_zeros"] = "not computed (rank condition failed)"
    return UIOConditions(holds, values, tuple(reasons), E, Ly)


def _rename(text: str, names: Sequence[str]) -> str:
    for i in range(len(names) - 1, -1, -1):
        text = text.replace(f"x[{i}]", names[i])
    return text


def _dependent_columns(D: FloatArray) -> list[int]:
    """Indices of columns that are linear combinations of earlier columns."""
    dep = []
    for j in range(D.shape[1]):
        r_with = svd_rank(D[:, : j + 1])[0]
        r_without = svd_rank(D[:, :j])[0] if j > 0 else 0
        if r_with == r_without:
            dep.append(j)
    return dep
