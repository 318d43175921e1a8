"""Unknown-input observer (16)–(17) with its existence checks (docs/paper-notes.md M3, U2, 6).

The observer is ``ż = M z + N u + P_y y (+ E F_x f̂)``, ``x̂ = z − L_y y`` with

``L_y = −D_x (C D_x)⁺``, ``E = I + L_y C`` (so ``E D_x = 0``), ``M = E A − K1 C``,
``N = E B``, ``P_y = K1 − M L_y`` (then ``M E + P_y C = E A``, the first identity of (17)).

The error ``e = x̂ − x`` obeys ``ė = M e`` whatever the disturbance ``d`` is.

Existence
---------
Checked before any gain is computed, each reported by name in ``UIODesign.checks``:

1. ``D_x`` has full column rank (a rank-deficient ``D_x`` is rejected naming the dependent
   columns, docs/paper-notes.md M3);
2. ``rank(C D_x) = rank(D_x)`` (Assumption 1);
3. every finite invariant zero of ``(A, D_x, C)`` has ``Re < −tol``: the zeros are
   eigenvalues of ``M`` whatever ``K1`` is (docs/paper-notes.md U1), for an LTI model too;
4. ``(C, E A)`` detectable. Given 2, its unobservable modes *are* the invariant zeros
   (if ``(A − sI)v + D_x w = 0`` and ``C v = 0`` then ``E A v = s v``, and conversely), so
   3 and 4 fail together; 4 is kept as an independent numerical cross-check.

Invariant zeros are computed from the Rosenbrock pencil ``[[A − sI, D_x], [C, 0]]``: the
constant rows of the pencil are deflated (each step restricts to the null space of the
equations without ``s``) until every row carries ``s``; the pencil is then square with an
invertible ``B`` part (otherwise every ``s`` is a zero), and ``scipy.linalg.eigvals`` of
that generalized pencil gives the finite zeros. Deflating first, rather than asking
``eig`` for the infinite eigenvalues of the singular pencil, avoids the spurious huge
"finite" zeros that Jordan chains at infinity produce in floating point.

Tolerances
----------
Ranks use :func:`coopdiag._validation.svd_rank` with its default tolerance
``max(shape)·eps·s_max``. Null spaces in the deflation and in the unobservable subspace use
the relative tolerance ``1e-10·max(1, ‖[A D_x; C 0]‖₂)``. A zero (or mode) counts as
stable when ``Re < −tol`` with ``tol = 1e-8·max(1, ‖A‖₂)`` unless given.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg as sla
import scipy.signal as ssig
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation import as_matrix, as_vector, svd_rank
from coopdiag.errors import ArgumentError, DimensionError, UIOConditionError
from coopdiag.observers.form import OnlineForm

__all__ = [
    "UIOConditions",
    "UIODesign",
    "design_uio",
    "invariant_zeros",
    "uio_conditions",
]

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


# ---------------------------------------------------------------------------- design
@dataclass(frozen=True)
class UIODesign:
    """A designed unknown-input observer (16)–(17).

    Attributes
    ----------
    A, C, Dx : ndarray
        The model it was designed for (``A`` the nominal state matrix).
    B : ndarray or None
        Input matrix, if given; ``N = E B``.
    E, Ly, M, N, Py, K1 : ndarray
        The observer matrices; ``M = E A − K1 C`` Hurwitz, ``P_y = K1 − M L_y``.
        ``N`` has shape (n, 0) when ``B`` is None.
    checks : dict
        Each existence condition by name with its numbers, and the gain method.
    A_vertices : tuple of ndarray
        Vertices of an LPV model (empty for LTI).
    M_vertices, Py_vertices : tuple of ndarray
        ``M_i = E A_i − K1 C`` and ``P_y,i = K1 − M_i L_y`` per vertex (empty for LTI).
    P_lyap : ndarray or None
        Common Lyapunov matrix of the LPV gain LMI (None for LTI).
    """

    A: FloatArray
    C: FloatArray
    Dx: FloatArray
    B: FloatArray | None
    E: FloatArray
    Ly: FloatArray
    M: FloatArray
    N: FloatArray
    Py: FloatArray
    K1: FloatArray
    checks: dict[str, Any]
    A_vertices: tuple[FloatArray, ...] = ()
    M_vertices: tuple[FloatArray, ...] = ()
    Py_vertices: tuple[FloatArray, ...] = ()
    P_lyap: FloatArray | None = None

    @property
    def n_states(self) -> int:
        """Number of states n."""
        return int(self.A.shape[0])

    @property
    def n_outputs(self) -> int:
        """Number of outputs p."""
        return int(self.C.shape[0])

    def online_form(self) -> OnlineForm:
        """The matrices of the online equations (the ``ObserverDesign`` protocol).

        Raises
        ------
        UIOConditionError
            If the UIO was designed with ``A_vertices``: its identities hold at the nominal
            A only, so a single online form would not decouple the disturbance when A varies.
        """
        if self.A_vertices:
            raise UIOConditionError(
                "design: a UIO designed with A_vertices satisfies M E + P_y C = E A only at "
                "the nominal A, so its online form would not decouple the disturbance when A "
                "varies; use design_robot_observer (P_y scheduled with the measured phi_dot) "
                "or design at a fixed A"
            )
        n, p = self.n_states, self.n_outputs
        return OnlineForm(
            self.C, self.Ly, self.M, self.Py, None, self.N, None, None,
            np.zeros((n, 0)), None, None, np.zeros((0, p)), None, None, 0.0, 0.0, None, None,
        )

    def verify(self) -> dict[str, float]:
        """Residuals of the identities (17) and of the definition of E.

        For an LPV design the residual of ``M E + P_y C − E A`` is the maximum over the
        nominal model and every vertex.

        Returns
        -------
        dict
            ``"E Dx"``: ‖E D_x‖; ``"M E + Py C - E A"``; ``"N - E B"`` (0 without B);
            ``"E - (I + Ly C)"``; all spectral norms.
        """
        E, C = self.E, self.C
        n = self.n_states
        r17 = float(np.linalg.norm(self.M @ E + self.Py @ C - E @ self.A, 2))
        for Ai, Mi, Pi in zip(self.A_vertices, self.M_vertices, self.Py_vertices, strict=True):
            r17 = max(r17, float(np.linalg.norm(Mi @ E + Pi @ C - E @ Ai, 2)))
        rN = 0.0 if self.B is None else float(np.linalg.norm(self.N - E @ self.B, 2))
        return {
            "E Dx": float(np.linalg.norm(E @ self.Dx, 2)),
            "M E + Py C - E A": r17,
            "N - E B": rN,
            "E - (I + Ly C)": float(np.linalg.norm(E - (np.eye(n) + self.Ly @ C), 2)),
        }


def _raise_conditions(cond: UIOConditions, extra: str = "") -> None:
    failed = [k for k, v in cond.holds.items() if not v]
    msg = "UIO (16)-(17) does not exist: failed " + ", ".join(repr(k) for k in failed)
    msg += ". " + " ".join(r.rstrip(".") + "." for r in cond.reasons)
    if extra:
        msg += " " + extra
    raise UIOConditionError(msg)


def _observable_split(EA: FloatArray, C: FloatArray, tol: float) -> tuple[FloatArray, ...]:
    n = EA.shape[0]
    Tu = _unobservable_subspace(EA, C, tol)
    To = _orth_complement(Tu, n)
    return To, Tu


def _lti_gain(
    EA: FloatArray, C: FloatArray, To: FloatArray, poles: ComplexArray | None, decay: float
) -> tuple[FloatArray, str]:
    """Gain K1 = To K_o on the observable part of (C, E A); unobservable modes stay."""
    n, p = EA.shape[0], C.shape[0]
    k = To.shape[1]
    if k == 0:
        if poles is not None and len(poles):
            raise ArgumentError(
                "poles: (C, E A) has no observable part, so no pole can be placed; "
                "pass poles=None"
            )
        return np.zeros((n, p)), "none (no observable part)"
    Aoo = To.T @ EA @ To
    Co = C @ To
    u, s, vt = np.linalg.svd(Co, full_matrices=False)
    rk = int(np.sum(s > max(Co.shape) * np.finfo(float).eps * (s[0] if s.size else 0.0)))
    Ur = u[:, :rk]
    Cr = np.diag(s[:rk]) @ vt[:rk]  # Co = Ur Cr
    if poles is None:
        X = sla.solve_continuous_are(
            (Aoo + decay * np.eye(k)).T, Cr.T, np.eye(k), np.eye(rk)
        )
        Kr = X @ Cr.T
        method = f"dual LQ (CARE) on the observable part, shifted by decay = {decay:g}"
    else:
        if len(poles) != k:
            raise DimensionError(
                f"poles: expected {k} values (the observable dimension of (C, E A); "
                f"{n - k} eigenvalues of M are fixed by the invariant zeros), "
                f"received {len(poles)}"
            )
        try:
            res = ssig.place_poles(Aoo.T, Cr.T, poles)
        except ValueError as exc:
            raise ArgumentError(
                f"poles: pole placement failed ({exc}); a pole's multiplicity may not "
                f"exceed rank(C) = {rk}; use distinct poles"
            ) from None
        Kr = np.asarray(res.gain_matrix).T
        method = "pole placement (scipy.signal.place_poles)"
    Ko = Kr @ Ur.T
    return To @ Ko, method


def design_uio(
    A: ArrayLike | Any,
    C: ArrayLike | None = None,
    Dx: ArrayLike | None = None,
    *,
    B: ArrayLike | None = None,
    poles: ArrayLike | None = None,
    A_vertices: Sequence[ArrayLike] | None = None,
    decay: float = 0.5,
    tol: float | None = None,
) -> UIODesign:
    """Design the full-order unknown-input observer (16)–(17).

    Parameters
    ----------
    A : array_like, shape (n, n), or control.StateSpace or LinearModel
        State matrix (for an LPV model, the nominal value; the vertices go in
        ``A_vertices``). A state-space object supplies ``A``, ``B`` and ``C`` (then pass
        neither ``C`` nor ``B``), and ``Dx`` too if it has one (a ``LinearModel``).
    C : array_like, shape (p, n)
        Output matrix (required with a matrix ``A``).
    Dx : array_like, shape (n, q)
        Disturbance matrix, full column rank (required unless ``A`` carries it).
    B : array_like, shape (n, m), optional
        Input matrix; ``N = E B``.
    poles : array_like, optional
        Desired eigenvalues of the observable part of ``M`` (LTI only), as many as the
        observable dimension of ``(C, E A)`` (n minus the number of invariant zeros),
        closed under conjugation, each of multiplicity at most rank(C). Default: the
        dual LQ gain (CARE with Q = I, R = I) of the observable part shifted by ``decay``,
        so every movable eigenvalue has ``Re < −decay``.
    A_vertices : sequence of array_like, optional
        Vertices of an LPV model. Then ``K1`` comes from the LMI of
        :func:`coopdiag.observers.lmi.solve_decay_gain` (common ``P``, ``Y = P K1``,
        decay rate ``decay``) over the vertices and ``A``.
    decay : float
        Decay rate (>= 0) of the default / LMI gain.
    tol : float, optional
        Stability tolerance of the invariant zeros (module docstring).

    Returns
    -------
    UIODesign

    Raises
    ------
    UIOConditionError
        A condition fails; the message names it, gives the numbers and what would fix it.
    DimensionError
        Inconsistent shapes, bad poles, ``poles`` together with ``A_vertices``.
    ArgumentError
        Bad poles, ``poles`` together with ``A_vertices``, a bad ``decay``.
    InfeasibleLMIError, SolverError
        The LPV gain LMI has no solution / the solver failed.
    """
    if not isinstance(A, (np.ndarray, list, tuple)) and hasattr(A, "A") and hasattr(A, "C"):
        from coopdiag.models.statespace import as_abc

        if B is not None:
            raise ArgumentError(
                "B: received a state-space object and an explicit B; pass the object alone"
            )
        sys_ = A
        A, B, C = as_abc(sys_, None, C)
        if Dx is None:
            Dx = getattr(sys_, "Dx", None)
    if C is None or Dx is None:
        missing = " and ".join(k for k, v in (("C", C), ("Dx", Dx)) if v is None)
        raise ArgumentError(f"design_uio: expected A, C and Dx, received no {missing}")
    A_ = as_matrix(A, "A", square=True)
    n = A_.shape[0]
    C_ = as_matrix(C, "C", cols=n)
    D_ = as_matrix(Dx, "Dx", rows=n)
    B_ = None if B is None else as_matrix(B, "B", rows=n)
    if not (np.isfinite(decay) and decay >= 0):
        raise ArgumentError(f"decay: expected a finite number >= 0, received {decay!r}")
    poles_ = None
    if poles is not None:
        poles_ = np.asarray(poles, dtype=np.complex128).ravel()
        if poles_.size and np.all(np.abs(poles_.imag) == 0):
            poles_ = as_vector(poles_.real, "poles").astype(np.complex128)
        if not np.all(np.isfinite(poles_)) or np.any(poles_.real >= 0):
            raise ArgumentError(
                f"poles: expected finite values with Re < 0, received {np.asarray(poles)!r}"
            )
    verts = tuple(as_matrix(Ai, f"A_vertices[{i}]", rows=n, cols=n)
                  for i, Ai in enumerate(A_vertices or ()))
    if verts and poles_ is not None:
        raise ArgumentError(
            "poles: pole placement is for an LTI model; with A_vertices the gain comes from "
            "the LMI (pass poles=None)"
        )

    cond = uio_conditions(A_, C_, D_, tol=tol)
    if not cond.ok:
        _raise_conditions(cond)
    checks: dict[str, Any] = {k: v for k, v in cond.holds.items()}
    checks.update(cond.values)
    for i, Ai in enumerate(verts):
        ci = uio_conditions(Ai, C_, D_, tol=tol)
        if not ci.ok:
            _raise_conditions(ci, extra=f"(at A_vertices[{i}])")
        checks[f"max_re_invariant_zero[vertex {i}]"] = ci.values["max_re_invariant_zero"]
    assert cond.E is not None and cond.Ly is not None
    E, Ly = cond.E, cond.Ly
    EA = E @ A_
    null_tol = _pencil_tol(A_, D_, C_)

    P_lyap = None
    if verts:
        from coopdiag.observers.lmi import solve_decay_gain

        zmax = max(
            [checks["max_re_invariant_zero"]]
            + [checks[f"max_re_invariant_zero[vertex {i}]"] for i in range(len(verts))]
        )
        if zmax >= -decay:
            raise UIOConditionError(
                f"UIO gain LMI: an invariant zero has Re = {zmax:.6g} >= -decay = {-decay:g}; "
                "it is an eigenvalue of M for every K1, so the decay rate cannot be reached; "
                f"choose decay < {-zmax:.6g}"
            )
        sol = solve_decay_gain([EA] + [E @ Ai for Ai in verts], C_, decay)
        K1 = sol.K1
        P_lyap = sol.P
        checks["gain"] = "LMI: common P over the vertices with decay rate"
        checks["lmi_solver"] = sol.solver
        checks["lmi_solve_time_s"] = sol.solve_time
        checks["lmi_wall_time_s"] = sol.wall_time
    else:
        To, _ = _observable_split(EA, C_, null_tol)
        checks["n_observable(C, E A)"] = int(To.shape[1])
        K1, method = _lti_gain(EA, C_, To, poles_, decay)
        checks["gain"] = method
    M = EA - K1 @ C_
    Py = K1 - M @ Ly
    eigM = np.linalg.eigvals(M)
    checks["max_re_eig_M"] = float(np.max(eigM.real))
    checks["decay"] = float(decay)
    M_v = tuple(E @ Ai - K1 @ C_ for Ai in verts)
    Py_v = tuple(K1 - Mi @ Ly for Mi in M_v)
    if verts:
        Pl = P_lyap
        assert Pl is not None
        lm = max(
            float(np.max(np.linalg.eigvalsh(Mi.T @ Pl + Pl @ Mi + 2 * decay * Pl)))
            for Mi in (M, *M_v)
        )
        checks["lyapunov_margin"] = lm
        checks["max_re_eig_M_vertices"] = max(
            float(np.max(np.linalg.eigvals(Mi).real)) for Mi in M_v
        )
    if not checks["max_re_eig_M"] < 0:
        raise UIOConditionError(
            f"the designed M is not Hurwitz (max Re eig = {checks['max_re_eig_M']:.6g}); "
            "choose poles with Re < 0 or a positive decay"
        )
    N = E @ B_ if B_ is not None else np.zeros((n, 0))
    return UIODesign(
        A=A_, C=C_, Dx=D_, B=B_, E=E, Ly=Ly, M=M, N=N, Py=Py, K1=K1, checks=checks,
        A_vertices=verts, M_vertices=M_v, Py_vertices=Py_v, P_lyap=P_lyap,
    )
