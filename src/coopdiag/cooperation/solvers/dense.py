"""Dense solver, compiled: batched damped Gauss–Newton with ``(2k x 2k)`` normal equations.

The default solver up to :data:`~coopdiag.cooperation.localization.DENSE_MAX_ROBOTS`
robots (``solver="dense"``, ``backend="numba"``). For a few robots the numpy loop of
:mod:`~coopdiag.cooperation.solvers.reference` is dominated by the interpreter overhead
of ~40 small array operations per iteration; here the batch is looped inside compiled
code, one problem after the other, with the step/accept rule of
:mod:`~coopdiag.cooperation.solvers.rule`. Least-squares loss only (the Huber loss runs
on the reference solver). Results agree with the reference solver to rounding (the
normal equations are summed in another order; pinned by a test).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numba import njit
from numpy.typing import NDArray

from coopdiag.cooperation.solvers.kernels import cost as _cost
from coopdiag.cooperation.solvers.kernels import norms, pair_geometry, residuals
from coopdiag.cooperation.solvers.rule import LAMBDA_START_LM, Pass, accept, stop_scales

if TYPE_CHECKING:
    from coopdiag.cooperation.localization import LocalizationProblem

__all__ = ["iterate"]


def iterate(
    problem: LocalizationProblem, X: NDArray[np.float64], Dz: NDArray[np.float64],
    W: NDArray[np.float64], run: Pass,
) -> tuple[NDArray[np.float64], NDArray[np.int_], NDArray[np.bool_]]:
    """Iterate every problem of the batch from X (B, k, 2); returns X, iterations, done."""
    Xc = np.ascontiguousarray(X, dtype=np.float64)
    _, it, cv = _iterate(
        Xc, np.ascontiguousarray(Dz, dtype=np.float64),
        np.ascontiguousarray(W, dtype=np.float64), problem._dense_c, problem._idx["ri0"],
        problem._idx["ri1"], run.gauss_newton, int(run.max_iter), float(run.tol),
        bool(run.squared), float(problem.scale),
    )
    return Xc, it.astype(np.int_), cv


@njit(cache=True)
def _iterate(
    X: np.ndarray,
    D: np.ndarray,
    W: np.ndarray,
    c: np.ndarray,
    ri0: np.ndarray,
    ri1: np.ndarray,
    gn: bool,
    max_iter: int,
    tol: float,
    squared: bool,
    scale: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    B = X.shape[0]
    k = X.shape[1]
    m = c.shape[0]
    n = 2 * k
    iters = np.zeros(B, dtype=np.int64)
    conv = np.zeros(B, dtype=np.bool_)
    tiny = 1e-12 * scale
    gscale, cfloor = stop_scales(scale, squared)
    r = np.empty(m)
    u = np.empty((m, 2))
    # the pair geometry at the current point (b) and at the trial point (n)
    diff_b = np.empty((m, 2))
    dist_b = np.empty(m)
    diff_n = np.empty((m, 2))
    dist_n = np.empty(m)
    H = np.empty((n, n))
    Hd = np.empty((n, n))
    g = np.empty(n)
    Xn = np.empty((k, 2))
    for b in range(B):
        Xb = X[b]
        d = D[b]
        w = W[b]
        lam = 0.0 if gn else LAMBDA_START_LM
        pair_geometry(Xb, c, ri0, ri1, diff_b, dist_b)
        cost = _cost(dist_b, d, w, squared)
        for _ in range(max_iter):
            residuals(diff_b, dist_b, d, squared, tiny, r, u)
            H[:, :] = 0.0
            g[:] = 0.0
            for s in range(m):
                ws = w[s]
                if ws == 0.0:
                    continue
                ux = u[s, 0]
                uy = u[s, 1]
                # J row: +u at robot ri0, -u at robot ri1
                for e in range(2):
                    re = ri0[s] if e == 0 else ri1[s]
                    if re < 0:
                        continue
                    se = 1.0 if e == 0 else -1.0
                    g[2 * re] += ws * se * ux * r[s]
                    g[2 * re + 1] += ws * se * uy * r[s]
                    for f in range(2):
                        rf = ri0[s] if f == 0 else ri1[s]
                        if rf < 0:
                            continue
                        sf = 1.0 if f == 0 else -1.0
                        sc = ws * se * sf
                        H[2 * re, 2 * rf] += sc * ux * ux
                        H[2 * re, 2 * rf + 1] += sc * ux * uy
                        H[2 * re + 1, 2 * rf] += sc * uy * ux
                        H[2 * re + 1, 2 * rf + 1] += sc * uy * uy
            dmax = 0.0
            for i in range(n):
                if H[i, i] > dmax:
                    dmax = H[i, i]
            floor = 1e-12 * dmax + 1e-300
            for i in range(n):
                for j in range(n):
                    Hd[i, j] = H[i, j]
                Hd[i, i] += lam * H[i, i] + floor * (1.0 + lam)
            step = -np.linalg.solve(Hd, g)
            pred = 0.0
            for i in range(n):
                hs = 0.0
                for j in range(n):
                    hs += H[i, j] * step[j]
                pred += -g[i] * step[i] - 0.5 * step[i] * hs
            for i in range(k):
                Xn[i, 0] = Xb[i, 0] + step[2 * i]
                Xn[i, 1] = Xb[i, 1] + step[2 * i + 1]
            pair_geometry(Xn, c, ri0, ri1, diff_n, dist_n)
            cn = _cost(dist_n, d, w, squared)
            iters[b] += 1
            xn, xo, snorm, gnorm = norms(Xb, Xn, step, g)
            ok, cost, lam, done, stop = accept(cn, cost, lam, pred, snorm, xn, xo, gnorm, gn,
                                               tol, gscale, cfloor)
            if ok:  # the trial point's geometry becomes the current one
                Xb[:, :] = Xn
                diff_b, diff_n = diff_n, diff_b
                dist_b, dist_n = dist_n, dist_b
            if done:
                conv[b] = True
            if stop:
                break
    return X, iters, conv
