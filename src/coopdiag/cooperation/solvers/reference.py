"""Reference solver (numpy): the batched damped Gauss–Newton loop, dense normal equations.

``backend="numpy"`` on the dense path, and the Huber loss (IRLS) of the dense path. Every
problem of the batch iterates together, vectorized, without a Python loop over the
batch; a converged problem leaves the active set. The normal equations of the active
problems are one batched ``numpy.linalg.solve`` on ``(B, 2k, 2k)``. The loop
(:func:`run`) takes the normal-equation step as a function, so the sparse solver
(:mod:`~coopdiag.cooperation.solvers.sparse`) is the same loop with another step. The
step/accept rule is :func:`~coopdiag.cooperation.solvers.rule.accept_batch`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from coopdiag.cooperation.solvers.rule import (
    LAMBDA_START_LM,
    Pass,
    accept_batch,
    stop_scales,
)

if TYPE_CHECKING:
    from coopdiag.cooperation.localization import LocalizationProblem

__all__ = ["StepFn", "cost", "iterate", "run"]

FloatArray = NDArray[np.float64]
#: ``step(problem, u, w, r, lam) -> (g, step, H step)``, each (B, 2k), for the active batch.
StepFn = Callable[
    ["LocalizationProblem", FloatArray, FloatArray, FloatArray, FloatArray],
    tuple[FloatArray, FloatArray, FloatArray],
]


def cost(
    problem: LocalizationProblem, X: FloatArray, Dz: FloatArray, W: FloatArray,
    delta: FloatArray | None, squared: bool = False,
) -> FloatArray:
    """Cost of each problem at X (B, k, 2): least squares, squared ranges or Huber."""
    _, dist = problem._geometry(X)
    if squared:
        r = dist * dist - Dz * Dz
        return np.asarray(0.5 * np.sum(W * r * r, axis=1))
    r = dist - Dz
    if delta is None:
        return np.asarray(0.5 * np.sum(W * r * r, axis=1))
    ar = np.abs(r)
    dl = delta if delta.ndim == 2 else delta[:, None]
    rho = np.where(ar <= dl, 0.5 * r * r, dl * ar - 0.5 * dl * dl)
    return np.asarray(np.sum(W * rho, axis=1))


def dense_step(
    problem: LocalizationProblem, u: FloatArray, w: FloatArray, r: FloatArray, la: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The damped step of the active batch by batched dense solves."""
    n = 2 * problem.n_robots
    diag_idx = np.arange(n)
    J = problem._dense_jacobian(u)
    JwT = (J * w[..., None]).transpose(0, 2, 1)
    H = JwT @ J
    g = (JwT @ r[..., None])[..., 0]
    dg = H[:, diag_idx, diag_idx]
    floor = 1e-12 * dg.max(axis=1, keepdims=True) + 1e-300
    Hd = H.copy()
    Hd[:, diag_idx, diag_idx] += la[:, None] * dg + floor * (1.0 + la[:, None])
    step = -np.linalg.solve(Hd, g[..., None])[..., 0]
    Hstep = (H @ step[..., None])[..., 0]
    return g, np.asarray(step, dtype=np.float64), Hstep


def iterate(
    problem: LocalizationProblem, X: FloatArray, Dz: FloatArray, W: FloatArray, run_: Pass
) -> tuple[FloatArray, NDArray[np.int_], NDArray[np.bool_]]:
    """Iterate every problem of the batch from X (B, k, 2); returns X, iterations, done."""
    return run(problem, X, Dz, W, run_, dense_step)


def run(
    problem: LocalizationProblem, X: FloatArray, Dz: FloatArray, W: FloatArray, p: Pass,
    step_fn: StepFn,
) -> tuple[FloatArray, NDArray[np.int_], NDArray[np.bool_]]:
    """The vectorized loop with the normal-equation step ``step_fn``; X is updated."""
    B = X.shape[0]
    k = problem.n_robots
    iters = np.zeros(B, dtype=np.int_)
    conv = np.zeros(B, dtype=bool)
    gn, squared, delta = p.gauss_newton, p.squared, p.delta
    lam = np.full(B, 0.0 if gn else LAMBDA_START_LM)
    act = np.arange(B)
    c = cost(problem, X, Dz, W, delta, squared)
    gscale, cfloor = stop_scales(float(problem.scale), squared)
    Xa, Da, Wa, da = X, Dz, W, delta
    for _ in range(p.max_iter):
        Ba = act.size
        diff, dist = problem._geometry(Xa)
        if squared:
            r = dist * dist - Da * Da
            u = 2.0 * diff
        else:
            r = dist - Da
            u = problem._units(diff, dist)
        w = Wa if da is None else Wa * np.minimum(
            1.0, (da if da.ndim == 2 else da[:, None]) / (np.abs(r) + 1e-300))
        la = lam[act]
        g, step, Hstep = step_fn(problem, u, w, r, la)
        ca = c[act]
        pred = -(g * step).sum(axis=1) - 0.5 * (step * Hstep).sum(axis=1)
        Xn = Xa + step.reshape(Ba, k, 2)
        cn = cost(problem, Xn, Da, Wa, da, squared)
        ok, ca, lam_new, done, stop = accept_batch(
            cn, ca, la, pred, np.abs(step).max(axis=1),
            np.abs(Xn).reshape(Ba, -1).max(axis=1), np.abs(Xa).reshape(Ba, -1).max(axis=1),
            np.abs(g).max(axis=1), gn, p.tol, gscale, cfloor,
        )
        iters[act] += 1
        Xa = np.where(ok[:, None, None], Xn, Xa)
        # write back the active problems
        X[act] = Xa
        c[act] = ca
        lam[act] = lam_new
        conv[act] = done
        if stop.all():
            break
        if stop.any():
            keep = ~stop
            act = act[keep]
            Xa, Da, Wa = Xa[keep], Da[keep], Wa[keep]
            da = None if da is None else da[keep]
    return X, iters, conv
