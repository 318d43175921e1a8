"""Sparse solver (numpy/scipy): the reference loop with block-diagonal sparse equations.

``solver="sparse"`` (the default above
:data:`~coopdiag.cooperation.localization.DENSE_MAX_ROBOTS` robots), and the exact
fallback of the iterative solver for the Huber loss and ``backend="numpy"``. The active
batch's normal equations are one block-diagonal ``scipy.sparse`` system (``B * 2k``
unknowns, a few non-zeros per row) solved with SuperLU (``spsolve``); the loop and the
step/accept rule are those of :mod:`~coopdiag.cooperation.solvers.reference`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from coopdiag.cooperation.solvers import reference
from coopdiag.cooperation.solvers.rule import Pass

if TYPE_CHECKING:
    from coopdiag.cooperation.localization import LocalizationProblem

__all__ = ["iterate", "sparse_step"]

FloatArray = NDArray[np.float64]


def sparse_step(
    problem: LocalizationProblem, u: FloatArray, w: FloatArray, r: FloatArray, la: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The damped step of the active batch by one sparse LU solve."""
    Ba = u.shape[0]
    n = 2 * problem.n_robots
    Js = problem._sparse_jacobian(u)
    Jw = sp.diags(w.ravel()) @ Js
    Hs = (Js.T @ Jw).tocsc()
    g = (Jw.T @ r.ravel()).reshape(Ba, n)
    dg = Hs.diagonal().reshape(Ba, n)
    floor = 1e-12 * dg.max(axis=1, keepdims=True) + 1e-300
    add = (la[:, None] * dg + floor * (1.0 + la[:, None])).ravel()
    Hd = (Hs + sp.diags(add)).tocsc()
    step = -np.asarray(spla.spsolve(Hd, g.ravel())).reshape(Ba, n)
    Hstep = (Hs @ step.ravel()).reshape(Ba, n)
    return g, step, Hstep


def iterate(
    problem: LocalizationProblem, X: FloatArray, Dz: FloatArray, W: FloatArray, run: Pass
) -> tuple[FloatArray, NDArray[np.int_], NDArray[np.bool_]]:
    """Iterate every problem of the batch from X (B, k, 2); returns X, iterations, done."""
    return reference.run(problem, X, Dz, W, run, sparse_step)
