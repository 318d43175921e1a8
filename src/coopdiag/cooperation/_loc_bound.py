"""The Cramér–Rao lower bound of snapshot localization from ranges."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation import as_matrix
from coopdiag.analysis.localizability import (
    null_space_robots,
    range_jacobian,
    robot_name,
    validate_pairs,
)
from coopdiag.cooperation._loc_structure import NULL_RTOL
from coopdiag.errors import ArgumentError, NotLocalizableError

__all__ = ["crlb"]


def crlb(
    anchors: ArrayLike, positions: ArrayLike, pairs: ArrayLike, sigma: float | ArrayLike
) -> NDArray[np.float64]:
    """Cramér–Rao lower bound on each robot's position RMSE (metres).

    The Fisher information of independent Gaussian ranges is ``F = J^T diag(1/sigma^2) J``
    (J the range Jacobian at the true positions); the bound on robot r's RMSE is
    ``sqrt(trace([F^{-1}]_rr))`` over its 2x2 block. For one robot and anchors in unit
    directions ``u_s``: ``F = sum_s u_s u_s^T / sigma^2``.

    Parameters
    ----------
    anchors : array_like, shape (a, 2)
    positions : array_like, shape (k, 2)
        True robot positions.
    pairs : array_like of int, shape (m, 2)
        As in :func:`localize`.
    sigma : float or array_like, shape (m,)
        Range noise standard deviation (per pair, e.g. sigma/sqrt(2) for two-way averaged
        ranges).

    Returns
    -------
    ndarray, shape (k,)

    Raises
    ------
    DimensionError
        Malformed input, sigma not positive and finite.
    ArgumentError
        ``sigma`` not positive and finite.
    NotLocalizableError
        The Fisher information is singular: the message names the robots.
    """
    A = as_matrix(anchors, "anchors", cols=2)
    X = as_matrix(positions, "positions", cols=2)
    k = X.shape[0]
    P, _ = validate_pairs(pairs, A.shape[0], k)
    sig = np.asarray(sigma, dtype=np.float64)
    if sig.ndim == 0:
        sig = np.full(P.shape[0], float(sig))
    if sig.shape != (P.shape[0],) or not np.all(np.isfinite(sig)) or np.any(sig <= 0):
        raise ArgumentError(
            f"sigma: expected a positive finite scalar or ({P.shape[0]},) array, received "
            f"{np.asarray(sigma)!r}"
        )
    J = range_jacobian(A, X, P, fallback=False)
    Jw = J / sig[:, None]
    F = Jw.T @ Jw
    evals, evecs = np.linalg.eigh(F)
    small = evals <= NULL_RTOL * max(evals[-1], 1e-300)
    if np.any(small):
        rank = int(np.sum(~small))
        bad = null_space_robots(Jw, rank, k)
        names = ", ".join(robot_name(r, A.shape[0]) for r in bad)
        raise NotLocalizableError(
            f"positions/pairs: expected a non-singular Fisher information, received rank "
            f"{rank} of {2 * k}; not determined: {names}"
        )
    cov = (evecs / evals) @ evecs.T
    blocks = np.diagonal(cov).reshape(k, 2).sum(axis=1)
    return np.asarray(np.sqrt(blocks), dtype=np.float64)
