"""Batched cooperative localization from ranges (paper §5.3, appendix; paper-notes L1, L5).

The robots' planar positions are estimated from range equations
``d_ij = ||p_i - p_j||`` between robots and anchors (beacons) and between robots, by
Gauss–Newton or Levenberg–Marquardt on the range residuals with the analytic Jacobian.
(The paper's appendix uses a scalar Newton step on ``f_s = d_ij^2 - ||p_i - p_j||^2``;
we minimize ``sum_s (||p_i - p_j|| - d_s)^2``, the maximum-likelihood cost for Gaussian
range noise, whose covariance attains the Cramér–Rao bound.)

Conventions
-----------
* Nodes are ``[anchors..., robots...]``; ``pairs[s] = (i, j)`` is equation ``s``; robot ``r``
  is node ``n_anchors + r``. Unknowns are ordered ``[x_0, y_0, x_1, y_1, ...]``.
* ``distances`` has shape ``(..., m)``: any leading batch shape (time samples, Monte-Carlo
  trials). All problems of a batch are solved together, without a Python loop over the
  batch. NaN means "not measured" (dropout): the equation gets weight 0.

Solver
------
One damped Gauss–Newton iteration per step, for every problem of the batch at once:
``(H + lambda * (diag H + eps)) delta = -g`` with ``H = J^T W J``, ``g = J^T W r``.

* ``method="gauss-newton"``: lambda starts at 0 (a pure Gauss–Newton step). A step that
  does not decrease the cost is rejected and lambda is raised (to 1e-3, then x10): the
  safeguard turns the step into a Levenberg–Marquardt step until the cost decreases, after
  which lambda decays back to 0.
* ``method="levenberg-marquardt"``: lambda starts at 1e-3 and is divided by 10 after a
  successful step, multiplied by 10 after a failed one.
* A problem stops when an accepted step satisfies ``||delta||_inf <= tol * (1 + ||x||_inf)``,
  when an accepted step decreased the cost by less than ``1e-10`` of it (converged in
  cost: near a beacon, or with large residuals, the neglected second-order term
  ``r_s (I - u u^T) / d_s`` of the Hessian is not small, Gauss–Newton converges only
  linearly and could not meet the step test in ``max_iter``), when the gradient vanishes,
  or when the predicted decrease of a rejected step is below rounding (``1e-15 * cost``).
  Converged problems are removed from the active set.
* ``loss="huber"``: iteratively reweighted least squares on the Huber cost, weights
  ``min(1, c/|r|)``. ``huber_delta`` c defaults to ``1.345 * 1.4826 * median|r|`` of the
  least-squares solution of each problem (a robust scale estimate), floored at 1e-9 times
  the scene size; the least-squares solution is the start.

**Coincident nodes** (e.g. the paper's start ``x0 = ones``, all robots at (1, 1)): the unit
vector ``u = (p_i - p_j)/||p_i - p_j||`` of the Jacobian is undefined at distance 0. We use,
for a pair closer than 1e-12 times the scene size, a fixed direction at angle
``s * golden_angle`` (``s`` the pair index): the one-sided directional derivative of the
range along that direction. It is deterministic, finite, and the first step separates the
coincident robots; no NaN can arise.

**Dense or sparse.** For ``k <= DENSE_MAX_ROBOTS`` robots the normal equations of the
whole batch are one batched dense solve ``numpy.linalg.solve`` on ``(B, 2k, 2k)``. Above,
the batch is one block-diagonal ``scipy.sparse`` system (``B * 2k`` unknowns, a few
non-zeros per row), solved with SuperLU (``spsolve``). ``solver="dense"|"sparse"``
overrides.

**Iterative (large teams).** ``solver="iterative"`` keeps the same damped Gauss–Newton
iteration and rules but solves its normal equations matrix-free by the conjugate gradient
method preconditioned with the robots' 2x2 diagonal blocks (block Jacobi), compiled with
numba (``_gn_sparse``): a product with ``H`` is one pass over the equations, so one
iteration costs O(m) per CG iteration and the memory is O(m + k) — no factorization, no
``(2k x 2k)`` matrix (and no eigendecomposition: of the rank tests only the local one,
a robot whose measured range directions are all parallel, flags robots, as on the sparse
path). CG stops at a relative preconditioned residual ``cg_rtol`` (default
1e-8: the steps are those of the exact solve to ~1e-8) or after ``cg_max_iter``
iterations. With a beacon grid every robot is anchored nearby, the preconditioned matrix
is well conditioned and CG needs a few tens of iterations whatever the team size (the
team engine uses this solver above :data:`DENSE_MAX_ROBOTS` robots; measured accuracy and
cost in ``docs/paper-notes.md``, L8). The Huber loss and ``backend="numpy"`` fall back to
the exact sparse solve.

**Unlocalizable robots and ambiguity.** A robot that lost too many ranges to dropouts
(fewer than 2 distinct measured partners, or no measured path to an anchor) or — dense
path — has a component in the numerical null space of ``H`` at the solution (eigenvalue
below ``NULL_RTOL * max eigenvalue``) or — sparse and iterative paths, a local test only —
a singular own 2x2 block of ``H`` (all its measured range directions parallel) is flagged
in ``unlocalizable`` (a ``(..., k)`` bool mask): its position and covariance rows are
NaN and its problem's ``converged`` is False.
``ambiguous`` (``(..., k)`` bool) marks robots with exactly 2 distinct measured partners:
the mirror image across the line through the partners fits the same ranges. (The complete
global-uniqueness test is :func:`coopdiag.localizability`.)

**Integrity.** After the solve every problem is checked (:mod:`coopdiag.cooperation.integrity`,
``docs/paper-notes.md``, "Localization integrity"): with ``sigma``, a chi-square test of
the residuals (per problem and per robot); always, flip tests (each robot across its
partners' line, the team across the anchors' line, robot groups behind 2- or 3-node
cuts) and a dilution-of-precision bound. ``status`` / ``trusted`` report the outcome per
robot; a failed test triggers a multi-start recovery (``recovered``). The checks run on
every solver path (dense, sparse, iterative).

**Fast path for the engine.** :class:`LocalizationProblem` validates anchors and pairs
and precomputes every index array once; :meth:`LocalizationProblem.solve` then only checks
the shapes of ``distances`` and ``x0`` (O(m) numpy work, no Python loop). For the dense
least-squares loop a compiled numba twin (``backend="numba"``, the default) removes the
interpreter overhead of the small array operations: a warm-started batch-of-1 solve for
3 robots costs ~0.1 ms (``benchmarks/bench_localization.py``). Warm-started callers can
pass ``two_phase=False`` and ``covariance=False`` to skip the first phase and the
covariance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components

from coopdiag._validation import as_matrix, as_real_array, check_finite
from coopdiag.analysis.localizability import (
    check_anchor_geometry,
    generic_positions,
    null_space_robots,
    range_jacobian,
    robot_name,
    structural_problems,
    validate_pairs,
)
from coopdiag.cooperation import integrity
from coopdiag.cooperation.recovery import adopt, multi_start
from coopdiag.cooperation.starts import place_on_two_circles
from coopdiag.errors import ArgumentError, DimensionError, NotLocalizableError

__all__ = [
    "DENSE_MAX_ROBOTS",
    "LocalizationProblem",
    "LocalizationResult",
    "crlb",
    "localize",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]
Method = Literal["gauss-newton", "levenberg-marquardt"]
Loss = Literal["linear", "huber"]

#: Largest team solved with batched dense normal equations (``solver="auto"``).
DENSE_MAX_ROBOTS = 32
#: Static generic-rank check at set-up only up to this many robots (dense SVD).
STATIC_RANK_MAX_ROBOTS = 200
#: Relative eigenvalue threshold of H = J^T J for the null space (singular values 1e-6).
NULL_RTOL = 1e-12
_GOLDEN = math.pi * (3.0 - math.sqrt(5.0))
_LAMBDA_START_LM = 1e-3
_LAMBDA_MAX = 1e16
_PHASE1_TOL = 1e-6
_COST_RTOL = 1e-13
_COST_FTOL = 1e-10  # the same as _gn_numba.COST_FTOL (cost convergence)


@dataclass(frozen=True)
class LocalizationResult:
    """Solution of a batch of localization problems (see :func:`localize`).

    Attributes
    ----------
    positions : ndarray, shape (..., k, 2)
        Robot positions; NaN rows for unlocalizable robots.
    covariance : ndarray, shape (..., 2k, 2k), or None
        ``(J^T J)^{-1}`` at the solution over the measured equations, i.e. the covariance
        for unit range variance (multiply by sigma^2). Rows/columns of unlocalizable robots
        are NaN. None when not computed (``covariance=False``, or the sparse path by
        default: it is dense).
    iterations : ndarray of int, shape (...)
        Iterations used by each problem.
    converged : ndarray of bool, shape (...)
        The solver met its tolerance *and* every robot is localizable.
    tolerance_met : ndarray of bool, shape (...)
        The solver met its tolerance (whether or not some robot is unlocalizable): when
        False, no position of that problem can be trusted.
    residual_rms : ndarray, shape (...)
        RMS of the range residuals over the measured equations at the solution (metres).
    unlocalizable : ndarray of bool, shape (..., k)
        Robots whose position the measurements do not determine.
    ambiguous : ndarray of bool, shape (..., k)
        Robots with a structural mirror-image ambiguity (exactly 2 distinct measured
        partners). The data-driven tests (near-collinear partners or anchors, groups,
        dilution of precision) are in ``status`` (code 3).
    method : str
        Solver used.
    solver : str
        ``"dense"``, ``"sparse"`` or ``"iterative"``.
    status : ndarray of int8, shape (..., k)
        Integrity status of each robot: 0 ok, 1 not_converged, 2 inconsistent,
        3 ambiguous, 4 unlocalizable (table and tests:
        :mod:`coopdiag.cooperation.integrity`; names in
        :data:`~coopdiag.cooperation.integrity.STATUS_NAMES`).
    problem_status : ndarray of int8, shape (...)
        The most severe status of the problem's robots.
    trusted : ndarray of bool, shape (..., k)
        ``status == 0``: the robot's position passed every check. Without ``sigma`` the
        range noise is estimated from a batch of at least
        :data:`~coopdiag.cooperation.integrity.POOL_MIN` problems with redundancy (median
        of their residual variances: the problems must share one noise level) and the
        consistency test runs at that estimate; in a smaller batch there is no consistency
        test (``chi2`` is NaN) and ``trusted`` rests on the flip and DOP checks alone: it
        does not catch a wrong local minimum or an outlier (pass ``sigma``). With
        ``loss="huber"`` the chi-square test runs on the inliers (residual within
        ``sqrt(chi2.ppf(1 - false_alarm, 1)) sigma``, 3.29 sigma at 1e-3): the outliers the
        robust loss down-weights are left out of the test and of ``dof``.
    recovered : ndarray of bool, shape (...)
        The solve failed a check and a restart (flipped or trilateration start) found a
        lower cost, which is the reported solution.
    chi2 : ndarray, shape (...)
        Weighted residual sum ``sum_s r_s^2 / sigma_s^2`` (NaN without sigma).
    dof : ndarray of int, shape (...)
        Degrees of freedom of the consistency test (measured equations - 2 * localizable
        robots).
    chi2_threshold : ndarray, shape (...)
        ``chi2.ppf(1 - false_alarm, dof)`` (NaN without sigma or when ``dof <= 0``).
    flip_gap : ndarray, shape (..., k)
        Cost increase of the robot's refined mirror image (chi-square units; without sigma
        in units of the residual variance); +inf when the flip refines back onto the
        solution.
    dop : ndarray, shape (..., k)
        Position standard deviation per unit range noise (dilution of precision).
    cg_iterations : ndarray of int, shape (...), or None
        Conjugate-gradient iterations of each problem (all Gauss–Newton iterations
        together; ``solver="iterative"`` only, else None).
    """

    positions: FloatArray
    covariance: FloatArray | None = field(repr=False)
    iterations: NDArray[np.int_]
    converged: BoolArray
    tolerance_met: BoolArray
    residual_rms: FloatArray
    unlocalizable: BoolArray
    ambiguous: BoolArray
    method: str
    solver: str
    status: NDArray[np.int8]
    problem_status: NDArray[np.int8]
    trusted: BoolArray
    recovered: BoolArray
    chi2: FloatArray
    dof: NDArray[np.int_]
    chi2_threshold: FloatArray
    flip_gap: FloatArray
    dop: FloatArray
    cg_iterations: NDArray[np.int_] | None = None

    @property
    def message(self) -> NDArray[np.str_]:
        """Message of each problem's status, shape (...)."""
        return integrity.messages(self.problem_status)

    @property
    def robot_message(self) -> NDArray[np.str_]:
        """Message of each robot's status, shape (..., k)."""
        return integrity.messages(self.status)

    def unlocalizable_robots(self) -> list[int]:
        """Indices of robots unlocalizable in at least one problem of the batch.

        Returns
        -------
        list of int
        """
        flat = self.unlocalizable.reshape(-1, self.unlocalizable.shape[-1])
        return [int(r) for r in np.flatnonzero(flat.any(axis=0))]


