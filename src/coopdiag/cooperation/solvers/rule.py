"""The step/accept rule shared by every localization solver, and the settings of a pass.

Every solver of :mod:`coopdiag.cooperation.solvers` runs the same damped Gauss–Newton
iteration ``(H + lambda (diag H + eps)) delta = -g`` (module notes of
:mod:`coopdiag.cooperation.localization`); they differ only in how they build and solve
the normal equations. What happens with a trial step — accept or reject it, update the
damping ``lambda``, decide convergence — is :func:`accept`, one function compiled by
numba for the compiled kernels and applied to a whole batch by :func:`accept_batch` for
the numpy solvers. Both call the same scalar code, so the rule cannot drift between
solvers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "COST_FTOL",
    "COST_RTOL",
    "LAMBDA_MAX",
    "LAMBDA_START_LM",
    "PHASE1_TOL",
    "Pass",
    "accept",
    "accept_batch",
    "stop_scales",
]

F = TypeVar("F", bound=Callable[..., Any])

try:
    from numba import njit as _njit

    def _jit(fn: F) -> F:
        return _njit(cache=True)(fn)  # type: ignore[return-value]
except ImportError:  # pragma: no cover - numba is a core dependency

    def _jit(fn: F) -> F:
        return fn


#: Damping of the first Levenberg–Marquardt step (and of Gauss–Newton after a failure).
LAMBDA_START_LM = 1e-3
#: A problem whose damping exceeds this stops (not converged).
LAMBDA_MAX = 1e16
#: Step tolerance of the squared-range first phase.
PHASE1_TOL = 1e-6
#: Relative slack of the cost test: ties at the rounding floor of the cost are a success.
COST_RTOL = 1e-13
#: Relative cost decrease of an accepted step below which a problem has converged.
COST_FTOL = 1e-10


@dataclass(frozen=True)
class Pass:
    """Settings of one pass of the iteration over a batch (one phase of a solve).

    Attributes
    ----------
    gauss_newton : bool
        Gauss–Newton (damping starts at 0) or Levenberg–Marquardt (starts at
        :data:`LAMBDA_START_LM`).
    max_iter : int
    tol : float
        Step tolerance relative to ``1 + ||x||_inf``.
    squared : bool
        Squared-range residuals ``d^2 - ||p_i - p_j||^2`` (the first phase).
    delta : ndarray, shape (B,) or (B, m), or None
        Huber thresholds, per problem or per equation (IRLS weights ``min(1, delta/|r|)``);
        None: least squares.
    cg_rtol, cg_max_iter : float, int
        Conjugate-gradient stop (iterative solver only).
    cg_count : ndarray of int, shape (B,), or None
        Incremented by the conjugate-gradient iterations used (iterative solver only).
    """

    gauss_newton: bool
    max_iter: int
    tol: float
    squared: bool = False
    delta: NDArray[np.float64] | None = None
    cg_rtol: float = 1e-8
    cg_max_iter: int = 500
    cg_count: NDArray[np.int_] | None = None


@_jit
def stop_scales(scale: float, squared: bool) -> tuple[float, float]:
    """The accept rule's gradient floor ``gscale`` and cost floor ``cfloor`` of a problem.

    ``1e-15`` of the gradient's and of the residual's size at the problem's length scale
    (cubed / squared for the squared-range phase); one definition for every solver.
    """
    gscale = 1e-15 * (scale**3 if squared else scale)
    cs = scale**2 if squared else scale
    return gscale, (1e-15 * cs) ** 2


@_jit
def accept(
    cn: float,
    cost: float,
    lam: float,
    pred: float,
    snorm: float,
    xnorm_new: float,
    xnorm_old: float,
    gnorm: float,
    gn: bool,
    tol: float,
    gscale: float,
    cfloor: float,
) -> tuple[bool, float, float, bool, bool]:
    """Accept or reject a trial step, update the damping, decide convergence.

    The trial point (cost ``cn``) is accepted when ``cn <= cost (1 + COST_RTOL)``. The
    damping: Gauss–Newton is undamped after a success (``lam`` decays by 10 to 0) and
    damped from ``LAMBDA_START_LM`` (x10) after a failure; Levenberg–Marquardt ÷10
    (floor 1e-12) / x10. Converged: an accepted step with ``snorm <= tol (1 + ||x||)``,
    a gradient below ``gscale``, a rejected step whose predicted decrease ``pred`` is
    below rounding (while ``lam < 1e3``), a cost at the floor ``cfloor``, or an
    accepted step that decreased the cost by at most ``COST_FTOL`` relative (a linearly
    convergent iteration near a node may never meet the step test in ``max_iter``).

    Parameters
    ----------
    cn, cost : float
        Cost at the trial point and at the current point.
    lam : float
        Damping of the step.
    pred : float
        Decrease predicted by the quadratic model.
    snorm, gnorm : float
        ``||step||_inf`` and ``||g||_inf``.
    xnorm_new, xnorm_old : float
        ``||x||_inf`` at the trial and at the current point.
    gn : bool
        Gauss–Newton (else Levenberg–Marquardt).
    tol, gscale, cfloor : float
        Step tolerance, gradient floor and cost floor.

    Returns
    -------
    ok : bool
        The step is accepted.
    cost : float
        The cost after the decision.
    lam : float
        The next damping.
    done : bool
        Converged.
    stop : bool
        Stop iterating (converged, or the damping exceeded :data:`LAMBDA_MAX`).
    """
    ok = cn <= cost * (1.0 + COST_RTOL)
    flat = ok and (cost - cn) <= COST_FTOL * cost
    ca = cn if ok else cost
    if not gn:
        lam_new = max(0.1 * lam, 1e-12) if ok else 10.0 * lam
    elif ok:
        lam_new = 0.1 * lam if lam > 1e-9 else 0.0
    else:
        lam_new = max(10.0 * lam, LAMBDA_START_LM)
    xnorm = xnorm_new if ok else xnorm_old
    done = (ok and snorm <= tol * (1.0 + xnorm)) or gnorm <= gscale
    done = done or ((not ok) and pred <= COST_RTOL * ca + 1e-300 and lam < 1e3)
    done = done or ca <= cfloor or flat
    return ok, ca, lam_new, done, done or lam_new > LAMBDA_MAX


@_jit
def _accept_many(
    cn: NDArray[np.float64],
    cost: NDArray[np.float64],
    lam: NDArray[np.float64],
    pred: NDArray[np.float64],
    snorm: NDArray[np.float64],
    xnorm_new: NDArray[np.float64],
    xnorm_old: NDArray[np.float64],
    gnorm: NDArray[np.float64],
    gn: bool,
    tol: float,
    gscale: float,
    cfloor: float,
    ok: NDArray[np.bool_],
    ca: NDArray[np.float64],
    lam_new: NDArray[np.float64],
    done: NDArray[np.bool_],
    stop: NDArray[np.bool_],
) -> None:
    for b in range(cn.shape[0]):
        ok[b], ca[b], lam_new[b], done[b], stop[b] = accept(
            cn[b], cost[b], lam[b], pred[b], snorm[b], xnorm_new[b], xnorm_old[b], gnorm[b],
            gn, tol, gscale, cfloor,
        )


def accept_batch(
    cn: NDArray[np.float64],
    cost: NDArray[np.float64],
    lam: NDArray[np.float64],
    pred: NDArray[np.float64],
    snorm: NDArray[np.float64],
    xnorm_new: NDArray[np.float64],
    xnorm_old: NDArray[np.float64],
    gnorm: NDArray[np.float64],
    gn: bool,
    tol: float,
    gscale: float,
    cfloor: float,
) -> tuple[NDArray[np.bool_], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_],
           NDArray[np.bool_]]:
    """:func:`accept` for each problem of a batch (arrays of shape (B,)), compiled.

    Returns
    -------
    ok, cost, lam, done, stop : ndarray, shape (B,)
    """
    B = cn.shape[0]
    ok = np.empty(B, dtype=np.bool_)
    done = np.empty(B, dtype=np.bool_)
    stop = np.empty(B, dtype=np.bool_)
    ca = np.empty(B)
    lam_new = np.empty(B)
    f8 = np.float64
    _accept_many(
        np.ascontiguousarray(cn, f8), np.ascontiguousarray(cost, f8),
        np.ascontiguousarray(lam, f8), np.ascontiguousarray(pred, f8),
        np.ascontiguousarray(snorm, f8), np.ascontiguousarray(xnorm_new, f8),
        np.ascontiguousarray(xnorm_old, f8), np.ascontiguousarray(gnorm, f8),
        bool(gn), float(tol), float(gscale), float(cfloor), ok, ca, lam_new, done, stop,
    )
    return ok, ca, lam_new, done, stop
