"""UIO + FAFE for an LPV robot such as :class:`coopdiag.Omni3` (docs/paper-notes.md U1–F3).

The robot is ``ẋ = A(φ̇) x + B(φ)(u + f) + D_x d`` with ``A(φ̇) = A0 + φ̇ A1``,
``B(φ) = B0 + cos φ Bc + sin φ Bs`` and additive actuator faults (``F_x = B(φ)``).

Design (:func:`design_robot_observer`):

1. existence checks (:func:`observer_conditions`): the UIO conditions at every ``φ̇`` of the
   verification grid, ``φ`` and ``φ̇`` measured directly (the scheduling uses the measured
   values), ``E A1`` in the row space of ``C`` (so ``M`` can be held constant),
   ``rank(C E B(φ)) = r`` on the φ grid;
2. ``M_d`` = the LTI UIO at ``φ̇ = 0`` (:func:`~coopdiag.observers.uio.design_uio` with
   ``decay``/``poles``), then ``K1(φ̇) = K1_0 + φ̇ K1_1`` with ``K1_1 = E A1 C⁺`` so that
   ``M = E A(φ̇) − K1(φ̇) C = M_d`` for every ``φ̇`` and ``P_y(φ̇) = Py0 + φ̇ Py1`` with
   ``Py0 = K1_0 − M L_y``, ``Py1 = K1_1`` (docs/paper-notes.md U1);
3. the FAFE LMI with ``F(φ) = F0 + cos φ F1 + sin φ F2`` imposed at ``n_phi`` equally spaced
   headings with a common ``P`` and ``G`` (``Ξ`` does not depend on ``φ̇`` since ``M`` is
   constant);
4. a-posteriori check on a dense ``verify_n_phi × verify_n_phidot`` grid over
   ``[0, 2π) × [−φ̇_max, φ̇_max]``, with ``M(φ̇)`` recomputed from the scheduled gain:
   ``margin`` = the largest eigenvalue of ``Ξ``, ``eta`` = the largest
   ``‖(E B(φ))ᵀP − F(φ)C‖₂``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation import as_matrix
from coopdiag.errors import CoopdiagError
from coopdiag.models.robot import RobotModel
from coopdiag.observers.fafe import (
    DEFAULT_ETA_TOL,
    _a_posteriori,
    _positive,
    xi_matrix,
)
from coopdiag.observers.form import OnlineForm
from coopdiag.observers.lmi import DEFAULT_OFFSET, DEFAULT_SOLVER, solve_fafe
from coopdiag.observers.robot_structure import (
    _check_grid_args,
    _raise_for,
    _structure,
    _validate_model,
)
from coopdiag.observers.uio import UIODesign, design_uio

__all__ = [
    "ObserverConditions",
    "RobotObserverDesign",
    "design_robot_observer",
    "observer_conditions",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RobotObserverDesign:
    """UIO (16)–(17) + scheduled FAFE (19)–(23) for an LPV robot.

    Field names and the online equations are the contract with the simulation engine
    (see :func:`coopdiag.observers.online.observer_rhs`).

    Attributes
    ----------
    C : ndarray, shape (p, n)
        Output matrix.
    E, Ly, M : ndarray
        ``E = I + L_y C``, ``L_y = −D_x (C D_x)⁺``, ``M`` constant Hurwitz.
    Py0, Py1 : ndarray, shape (n, p)
        ``P_y(φ̇) = Py0 + φ̇ Py1``.
    EB0, EBc, EBs : ndarray, shape (n, r)
        ``E B(φ) = EB0 + cos φ EBc + sin φ EBs`` (= ``N(φ) = E F_x(φ)``).
    F0, F1, F2 : ndarray, shape (r, p)
        ``F(φ) = F0 + cos φ F1 + sin φ F2``.
    P : ndarray, shape (n, n)
        Common Lyapunov matrix, ``P ⪰ I``.
    G : ndarray, shape (r, r)
        Theorem 2's G.
    sigma, mu : float
        Theorem 2's scalars (``σ`` is also the law's).
    eta : float
        Largest ``‖(E B(φ))ᵀP − F(φ)C‖₂`` on the verification grid.
    margin : float
        Largest eigenvalue of ``Ξ`` on the verification grid (< 0 holds).
    solve_time : float
        Solver time of the FAFE LMI (s), as reported by the solver.
    phi_output, phidot_output : int
        Entries of ``y`` that carry ``φ`` and ``φ̇``.
    checks : dict
        Conditions and numbers (see :func:`observer_conditions`), solver, grid sizes.
    uio : UIODesign
        The LTI UIO at ``φ̇ = 0`` (``B`` at ``φ = 0``) it was built from.
    """

    C: FloatArray
    E: FloatArray
    Ly: FloatArray
    M: FloatArray
    Py0: FloatArray
    Py1: FloatArray
    EB0: FloatArray
    EBc: FloatArray
    EBs: FloatArray
    F0: FloatArray
    F1: FloatArray
    F2: FloatArray
    P: FloatArray
    G: FloatArray
    sigma: float
    mu: float
    eta: float
    margin: float
    solve_time: float
    phi_output: int
    phidot_output: int
    checks: dict[str, Any] = field(repr=False)
    uio: UIODesign = field(repr=False)

    @property
    def n_states(self) -> int:
        """Number of states n."""
        return int(self.M.shape[0])

    @property
    def n_outputs(self) -> int:
        """Number of outputs p."""
        return int(self.C.shape[0])

    @property
    def n_faults(self) -> int:
        """Number of faults r (= inputs)."""
        return int(self.EB0.shape[1])

    def F(self, phi: float) -> FloatArray:
        """The scheduled gain ``F(φ)``, shape (r, p)."""
        return np.asarray(self.F0 + np.cos(phi) * self.F1 + np.sin(phi) * self.F2, dtype=np.float64)

    def EB(self, phi: float) -> FloatArray:
        """``E B(φ)``, shape (n, r)."""
        out = self.EB0 + np.cos(phi) * self.EBc + np.sin(phi) * self.EBs
        return np.asarray(out, dtype=np.float64)

    def Py(self, phidot: float) -> FloatArray:
        """``P_y(φ̇)``, shape (n, p)."""
        return self.Py0 + phidot * self.Py1

    def K1(self, phidot: float) -> FloatArray:
        """The scheduled UIO gain ``K1(φ̇) = P_y(φ̇) + M L_y``, shape (n, p)."""
        return self.Py(phidot) + self.M @ self.Ly

    def online_form(self) -> OnlineForm:
        """The matrices of the online equations (the ``ObserverDesign`` protocol)."""
        return OnlineForm(
            self.C, self.Ly, self.M, self.Py0, self.Py1, self.EB0, self.EBc, self.EBs,
            self.EB0, self.EBc, self.EBs, self.F0, self.F1, self.F2, self.sigma, 1.0,
            self.phi_output, self.phidot_output,
        )


@dataclass(frozen=True)
class ObserverConditions:
    """Which UIO/FAFE conditions hold for a robot and an output matrix, and why.

    Attributes
    ----------
    C : ndarray, shape (p, n)
        The output matrix examined.
    holds : dict
        Condition name -> bool (in the order checked).
    values : dict
        Named numbers (ranks, zeros, residuals, margin, eta, solve time).
    reasons : tuple of str
        One sentence per failed condition, with the numbers and what would fix it.
    uio_exists, fafe_exists : bool
        Whether the UIO, and the whole UIO + FAFE design, exist.
    margin, eta, solve_time : float or None
        From the FAFE design when it was attempted (None otherwise).
    """

    C: FloatArray
    holds: dict[str, bool]
    values: dict[str, Any]
    reasons: tuple[str, ...]
    uio_exists: bool
    fafe_exists: bool
    margin: float | None = None
    eta: float | None = None
    solve_time: float | None = None

    def as_dict(self) -> dict[str, Any]:
        """A JSON-friendly summary (for the CLI ``analyze`` command).

        Returns
        -------
        dict
            ``holds``, ``values`` (floats, ints, bools, strings), ``reasons``,
            ``uio_exists``, ``fafe_exists``, ``margin``, ``eta``, ``solve_time_s``.
        """
        def clean(v: Any) -> Any:
            if isinstance(v, (bool, np.bool_)):
                return bool(v)
            if isinstance(v, (int, np.integer)):
                return int(v)
            if isinstance(v, (float, np.floating)):
                f = float(v)
                return f if np.isfinite(f) else str(f)
            return str(v)

        return {
            "C": self.C.tolist(),
            "holds": {k: bool(v) for k, v in self.holds.items()},
            "values": {k: clean(v) for k, v in self.values.items()},
            "reasons": list(self.reasons),
            "uio_exists": self.uio_exists,
            "fafe_exists": self.fafe_exists,
            "margin": self.margin,
            "eta": self.eta,
            "solve_time_s": self.solve_time,
        }


def design_robot_observer(
    model: RobotModel,
    C: ArrayLike,
    *,
    sigma: float = 2.0,
    mu: float = 1.0,
    decay: float = 0.5,
    poles: ArrayLike | None = None,
    n_phi: int = 24,
    phidot_max: float = 10.0,
    verify_n_phi: int = 361,
    verify_n_phidot: int = 11,
    offset: float = DEFAULT_OFFSET,
    eta_tol: float = DEFAULT_ETA_TOL,
    solver: str = DEFAULT_SOLVER,
) -> RobotObserverDesign:
    """Design the UIO + scheduled FAFE of a robot (module docstring; paper-notes U1–F3).

    Parameters
    ----------
    model : robot
        Exposes ``A_parts()``, ``B_affine()``, ``Dx``, ``phi_index``, ``phidot_index``,
        ``n_states``, ``n_inputs`` (e.g. :class:`coopdiag.Omni3`).
    C : array_like, shape (p, n)
        Output matrix; must measure ``φ`` and ``φ̇`` directly (unit rows).
    sigma, mu : float
        Theorem 2's scalars.
    decay : float
        Decay rate of the default UIO gain at ``φ̇ = 0`` (``M_d``).
    poles : array_like, optional
        Eigenvalues of ``M_d`` by pole placement instead.
    n_phi : int
        Headings at which the LMIs are imposed.
    phidot_max : float
        Range ``[−φ̇_max, φ̇_max]`` of the UIO checks and the a-posteriori check (rad/s).
    verify_n_phi, verify_n_phidot : int
        Dense verification grid sizes.
    offset : float
        Solver strictness offset.
    eta_tol : float
        Largest accepted a-posteriori ``η``.
    solver : str
        cvxpy solver (default ``"CLARABEL"``).

    Returns
    -------
    RobotObserverDesign

    Raises
    ------
    UIOConditionError
        A UIO condition fails at some ``φ̇`` of the grid (e.g. the paper's outputs: invariant
        zeros at s = 0 from the unmeasured position), or ``M`` cannot be held constant. The
        message lists every failed condition, FAFE's included.
    MissingMeasurementError
        ``φ`` or ``φ̇`` is not measured (and the UIO conditions hold).
    InfeasibleLMIError
        ``rank(C E F_x) < r``, a certified infeasible LMI, or a failed a-posteriori check.
    SolverError
        The solver failed or returned an inaccurate status.
    DimensionError
        Bad shapes or parameters.
    ArgumentError
        A bad parameter value.
    """
    A0, A1, B0, Bc, Bs, Dx = _validate_model(model)
    n = A0.shape[0]
    C_ = as_matrix(C, "C", cols=n)
    s = _positive(sigma, "sigma")
    m_ = _positive(mu, "mu")
    _check_grid_args(n_phi, phidot_max, verify_n_phi, verify_n_phidot)
    holds, values, reasons, kinds, ex = _structure(model, C_, n_phi, phidot_max,
                                                   verify_n_phidot)
    if kinds:
        _raise_for(kinds, reasons)
    uio = design_uio(A0, C_, Dx, B=B0 + Bc, poles=poles, decay=decay)
    E, Ly, M = uio.E, uio.Ly, uio.M
    K11 = ex["K11"]
    Py0 = uio.Py
    Py1 = K11
    EB0, EBc, EBs = E @ B0, E @ Bc, E @ Bs
    phis = 2 * np.pi * np.arange(n_phi) / n_phi
    Ns = [EB0 + np.cos(f) * EBc + np.sin(f) * EBs for f in phis]
    W = np.stack([np.ones(n_phi), np.cos(phis), np.sin(phis)], axis=1)
    sol = solve_fafe([M] * n_phi, Ns, W, C_, sigma=s, mu=m_, offset=offset, solver=solver)
    F0, F1, F2 = sol.F_parts
    design = RobotObserverDesign(
        C=C_, E=E, Ly=Ly, M=M, Py0=Py0, Py1=Py1, EB0=EB0, EBc=EBc, EBs=EBs,
        F0=F0, F1=F1, F2=F2, P=sol.P, G=sol.G, sigma=s, mu=m_, eta=np.nan, margin=np.nan,
        solve_time=sol.solve_time, phi_output=int(ex["phi_out"]),
        phidot_output=int(ex["phidot_out"]), checks={}, uio=uio,
    )
    t0 = time.perf_counter()
    ver = _verify_design(design, A0, A1, phidot_max, verify_n_phi, verify_n_phidot)
    checks: dict[str, Any] = dict(holds)
    checks.update(values)
    checks.update(uio.checks)
    checks.update(ver)
    checks.update(
        solver=sol.solver, status=sol.status, eta_solver=sol.eta, wall_time_s=sol.wall_time,
        verify_time_s=time.perf_counter() - t0, offset=offset, n_phi=n_phi,
        phidot_max=float(phidot_max), verify_grid=f"{verify_n_phi} x {verify_n_phidot}",
        min_eig_P=float(np.min(np.linalg.eigvalsh(sol.P))),
        min_eig_G=float(np.min(np.linalg.eigvalsh(sol.G))),
    )
    _a_posteriori(ver["margin"], ver["eta"], float(eta_tol),
                  min(checks["min_eig_P"], checks["min_eig_G"]))
    return _replace(design, eta=ver["eta"], margin=ver["margin"], checks=checks)


def _replace(d: RobotObserverDesign, **kw: Any) -> RobotObserverDesign:
    from dataclasses import replace

    return replace(d, **kw)


def _verify_design(
    d: RobotObserverDesign, A0: FloatArray, A1: FloatArray, phidot_max: float,
    n_phi: int, n_phidot: int,
) -> dict[str, float]:
    """Dense a-posteriori check: margin, eta and the identity residuals over the grid."""
    phis = np.linspace(0.0, 2 * np.pi, n_phi)
    phidots = np.linspace(-phidot_max, phidot_max, n_phidot) if n_phidot > 1 else np.zeros(1)
    E, C = d.E, d.C
    margin = -np.inf
    r17 = 0.0
    dM = 0.0
    Ms = []
    for w in phidots:
        Mw = E @ (A0 + w * A1) - d.K1(w) @ C  # recomputed from the scheduled gain
        dM = max(dM, float(np.linalg.norm(Mw - d.M, 2)))
        r17 = max(r17, float(np.linalg.norm(d.M @ E + d.Py(w) @ C - E @ (A0 + w * A1), 2)))
        Ms.append(Mw)
    eta = 0.0
    for f in phis:
        N = d.EB(f)
        eta = max(eta, float(np.linalg.norm(N.T @ d.P - d.F(f) @ C, 2)))
        for Mw in Ms:
            lam = float(np.max(np.linalg.eigvalsh(xi_matrix(Mw, N, d.P, d.G, d.sigma, d.mu))))
            margin = max(margin, lam)
    return {
        "margin": margin,
        "eta": eta,
        "max ||M(phidot) - M||": dM,
        "max ||M E + Py(phidot) C - E A(phidot)||": r17,
        "||E Dx||": float(np.linalg.norm(E @ d.uio.Dx, 2)),
    }


def observer_conditions(
    model: RobotModel,
    C: ArrayLike,
    *,
    sigma: float = 2.0,
    mu: float = 1.0,
    decay: float = 0.5,
    n_phi: int = 24,
    phidot_max: float = 10.0,
    verify_n_phi: int = 361,
    verify_n_phidot: int = 11,
) -> ObserverConditions:
    """Report which UIO/FAFE conditions hold for ``model`` with outputs ``C``, and why.

    When every structural condition holds the full design is attempted
    (:func:`design_robot_observer`) and its margin, η and LMI solve time are reported;
    the report never raises for a failed condition.

    Parameters
    ----------
    model : robot
        As for :func:`design_robot_observer`.
    C : array_like, shape (p, n)
        Output matrix (e.g. ``model.C_paper`` or ``model.C_full``).
    sigma, mu, decay, n_phi, phidot_max, verify_n_phi, verify_n_phidot
        As for :func:`design_robot_observer`.

    Returns
    -------
    ObserverConditions

    Raises
    ------
    DimensionError
        Bad shapes or parameters.
    ArgumentError
        A bad parameter value.
    """
    A0 = _validate_model(model)[0]
    C_ = as_matrix(C, "C", cols=A0.shape[0])
    _check_grid_args(n_phi, phidot_max, verify_n_phi, verify_n_phidot)
    holds, values, reasons, kinds, _ = _structure(model, C_, n_phi, phidot_max,
                                                  verify_n_phidot)
    uio_ok = "uio" not in kinds
    margin = eta = st = None
    fafe_ok = False
    if not kinds:
        try:
            d = design_robot_observer(
                model, C_, sigma=sigma, mu=mu, decay=decay, n_phi=n_phi,
                phidot_max=phidot_max, verify_n_phi=verify_n_phi,
                verify_n_phidot=verify_n_phidot,
            )
        except CoopdiagError as exc:
            holds["FAFE LMI feasible"] = False
            reasons.append(str(exc))
        else:
            holds["FAFE LMI feasible"] = True
            fafe_ok = True
            margin, eta, st = d.margin, d.eta, d.solve_time
            values.update(margin=d.margin, eta=d.eta, solve_time_s=d.solve_time,
                          wall_time_s=d.checks["wall_time_s"], solver=d.checks["solver"],
                          max_re_eig_M=d.checks["max_re_eig_M"])
    else:
        holds["FAFE LMI feasible"] = False
        values["FAFE LMI"] = "not attempted: a structural condition fails"
    return ObserverConditions(C_, holds, values, tuple(reasons), uio_ok, fafe_ok,
                              margin, eta, st)
