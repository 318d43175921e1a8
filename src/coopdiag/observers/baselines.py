"""Baselines for comparison, with the interface of the FAFE observer.

* **Luenberger observer** (no decoupling): ``x̂̇ = A x̂ + B u + L (y − C x̂)``, i.e. the UIO
  equations with ``E = I``, ``L_y = 0``, ``M = A − L C``, ``P_y = L`` and no fault estimate
  (``f̂ ≡ 0``). The gain ``L`` is placed like the UIO's (:func:`design_luenberger`: pole
  placement, or the dual LQ gain shifted by ``decay``); for a robot it is scheduled,
  ``L(φ̇) = L0 + φ̇ A1 C⁺``, so that ``M`` is constant (:func:`design_robot_luenberger`). The
  disturbance ``d`` enters its error, ``ė = M e − D_x d − F_x f``: this is what the UIO
  removes.
* **Conventional adaptive fault estimator** (AFE): the law ``f̂̇ = −Ψ σ F e_y`` without the
  derivative term of (21), on the same UIO and with the same gain ``F`` as the FAFE design
  it is built from (:func:`design_afe`), so a comparison isolates the derivative term. In
  the integrated form it is ``f̂ = −Ψ ξ``, ``ξ̇ = σ F e_y`` (``kappa = 0`` in
  :mod:`coopdiag.observers.online`).

All of them run through :func:`~coopdiag.observers.online.observer_rhs`,
:func:`~coopdiag.observers.online.step_rk4` and
:func:`~coopdiag.observers.online.check_step_size`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation import as_matrix
from coopdiag.errors import (
    ArgumentError,
    DimensionError,
    MissingMeasurementError,
    NotObservableError,
)
from coopdiag.models.robot import RobotModel
from coopdiag.observers.fafe import FAFEDesign
from coopdiag.observers.online import OnlineForm
from coopdiag.observers.robot import RobotObserverDesign
from coopdiag.observers.robot_structure import _direct_output, _validate_model
from coopdiag.observers.uio import _lti_gain, _observable_split
from coopdiag.observers.uio_conditions import _fmt_complex, _pencil_tol

__all__ = [
    "AFEDesign",
    "LuenbergerDesign",
    "design_afe",
    "design_luenberger",
    "design_robot_luenberger",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LuenbergerDesign:
    """A Luenberger observer (no disturbance decoupling, no fault estimate).

    Attributes
    ----------
    C : ndarray, shape (p, n)
        Output matrix.
    M : ndarray, shape (n, n)
        ``A − L C`` (constant; for a robot ``A(φ̇) − L(φ̇) C``), Hurwitz.
    L0, L1 : ndarray, shape (n, p)
        ``L(φ̇) = L0 + φ̇ L1`` (``L1 = 0`` for an LTI design).
    B0, Bc, Bs : ndarray, shape (n, m)
        ``B(φ) = B0 + cos φ Bc + sin φ Bs`` (``Bc = Bs = 0`` for LTI).
    n_faults : int
        Width of the (always zero) fault estimate, to share the FAFE interface.
    phi_output, phidot_output : int or None
        Entries of y with ``φ``, ``φ̇`` (None for LTI).
    checks : dict
        Observability numbers and the gain method.
    """

    C: FloatArray
    M: FloatArray
    L0: FloatArray
    L1: FloatArray
    B0: FloatArray
    Bc: FloatArray
    Bs: FloatArray
    n_faults: int
    phi_output: int | None
    phidot_output: int | None
    checks: dict[str, Any]

    def online_form(self) -> OnlineForm:
        """The matrices of the online equations (the ``ObserverDesign`` protocol)."""
        n, p = self.M.shape[0], self.C.shape[0]
        r = self.n_faults
        return OnlineForm(
            self.C, np.zeros((n, p)), self.M, self.L0, self.L1, self.B0, self.Bc, self.Bs,
            np.zeros((n, r)), None, None, np.zeros((r, p)), None, None, 0.0, 0.0,
            self.phi_output, self.phidot_output,
        )


@dataclass(frozen=True)
class AFEDesign:
    """The conventional adaptive fault estimator on a FAFE design's UIO and gain ``F``.

    Attributes
    ----------
    base : RobotObserverDesign or FAFEDesign
        The FAFE design whose UIO, ``F`` and ``σ`` it uses.
    """

    base: RobotObserverDesign | FAFEDesign

    @property
    def sigma(self) -> float:
        """The law's ``σ`` (from the base design)."""
        return float(self.base.sigma)

    def online_form(self) -> OnlineForm:
        """The matrices of the online equations (the ``ObserverDesign`` protocol)."""
        return replace(self.base.online_form(), kappa=0.0)


def design_afe(design: RobotObserverDesign | FAFEDesign) -> AFEDesign:
    """The conventional adaptive estimator ``f̂̇ = −Ψ σ F e_y`` on a FAFE design.

    Parameters
    ----------
    design : RobotObserverDesign or FAFEDesign
        The FAFE design (its UIO, ``F`` and ``σ`` are reused).

    Returns
    -------
    AFEDesign

    Raises
    ------
    ArgumentError
        If ``design`` is not a FAFE design.
    """
    if not isinstance(design, (RobotObserverDesign, FAFEDesign)):
        raise ArgumentError(
            "design: expected a RobotObserverDesign or FAFEDesign, received "
            f"{type(design).__name__}"
        )
    return AFEDesign(design)


