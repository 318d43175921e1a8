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
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla
import scipy.signal as ssig
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation import as_matrix, as_vector
from coopdiag.errors import ArgumentError, DimensionError, UIOConditionError
from coopdiag.observers.form import OnlineForm
from coopdiag.observers.uio_conditions import (
    UIOConditions,
    _orth_complement,
    _pencil_tol,
    _unobservable_subspace,
    invariant_zeros,
    uio_conditions,
)

__all__ = [
    "UIOConditions",
    "UIODesign",
    "design_uio",
    "invariant_zeros",
    "uio_conditions",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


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
