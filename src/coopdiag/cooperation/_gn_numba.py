"""Compiled (numba) twin of the dense damped Gauss–Newton loop of ``localization.py``.

Same algorithm, same constants, same acceptance and stopping rules as
``LocalizationProblem._iterate`` for the least-squares loss (range or squared-range
residuals); it exists because, for a few robots, the numpy loop is dominated by the
interpreter overhead of ~40 small array operations per iteration. The batch is looped
inside compiled code. Results agree with the numpy path to rounding (pinned by a test).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_GOLDEN = math.pi * (3.0 - math.sqrt(5.0))
#: Relative cost decrease of an accepted step below which a problem has converged.
COST_FTOL = 1e-10


@njit(cache=True)
def _residuals(
    X: np.ndarray,
    c: np.ndarray,
    ri0: np.ndarray,
    ri1: np.ndarray,
    d: np.ndarray,
    squared: bool,
    tiny: float,
    r: np.ndarray,
    u: np.ndarray,
) -> None:
    m = c.shape[0]
    for s in range(m):
        dx = c[s, 0]
        dy = c[s, 1]
        if ri0[s] >= 0:
            dx += X[ri0[s], 0]
            dy += X[ri0[s], 1]
        if ri1[s] >= 0:
            dx -= X[ri1[s], 0]
            dy -= X[ri1[s], 1]
        dist = math.hypot(dx, dy)
        if squared:
            r[s] = dist * dist - d[s] * d[s]
            u[s, 0] = 2.0 * dx
            u[s, 1] = 2.0 * dy
        else:
            r[s] = dist - d[s]
            if dist <= tiny:
                u[s, 0] = math.cos(s * _GOLDEN)
                u[s, 1] = math.sin(s * _GOLDEN)
            else:
                u[s, 0] = dx / dist
                u[s, 1] = dy / dist


@njit(cache=True)
def _cost(
    X: np.ndarray,
    c: np.ndarray,
    ri0: np.ndarray,
    ri1: np.ndarray,
    d: np.ndarray,
    w: np.ndarray,
    squared: bool,
) -> float:
    m = c.shape[0]
    total = 0.0
    for s in range(m):
        dx = c[s, 0]
        dy = c[s, 1]
        if ri0[s] >= 0:
            dx += X[ri0[s], 0]
            dy += X[ri0[s], 1]
        if ri1[s] >= 0:
            dx -= X[ri1[s], 0]
            dy -= X[ri1[s], 1]
        dist = math.hypot(dx, dy)
        rr = dist * dist - d[s] * d[s] if squared else dist - d[s]
        total += w[s] * rr * rr
    return 0.5 * total


@njit(cache=True)
def _accept_step(
    Xb: np.ndarray,
    Xn: np.ndarray,
    step: np.ndarray,
    g: np.ndarray,
    pred: float,
    cn: float,
    cost: float,
    lam: float,
    gn: bool,
    lam_start_lm: float,
    tol: float,
    gscale: float,
    cost_rtol: float,
    cfloor: float,
) -> tuple[float, float, bool]:
    """The damping and stopping rules shared by the dense and the iterative loops.

    Accepts the trial point ``Xn`` into ``Xb`` when its cost ``cn`` does not exceed
    ``cost`` (relative slack ``cost_rtol``), updates the damping ``lam`` (Gauss–Newton:
    undamped after a success, LM damping from ``lam_start_lm`` after a failure;
    Levenberg–Marquardt: ÷10 / ×10) and decides convergence (small step, small gradient,
    no predicted decrease left, a cost at the noise floor ``cfloor``, or an accepted
    step that decreased the cost by less than ``COST_FTOL`` relative).

    Returns
    -------
    cost, lam_new, done
    """
    ok = cn <= cost * (1.0 + cost_rtol)
    # converged in cost: a linearly convergent iteration (large residuals, a robot close
    # to a node) may never meet the step test in max_iter, although it is at the minimum
    flat = ok and (cost - cn) <= COST_FTOL * cost
    ca = cost
    if ok:
        Xb[:, :] = Xn
        ca = cn
    if not gn:
        lam_new = max(0.1 * lam, 1e-12) if ok else 10.0 * lam
    elif ok:
        lam_new = 0.1 * lam if lam > 1e-9 else 0.0
    else:
        lam_new = max(10.0 * lam, lam_start_lm)
    xnorm = 0.0
    snorm = 0.0
    gnorm = 0.0
    for i in range(Xb.shape[0]):
        xnorm = max(xnorm, abs(Xb[i, 0]), abs(Xb[i, 1]))
    for i in range(step.shape[0]):
        snorm = max(snorm, abs(step[i]))
        gnorm = max(gnorm, abs(g[i]))
    done = (ok and snorm <= tol * (1.0 + xnorm)) or gnorm <= gscale
    done = done or ((not ok) and pred <= cost_rtol * ca + 1e-300 and lam < 1e3)
    done = done or ca <= cfloor or flat
    return ca, lam_new, done


@njit(cache=True)
def iterate(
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
    lam_start_lm: float,
    lam_max: float,
    cost_rtol: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Damped Gauss-Newton for every problem of the batch; X is updated in place."""
    B = X.shape[0]
    k = X.shape[1]
    m = c.shape[0]
    n = 2 * k
    iters = np.zeros(B, dtype=np.int64)
    conv = np.zeros(B, dtype=np.bool_)
    tiny = 1e-12 * scale
    gscale = 1e-15 * (scale**3 if squared else scale)
    cs = scale**2 if squared else scale
    cfloor = (1e-15 * cs) ** 2
    r = np.empty(m)
    u = np.empty((m, 2))
    H = np.empty((n, n))
    Hd = np.empty((n, n))
    g = np.empty(n)
    Xn = np.empty((k, 2))
    for b in range(B):
        Xb = X[b]
        d = D[b]
        w = W[b]
        lam = 0.0 if gn else lam_start_lm
        cost = _cost(Xb, c, ri0, ri1, d, w, squared)
        for _ in range(max_iter):
            _residuals(Xb, c, ri0, ri1, d, squared, tiny, r, u)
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
            cn = _cost(Xn, c, ri0, ri1, d, w, squared)
            iters[b] += 1
            cost, lam_new, done = _accept_step(
                Xb, Xn, step, g, pred, cn, cost, lam, gn, lam_start_lm, tol, gscale,
                cost_rtol, cfloor,
            )
            lam = lam_new
            if done:
                conv[b] = True
                break
            if lam_new > lam_max:
                break
    return X, iters, conv
