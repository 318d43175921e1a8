"""Online observers: the right-hand side, RK4 step and step-size check (docs/paper-notes.md F4, S1).

Every design (:class:`~coopdiag.observers.robot.RobotObserverDesign`,
:class:`~coopdiag.observers.fafe.FAFEDesign`, :class:`~coopdiag.observers.uio.UIODesign` and
the baselines of :mod:`coopdiag.observers.baselines`) runs through the same equations,
vectorized over a leading robot axis R. With the measurement ``y`` (R, p) held (ZOH) over a
step, the input ``u`` (R, m) and the state ``(z, ξ)``:

.. code-block:: text

    phi = y[:, phi_output], phidot = y[:, phidot_output]     (scheduled designs)
    x_hat = z - y @ Ly.T
    e_y   = x_hat @ C.T - y
    F     = F0 + cos(phi) F1 + sin(phi) F2
    Fdot  = phidot * (-sin(phi) F1 + cos(phi) F2)
    f_hat = -(kappa F e_y + xi) @ Psi.T
    z_dot = z @ M.T + N(phi) u + [E F_x](phi) f_hat + P_y(phidot) y          # (16)
    xi_dot = sigma F e_y - kappa Fdot e_y                                    # (21), integrated

``kappa = 1`` for FAFE (then ``d f̂/dt = −Ψ F (ė_y + σ e_y)``, (21) with the dot on f̂);
``kappa = 0`` for the conventional adaptive estimator (``d f̂/dt = −Ψ σ F e_y``). For the
robot ``N(φ) = E F_x(φ) = E B(φ)``. A bare UIO has no fault channel (r = 0, ``ξ`` of shape
(R, 0)).

Step size. :func:`check_step_size` raises :class:`StepSizeError` (a
:class:`~coopdiag.errors.CoopdiagError` and :class:`ValueError`) when the RK4-discretized
observer is unstable: the spectral radius of the RK4 amplification polynomial
``R(h) = 1 + h + h²/2 + h³/6 + h⁴/24`` at ``h = λ·dt`` over the eigenvalues ``λ`` of ``M``
(and, when ``Psi`` is given, of the (z, ξ) Jacobian at 24 headings) is ``≥ 1``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation import check_finite
from coopdiag.errors import ArgumentError, DimensionError, StepSizeError
from coopdiag.observers.form import ObserverDesign, OnlineForm

__all__ = [
    "ObserverDesign",
    "OnlineForm",
    "StepSizeError",
    "check_step_size",
    "initial_state",
    "observer_eigenvalues",
    "observer_outputs",
    "observer_rhs",
    "online_form",
    "rk4_amplification",
    "step_rk4",
]

FloatArray = NDArray[np.float64]


def online_form(design: ObserverDesign) -> OnlineForm:
    """The online matrices of a design (its :meth:`ObserverDesign.online_form`).

    Parameters
    ----------
    design : ObserverDesign
        Any designed observer of :mod:`coopdiag.observers` (RobotObserverDesign,
        FAFEDesign, UIODesign, the baselines) or any object with an ``online_form()``
        method returning an :class:`OnlineForm`.

    Returns
    -------
    OnlineForm

    Raises
    ------
    ArgumentError
        If ``design`` is not an observer design.
    UIOConditionError
        If the design is an LPV UIO (``A_vertices``): its identities hold at the nominal
        A only, so a single online form would be wrong when A varies.
    """
    if not isinstance(design, ObserverDesign):
        raise ArgumentError(
            f"design: expected an observer design (RobotObserverDesign, FAFEDesign, UIODesign "
            f"or a baseline), received {type(design).__name__}"
        )
    out = design.online_form()
    if not isinstance(out, OnlineForm):
        raise ArgumentError(
            f"design: {type(design).__name__}.online_form() returned "
            f"{type(out).__name__}, expected an OnlineForm"
        )
    return out


def _as_batch(x: ArrayLike, name: str, cols: int, rows: int | None) -> FloatArray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != cols or (rows is not None and a.shape[0] != rows):
        want = f"({rows if rows is not None else 'R'}, {cols})"
        raise DimensionError(f"{name}: expected shape {want}, received {a.shape}")
    check_finite(a, name)
    return a


def _psi(Psi: ArrayLike, r: int) -> FloatArray:
    a = np.asarray(Psi, dtype=np.float64)
    if a.shape != (r, r):
        raise DimensionError(
            f"Psi: expected the ({r}, {r}) learning-rate matrix, received shape {a.shape}"
        )
    check_finite(a, "Psi")
    return a


def _validate(
    f: OnlineForm, Psi: ArrayLike, z: ArrayLike, xi: ArrayLike, y: ArrayLike,
    u: ArrayLike | None,
) -> tuple[FloatArray, ...]:
    z_ = _as_batch(z, "z", f.n, None)
    R = z_.shape[0]
    xi_ = _as_batch(xi, "xi", f.r, R)
    y_ = _as_batch(y, "y", f.p, R)
    P_ = _psi(Psi, f.r)
    u_ = _as_batch(u, "u", f.m, R) if u is not None else np.zeros((R, f.m))
    return P_, z_, xi_, y_, u_


def _trig(f: OnlineForm, y: FloatArray) -> tuple[FloatArray | None, FloatArray | None]:
    if f.phi_output is None:
        return None, None
    phi = y[:, f.phi_output]
    return np.cos(phi)[:, None], np.sin(phi)[:, None]


def _affine(x: FloatArray, A0: FloatArray, Ac: FloatArray | None, As: FloatArray | None,
            c: FloatArray | None, s: FloatArray | None) -> FloatArray:
    """``x @ (A0 + c Ac + s As).T`` row-wise, without forming per-robot matrices."""
    out = x @ A0.T
    if c is not None and s is not None:
        if Ac is not None:
            out = out + c * (x @ Ac.T)
        if As is not None:
            out = out + s * (x @ As.T)
    return out


def _core(
    f: OnlineForm, Psi: FloatArray, z: FloatArray, xi: FloatArray, y: FloatArray,
    u: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    c, s = _trig(f, y)
    x_hat = z - y @ f.Ly.T
    e_y = x_hat @ f.C.T - y
    Fe = _affine(e_y, f.F0, f.F1, f.F2, c, s)
    f_hat = -(f.kappa * Fe + xi) @ Psi.T
    z_dot = z @ f.M.T + _affine(u, f.N0, f.Nc, f.Ns, c, s) + _affine(
        f_hat, f.G0, f.Gc, f.Gs, c, s
    ) + y @ f.Py0.T
    if f.Py1 is not None and f.phidot_output is not None:
        z_dot = z_dot + y[:, f.phidot_output][:, None] * (y @ f.Py1.T)
    xi_dot = f.sigma * Fe
    if f.kappa != 0.0 and c is not None and s is not None and f.phidot_output is not None:
        w = y[:, f.phidot_output][:, None]
        Fdot_e = np.zeros_like(Fe)
        if f.F1 is not None:
            Fdot_e = Fdot_e - s * (e_y @ f.F1.T)
        if f.F2 is not None:
            Fdot_e = Fdot_e + c * (e_y @ f.F2.T)
        xi_dot = xi_dot - f.kappa * w * Fdot_e
    return z_dot, xi_dot, x_hat, e_y, f_hat


def observer_rhs(
    design: ObserverDesign, Psi: ArrayLike, z: ArrayLike, xi: ArrayLike, y: ArrayLike, u: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Right-hand side of the online observer (16) + law (21) (module docstring).

    Parameters
    ----------
    design : observer design
        E.g. from :func:`~coopdiag.observers.robot.design_robot_observer`.
    Psi : array_like, shape (r, r)
        Learning rate Ψ.
    z : array_like, shape (R, n)
        UIO states.
    xi : array_like, shape (R, r)
        Integrator states of the fault law.
    y : array_like, shape (R, p)
        Measurements (held over the step).
    u : array_like, shape (R, m)
        Commanded inputs.

    Returns
    -------
    z_dot : ndarray, shape (R, n)
    xi_dot : ndarray, shape (R, r)
    x_hat : ndarray, shape (R, n)
        State estimate ``z − L_y y``.
    f_hat : ndarray, shape (R, r)
        Fault estimate.

    Raises
    ------
    DimensionError
        Wrong shapes or non-finite values.
    """
    f = online_form(design)
    P_, z_, xi_, y_, u_ = _validate(f, Psi, z, xi, y, u)
    z_dot, xi_dot, x_hat, _, f_hat = _core(f, P_, z_, xi_, y_, u_)
    return z_dot, xi_dot, x_hat, f_hat