def _gain(A: FloatArray, C: FloatArray, poles: ArrayLike | None, decay: float
          ) -> tuple[FloatArray, dict[str, Any]]:
    n = A.shape[0]
    tol = _pencil_tol(A, np.zeros((n, 1)), C)
    To, Tu = _observable_split(A, C, tol)
    modes = np.linalg.eigvals(Tu.T @ A @ Tu) if Tu.shape[1] else np.zeros(0, dtype=complex)
    stol = 1e-8 * max(1.0, float(np.linalg.norm(A, 2)))
    checks: dict[str, Any] = {
        "n_observable(C, A)": int(To.shape[1]),
        "unobservable_modes(C, A)": _fmt_complex(np.asarray(modes, dtype=np.complex128), stol),
    }
    if modes.size and np.max(modes.real) >= -stol:
        raise NotObservableError(
            f"Luenberger observer: (C, A) is not detectable, unobservable mode(s) "
            f"{checks['unobservable_modes(C, A)']} with Re >= 0 (e.g. an unmeasured position "
            "integrator); measure those states"
        )
    p_ = None if poles is None else np.asarray(poles, dtype=np.complex128).ravel()
    if p_ is not None and (not np.all(np.isfinite(p_)) or np.any(p_.real >= 0)):
        raise ArgumentError(f"poles: expected finite values with Re < 0, received {poles!r}")
    L, method = _lti_gain(A, C, To, p_, decay)
    checks["gain"] = method
    return L, checks


def design_luenberger(
    A: ArrayLike,
    C: ArrayLike,
    *,
    B: ArrayLike | None = None,
    poles: ArrayLike | None = None,
    decay: float = 0.5,
    n_faults: int = 0,
) -> LuenbergerDesign:
    """Design an LTI Luenberger observer ``x̂̇ = A x̂ + B u + L (y − C x̂)``.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    C : array_like, shape (p, n)
        Output matrix.
    B : array_like, shape (n, m), optional
        Input matrix (None: no input, m = 0).
    poles : array_like, optional
        Eigenvalues of the observable part of ``A − L C``; default the dual LQ gain shifted
        by ``decay``.
    decay : float
        Decay rate of the default gain.
    n_faults : int
        Width of the zero fault estimate (to share an interface with a FAFE design).

    Returns
    -------
    LuenbergerDesign

    Raises
    ------
    NotObservableError
        ``(C, A)`` is not detectable.
    DimensionError
        Bad shapes or poles.
    ArgumentError
        Bad poles, ``decay`` or ``n_faults``.
    """
    A_ = as_matrix(A, "A", square=True)
    n = A_.shape[0]
    C_ = as_matrix(C, "C", cols=n)
    B_ = np.zeros((n, 0)) if B is None else as_matrix(B, "B", rows=n)
    if not (np.isfinite(decay) and decay >= 0):
        raise ArgumentError(f"decay: expected a finite number >= 0, received {decay!r}")
    if not isinstance(n_faults, (int, np.integer)) or n_faults < 0:
        raise ArgumentError(f"n_faults: expected an integer >= 0, received {n_faults!r}")
    L, checks = _gain(A_, C_, poles, decay)
    M = A_ - L @ C_
    checks["max_re_eig_M"] = float(np.max(np.linalg.eigvals(M).real))
    z = np.zeros_like(B_)
    return LuenbergerDesign(C_, M, L, np.zeros_like(L), B_, z, z.copy(), int(n_faults),
                            None, None, checks)


def design_robot_luenberger(
    model: RobotModel,
    C: ArrayLike,
    *,
    poles: ArrayLike | None = None,
    decay: float = 0.5,
) -> LuenbergerDesign:
    """Luenberger observer for an LPV robot, ``L(φ̇) = L0 + φ̇ A1 C⁺`` so ``M`` is constant.

    Parameters
    ----------
    model : robot
        As for :func:`~coopdiag.observers.robot.design_robot_observer`.
    C : array_like, shape (p, n)
        Output matrix; must measure ``φ`` and ``φ̇`` directly.
    poles : array_like, optional
        Eigenvalues of ``M`` (default: dual LQ gain shifted by ``decay``).
    decay : float
        Decay rate of the default gain.

    Returns
    -------
    LuenbergerDesign
        With ``n_faults = model.n_inputs`` (``f̂ ≡ 0``).

    Raises
    ------
    NotObservableError
        ``(C, A(0))`` is not detectable (e.g. the paper's outputs).
    MissingMeasurementError
        ``φ`` or ``φ̇`` is not measured directly.
    DimensionError
        ``A1`` is not in the row space of ``C`` (M cannot be held constant), bad shapes.
    """
    A0, A1, B0, Bc, Bs, _ = _validate_model(model)
    n = A0.shape[0]
    C_ = as_matrix(C, "C", cols=n)
    L0, checks = _gain(A0, C_, poles, decay)
    phi_out = _direct_output(C_, int(model.phi_index))
    phidot_out = _direct_output(C_, int(model.phidot_index))
    if phi_out is None or phidot_out is None:
        raise MissingMeasurementError(
            "Luenberger robot observer: phi and phi_dot must be measured directly (unit rows "
            "of C) for the scheduled gain and B(phi)"
        )
    L1 = A1 @ np.linalg.pinv(C_)
    res = float(np.linalg.norm(L1 @ C_ - A1, 2))
    if res > 1e-9 * max(1.0, float(np.linalg.norm(A1, 2))):
        raise DimensionError(
            f"C: A1 is not in the row space of C (residual {res:.3g}), so M = A(phidot) - "
            "L(phidot) C cannot be held constant; measure the states A1 acts on"
        )
    M = A0 - L0 @ C_
    checks["max_re_eig_M"] = float(np.max(np.linalg.eigvals(M).real))
    return LuenbergerDesign(C_, M, L0, L1, B0, Bc, Bs, int(B0.shape[1]), phi_out, phidot_out,
                            checks)
