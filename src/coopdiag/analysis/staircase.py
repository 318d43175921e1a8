"""Observability staircase: rank decisions by orthogonal similarity, never by powers of A.

The observable subspace of ``(A, C)`` is found by the staircase (block Hessenberg)
reduction behind SLICOT's TB01UD / TB01PD and Varga's minimal-realization routines,
here on the dual pair ``(A^T, C^T)``:

1. SVD of ``C^T`` (n x p): its numerical rank r_1 (singular values above the step
   tolerance) gives the directions seen directly by the outputs; an orthogonal change of
   basis puts them first.
2. Step k >= 2: SVD of the block of (the transformed) ``A^T`` that maps the directions of
   step k - 1 into the not yet reached ones (rows ``s:``, columns of block k - 1,
   ``s = r_1 + ... + r_(k-1)``); its rank r_k gives the directions reached from those.
   The rows beyond r_k of that block are set to exactly zero (their size, the rounding
   level, is kept in ``residual``).
3. Stop when ``r_k = 0`` (the rest is unobservable) or every state is reached.

With ``Q`` the product of the orthogonal transforms and ``r = sum r_k``,
``Q^T A Q = [[A11, 0], [A21, A22]]``, ``C Q = [C1, 0]`` with ``(A11, C1)`` observable:
the Kalman decomposition (5)-(8) of the paper, observable coordinates first (Remark 1),
and the unobservable modes are the eigenvalues of ``A22``. Every step is a backward
stable orthogonal transformation of a block of size at most n, so nothing grows like
``||A||^k`` (the observability matrix ``O`` is never formed) and the cost is O(n^3).

Tolerances
----------
Each step is a rank decision on a block of C (step 1) or of A (steps >= 2), so each is
measured against the scale of its own matrix:

* step 1: ``tol_C = 10 max(n, p)^2 * eps * ||C||_F``;
* steps >= 2: ``tol_A = 10 max(n, p)^2 * eps * ||A||_F``

(ten times SLICOT's default ``N^2 eps`` of TB01UD / TB01PD). The orthogonal transforms
perturb the blocks by a few ``eps`` times these norms per step, and the perturbation of a
step's basis is carried into the next step amplified by about ``||A|| / sigma_min`` of
the previous step's kept block: an unobservable direction shows up somewhat above
``eps ||A||`` while an observable one is at the scale of the entries that couple it to
the outputs. Measured on random known systems (``docs/paper-notes.md``, "Observability by an
orthogonal staircase"): with ``n eps`` the dropped singular values exceeded the tolerance
in 8 of 10 systems of 30 states in random orthogonal coordinates; with ``N^2 eps`` none
did up to 400 states, but after a change of units (x = diag(10^-2..10^2) Q z) 6 of 132
decisions (66 systems of 10 to 200 states, with and without balancing) came out too
high; with ``10 N^2 eps`` none did, and no rank came out too low. Both tolerances are
invariant under orthogonal changes of state basis, a change of output units (C -> s C;
with the default tolerances each row of C is first divided by its largest entry, so
C -> D C for any invertible diagonal D too) and of time units (A -> s A), for any
magnitude of the entries (the norms are taken scaled: no overflow or underflow).
Long chains (many steps with few outputs) and weak pivots
amplify rounding geometrically; ``margin`` shows when that happens. A caller's ``tol``
is an absolute tolerance applied to the singular values of every step. All
singular values and tolerances are returned: ``gap`` (smallest ``sigma_r / sigma_(r+1)``
of a step) and ``margin`` (smallest factor between a singular value and its step's
tolerance) say how close the call was.

Balancing (``balance=True``) first applies a diagonal similarity ``D`` (powers of two,
exact in floating point) from LAPACK's ``gebal`` on ``[[A, 0], [C, 0]]``
(:func:`scipy.linalg.matrix_balance`), the same scaling on the columns of C: ``A_b =
D^-1 A D``, ``C_b = C D``. It undoes badly chosen state units before the decision; the
rank and the modes do not depend on it mathematically. The tolerances above are not
invariant under a diagonal change of state units: ``||A||_F`` is set by the largest
entries, and units spread over 10^5 or more can push a genuine direction below it;
:func:`coopdiag.analysis.observability.observability` cross-checks its unbalanced
decisions in balanced coordinates (docs/paper-notes.md, O8).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.csgraph
from numpy.typing import NDArray

from coopdiag.errors import ArgumentError

__all__ = [
    "Staircase",
    "balancing",
    "coupling_components",
    "observability_staircase",
    "scaled_frobenius",
    "scaled_norm2",
    "staircase_tolerances",
    "unit_rows",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_EPS = float(np.finfo(np.float64).eps)
_TOL_FACTOR = 10.0  # over SLICOT's N^2 eps: see the module docstring
#: A kept singular value closer than this factor to its step's tolerance makes the decision
#: unreliable (measured: spurious "observable" values of rotated-and-rescaled unobservable
#: systems reach 5.5e4 x tol, docs/paper-notes.md "Observability by an orthogonal staircase").
RELIABLE_FACTOR = 1e6


@dataclass(frozen=True, eq=False)
class Staircase:
    """Result of :func:`observability_staircase`.

    Attributes
    ----------
    Q : ndarray, shape (n, n)
        Orthogonal, ``x_b = Q z`` (``x_b = D^-1 x``, the balanced state; ``x_b = x``
        without balancing).
    A : ndarray, shape (n, n)
        ``Q^T A_b Q``; ``A[:rank, rank:]`` is exactly zero.
    C : ndarray, shape (p, n)
        ``C_b Q``; ``C[:, rank:]`` is exactly zero.
    rank : int
        Dimension r of the observable subspace.
    block_sizes : tuple of int
        ``r_1, r_2, ...`` of the steps (sum = rank; a trailing 0 when a step found no new
        direction before all n states were reached).
    step_singular_values : tuple of ndarray
        Singular values of the block ranked at each step, descending.
    step_tols : tuple of float
        Tolerance of each step (singular values strictly above it count).
    scaling : ndarray, shape (n,)
        Diagonal of the balancing similarity D (all ones without balancing).
    residual : float
        Largest entry set to zero (rows dropped at each step, the zero blocks); rounding
        level when the decision is clear.
    """

    Q: FloatArray
    A: FloatArray
    C: FloatArray
    rank: int
    block_sizes: tuple[int, ...]
    step_singular_values: tuple[FloatArray, ...]
    step_tols: tuple[float, ...]
    scaling: FloatArray
    residual: float

    @property
    def n(self) -> int:
        """Number of states."""
        return int(self.A.shape[0])

    @property
    def weakest_kept(self) -> tuple[int, float, float]:
        """``(step, sigma, tol)`` of the kept singular value closest to its tolerance.

        Steps counted from 1; ``(0, inf, 0.0)`` when nothing was kept.
        """
        best: tuple[int, float, float] = (0, np.inf, 0.0)
        ratio = np.inf
        for k, (s, r, t) in enumerate(
            zip(self.step_singular_values, self.block_sizes, self.step_tols, strict=True)
        ):
            if r > 0:
                q = float(s[r - 1] / t) if t > 0 else np.inf
                if q < ratio or best[0] == 0:
                    ratio, best = q, (k + 1, float(s[r - 1]), float(t))
        return best

    @property
    def keep_margin(self) -> float:
        """Smallest ``sigma_kept / tol`` over all steps (``inf`` if nothing kept)."""
        _, s, t = self.weakest_kept
        return float(s / t) if t > 0 else np.inf

    @property
    def largest_dropped(self) -> float:
        """Largest singular value dropped at any step (0.0 if none)."""
        out = 0.0
        for s, r in zip(self.step_singular_values, self.block_sizes, strict=True):
            if r < s.size:
                out = max(out, float(s[r]))
        return out

    @property
    def gap(self) -> float:
        """``(smallest kept) / (largest dropped)`` pooled over all steps.

        Every step's decision is pooled, so a chain with one output (one value per step)
        still shows a weak step: a kept 2.7e-8 among O(1) values against a dropped 1e-14
        gives 2.7e6. ``inf`` when nothing was dropped (then see ``keep_margin``).
        """
        _, s, _ = self.weakest_kept
        d = self.largest_dropped
        if not np.isfinite(s):
            return np.inf
        return float(s / d) if d > 0 else np.inf

    @property
    def reliable(self) -> bool:
        """False when a kept value lies within ``RELIABLE_FACTOR`` of its tolerance."""
        return self.keep_margin >= RELIABLE_FACTOR

    @property
    def margin(self) -> float:
        """Smallest factor between a singular value and its step's tolerance (>= 1).

        ``min(sigma_kept / tol, tol / sigma_dropped)`` over all steps: the factor by which
        the tolerance (or the data's scale) can change before the rank changes.
        """
        out = np.inf
        for s, r, t in zip(
            self.step_singular_values, self.block_sizes, self.step_tols, strict=True
        ):
            if r > 0:
                out = min(out, float(s[r - 1] / t) if t > 0 else np.inf)
            if r < s.size and s[r] > 0:
                out = min(out, float(t / s[r]))
        return out


def staircase_tolerances(A: FloatArray, C: FloatArray) -> tuple[float, float]:
    """Default step tolerances ``(tol_C, tol_A)`` of the staircase (module docstring).

    Parameters
    ----------
    A : ndarray, shape (n, n)
    C : ndarray, shape (p, n)

    Returns
    -------
    tol_C : float
        ``10 max(n, p)^2 * eps * ||C||_F`` (step 1).
    tol_A : float
        ``10 max(n, p)^2 * eps * ||A||_F`` (steps >= 2).
    """
    n, p = A.shape[0], C.shape[0]
    k = _TOL_FACTOR * float(max(n, p)) ** 2 * _EPS
    return k * scaled_frobenius(C), k * scaled_frobenius(A)


def scaled_frobenius(M: FloatArray) -> float:
    """``||M||_F`` without overflow or underflow of the squares (scaled by max |m_ij|)."""
    big = float(np.max(np.abs(M), initial=0.0))
    if big == 0.0:
        return 0.0
    return big * float(np.linalg.norm(M / big))


def scaled_norm2(M: FloatArray) -> float:
    """``||M||_2`` without overflow or underflow (of ``M`` divided by its Frobenius norm)."""
    f = scaled_frobenius(M)
    return f * float(np.linalg.norm(M / f, 2)) if f > 0.0 else 0.0


def unit_rows(C: FloatArray) -> FloatArray:
    """C with each nonzero row divided by its largest entry (the outputs' units removed)."""
    big = np.max(np.abs(C), axis=1, initial=0.0)
    return C / np.where(big > 0.0, big, 1.0)[:, None]


def balancing(A: FloatArray, C: FloatArray) -> FloatArray:
    """Diagonal D (powers of two) of gebal on [[A, 0], [C, 0]], state part."""
    n, p = A.shape[0], C.shape[0]
    M = np.zeros((n + p, n + p))
    M[:n, :n] = A
    M[n:, :n] = C
    _, (scale, _) = scipy.linalg.matrix_balance(M, permute=False, separate=True)
    return np.asarray(scale[:n], dtype=np.float64)


def _rank_basis(M: FloatArray, tol: float) -> tuple[FloatArray, FloatArray, int]:
    """Rank of M (m x c) by SVD and an orthogonal (m x m) U whose first r columns span it.

    Thin SVD for the decision; U completed by a Householder QR of the r kept left
    singular vectors (cheaper than the full SVD basis for tall blocks).
    """
    m = M.shape[0]
    if M.size == 0:
        return np.eye(m), np.zeros(0), 0
    U1, s, _ = np.linalg.svd(M, full_matrices=False)
    r = int(np.sum(s > tol))
    if r == 0:
        return np.eye(m), s, 0
    U, _ = np.linalg.qr(U1[:, :r], mode="complete")
    return np.asarray(U), s, r


def observability_staircase(
    A: FloatArray,
    C: FloatArray,
    tol: float | None = None,
    *,
    balance: bool = False,
    tol_factor: float = 1.0,
) -> Staircase:
    """Observability staircase of ``(A, C)`` (module docstring).

    Parameters
    ----------
    A : ndarray, shape (n, n)
        State matrix (validated, finite).
    C : ndarray, shape (p, n)
        Output matrix (validated, finite).
    tol : float, optional
        Absolute tolerance for every step; default :func:`staircase_tolerances`, then of
        ``C`` with each row divided by its largest entry (the decision does not depend on
        the units of the outputs); ``C`` is used as given with an explicit ``tol``.
    balance : bool
        Balance ``(A, C)`` by a diagonal similarity first (default False).
    tol_factor : float
        Multiplies the step tolerances (used to ask which rank a larger tolerance gives).

    Returns
    -------
    Staircase

    Raises
    ------
    DimensionError
        If ``tol`` is negative or not finite.
    """
    if tol is not None and not (np.isfinite(tol) and tol >= 0):
        raise ArgumentError(f"tol: expected a finite non-negative number, received {tol!r}")
    n = A.shape[0]
    if tol is None:
        # y -> D y (D diagonal, invertible) never changes observability: with the default,
        # relative tolerance the outputs' units must not either
        C = unit_rows(C)
    d = balancing(A, C) if balance and n else np.ones(n)
    Ab = A * (d[None, :] / d[:, None]) if balance else A
    Cb = C * d[None, :] if balance else C
    tol_c, tol_a = staircase_tolerances(Ab, Cb) if tol is None else (float(tol), float(tol))
    tol_c, tol_a = tol_c * tol_factor, tol_a * tol_factor
    # Work on the dual pair (F, G) = (A^T, C^T): a controllability staircase.
    F = np.array(Ab.T, dtype=np.float64, order="C")
    G = np.array(Cb.T, dtype=np.float64)
    Q = np.eye(n)
    sizes: list[int] = []
    svals: list[FloatArray] = []
    tols: list[float] = []
    resid = 0.0
    if n == 0:
        return _result(Q, F, G, 0, sizes, svals, tols, d, resid)
    # step 1: the directions seen by the outputs
    U, s, r = _rank_basis(G, tol_c)
    F = U.T @ F @ U
    G = U.T @ G
    Q = U.copy()
    if r < n:
        resid = max(resid, float(np.max(np.abs(G[r:]), initial=0.0)))
        G[r:] = 0.0
    sizes.append(r)
    svals.append(s)
    tols.append(tol_c)
    start, done = 0, r  # columns of the previous block: start:done
    while r > 0 and done < n:
        blk = F[done:, start:done]
        U, s, r = _rank_basis(blk, tol_a)
        # similarity on the trailing coordinates done: (rows and columns)
        F[done:, start:] = U.T @ F[done:, start:]
        F[:, done:] = F[:, done:] @ U
        Q[:, done:] = Q[:, done:] @ U
        if done + r < n:
            tail = F[done + r :, start:done]
            resid = max(resid, float(np.max(np.abs(tail), initial=0.0)))
            tail[:] = 0.0
        sizes.append(r)
        svals.append(s)
        tols.append(tol_a)
        start, done = done, done + r
    rank = done
    # the zero structure of the dual below the staircase, exactly
    if rank < n:
        lower = F[rank:, :rank]
        resid = max(resid, float(np.max(np.abs(lower), initial=0.0)))
        lower[:] = 0.0
    return _result(Q, F, G, rank, sizes, svals, tols, d, resid)


def _result(
    Q: FloatArray,
    F: FloatArray,
    G: FloatArray,
    rank: int,
    sizes: list[int],
    svals: list[FloatArray],
    tols: list[float],
    d: FloatArray,
    resid: float,
) -> Staircase:
    for a in (Q, F, G, d, *svals):
        a.setflags(write=False)
    At = np.ascontiguousarray(F.T)
    Ct = np.ascontiguousarray(G.T)
    for a in (At, Ct):
        a.setflags(write=False)
    return Staircase(
        Q=Q,
        A=At,
        C=Ct,
        rank=rank,
        block_sizes=tuple(sizes),
        step_singular_values=tuple(svals),
        step_tols=tuple(tols),
        scaling=d,
        residual=resid,
    )


def coupling_components(A: FloatArray, C: FloatArray) -> list[tuple[IntArray, IntArray]]:
    """Split the states into groups that are decoupled in A and in the outputs.

    States i and j are linked when ``A[i, j] != 0``, ``A[j, i] != 0`` or some output row
    of C has non-zero entries in both columns. Over the connected components of that graph
    A is block diagonal (after a permutation) and every output row sees one component
    only, so the observable subspace is the direct sum of the components' ones: the rank
    of ``(A, C)`` is the sum of the ranks of the ``(A[S, S], C[R, S])``.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    C : ndarray, shape (p, n)

    Returns
    -------
    list of (states, rows)
        For each component its state indices S and the output rows R that see it (both
        ascending; R may be empty), components ordered by their smallest state. Output
        rows that are entirely zero belong to no component.
    """
    n, p = A.shape[0], C.shape[0]
    if n == 0:
        return []
    ai, aj = np.nonzero(A)
    ci, cj = np.nonzero(C)
    # bipartite graph: states 0..n-1, outputs n..n+p-1 (an output joins its states)
    rows = np.concatenate([ai, cj])
    cols = np.concatenate([aj, n + ci])
    g = scipy.sparse.coo_matrix(
        (np.ones(rows.size, dtype=np.int8), (rows, cols)), shape=(n + p, n + p)
    )
    _, labels = scipy.sparse.csgraph.connected_components(g, directed=False)
    order = np.argsort(labels, kind="stable")  # within a label: states first, ascending
    cuts = np.flatnonzero(np.diff(labels[order])) + 1
    out: list[tuple[IntArray, IntArray]] = []
    for grp in np.split(order, cuts):
        states = grp[grp < n].astype(np.int64)
        if states.size:
            out.append((states, (grp[grp >= n] - n).astype(np.int64)))
    out.sort(key=lambda sr: int(sr[0][0]))
    return out