def observer_outputs(
    design: ObserverDesign, Psi: ArrayLike, z: ArrayLike, xi: ArrayLike, y: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """State estimate, output error and fault estimate for the current state.

    Parameters
    ----------
    design : observer design
        Any design of :mod:`coopdiag.observers`.
    Psi : array_like, shape (r, r)
        Learning rate.
    z : array_like, shape (R, n)
        UIO states.
    xi : array_like, shape (R, r)
        Integrator states.
    y : array_like, shape (R, p)
        Measurements.

    Returns
    -------
    x_hat : ndarray, shape (R, n)
    e_y : ndarray, shape (R, p)
        ``C x̂ − y`` (the residual).
    f_hat : ndarray, shape (R, r)

    Raises
    ------
    DimensionError
        Wrong shapes or non-finite values.
    """
    f = online_form(design)
    P_, z_, xi_, y_, _ = _validate(f, Psi, z, xi, y, None)
    c, s = _trig(f, y_)
    x_hat = z_ - y_ @ f.Ly.T
    e_y = x_hat @ f.C.T - y_
    f_hat = -(f.kappa * _affine(e_y, f.F0, f.F1, f.F2, c, s) + xi_) @ P_.T
    return x_hat, e_y, f_hat


def step_rk4(
    design: ObserverDesign, Psi: ArrayLike, z: ArrayLike, xi: ArrayLike, y: ArrayLike, u: ArrayLike,
    dt: float,
) -> tuple[FloatArray, FloatArray]:
    """One classical RK4 step of the observer with ``y`` and ``u`` held (ZOH).

    Parameters
    ----------
    design : observer design
        Any design of :mod:`coopdiag.observers`.
    Psi : array_like, shape (r, r)
        Learning rate.
    z, xi, y, u : array_like
        As for :func:`observer_rhs`.
    dt : float
        Step (s), > 0.

    Returns
    -------
    z_next : ndarray, shape (R, n)
    xi_next : ndarray, shape (R, r)

    Raises
    ------
    DimensionError
        Wrong shapes, non-finite values or a non-positive step.
    ArgumentError
        A non-positive step.
    """
    h = float(dt)
    if not (np.isfinite(h) and h > 0):
        raise ArgumentError(f"dt: expected a finite positive step, received {dt!r}")
    f = online_form(design)
    P_, z0, x0, y_, u_ = _validate(f, Psi, z, xi, y, u)

    def rhs(zz: FloatArray, xx: FloatArray) -> tuple[FloatArray, FloatArray]:
        a, b, *_ = _core(f, P_, zz, xx, y_, u_)
        return a, b

    k1z, k1x = rhs(z0, x0)
    k2z, k2x = rhs(z0 + 0.5 * h * k1z, x0 + 0.5 * h * k1x)
    k3z, k3x = rhs(z0 + 0.5 * h * k2z, x0 + 0.5 * h * k2x)
    k4z, k4x = rhs(z0 + h * k3z, x0 + h * k3x)
    z1 = z0 + (h / 6.0) * (k1z + 2 * k2z + 2 * k3z + k4z)
    x1 = x0 + (h / 6.0) * (k1x + 2 * k2x + 2 * k3x + k4x)
    return z1, x1


def rk4_amplification(h: ArrayLike) -> NDArray[np.complex128]:
    """RK4 amplification polynomial ``R(h) = 1 + h + h²/2 + h³/6 + h⁴/24``.

    Parameters
    ----------
    h : array_like of complex
        ``λ·dt`` values.

    Returns
    -------
    ndarray of complex
        ``R(h)``; the discretized mode is stable iff ``|R(h)| < 1``.
    """
    x = np.asarray(h, dtype=np.complex128)
    return 1.0 + x * (1.0 + x * (0.5 + x * (1.0 / 6.0 + x / 24.0)))


def _jacobian(f: OnlineForm, Psi: FloatArray, phi: float) -> FloatArray:
    c, s = np.cos(phi), np.sin(phi)

    def at(A0: FloatArray, Ac: FloatArray | None, As: FloatArray | None) -> FloatArray:
        out = A0.copy()
        if f.phi_output is not None:
            if Ac is not None:
                out = out + c * Ac
            if As is not None:
                out = out + s * As
        return out

    G = at(f.G0, f.Gc, f.Gs)
    F = at(f.F0, f.F1, f.F2)
    r = f.r
    top = np.hstack([f.M - f.kappa * G @ Psi @ F @ f.C, -G @ Psi])
    bot = np.hstack([f.sigma * F @ f.C, np.zeros((r, r))])
    return np.vstack([top, bot])


def observer_eigenvalues(
    design: ObserverDesign, Psi: ArrayLike | None = None
) -> NDArray[np.complex128]:
    """Eigenvalues of the linearized observer: ``M``, and the (z, ξ) Jacobian at 24 headings.

    Parameters
    ----------
    design : observer design
        Any design of :mod:`coopdiag.observers`.
    Psi : array_like, shape (r, r), optional
        Learning rate; when given (and the design has fault channels) the eigenvalues of
        the (z, ξ) Jacobian of the online equations at ``φ̇ = 0`` and 24 equally spaced
        headings (one heading for an unscheduled design) follow those of ``M``.

    Returns
    -------
    ndarray of complex
        ``n`` eigenvalues of ``M``, then ``n + r`` per heading.

    Raises
    ------
    DimensionError
        Not a design, or a bad ``Psi``.
    ArgumentError
        Not a design.
    """
    f = online_form(design)
    lams = [np.linalg.eigvals(f.M)]
    if Psi is not None and f.r > 0:
        P_ = _psi(Psi, f.r)
        phis = 2 * np.pi * np.arange(24) / 24 if f.phi_output is not None else np.zeros(1)
        lams.extend(np.linalg.eigvals(_jacobian(f, P_, float(ph))) for ph in phis)
    return np.asarray(np.concatenate(lams), dtype=np.complex128)


def check_step_size(design: ObserverDesign, dt: float, Psi: ArrayLike | None = None) -> float:
    """Reject a step for which the RK4-discretized observer is unstable (docs/paper-notes.md S1).

    Parameters
    ----------
    design : observer design
        Any design of :mod:`coopdiag.observers`.
    dt : float
        Step (s), > 0.
    Psi : array_like, shape (r, r), optional
        Learning rate; when given the (z, ξ) Jacobian of the online equations at 24
        headings (``φ̇ = 0``) is checked too, not only ``M``.

    Returns
    -------
    float
        The spectral radius ``max |R(λ dt)|`` (< 1).

    Notes
    -----
    ``R(h) = 1 + h + h²/2 + h³/6 + h⁴/24`` is the RK4 amplification. The (z, ξ) Jacobian is
    taken at ``φ̇ = 0``: there it is similar to the (e, e_f) error dynamics, which do not
    depend on φ̇ (the Ḟ terms cancel). A frozen Jacobian at large ``φ̇`` can show
    eigenvalues with positive real part that the time-varying system does not have, so it
    is deliberately not used. Measurements are held over a step, so the online observer
    is first order in ``dt`` (an O(dt) bias in x̂ and f̂; the engine's dt vs dt/2 check).

    Raises
    ------
    StepSizeError
        If the spectral radius is >= 1; the message gives the largest stable step found.
    DimensionError
        Non-positive step or a bad ``Psi``.
    ArgumentError
        A non-positive step.
    """
    h = float(dt)
    if not (np.isfinite(h) and h > 0):
        raise ArgumentError(f"dt: expected a finite positive step, received {dt!r}")
    lam = observer_eigenvalues(design, Psi)
    rho = float(np.max(np.abs(rk4_amplification(lam * h))))
    if rho >= 1.0:
        # largest stable step by bisection on the spectral radius
        lo, hi = 0.0, h
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if np.max(np.abs(rk4_amplification(lam * mid))) < 1.0:
                lo = mid
            else:
                hi = mid
        fastest = lam[np.argmax(np.abs(lam))]
        fix = (
            f"use dt < {lo:.4g} s"
            if lo > 0.0
            else "no step is stable: the observer has a mode with Re >= 0 (redesign it)"
        )
        raise StepSizeError(
            f"dt = {h:g} s: the RK4-discretized observer is unstable (spectral radius "
            f"{rho:.6g} >= 1, fastest eigenvalue {fastest:.4g}); {fix}"
        )
    return rho


def initial_state(
    design: ObserverDesign, y0: ArrayLike, x_hat0: ArrayLike | None = None
) -> tuple[FloatArray, FloatArray]:
    """Initial ``(z0, ξ0)`` with ``f̂0 = 0``: ``z0 = x̂0 + L_y y0``, ``ξ0 = −κ F(φ0) e_y0``.

    Parameters
    ----------
    design : observer design
        Any design of :mod:`coopdiag.observers`.
    y0 : array_like, shape (R, p)
        First measurements.
    x_hat0 : array_like, shape (R, n), optional
        Initial state estimate; default the least-squares ``C⁺ y0`` (``= y0`` for ``C = I``).

    Returns
    -------
    z0 : ndarray, shape (R, n)
    xi0 : ndarray, shape (R, r)

    Raises
    ------
    DimensionError
        Wrong shapes or non-finite values.
    """
    f = online_form(design)
    y_ = _as_batch(y0, "y0", f.p, None)
    R = y_.shape[0]
    xh = (
        y_ @ np.linalg.pinv(f.C).T if x_hat0 is None else _as_batch(x_hat0, "x_hat0", f.n, R)
    )
    z0 = xh + y_ @ f.Ly.T
    e_y = xh @ f.C.T - y_
    c, s = _trig(f, y_)
    xi0 = -f.kappa * _affine(e_y, f.F0, f.F1, f.F2, c, s)
    return z0, np.asarray(xi0, dtype=np.float64)
