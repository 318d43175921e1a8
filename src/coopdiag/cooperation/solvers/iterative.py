# mypy: allow-untyped-defs
"""Iterative solver, compiled: damped Gauss–Newton with matrix-free CG normal equations.

``solver="iterative"`` (large teams). The same damped Gauss–Newton / Levenberg–Marquardt
iteration and step/accept rule (:mod:`~coopdiag.cooperation.solvers.rule`) as the other
solvers, for the least-squares loss (the Huber loss and ``backend="numpy"`` fall back to
the exact :mod:`~coopdiag.cooperation.solvers.sparse` solve), but the damped normal
equations
``(H + lambda (diag H + eps)) delta = -g``, ``H = J^T W J``, are solved by the conjugate
gradient method preconditioned with the 2x2 diagonal blocks of the matrix (block Jacobi),
matrix-free: one product with the matrix costs one pass over the m range equations, so an
iteration is O(m · CG iterations) in time and O(m + k) in memory. No factorization, no
sparsity pattern, no (2k x 2k) matrix is formed.

CG starts from 0 and stops when the preconditioned residual has dropped by ``cg_rtol``
(relative to the gradient) or after ``cg_max_iter`` iterations (an inexact Newton step;
the outer acceptance test keeps the cost decreasing either way). The batch is looped inside
compiled code, one problem after the other.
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
    """Iterate every problem of the batch from X (B, k, 2); returns X, iterations, done.

    Only the equations measured in some problem of the batch enter the kernel; the
    conjugate-gradient iterations are added to ``run.cg_count``.
    """
    Xc = np.ascontiguousarray(X, dtype=np.float64)
    Du, Wu, cu, r0u, r1u = _compact(np.ascontiguousarray(Dz, dtype=np.float64),
                                    np.ascontiguousarray(W, dtype=np.float64),
                                    problem._dense_c, problem._idx["ri0"], problem._idx["ri1"])
    _, it, cv, ncg = _iterate(
        Xc, Du, Wu, cu, r0u, r1u,
        run.gauss_newton, int(run.max_iter), float(run.tol), bool(run.squared),
        float(problem.scale), float(run.cg_rtol), int(run.cg_max_iter),
    )
    if run.cg_count is not None:
        run.cg_count[:] += ncg
    return Xc, it.astype(np.int_), cv



@njit(cache=True)
def _compact(D, W, c, ri0, ri1):  # pragma: no cover
    """The equations measured in some problem of the batch (in order): D, W, c, ri0, ri1.

    The measured set is irregular (the pairs in range), so its test is branch-free (a
    branch per equation mispredicts about as often as not): every equation's index is
    written, the count advances by whether it is kept.
    """
    B, m = W.shape
    idx = np.empty(m, dtype=np.int64)
    n = 0
    if B == 1:  # one problem (the engine's): its row, without the loop over problems
        w0 = W[0]
        for s in range(m):
            idx[n] = s
            n += w0[s] != 0.0
    else:
        for s in range(m):
            keep = False
            for b in range(B):
                keep |= W[b, s] != 0.0
            idx[n] = s
            n += keep
    Du = np.empty((B, n))
    Wu = np.empty((B, n))
    cu = np.empty((n, 2))
    r0u = np.empty(n, dtype=np.int64)
    r1u = np.empty(n, dtype=np.int64)
    for q in range(n):
        s = idx[q]
        cu[q, 0] = c[s, 0]
        cu[q, 1] = c[s, 1]
        r0u[q] = ri0[s]
        r1u[q] = ri1[s]
    for b in range(B):  # row by row (contiguous writes)
        for q in range(n):
            s = idx[q]
            Du[b, q] = D[b, s]
            Wu[b, q] = W[b, s]
    return Du, Wu, cu, r0u, r1u


@njit(cache=True)
def _matvec(v, u, w, ri0, ri1, diag_add, out):  # pragma: no cover
    """out = (J^T W J + diag(diag_add)) v, matrix-free over the m equations."""
    m = u.shape[0]
    k = v.shape[0] // 2
    for i in range(2 * k):
        out[i] = diag_add[i] * v[i]
    for s in range(m):
        ws = w[s]
        if ws == 0.0:
            continue
        a = ri0[s]
        b = ri1[s]
        t = 0.0
        if a >= 0:
            t += u[s, 0] * v[2 * a] + u[s, 1] * v[2 * a + 1]
        if b >= 0:
            t -= u[s, 0] * v[2 * b] + u[s, 1] * v[2 * b + 1]
        t *= ws
        if a >= 0:
            out[2 * a] += u[s, 0] * t
            out[2 * a + 1] += u[s, 1] * t
        if b >= 0:
            out[2 * b] -= u[s, 0] * t
            out[2 * b + 1] -= u[s, 1] * t


@njit(cache=True)
def _pcg(g, u, w, ri0, ri1, diag_add, Minv, cg_rtol, cg_max_iter, x, rr, z, p, q):
    """Solve A x = -g (A = H + diag(diag_add)) by block-Jacobi PCG from x = 0."""
    n = g.shape[0]
    k = n // 2
    for i in range(n):
        x[i] = 0.0
        rr[i] = -g[i]
    rz = 0.0
    for i in range(k):
        z[2 * i] = Minv[i, 0, 0] * rr[2 * i] + Minv[i, 0, 1] * rr[2 * i + 1]
        z[2 * i + 1] = Minv[i, 1, 0] * rr[2 * i] + Minv[i, 1, 1] * rr[2 * i + 1]
    for i in range(n):
        p[i] = z[i]
        rz += rr[i] * z[i]
    rz0 = rz
    if rz0 <= 0.0:
        return 0
    it = 0
    while it < cg_max_iter:
        _matvec(p, u, w, ri0, ri1, diag_add, q)
        pq = 0.0
        for i in range(n):
            pq += p[i] * q[i]
        if not pq > 0.0:
            break
        alpha = rz / pq
        for i in range(n):
            x[i] += alpha * p[i]
            rr[i] -= alpha * q[i]
        it += 1
        for i in range(k):
            z[2 * i] = Minv[i, 0, 0] * rr[2 * i] + Minv[i, 0, 1] * rr[2 * i + 1]
            z[2 * i + 1] = Minv[i, 1, 0] * rr[2 * i] + Minv[i, 1, 1] * rr[2 * i + 1]
        rz_new = 0.0
        for i in range(n):
            rz_new += rr[i] * z[i]
        if rz_new <= cg_rtol * cg_rtol * rz0:
            break
        beta = rz_new / rz
        rz = rz_new
        for i in range(n):
            p[i] = z[i] + beta * p[i]
    return it


@njit(cache=True, nogil=True)  # without the GIL: the engine's input thread runs meanwhile
def _iterate(
    X, D, W, c, ri0, ri1, gn, max_iter, tol, squared, scale, cg_rtol, cg_max_iter,
):  # pragma: no cover
    """Damped Gauss-Newton with PCG steps for every problem of the batch; X in place.

    Returns
    -------
    X : ndarray (B, k, 2)
    iters : ndarray of int64 (B,)
        Gauss-Newton iterations.
    conv : ndarray of bool (B,)
    cg_iters : ndarray of int64 (B,)
        Total conjugate-gradient iterations.
    """
    B = X.shape[0]
    k = X.shape[1]
    m = c.shape[0]
    n = 2 * k
    iters = np.zeros(B, dtype=np.int64)
    cg_iters = np.zeros(B, dtype=np.int64)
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
    g = np.empty(n)
    blk = np.empty((k, 2, 2))
    Minv = np.empty((k, 2, 2))
    diag_add = np.empty(n)
    zero_add = np.zeros(n)
    step = np.empty(n)
    Hstep = np.empty(n)
    rr = np.empty(n)
    z = np.empty(n)
    p = np.empty(n)
    q = np.empty(n)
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
            g[:] = 0.0
            blk[:, :, :] = 0.0
            for s in range(m):
                ws = w[s]
                if ws == 0.0:
                    continue
                ux = u[s, 0]
                uy = u[s, 1]
                for e in range(2):
                    re = ri0[s] if e == 0 else ri1[s]
                    if re < 0:
                        continue
                    se = 1.0 if e == 0 else -1.0
                    g[2 * re] += ws * se * ux * r[s]
                    g[2 * re + 1] += ws * se * uy * r[s]
                    blk[re, 0, 0] += ws * ux * ux
                    blk[re, 0, 1] += ws * ux * uy
                    blk[re, 1, 1] += ws * uy * uy
            dmax = 0.0
            for i in range(k):
                blk[i, 1, 0] = blk[i, 0, 1]
                dmax = max(dmax, blk[i, 0, 0], blk[i, 1, 1])
            floor = 1e-12 * dmax + 1e-300
            for i in range(k):
                for e in range(2):
                    diag_add[2 * i + e] = lam * blk[i, e, e] + floor * (1.0 + lam)
                a00 = blk[i, 0, 0] + diag_add[2 * i]
                a11 = blk[i, 1, 1] + diag_add[2 * i + 1]
                a01 = blk[i, 0, 1]
                det = a00 * a11 - a01 * a01
                Minv[i, 0, 0] = a11 / det
                Minv[i, 1, 1] = a00 / det
                Minv[i, 0, 1] = -a01 / det
                Minv[i, 1, 0] = -a01 / det
            cg_iters[b] += _pcg(g, u, w, ri0, ri1, diag_add, Minv, cg_rtol, cg_max_iter, step,
                                rr, z, p, q)
            _matvec(step, u, w, ri0, ri1, zero_add, Hstep)
            pred = 0.0
            for i in range(n):
                pred += -g[i] * step[i] - 0.5 * step[i] * Hstep[i]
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
    return X, iters, conv, cg_iters

