"""Fast adaptive fault estimation (19)–(23), LTI design (docs/paper-notes.md F1, F2, F3, F4).

Error dynamics. With ``e = x̂ − x``, ``e_y = C e``, ``e_f = f̂ − f``, the UIO (16) with the
fault channel ``E F_x f̂`` gives ``ė = M e + E F_x e_f``. With
``V = eᵀPe + (1/σ) e_fᵀ Ψ⁻¹ e_f`` and the equality ``(E F_x)ᵀ P = F C`` the condition for
``V̇ < 0`` (Lemma 1 on the ``ḟ`` term) is the symmetric matrix of docs/paper-notes.md F1

``Ξ = [[MᵀP + PM, −(1/σ) MᵀP E F_x], [·, −(2/σ)(E F_x)ᵀP(E F_x) + G/(σμ)]] ≺ 0``

(the printed (20) is neither symmetric nor this condition). The equality is relaxed as (23),
``‖(E F_x)ᵀP − F C‖₂ ≤ η``, with ``P ⪰ I`` (without it "minimize η" is trivial, item 8), and
``η`` minimized. Solved with Clarabel; the solution is always verified a posteriori in
numpy: ``margin`` = the largest eigenvalue of ``Ξ`` at the solution (< 0 holds) and
``eta`` = ``‖(E F_x)ᵀP − F C‖₂`` recomputed.

A structural obstruction is reported before solving: ``(E F_x)ᵀ P = F C`` with ``P ≻ 0``
gives ``F C E F_x = (E F_x)ᵀ P E F_x ≻ 0``, which needs ``rank(C E F_x) = r`` (the number of
faults); with the paper's outputs it is 2 < 3.

Estimator. The law (21) with the dot on ``f̂`` (item 10) in integrated form:
``ξ̇ = σ F e_y − Ḟ e_y``, ``f̂ = −Ψ (F e_y + ξ)`` (``Ḟ = 0`` for a constant F); see
:mod:`coopdiag.observers.online`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation import as_matrix, svd_rank
from coopdiag.errors import ArgumentError, InfeasibleLMIError
from coopdiag.observers.form import OnlineForm
from coopdiag.observers.lmi import DEFAULT_OFFSET, DEFAULT_SOLVER, solve_fafe
from coopdiag.observers.uio import UIODesign

__all__ = [
    "DEFAULT_ETA_TOL",
    "FAFEDesign",
    "design_fafe",
    "fafe_structure",
    "xi_matrix",
]

FloatArray = NDArray[np.float64]

#: Largest accepted a-posteriori ``η`` (docs/paper-notes.md F3: feasible means η ≤ 1e-6).
DEFAULT_ETA_TOL = 1e-6


def xi_matrix(
    M: FloatArray, N: FloatArray, P: FloatArray, G: FloatArray, sigma: float, mu: float
) -> FloatArray:
    """Assemble the symmetric Lyapunov matrix ``Ξ`` of docs/paper-notes.md F1 (Theorem 2).

    Parameters
    ----------
    M : ndarray, shape (n, n)
        Observer matrix.
    N : ndarray, shape (n, r)
        ``E F_x`` at the point considered.
    P : ndarray, shape (n, n)
        Lyapunov matrix.
    G : ndarray, shape (r, r)
        The matrix G of Theorem 2.
    sigma, mu : float
        Theorem 2's scalars.

    Returns
    -------
    ndarray, shape (n + r, n + r)
        ``Ξ``, symmetrized.
    """
    top = M.T @ P + P @ M
    off = -(1.0 / sigma) * (M.T @ P @ N)
    bot = -(2.0 / sigma) * (N.T @ P @ N) + G / (sigma * mu)
    X = np.block([[top, off], [off.T, bot]])
    return np.asarray((X + X.T) / 2, dtype=np.float64)


def fafe_structure(C: FloatArray, EFx_list: Sequence[FloatArray], Fx_rank: int) -> dict[str, Any]:
    """Structural (rank) conditions of (19), over a list of scheduling points.

    Parameters
    ----------
    C : ndarray, shape (p, n)
        Output matrix.
    EFx_list : sequence of ndarray, shape (n, r)
        ``E F_x`` at each point.
    Fx_rank : int
        ``rank(F_x)`` (the smallest over the points).

    Returns
    -------
    dict
        ``"r"``, ``"rank(F_x)"``, ``"rank(C E F_x)"`` (the smallest), ``"ok"`` (bool) and
        ``"reason"`` (empty when ok).
    """
    r = EFx_list[0].shape[1]
    rk = min(svd_rank(C @ N)[0] for N in EFx_list)
    out: dict[str, Any] = {"r": r, "rank(F_x)": Fx_rank, "rank(C E F_x)": rk}
    reasons = []
    if Fx_rank < r:
        reasons.append(
            f"rank(F_x) = {Fx_rank} < {r} faults: some faults act in the same direction and "
            "cannot be told apart; merge dependent fault channels"
        )
    if rk < r:
        reasons.append(
            f"rank(C E F_x) = {rk} < {r} faults: (19) (E F_x)^T P = F C needs "
            f"F C E F_x = (E F_x)^T P E F_x > 0, impossible when the outputs see only {rk} of "
            f"the {r} fault directions; measure the states the faults drive"
        )
    out["ok"] = not reasons
    out["reason"] = ". ".join(reasons)  # sentences: a full stop between them
    return out


@dataclass(frozen=True)
class FAFEDesign:
    """A designed fast adaptive fault estimator (Theorem 2), LTI fault matrix.

    Attributes
    ----------
    uio : UIODesign
        The observer it is built on.
    Fx : ndarray, shape (n, r)
        Fault matrix.
    sigma, mu : float
        Theorem 2's scalars.
    P : ndarray, shape (n, n)
        Lyapunov matrix, ``P ⪰ I``.
    G : ndarray, shape (r, r)
        Theorem 2's G.
    F : ndarray, shape (r, p)
        The gain of (19), ``F C ≈ (E F_x)ᵀ P``.
    eta : float
        A-posteriori ``‖(E F_x)ᵀ P − F C‖₂``.
    margin : float
        Largest eigenvalue of ``Ξ`` at the solution (over ``M`` and every LPV vertex of the
        UIO); negative means the LMI holds.
    solve_time : float
        Solver time (s) reported by the solver.
    checks : dict
        Structural ranks, solver name and status, the solver's η, wall time, offset.
    """

    uio: UIODesign
    Fx: FloatArray
    sigma: float
    mu: float
    P: FloatArray
    G: FloatArray
    F: FloatArray
    eta: float
    margin: float
    solve_time: float
    checks: dict[str, Any]

    @property
    def EFx(self) -> FloatArray:
        """``E F_x``, the fault channel of the observer."""
        return self.uio.E @ self.Fx

    def online_form(self) -> OnlineForm:
        """The matrices of the online equations (the ``ObserverDesign`` protocol).

        Raises
        ------
        UIOConditionError
            If the UIO was designed with ``A_vertices`` (see :meth:`UIODesign.online_form`).
        """
        u = self.uio
        u.online_form()  # refuses an LPV UIO
        return OnlineForm(
            u.C, u.Ly, u.M, u.Py, None, u.N, None, None, self.EFx, None, None,
            self.F, None, None, self.sigma, 1.0, None, None,
        )


def _positive(x: float, name: str) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ArgumentError(f"{name}: expected a positive number, received {x!r}") from None
    if not (np.isfinite(v) and v > 0):
        raise ArgumentError(f"{name}: expected a finite positive number, received {x!r}")
    return v


def design_fafe(
    uio: UIODesign,
    Fx: ArrayLike,
    *,
    sigma: float,
    mu: float = 1.0,
    offset: float = DEFAULT_OFFSET,
    eta_tol: float = DEFAULT_ETA_TOL,
    solver: str = DEFAULT_SOLVER,
) -> FAFEDesign:
    """Design the FAFE gain ``F`` and verify Theorem 2's LMI (docs/paper-notes.md F1, F2).

    For an LPV UIO (designed with ``A_vertices``) ``Ξ ≺ 0`` is imposed at ``M`` and at every
    vertex ``M_i`` with one common ``P``.

    Parameters
    ----------
    uio : UIODesign
        From :func:`coopdiag.observers.uio.design_uio`.
    Fx : array_like, shape (n, r)
        Fault matrix (constant).
    sigma, mu : float
        Positive scalars of Theorem 2 (``σ`` also sets the law (21)).
    offset : float
        Solver strictness offset (``Ξ ⪯ −offset·I``, ``G ⪰ offset·I``).
    eta_tol : float
        Largest accepted ``η`` (default 1e-6): above it (19) does not hold.
    solver : str
        cvxpy solver (default ``"CLARABEL"``).

    Returns
    -------
    FAFEDesign

    Raises
    ------
    InfeasibleLMIError
        Structural obstruction (``rank(C E F_x) < r``, ``rank(F_x) < r``), a certified
        infeasible LMI, or a solution failing the a-posteriori check (``margin ≥ 0`` or
        ``η > eta_tol``).
    SolverError
        The solver failed or returned an inaccurate status.
    DimensionError
        Bad shapes or scalars.
    ArgumentError
        A bad scalar (``sigma``, ``mu``, ``eta_tol``) or ``uio`` not a UIODesign.
    """
    if not isinstance(uio, UIODesign):
        raise ArgumentError(
            f"uio: expected a UIODesign from design_uio, received {type(uio).__name__}"
        )
    n = uio.n_states
    Fx_ = as_matrix(Fx, "Fx", rows=n)
    s = _positive(sigma, "sigma")
    m = _positive(mu, "mu")
    et = float(eta_tol)
    if not (np.isfinite(et) and et >= 0):
        raise ArgumentError(f"eta_tol: expected a finite number >= 0, received {eta_tol!r}")
    N = uio.E @ Fx_
    C = uio.C
    struct = fafe_structure(C, [N], svd_rank(Fx_)[0])
    checks: dict[str, Any] = {k: v for k, v in struct.items() if k not in ("ok", "reason")}
    if not struct["ok"]:
        raise InfeasibleLMIError("FAFE (19)-(20) cannot hold: " + struct["reason"])
    Ms = [uio.M, *uio.M_vertices]
    sol = solve_fafe(Ms, [N] * len(Ms), np.ones((len(Ms), 1)), C, sigma=s, mu=m,
                     offset=offset, solver=solver)
    F = sol.F_parts[0]
    margin = max(float(np.max(np.linalg.eigvalsh(xi_matrix(Mi, N, sol.P, sol.G, s, m))))
                 for Mi in Ms)
    eta = float(np.linalg.norm(N.T @ sol.P - F @ C, 2))
    checks.update(
        solver=sol.solver, status=sol.status, eta_solver=sol.eta, wall_time_s=sol.wall_time,
        offset=offset, min_eig_P=float(np.min(np.linalg.eigvalsh(sol.P))),
        min_eig_G=float(np.min(np.linalg.eigvalsh(sol.G))),
    )
    _a_posteriori(margin, eta, et, min(checks["min_eig_P"], checks["min_eig_G"]))
    return FAFEDesign(uio, Fx_, s, m, sol.P, sol.G, F, eta, margin, sol.solve_time, checks)


def _a_posteriori(margin: float, eta: float, eta_tol: float, min_eig: float) -> None:
    """Raise if the verified solution does not satisfy Theorem 2."""
    if not margin < 0:
        raise InfeasibleLMIError(
            f"FAFE a-posteriori check failed: largest eigenvalue of Xi = {margin:.6g} >= 0 at "
            "the solver's answer (the LMI does not hold); try a smaller sigma, a slower M "
            "(smaller decay or poles), or a finer grid"
        )
    if not eta <= eta_tol:
        raise InfeasibleLMIError(
            f"FAFE a-posteriori check failed: eta = ||(E F_x)^T P - F C|| = {eta:.6g} > "
            f"{eta_tol:g}: (19) does not hold with these outputs; measure more states"
        )
    if not min_eig > 0:
        raise InfeasibleLMIError(
            f"FAFE a-posteriori check failed: P or G not positive definite (min eig "
            f"{min_eig:.3g})"
        )