@dataclass(frozen=True, eq=False)
class LocalizationProblem:
    """A validated range-localization problem: anchors and equations, solved many times.

    Construct once (validation, geometry checks and index set-up), then call
    :meth:`solve` at every sample with new ``distances`` and a warm start ``x0``.

    Parameters
    ----------
    anchors : array_like, shape (a, 2)
        Anchor (beacon) positions; at least 3 non-collinear.
    pairs : array_like of int, shape (m, 2)
        Node indices into ``[anchors..., robots...]``.
    n_robots : int, optional
        Number of robots k; default inferred from the largest index in ``pairs``.
    solver : {"auto", "dense", "sparse", "iterative"}
        Normal-equation solver; ``"auto"`` is dense up to :data:`DENSE_MAX_ROBOTS`, sparse
        above; ``"iterative"``: matrix-free preconditioned conjugate gradients (large teams,
        see the module notes).
    backend : {"auto", "numpy", "numba"}
        Implementation of the dense least-squares loop: ``"numba"`` (default when numba
        imports) is a compiled twin of the numpy loop with the same rules (results agree to
        rounding); the Huber loss and the sparse path always use numpy. The first call
        compiles (cached on disk afterwards).

    Raises
    ------
    DimensionError
        Malformed anchors or pairs (index naming no node, self-pair, anchor-anchor pair).
    DegenerateGeometryError
        Fewer than 3 anchors, or all anchors collinear/coincident.
    NotLocalizableError
        Fewer equations than unknowns (m < 2k); a robot with no path to any anchor or
        fewer than 2 range partners; or (up to :data:`STATIC_RANK_MAX_ROBOTS` robots) a
        range Jacobian at generic positions without full column rank. The message names
        the robots.
    """

    anchors: FloatArray
    pairs: IntArray
    n_robots: int
    solver: str
    # precomputed index data (not part of the public interface)
    _idx: dict[str, IntArray] = field(repr=False)
    _emap: sp.csr_matrix = field(repr=False)
    _dense_G: FloatArray = field(repr=False)
    _static_ambiguous: BoolArray = field(repr=False)
    _flip_index: dict[str, Any] = field(repr=False)
    _backend: str = field(repr=False)
    _end_inc: sp.csr_matrix = field(repr=False)
    _dense_c: FloatArray = field(repr=False)
    _inc: sp.csr_matrix = field(repr=False)
    scale: float = field(repr=False)

    def __init__(
        self,
        anchors: ArrayLike,
        pairs: ArrayLike,
        n_robots: int | None = None,
        *,
        solver: Literal["auto", "dense", "sparse", "iterative"] = "auto",
        backend: Literal["auto", "numpy", "numba"] = "auto",
    ) -> None:
        A = as_matrix(anchors, "anchors", cols=2)
        check_anchor_geometry(A)
        a = A.shape[0]
        P, k = validate_pairs(pairs, a, n_robots)
        m = P.shape[0]
        if m < 2 * k:
            raise NotLocalizableError(
                f"pairs: expected at least {2 * k} range equations for {k} robots (2 unknowns "
                f"each), received {m}; add ranges to anchors or between robots"
            )
        problems, _ = structural_problems(a, k, P)
        if problems:
            names = "; ".join(f"{robot_name(r, a)} {why}" for r, why in problems)
            raise NotLocalizableError(
                f"pairs: expected every robot to be determined by its ranges, but {names}. "
                "Add range pairs to these robots."
            )
        if k <= STATIC_RANK_MAX_ROBOTS:
            J = range_jacobian(A, generic_positions(A, k), P)
            s = np.linalg.svd(J, compute_uv=False)
            rank = int(np.sum(s > max(J.shape) * np.finfo(float).eps * s[0]))
            if rank < 2 * k:
                bad = null_space_robots(J, rank, k)
                names = ", ".join(robot_name(r, a) for r in bad)
                raise NotLocalizableError(
                    f"pairs: expected a range Jacobian of rank {2 * k} at generic positions, "
                    f"received rank {rank}; not determined: {names}. Add ranges to anchors."
                )
        if solver not in ("auto", "dense", "sparse", "iterative"):
            raise ArgumentError(
                f"solver: expected 'auto', 'dense', 'sparse' or 'iterative', received "
                f"{solver!r}"
            )
        chosen = ("dense" if k <= DENSE_MAX_ROBOTS else "sparse") if solver == "auto" else solver
        if backend not in ("auto", "numpy", "numba"):
            raise ArgumentError(
                f"backend: expected 'auto', 'numpy' or 'numba', received {backend!r}"
            )
        if backend == "auto":
            backend = "numba" if _numba_available() else "numpy"
        elif backend == "numba" and not _numba_available():
            raise ArgumentError("backend: 'numba' requested but numba cannot be imported")
        rows = np.arange(m)
        isr0 = P[:, 0] >= a
        isr1 = P[:, 1] >= a
        # undirected distinct edges, for the dynamic degree of each robot
        und = np.sort(P, axis=1)
        uniq, edge_of_pair = np.unique(und, axis=0, return_inverse=True)
        idx = {
            "i": P[:, 0],
            "j": P[:, 1],
            "r0": rows[isr0],
            "c0": P[isr0, 0] - a,
            "r1": rows[isr1],
            "c1": P[isr1, 1] - a,
            "edge_of_pair": edge_of_pair.reshape(-1).astype(np.intp),
            "ri0": np.where(isr0, P[:, 0] - a, -1).astype(np.int64),
            "ri1": np.where(isr1, P[:, 1] - a, -1).astype(np.int64),
            "edges": uniq,
        }
        E = uniq.shape[0]
        emap = sp.csr_matrix(
            (np.ones(m), (np.arange(m), idx["edge_of_pair"])), shape=(m, E)
        ).T.tocsr()
        inc_rows, inc_cols = [], []
        for e in (0, 1):
            isr = uniq[:, e] >= a
            inc_rows.append(np.flatnonzero(isr))
            inc_cols.append(uniq[isr, e] - a)
        inc = sp.csr_matrix(
            (
                np.ones(sum(r.size for r in inc_rows)),
                (np.concatenate(inc_rows), np.concatenate(inc_cols)),
            ),
            shape=(E, k),
        ).T.tocsr()
        spread = float(np.max(np.ptp(A, axis=0)))
        # the signed robot incidence (m, k), dense: only for the dense solver (O(m k))
        G = np.zeros((m, k) if chosen == "dense" else (0, k))
        if chosen == "dense":
            G[idx["r0"], idx["c0"]] += 1.0
            G[idx["r1"], idx["c1"]] -= 1.0
        c = np.zeros((m, 2))
        c[~isr0] += A[P[~isr0, 0]]
        c[~isr1] -= A[P[~isr1, 1]]
        static_deg = np.bincount(uniq.ravel(), minlength=a + k)[a:]
        object.__setattr__(self, "_static_ambiguous", static_deg == 2)
        object.__setattr__(self, "_dense_G", G)
        object.__setattr__(self, "_dense_c", c)
        object.__setattr__(self, "_emap", emap)
        object.__setattr__(self, "_inc", inc)
        object.__setattr__(self, "anchors", A)
        object.__setattr__(self, "pairs", P)
        object.__setattr__(self, "n_robots", k)
        # robot endpoints of the pairs, for the multilateration start
        end_s = np.concatenate([rows[isr0], rows[isr1]])
        end_r = np.concatenate([P[isr0, 0] - a, P[isr1, 1] - a])
        end_p = np.concatenate([P[isr0, 1], P[isr1, 0]])
        idx["end_s"], idx["end_r"], idx["end_p"] = end_s, end_r, end_p
        end_inc = sp.csr_matrix(
            (np.ones(end_s.size), (end_r, np.arange(end_s.size))), shape=(k, end_s.size)
        )
        object.__setattr__(self, "_end_inc", end_inc)
        object.__setattr__(self, "solver", chosen)
        object.__setattr__(self, "_backend", backend)
        object.__setattr__(self, "_idx", idx)
        object.__setattr__(self, "_flip_index", integrity.flip_index(A, k, P, idx))
        object.__setattr__(self, "scale", max(spread, 1.0))

    # ------------------------------------------------------------------ pieces

    @property
    def n_anchors(self) -> int:
        """Number of anchors."""
        return int(self.anchors.shape[0])

    @property
    def n_equations(self) -> int:
        """Number of range equations m."""
        return int(self.pairs.shape[0])

    def _geometry(self, X: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Differences ``p_i - p_j`` (B, m, 2) and distances (B, m) for positions X (B, k, 2)."""
        if self.solver == "dense":
            # p_i - p_j = c + G X with the signed robot incidence G (m, k)
            diff = self._dense_c + self._dense_G @ X
            return diff, np.hypot(diff[..., 0], diff[..., 1])
        B = X.shape[0]
        nodes = np.empty((B, self.n_anchors + self.n_robots, 2))
        nodes[:, : self.n_anchors] = self.anchors
        nodes[:, self.n_anchors :] = X
        diff = nodes[:, self._idx["i"]] - nodes[:, self._idx["j"]]
        dist = np.sqrt(diff[..., 0] ** 2 + diff[..., 1] ** 2)
        return diff, dist

    def _units(self, diff: FloatArray, dist: FloatArray) -> FloatArray:
        tiny = 1e-12 * self.scale
        if dist.min() <= tiny:
            close = dist <= tiny
            b, s = np.nonzero(close)
            ang = s * _GOLDEN
            safe = np.where(close, 1.0, dist)
            u = diff / safe[..., None]
            u[b, s, 0] = np.cos(ang)
            u[b, s, 1] = np.sin(ang)
            return u
        return diff / dist[..., None]

    def _dense_jacobian(self, u: FloatArray) -> FloatArray:
        B, m = u.shape[:2]
        J = self._dense_G[None, :, :, None] * u[:, :, None, :]
        return J.reshape(B, m, 2 * self.n_robots)

    def _sparse_jacobian(self, u: FloatArray) -> sp.csr_matrix:
        B, m = u.shape[:2]
        n = 2 * self.n_robots
        r0, c0, r1, c1 = self._idx["r0"], self._idx["c0"], self._idx["r1"], self._idx["c1"]
        boff = np.arange(B)[:, None]
        rows = np.concatenate(
            [
                (boff * m + r0).ravel(),
                (boff * m + r0).ravel(),
                (boff * m + r1).ravel(),
                (boff * m + r1).ravel(),
            ]
        )
        cols = np.concatenate(
            [
                (boff * n + 2 * c0).ravel(),
                (boff * n + 2 * c0 + 1).ravel(),
                (boff * n + 2 * c1).ravel(),
                (boff * n + 2 * c1 + 1).ravel(),
            ]
        )
        data = np.concatenate(
            [
                u[:, r0, 0].ravel(),
                u[:, r0, 1].ravel(),
                -u[:, r1, 0].ravel(),
                -u[:, r1, 1].ravel(),
            ]
        )
        return sp.csr_matrix((data, (rows, cols)), shape=(B * m, B * n))

    # ------------------------------------------------------------------ starts

    def initial_guess(self, distances: FloatArray, two_circles: bool = True) -> FloatArray:
        """Deterministic start from the ranges (used when ``x0`` is None).

        Iterative linearized multilateration: in round 1 every robot with at least 3
        measured ranges to anchors is placed by the least-squares solution of
        ``-2 q_s^T p + z = d_s^2 - ||q_s||^2`` in ``(p, z)`` (``q_s`` the partner's position,
        ``z = ||p||^2`` treated as a third unknown; exact for noise-free ranges and
        non-collinear partners); in the next rounds, robots with at least 3 measured ranges
        to already placed nodes, and so on. When a round places no robot, the robots with
        2 measured placed partners take the intersection of the two range circles that
        fits all their measured ranges best (:mod:`coopdiag.cooperation.starts`), and the
        rounds go on. Robots never placed (or with an ill-conditioned system) start at
        the anchors' centroid plus ``0.25 * spread`` at angle ``r * golden_angle``. Rounds
        loop over the depth of the graph, never over the batch.

        Parameters
        ----------
        distances : ndarray, shape (B, m)
        two_circles : bool
            Place robots with 2 placed partners on a circle intersection (default);
            False: they take the fallback start (a further start of the recovery).

        Returns
        -------
        ndarray, shape (B, k, 2)
        """
        B = distances.shape[0]
        a, k = self.n_anchors, self.n_robots
        end_s, end_r, end_p = self._idx["end_s"], self._idx["end_r"], self._idx["end_p"]
        L = end_s.size
        inc = self._end_inc  # (k, L)
        centre = self.anchors.mean(axis=0)
        sc = self.scale
        ang = np.arange(k) * _GOLDEN
        fallback = 0.25 * np.column_stack([np.cos(ang), np.sin(ang)])
        pos = np.zeros((B, a + k, 2))
        pos[:, :a] = (self.anchors - centre) / sc
        pos[:, a:] = fallback
        placed = np.zeros((B, a + k), dtype=bool)
        placed[:, :a] = True
        d = distances[:, end_s] / sc
        meas = np.isfinite(d)
        d = np.where(meas, d, 0.0)
        for _ in range(k):
            w = (meas & placed[:, end_p] & ~placed[:, a + end_r]).astype(np.float64)
            if not w.any():
                break
            q = pos[:, end_p]  # (B, L, 2)
            phi = np.concatenate([-2.0 * q, np.ones((B, L, 1))], axis=2)  # (B, L, 3)
            y = d * d - np.sum(q * q, axis=2)
            outer = (w[..., None, None] * phi[..., :, None] * phi[..., None, :]).reshape(B, L, 9)
            N = (inc @ outer.transpose(1, 0, 2).reshape(L, B * 9)).reshape(k, B, 9)
            rhs = (inc @ (w[..., None] * y[..., None] * phi).transpose(1, 0, 2).reshape(L, B * 3))
            N = N.transpose(1, 0, 2).reshape(B, k, 3, 3)
            rhs = rhs.reshape(k, B, 3).transpose(1, 0, 2)
            count = (inc @ w.T).T  # (B, k)
            det = np.linalg.det(N)
            tr = np.trace(N, axis1=-2, axis2=-1)
            good = (count >= 3) & (np.abs(det) > 1e-9 * np.maximum(tr, 1e-300) ** 3)
            if not good.any():
                # robots with 2 placed partners: the better of the circles' intersections
                if not (two_circles and place_on_two_circles(pos, placed, d, meas, end_r,
                                                             end_p, inc, a).any()):
                    break
                continue
            sol = np.linalg.solve(N[good], rhs[good][..., None])[..., 0]
            bb, rr = np.nonzero(good)
            pos[bb, a + rr] = sol[:, :2]
            placed[bb, a + rr] = True
        return np.asarray(pos[:, a:] * sc + centre, dtype=np.float64)

    # ------------------------------------------------------------------ solve

    def solve(
        self,
        distances: ArrayLike,
        x0: ArrayLike | None = None,
        *,
        method: Method = "gauss-newton",
        max_iter: int = 50,
        tol: float = 1e-10,
        loss: Loss = "linear",
        huber_delta: float | None = None,
        covariance: bool | None = None,
        two_phase: bool = True,
        cg_rtol: float = 1e-8,
        cg_max_iter: int = 500,
        sigma: float | ArrayLike | None = None,
        false_alarm: float = integrity.FALSE_ALARM,
        max_dop: float = integrity.MAX_DOP,
        recover: bool = True,
        starts: int = 0,
        seed: int = 0,
    ) -> LocalizationResult:
        """Solve the range equations for every problem of a batch, then check the fixes.

        Parameters
        ----------
        distances : array_like, shape (..., m)
            Measured ranges (metres), NaN = not measured. Must be >= 0 where finite.
        x0 : array_like, shape (k, 2) or (..., k, 2), optional
            Start (warm start from the previous sample, or the paper's ``ones``); broadcast
            over the batch. None: :meth:`initial_guess`.
        method : {"gauss-newton", "levenberg-marquardt"}
            See the module notes (Gauss–Newton is safeguarded by LM damping).
        max_iter : int
            Maximum number of iterations per problem.
        tol : float
            Step tolerance, relative to ``1 + ||x||_inf``.
        loss : {"linear", "huber"}
            Least squares, or Huber's robust loss by IRLS.
        huber_delta : float, optional
            Huber threshold (metres); default a robust per-problem scale estimate.
        covariance : bool, optional
            Compute the ``(2k, 2k)`` covariance. Default: True on the dense path, False on
            the sparse path.
        two_phase : bool
            Run the squared-range phase first (default). Warm-started callers close to the
            solution may pass False to save its iterations.
        cg_rtol : float
            ``solver="iterative"`` only: relative residual at which conjugate gradients stop
            (per Gauss–Newton step), in (0, 1).
        cg_max_iter : int
            ``solver="iterative"`` only: conjugate-gradient iterations per Gauss–Newton step.
        sigma : float or array_like, shape (m,), optional
            Standard deviation of the ranges (metres; per pair, e.g.
            :meth:`coopdiag.RangingConfig.pair_sigma`). Enables the chi-square consistency
            test and measures the flip test's gap in chi-square units (see
            :mod:`coopdiag.cooperation.integrity`). None: estimated from the batch's
            residuals when at least :data:`~coopdiag.cooperation.integrity.POOL_MIN`
            problems have redundancy, else no consistency test (see ``trusted`` in
            :class:`LocalizationResult`).
        false_alarm : float
            False-alarm probability of the consistency and flip tests, in (0, 0.5).
        max_dop : float
            Largest position standard deviation per unit range noise of a trusted robot.
        recover : bool
            When a problem fails its consistency test or a flip of lower cost exists,
            solve again from the flipped and the trilateration starts and keep the lowest
            cost (``recovered`` says where it did).
        starts : int
            Random restarts per problem (default 0): the lowest cost is kept and a
            distinct configuration of comparable cost makes the robots it moves
            ambiguous (:mod:`coopdiag.cooperation.recovery`; costs ``starts`` solves).
        seed : int
            Seed of the random restarts.

        Returns
        -------
        LocalizationResult

        Raises
        ------
        DimensionError
            Wrong shapes; negative or infinite ranges (the message gives the pair);
            non-finite ``x0``; bad method, loss, tolerances, sigma, false_alarm, max_dop.
        ArgumentError
            A bad method, loss, tolerance, sigma, false_alarm or max_dop.
        """
        D = as_real_array(distances, "distances")
        m, k = self.n_equations, self.n_robots
        if D.ndim < 1 or D.shape[-1] != m:
            raise DimensionError(
                f"distances: expected shape (..., {m}) (one range per pair), received "
                f"shape {D.shape}"
            )
        if D.size == 0:
            raise DimensionError(
                f"distances: an empty batch (shape {D.shape}); pass at least one problem"
            )
        with np.errstate(invalid="ignore"):
            bad = (D < 0) | np.isposinf(D)
        if bad.any():
            where = tuple(int(v) for v in np.argwhere(bad)[0])
            s = where[-1]
            raise DimensionError(
                f"distances: expected ranges >= 0 (NaN = not measured), received {D[where]!r} "
                f"at index {where}, pair {s} = {self.pairs[s].tolist()}"
            )
        if method not in ("gauss-newton", "levenberg-marquardt"):
            raise ArgumentError(
                f"method: expected 'gauss-newton' or 'levenberg-marquardt', received {method!r}"
            )
        if loss not in ("linear", "huber"):
            raise ArgumentError(f"loss: expected 'linear' or 'huber', received {loss!r}")
        if not (isinstance(max_iter, (int, np.integer)) and max_iter >= 1):
            raise ArgumentError(f"max_iter: expected a positive integer, received {max_iter!r}")
        if not (np.isfinite(tol) and tol > 0):
            raise ArgumentError(f"tol: expected a positive finite number, received {tol!r}")
        if not (np.isfinite(cg_rtol) and 0 < cg_rtol < 1):
            raise ArgumentError(f"cg_rtol: expected a number in (0, 1), received {cg_rtol!r}")
        if not (isinstance(cg_max_iter, (int, np.integer)) and cg_max_iter >= 1):
            raise ArgumentError(
                f"cg_max_iter: expected a positive integer, received {cg_max_iter!r}"
            )
        if huber_delta is not None and not (np.isfinite(huber_delta) and huber_delta > 0):
            raise ArgumentError(
                f"huber_delta: expected a positive finite number, received {huber_delta!r}"
            )
        sig = self._check_sigma(sigma)
        if not (np.isfinite(false_alarm) and 0.0 < false_alarm < 0.5):
            raise ArgumentError(
                f"false_alarm: expected a probability in (0, 0.5), received {false_alarm!r}"
            )
        if not (np.isfinite(max_dop) and max_dop > 0):
            raise ArgumentError(f"max_dop: expected a positive number, received {max_dop!r}")
        if not (isinstance(starts, (int, np.integer)) and not isinstance(starts, bool)
                and starts >= 0):
            raise ArgumentError(
                f"starts: expected a number of restarts >= 0, received {starts!r}"
            )
        batch_shape = D.shape[:-1]
        Df = D.reshape(-1, m)
        B = Df.shape[0]
        if x0 is None:
            X = self.initial_guess(Df)
        else:
            X0 = as_real_array(x0, "x0")
            if X0.ndim < 2 or X0.shape[-2:] != (k, 2):
                raise DimensionError(
                    f"x0: expected shape ({k}, 2) or (..., {k}, 2), received shape {X0.shape}"
                )
            check_finite(X0, "x0")
            try:
                X = np.broadcast_to(X0, (*batch_shape, k, 2)).reshape(B, k, 2).copy()
            except ValueError:
                raise DimensionError(
                    f"x0: expected a shape broadcastable to {(*batch_shape, k, 2)}, received "
                    f"{X0.shape}"
                ) from None
        opts: dict[str, Any] = dict(method=method, max_iter=max_iter, tol=tol, loss=loss,
                    huber_delta=huber_delta, covariance=covariance, two_phase=two_phase,
                    cg_rtol=cg_rtol, cg_max_iter=cg_max_iter)
        out = self._solve_flat(Df, X, sig, false_alarm, max_dop, **opts)
        if sig is None:
            sig = integrity.pooled_sigma(out["checks"], out["residual_rms"],
                                         out["check_args"][1], self.n_equations)
            if sig is not None:  # the checks again, at the batch's estimated noise
                Dz, Wc, unl, tmet, tl, eig = out["check_args"]
                out["checks"] = integrity.check(self, out["solved"], Dz, Wc, unl, tmet, sig,
                                                false_alarm, max_dop, tl, eig)
        recovered = np.zeros(B, dtype=bool)
        if recover:
            recovered = self._recover(Df, out, sig, false_alarm, max_dop, opts)
        if starts:
            recovered |= multi_start(self, Df, out, sig, false_alarm, max_dop, opts,
                                     int(starts), int(seed))
        return self._result(out, recovered, batch_shape, method)

    def _solve_flat(
        self,
        Df: FloatArray,
        X: FloatArray,
        sig: FloatArray | None,
        false_alarm: float,
        max_dop: float,
        *,
        method: str,
        max_iter: int,
        tol: float,
        loss: str,
        huber_delta: float | None,
        covariance: bool | None,
        two_phase: bool,
        cg_rtol: float,
        cg_max_iter: int,
    ) -> dict[str, Any]:
        """Solve and check the flat batch Df (B, m) from X (B, k, 2): arrays by name."""
        B, m = Df.shape
        k = self.n_robots
        measured = ~np.isnan(Df)
        unloc = np.zeros((B, k), dtype=bool)
        if measured.all():
            W = np.ones((B, m))
            Dz = Df
            ambiguous = np.broadcast_to(self._static_ambiguous, (B, k)).copy()
        else:
            # dynamic structure: dropouts can leave robots undetermined
            W = measured.astype(np.float64)
            Dz = np.where(measured, Df, 0.0)
            deg = self._degrees(measured)
            ambiguous = deg == 2
            unloc |= deg < 2
            unloc |= self._disconnected(measured)

        use_dense = self.solver == "dense"
        iters = np.zeros(B, dtype=np.int_)
        cg = (float(cg_rtol), int(cg_max_iter), np.zeros(B, dtype=np.int_))
        if two_phase:
            X, iters, _ = self._iterate(
                X, Dz, W, method, max_iter, _PHASE1_TOL, None, use_dense, squared=True, cg=cg
            )
        X, it1, conv = self._iterate(X, Dz, W, method, max_iter, tol, None, use_dense, cg=cg)
        iters = iters + it1
        if loss == "huber":
            _, dist = self._geometry(X)
            r = np.abs(dist - Dz)
            if huber_delta is None:
                rr = np.where(measured, r, np.nan)
                with np.errstate(all="ignore"):
                    med = np.nanmedian(np.where(np.all(~measured, axis=1)[:, None], 0, rr), 1)
                delta = np.maximum(1.345 * 1.4826 * med, 1e-9 * self.scale)
            else:
                delta = np.full(B, float(huber_delta))
            X, it2, conv = self._iterate(X, Dz, W, method, max_iter, tol, delta, use_dense)
            iters = iters + it2

        diff, dist = self._geometry(X)
        res = np.where(measured, dist - Dz, 0.0)
        n_meas = np.maximum(measured.sum(axis=1), 1)
        rms = np.sqrt(np.sum(res**2, axis=1) / n_meas)

        want_cov = use_dense if covariance is None else bool(covariance)
        cov: FloatArray | None = None
        u = self._units(diff, dist)
        eig: tuple[FloatArray, FloatArray] | None = None
        if use_dense:
            J = self._dense_jacobian(u)
            JwT = (J * W[..., None]).transpose(0, 2, 1)
            evals, evecs = np.linalg.eigh(JwT @ J)
            small = evals <= NULL_RTOL * evals[:, -1:] + 1e-300  # (B, 2k)
            if small.any():
                nullw = np.sum((evecs**2) * small[:, None, :], axis=2).reshape(B, k, 2).sum(-1)
                unloc |= nullw > 1e-6
            inv = np.where(small, 0.0, 1.0 / np.where(small, 1.0, evals))
            eig = (evecs, inv)  # the robots' covariance blocks (integrity's DOP)
            if want_cov:
                cov = (evecs * inv[:, None, :]) @ evecs.transpose(0, 2, 1)
        else:
            # no (2k x 2k) eigendecomposition here: the local test on each robot's own 2x2
            # block of H (measured range directions all parallel: undetermined)
            unloc |= self._flat_blocks(u, W)
            if want_cov:
                cov = self._sparse_covariance(u, W, unloc)

        tolerance_met = conv.copy()
        Xs = np.where(unloc[..., None], 0.0, X)
        Wc = W
        if loss == "huber" and sig is not None:
            # the test matching the robust loss: on the inlier set (docs/paper-notes.md L9)
            Wc = W * integrity.inliers(res, sig, false_alarm)
        chk = integrity.check(self, Xs, Dz, Wc, unloc, tolerance_met, sig, false_alarm,
                              max_dop, tol, eig)
        any_unloc = unloc.any()
        if any_unloc:
            conv = conv & ~unloc.any(axis=1)
            X[unloc] = np.nan
        if cov is not None and any_unloc:
            mask2 = np.repeat(unloc, 2, axis=1)
            cov[mask2[:, :, None] | mask2[:, None, :]] = np.nan
        ambiguous &= ~unloc
        return {
            "positions": X, "covariance": cov, "iterations": iters, "converged": conv,
            "tolerance_met": tolerance_met, "residual_rms": rms, "unlocalizable": unloc,
            "ambiguous": ambiguous, "cg": cg[2], "checks": chk, "solved": Xs,
            "check_args": (Dz, Wc, unloc.copy(), tolerance_met, tol, eig),
        }

    def _result(
        self, out: dict[str, Any], recovered: BoolArray, batch_shape: tuple[int, ...],
        method: str,
    ) -> LocalizationResult:
        k = self.n_robots
        chk: integrity.Integrity = out["checks"]
        cov = out["covariance"]
        status = chk.status
        return LocalizationResult(
            positions=out["positions"].reshape(*batch_shape, k, 2),
            covariance=None if cov is None else cov.reshape(*batch_shape, 2 * k, 2 * k),
            iterations=out["iterations"].reshape(batch_shape),
            converged=out["converged"].reshape(batch_shape),
            tolerance_met=out["tolerance_met"].reshape(batch_shape),
            residual_rms=out["residual_rms"].reshape(batch_shape),
            unlocalizable=out["unlocalizable"].reshape(*batch_shape, k),
            ambiguous=out["ambiguous"].reshape(*batch_shape, k),
            method=method,
            solver=self.solver,
            cg_iterations=out["cg"].reshape(batch_shape) if self.solver == "iterative" else None,
            status=status.reshape(*batch_shape, k),
            problem_status=integrity.problem_status(status).reshape(batch_shape),
            trusted=(status == integrity.OK).reshape(*batch_shape, k),
            recovered=recovered.reshape(batch_shape),
            chi2=chk.chi2.reshape(batch_shape),
            dof=chk.dof.reshape(batch_shape),
            chi2_threshold=chk.chi2_threshold.reshape(batch_shape),
            flip_gap=chk.flip_gap.reshape(*batch_shape, k),
            dop=chk.dop.reshape(*batch_shape, k),
        )

    def _check_sigma(self, sigma: float | ArrayLike | None) -> FloatArray | None:
        if sigma is None:
            return None
        if isinstance(sigma, bool | np.bool_) or np.asarray(sigma).dtype == np.bool_:
            raise ArgumentError(
                f"sigma: expected a range standard deviation in metres, received {sigma!r}"
            )
        try:
            sig = as_real_array(sigma, "sigma")
        except DimensionError as exc:  # a string or complex sigma is a bad option value
            raise ArgumentError(str(exc)) from None
        m = self.n_equations
        if sig.ndim == 0:
            sig = np.full(m, float(sig))
        if sig.shape != (m,) or not (sig.min(initial=1.0) > 0 and sig.max(initial=1.0) < np.inf):
            raise ArgumentError(
                f"sigma: expected a positive finite scalar or ({m},) array (one range "
                f"standard deviation per pair), received {np.asarray(sigma)!r}; pass None "
                "to estimate it from the batch (or skip the consistency test)"
            )
        return sig

    def _recover(
        self,
        Df: FloatArray,
        out: dict[str, Any],
        sig: FloatArray | None,
        false_alarm: float,
        max_dop: float,
        opts: dict[str, Any],
    ) -> BoolArray:
        """Restart the problems that failed a check; keep the lowest cost (in ``out``).

        Starts: the solution with its inconsistent robots and those with a flip of lower
        cost replaced by their refined mirror images; the whole team's refined reflection
        across the anchors' line; the trilateration start (:meth:`initial_guess`), with
        and without the two-circle placement.
        """
        chk: integrity.Integrity = out["checks"]
        B = Df.shape[0]
        recovered = np.zeros(B, dtype=bool)
        if not chk.need_recovery.any():
            return recovered
        st = chk.status
        flip = np.isfinite(chk.flip_gap) & (chk.flip_gap < -1.0)
        glob = np.isfinite(chk.global_gap) & (chk.global_gap < -1.0)
        bad = st == integrity.INCONSISTENT
        need = np.flatnonzero(bad.any(axis=1) | flip.any(axis=1) | glob)
        if need.size == 0:
            return recovered
        Dn = Df[need]
        swap = (flip | bad)[need]
        c1 = np.where(swap[..., None], chk.flip_positions[need], out["solved"][need])
        c2 = chk.global_positions[need]
        warm = dict(opts, two_phase=False)
        cands = [
            self._solve_flat(np.concatenate([Dn, Dn]), np.concatenate([c1, c2]), sig,
                             false_alarm, max_dop, **warm),
            self._solve_flat(np.concatenate([Dn, Dn]),
                             np.concatenate([self.initial_guess(Dn),
                                             self.initial_guess(Dn, two_circles=False)]),
                             sig, false_alarm, max_dop, **dict(opts, two_phase=True)),
        ]
        n = need.size
        rows = [(0, j) for j in range(2)] + [(1, j) for j in range(2)]

        def cost(o: dict[str, Any]) -> FloatArray:
            c: integrity.Integrity = o["checks"]
            if sig is not None:
                return np.asarray(c.chi2, dtype=np.float64)
            return np.asarray(o["residual_rms"], dtype=np.float64) ** 2

        base = cost(out)[need]
        base_unloc = out["unlocalizable"][need].sum(axis=1)
        best = base.copy()
        pick = np.full(n, -1)
        extra_iters = np.zeros(n, dtype=np.int_)
        for c_idx, (ci, j) in enumerate(rows):
            o = cands[ci]
            sl = slice(j * n, (j + 1) * n)
            cc = cost(o)[sl]
            extra_iters += o["iterations"][sl]
            ok = (cc < best * (1.0 - 1e-9)) & (o["unlocalizable"][sl].sum(axis=1) <= base_unloc)
            best = np.where(ok, cc, best)
            pick = np.where(ok, c_idx, pick)
        for c_idx, (ci, j) in enumerate(rows):
            sel = np.flatnonzero(pick == c_idx)
            if sel.size == 0:
                continue
            dst = need[sel]
            adopt(out, cands[ci], j * n + sel, dst)
            recovered[dst] = True
        out["iterations"][need] += extra_iters
        return recovered

    # ------------------------------------------------------------------ internals

    def _flat_blocks(self, u: FloatArray, W: FloatArray) -> BoolArray:
        """Robots whose 2x2 diagonal block of ``H = J^T W J`` is singular, (B, k).

        ``lambda_min <= NULL_RTOL * lambda_max`` of ``sum_s w_s u_s u_s^T`` over the robot's
        equations (``lambda_min = det / lambda_max``). A necessary condition of
        localizability only (the dense path's null-space test is complete).
        """
        B = u.shape[0]
        k = self.n_robots
        acc = np.zeros((3, B * k))
        boff = (np.arange(B) * k)[:, None]
        for rows, cols in ((self._idx["r0"], self._idx["c0"]), (self._idx["r1"], self._idx["c1"])):
            ux, uy, w = u[:, rows, 0], u[:, rows, 1], W[:, rows]
            flat = (boff + cols[None, :]).ravel()
            for e, val in enumerate((w * ux * ux, w * ux * uy, w * uy * uy)):
                acc[e] += np.bincount(flat, weights=val.ravel(), minlength=B * k)
        hxx, hxy, hyy = acc.reshape(3, B, k)
        lam_max = 0.5 * (hxx + hyy) + np.sqrt(0.25 * (hxx - hyy) ** 2 + hxy * hxy)
        det = hxx * hyy - hxy * hxy
        return np.asarray(det <= NULL_RTOL * lam_max * lam_max, dtype=bool)

    def _degrees(self, measured: BoolArray) -> NDArray[np.int_]:
        """Distinct measured partners per robot, (B, k)."""
        edge_ok = (self._emap @ measured.T.astype(float)) > 0  # (E, B)
        out = np.rint((self._inc @ edge_ok.astype(float)).T).astype(np.int_)
        return np.asarray(out, dtype=np.int_)

    def _disconnected(self, measured: BoolArray) -> BoolArray:
        """Robots without a measured path to an anchor, (B, k), one graph call for the batch."""
        B = measured.shape[0]
        a, k = self.n_anchors, self.n_robots
        n = a + k
        b, s = np.nonzero(measured)
        rows = b * n + self._idx["i"][s]
        cols = b * n + self._idx["j"][s]
        # join every problem's anchors to its anchor 0
        ab = np.repeat(np.arange(B), max(a - 1, 0))
        arow = ab * n
        acol = ab * n + np.tile(np.arange(1, a), B)
        g = sp.csr_matrix(
            (
                np.ones(rows.size + arow.size),
                (np.concatenate([rows, arow]), np.concatenate([cols, acol])),
            ),
            shape=(B * n, B * n),
        )
        _, labels = connected_components(g, directed=False)
        lab = labels.reshape(B, n)
        return np.asarray(lab[:, a:] != lab[:, :1], dtype=np.bool_)

    def _cost(
        self,
        X: FloatArray,
        Dz: FloatArray,
        W: FloatArray,
        delta: FloatArray | None,
        squared: bool = False,
    ) -> FloatArray:
        _, dist = self._geometry(X)
        if squared:
            r = dist * dist - Dz * Dz
            return np.asarray(0.5 * np.sum(W * r * r, axis=1), dtype=np.float64)
        r = dist - Dz
        if delta is None:
            return np.asarray(0.5 * np.sum(W * r * r, axis=1), dtype=np.float64)
        ar = np.abs(r)
        dl = delta[:, None]
        rho = np.where(ar <= dl, 0.5 * r * r, dl * ar - 0.5 * dl * dl)
        return np.asarray(np.sum(W * rho, axis=1), dtype=np.float64)

    def _iterate(
        self,
        X: FloatArray,
        Dz: FloatArray,
        W: FloatArray,
        method: str,
        max_iter: int,
        tol: float,
        delta: FloatArray | None,
        dense: bool,
        squared: bool = False,
        cg: tuple[float, int, NDArray[np.int_]] | None = None,
    ) -> tuple[FloatArray, NDArray[np.int_], BoolArray]:
        """Damped Gauss-Newton on the active problems; returns positions, iterations, done.

        ``cg = (rtol, max_iter, counter)``: settings of the iterative solver; ``counter``
        (B,) is incremented by the CG iterations used.
        """
        if (
            self.solver == "iterative"
            and delta is None
            and self._backend == "numba"
            and cg is not None
        ):
            from coopdiag.cooperation import _gn_sparse

            Xc = np.ascontiguousarray(X, dtype=np.float64)
            used = np.flatnonzero(W.any(axis=0))  # equations measured in some problem
            _, it, cv, ncg = _gn_sparse.iterate(
                Xc,
                np.ascontiguousarray(Dz[:, used], dtype=np.float64),
                np.ascontiguousarray(W[:, used], dtype=np.float64),
                np.ascontiguousarray(self._dense_c[used]),
                np.ascontiguousarray(self._idx["ri0"][used]),
                np.ascontiguousarray(self._idx["ri1"][used]),
                method == "gauss-newton",
                int(max_iter),
                float(tol),
                bool(squared),
                float(self.scale),
                _LAMBDA_START_LM,
                _LAMBDA_MAX,
                _COST_RTOL,
                cg[0],
                cg[1],
            )
            cg[2][:] += ncg
            return Xc, it.astype(np.int_), cv
        if dense and delta is None and self._backend == "numba":
            from coopdiag.cooperation import _gn_numba

            Xc = np.ascontiguousarray(X, dtype=np.float64)
            _, it, cv = _gn_numba.iterate(
                Xc,
                np.ascontiguousarray(Dz, dtype=np.float64),
                np.ascontiguousarray(W, dtype=np.float64),
                self._dense_c,
                self._idx["ri0"],
                self._idx["ri1"],
                method == "gauss-newton",
                int(max_iter),
                float(tol),
                bool(squared),
                float(self.scale),
                _LAMBDA_START_LM,
                _LAMBDA_MAX,
                _COST_RTOL,
            )
            return Xc, it.astype(np.int_), cv
        B = X.shape[0]
        k = self.n_robots
        n = 2 * k
        iters = np.zeros(B, dtype=np.int_)
        conv = np.zeros(B, dtype=bool)
        gn = method == "gauss-newton"
        lam = np.full(B, 0.0 if gn else _LAMBDA_START_LM)
        act = np.arange(B)
        cost = self._cost(X, Dz, W, delta, squared)
        diag_idx = np.arange(n)
        gscale = 1e-15 * (self.scale**3 if squared else self.scale)
        cfloor = (1e-15 * (self.scale**2 if squared else self.scale)) ** 2
        Xa, Da, Wa, da = X, Dz, W, delta
        for _ in range(max_iter):
            Ba = act.size
            diff, dist = self._geometry(Xa)
            if squared:
                r = dist * dist - Da * Da
                u = 2.0 * diff
            else:
                r = dist - Da
                u = self._units(diff, dist)
            w = Wa if da is None else Wa * np.minimum(1.0, da[:, None] / (np.abs(r) + 1e-300))
            la = lam[act]
            if dense:
                J = self._dense_jacobian(u)
                JwT = (J * w[..., None]).transpose(0, 2, 1)
                H = JwT @ J
                g = (JwT @ r[..., None])[..., 0]
                dg = H[:, diag_idx, diag_idx]
                floor = 1e-12 * dg.max(axis=1, keepdims=True) + 1e-300
                Hd = H.copy()
                Hd[:, diag_idx, diag_idx] += la[:, None] * dg + floor * (1.0 + la[:, None])
                step = -np.linalg.solve(Hd, g[..., None])[..., 0]
                Hstep = (H @ step[..., None])[..., 0]
            else:
                Js = self._sparse_jacobian(u)
                Jw = sp.diags(w.ravel()) @ Js
                Hs = (Js.T @ Jw).tocsc()
                g = (Jw.T @ r.ravel()).reshape(Ba, n)
                dg = Hs.diagonal().reshape(Ba, n)
                floor = 1e-12 * dg.max(axis=1, keepdims=True) + 1e-300
                add = (la[:, None] * dg + floor * (1.0 + la[:, None])).ravel()
                Hd = (Hs + sp.diags(add)).tocsc()
                step = -np.asarray(spla.spsolve(Hd, g.ravel())).reshape(Ba, n)
                Hstep = (Hs @ step.ravel()).reshape(Ba, n)
            ca = cost[act]
            pred = -(g * step).sum(axis=1) - 0.5 * (step * Hstep).sum(axis=1)
            Xn = Xa + step.reshape(Ba, k, 2)
            cn = self._cost(Xn, Da, Wa, da, squared)
            # ties at the rounding floor of the cost count as success (_COST_RTOL)
            ok = cn <= ca * (1.0 + _COST_RTOL)  # False for NaN
            iters[act] += 1
            Xa = np.where(ok[:, None, None], Xn, Xa)
            ca = np.where(ok, cn, ca)
            if gn:
                lam_new = np.where(
                    ok, np.where(la > 1e-9, 0.1 * la, 0.0), np.maximum(10.0 * la, _LAMBDA_START_LM)
                )
            else:
                lam_new = np.where(ok, np.maximum(0.1 * la, 1e-12), 10.0 * la)
            xnorm = np.abs(Xa).reshape(Ba, -1).max(axis=1)
            snorm = np.abs(step).max(axis=1)
            done = (ok & (snorm <= tol * (1.0 + xnorm))) | (np.abs(g).max(axis=1) <= gscale)
            done |= ~ok & (pred <= _COST_RTOL * ca + 1e-300) & (la < 1e3)
            done |= ca <= cfloor
            done |= ok & (cost[act] - cn <= _COST_FTOL * cost[act])
            stop = done | (lam_new > _LAMBDA_MAX)
            # write back the active problems
            X[act] = Xa
            cost[act] = ca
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

    def _sparse_covariance(self, u: FloatArray, W: FloatArray, unloc: BoolArray) -> FloatArray:
        B = u.shape[0]
        n = 2 * self.n_robots
        Js = self._sparse_jacobian(u)
        Hs = (Js.T @ (sp.diags(W.ravel()) @ Js)).toarray()
        cov = np.empty((B, n, n))
        Hb = np.stack([Hs[b * n : (b + 1) * n, b * n : (b + 1) * n] for b in range(B)])
        mask2 = np.repeat(unloc, 2, axis=1)
        diag_idx = np.arange(n)
        Hb[mask2[:, :, None] | mask2[:, None, :]] = 0.0
        Hb[:, diag_idx, diag_idx] += mask2
        cov[:] = np.linalg.inv(Hb)
        return cov


def _numba_available() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:  # pragma: no cover - numba is a core dependency
        return False
    return True


def localize(
    anchors: ArrayLike,
    pairs: ArrayLike,
    distances: ArrayLike,
    x0: ArrayLike | None = None,
    *,
    method: Method = "gauss-newton",
    max_iter: int = 50,
    tol: float = 1e-10,
    loss: Loss = "linear",
    huber_delta: float | None = None,
    solver: Literal["auto", "dense", "sparse", "iterative"] = "auto",
    covariance: bool | None = None,
    two_phase: bool = True,
    sigma: float | ArrayLike | None = None,
    false_alarm: float = integrity.FALSE_ALARM,
    max_dop: float = integrity.MAX_DOP,
    recover: bool = True,
    starts: int = 0,
    seed: int = 0,
) -> LocalizationResult:
    """Estimate robot positions from ranges, batched (paper §5.3, docs/paper-notes.md L1).

    Minimizes ``sum_s w_s rho(||p_i - p_j|| - d_s)`` over the robot positions with
    safeguarded Gauss–Newton or Levenberg–Marquardt, for all problems of the batch at
    once (see the module notes for the algorithm, the handling of coincident nodes, the
    dense/sparse switch and the flags). For repeated calls with the same anchors and pairs,
    build a :class:`LocalizationProblem` once and call its ``solve``.

    Parameters
    ----------
    anchors : array_like, shape (a, 2)
        Anchor (beacon) positions, at least 3 non-collinear.
    pairs : array_like of int, shape (m, 2)
        Node indices into ``[anchors..., robots...]``, one row per range equation. The
        paper's 12 equations: :func:`coopdiag.paper_pairs`.
    distances : array_like, shape (..., m)
        Measured ranges, any leading batch shape; NaN = not measured (dropout).
    x0 : array_like, shape (k, 2) or (..., k, 2), optional
        Start, e.g. ``np.ones((3, 2))`` (the paper's) or the previous solution. None: a
        deterministic start from the anchor ranges (linearized trilateration).
    method : {"gauss-newton", "levenberg-marquardt"}
    max_iter : int
    tol : float
        Step tolerance relative to ``1 + ||x||_inf``.
    loss : {"linear", "huber"}
        Least squares or the Huber robust loss (IRLS) against NLOS outliers.
    huber_delta : float, optional
        Huber threshold in metres (default: robust per-problem scale estimate).
    solver : {"auto", "dense", "sparse", "iterative"}
        Normal-equation solver; auto = dense up to :data:`DENSE_MAX_ROBOTS` robots, sparse
        above; iterative = matrix-free preconditioned conjugate gradients (module notes).
    covariance : bool, optional
        Compute the covariance (default: dense path only).
    two_phase : bool
        First minimize the squared-range residuals (wide basin), then the range residuals
        (default True; see the module notes).
    sigma, false_alarm, max_dop, recover, starts, seed
        Integrity checks, recovery and random restarts, see :meth:`LocalizationProblem.solve` and
        :mod:`coopdiag.cooperation.integrity`: ``sigma`` (range standard deviation, scalar
        or per pair) enables the chi-square consistency test.

    Returns
    -------
    LocalizationResult
        positions (..., k, 2), covariance (..., 2k, 2k) for unit range variance,
        iterations, converged (...,), residual_rms (...,), unlocalizable (..., k) bool
        mask, ambiguous (..., k) bool mask, status (..., k) codes and trusted (..., k).

    Raises
    ------
    DimensionError
        Malformed input, negative or infinite ranges, a pair naming no node, a self-pair
        or an anchor-anchor pair.
    DegenerateGeometryError
        Fewer than 3 anchors, or all anchors collinear/coincident.
    NotLocalizableError
        Fewer equations than unknowns, a robot with no path to any anchor (or too few
        partners), a rank-deficient range Jacobian at generic positions.
    """
    x0_arr = None if x0 is None else as_real_array(x0, "x0")
    n_robots = None
    if x0_arr is not None and x0_arr.ndim >= 2:
        n_robots = int(x0_arr.shape[-2])
    problem = LocalizationProblem(anchors, pairs, n_robots, solver=solver)
    return problem.solve(
        distances,
        x0_arr,
        method=method,
        max_iter=max_iter,
        tol=tol,
        loss=loss,
        huber_delta=huber_delta,
        covariance=covariance,
        two_phase=two_phase,
        sigma=sigma,
        false_alarm=false_alarm,
        max_dop=max_dop,
        recover=recover,
        starts=starts,
        seed=seed,
    )


def crlb(
    anchors: ArrayLike, positions: ArrayLike, pairs: ArrayLike, sigma: float | ArrayLike
) -> FloatArray:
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
