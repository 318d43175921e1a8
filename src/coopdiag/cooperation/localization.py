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

Solvers
-------
Safeguarded damped Gauss–Newton (or Levenberg–Marquardt) on the range residuals, for
every problem of the batch at once; a first phase on the squared-range residuals (wide
basin) unless ``two_phase=False``; ``loss="huber"`` by IRLS. The iteration, its
step/accept rule, the coincident-node rule and the solvers (dense, numpy reference,
sparse, iterative) are documented in :mod:`coopdiag.cooperation.solvers`. This module is
a façade: it validates the problem and the options
(:mod:`~coopdiag.cooperation._loc_options`), sets up the index arrays
(:mod:`~coopdiag.cooperation._loc_structure`), runs the passes on the solver of the
table, then the integrity checks and the recovery. ``solver="auto"`` is dense up to
:data:`DENSE_MAX_ROBOTS` robots, sparse above.

**Unlocalizable robots, ambiguity and integrity**: the flat solve
(:mod:`~coopdiag.cooperation._loc_flat`) flags robots the measurements do not determine
(``unlocalizable``) or determine only up to a mirror image (``ambiguous``), then runs the
integrity checks (:mod:`coopdiag.cooperation.integrity`) on every solver path.

**Fast path for the engine.** The problem validates anchors and pairs and builds its index
arrays once; :meth:`LocalizationProblem.solve` only checks ``distances`` and ``x0``. The
compiled solvers (``backend="numba"``) and the compiled structure tests and checks do the
per-equation work (``benchmarks/bench_fix.py``, ``benchmarks/bench_loc_instant.py``);
warm-started callers pass ``two_phase=False`` and ``covariance=False``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation import as_matrix, as_real_array
from coopdiag.analysis.localizability import check_anchor_geometry, validate_pairs
from coopdiag.cooperation import integrity
from coopdiag.cooperation._loc_bound import crlb
from coopdiag.cooperation._loc_flat import solve_flat
from coopdiag.cooperation._loc_limits import MAX_SOLVE_BYTES, check_solve_memory
from coopdiag.cooperation._loc_options import (
    SolveOptions,
    check_backend,
    check_distances,
    check_sigma,
    check_solver,
    check_start,
    numba_available,
)
from coopdiag.cooperation._loc_result import (
    LocalizationResult,
    assemble_localization_result,
    concatenate_results,
)
from coopdiag.cooperation._loc_structure import (
    NULL_RTOL,
    STATIC_RANK_MAX_ROBOTS,
    check_structure,
    dense_jacobian,
    geometry,
    index_arrays,
    sparse_jacobian,
    units,
)
from coopdiag.cooperation.inlier_restarts import restart_inliers
from coopdiag.cooperation.recovery import multi_start, restart_suspects
from coopdiag.cooperation.recovery import recover as recover_failed
from coopdiag.cooperation.reliance import distrust_leaning
from coopdiag.cooperation.solvers import SOLVERS, Pass, choose
from coopdiag.cooperation.starts import multilateration
from coopdiag.errors import DimensionError

__all__ = [
    "DENSE_MAX_ROBOTS",
    "NULL_RTOL",
    "STATIC_RANK_MAX_ROBOTS",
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
    solver : str
        Normal-equation solver: ``"auto"`` or a public name of the solver table
        (:func:`coopdiag.cooperation.solvers.public_names`: ``"dense"``, ``"sparse"``,
        ``"iterative"`` or one registered since); ``"auto"`` is dense up to
        :data:`DENSE_MAX_ROBOTS`, sparse above; ``"iterative"``: matrix-free preconditioned
        conjugate gradients (large teams, see the module notes).
    backend : {"auto", "numpy", "numba"}
        Implementation of the dense and iterative least-squares loops: ``"numba"``
        (default when numba imports) runs the compiled solvers, ``"numpy"`` the numpy
        ones, with the same step/accept rule (results agree to rounding); the Huber loss
        and the sparse path always use numpy (:mod:`coopdiag.cooperation.solvers`). The first call
        compiles (cached on disk afterwards).

    Raises
    ------
    DimensionError
        Malformed anchors or pairs (index naming no node, self-pair, anchor-anchor pair).
    ArgumentError
        An unknown ``solver`` or ``backend``.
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
    # precomputed index data (not part of the public interface; _loc_structure)
    _idx: dict[str, IntArray] = field(repr=False)
    _dense_G: FloatArray = field(repr=False)
    _static_ambiguous: BoolArray = field(repr=False)
    _flip_index: dict[str, Any] = field(repr=False)
    _backend: str = field(repr=False)
    _end_inc: sp.csr_matrix = field(repr=False)
    _dense_c: FloatArray = field(repr=False)
    scale: float = field(repr=False)

    def __init__(
        self,
        anchors: ArrayLike,
        pairs: ArrayLike,
        n_robots: int | None = None,
        *,
        solver: str = "auto",
        backend: Literal["auto", "numpy", "numba"] = "auto",
    ) -> None:
        A = as_matrix(anchors, "anchors", cols=2)
        check_anchor_geometry(A)
        P, k = validate_pairs(pairs, A.shape[0], n_robots)
        check_structure(A, P, k)
        check_solver(solver)
        chosen = ("dense" if k <= DENSE_MAX_ROBOTS else "sparse") if solver == "auto" else solver
        backend = check_backend(backend, numba_available())  # type: ignore[assignment]
        arrays = index_arrays(A, P, k, SOLVERS[chosen].dense)
        for name, value in arrays.items():
            object.__setattr__(self, name, value)
        object.__setattr__(self, "anchors", A)
        object.__setattr__(self, "pairs", P)
        object.__setattr__(self, "n_robots", k)
        object.__setattr__(self, "solver", chosen)
        object.__setattr__(self, "_backend", backend)
        object.__setattr__(self, "_flip_index", integrity.flip_index(A, k, P, arrays["_idx"]))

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
        return geometry(self, X)

    def _units(self, diff: FloatArray, dist: FloatArray) -> FloatArray:
        return units(self, diff, dist)

    def _dense_jacobian(self, u: FloatArray) -> FloatArray:
        return dense_jacobian(self, u)

    def _sparse_jacobian(self, u: FloatArray) -> sp.csr_matrix:
        return sparse_jacobian(self, u)

    def _iterate(
        self, X: FloatArray, Dz: FloatArray, W: FloatArray, run: Pass
    ) -> tuple[FloatArray, NDArray[np.int_], BoolArray]:
        """One pass on the solver of the table that runs it (:func:`solvers.choose`)."""
        s = choose(self.solver, self._backend, run.delta is not None)
        return s.iterate(self, X, Dz, W, run)

    def initial_guess(self, distances: FloatArray, two_circles: bool = True) -> FloatArray:
        """Deterministic start from the ranges (used when ``x0`` is None).

        Linearized multilateration, round by round over the graph, with the two-circle
        placement (:func:`coopdiag.cooperation.starts.multilateration`).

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
        return multilateration(self, distances, two_circles)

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
        max_bytes: float = MAX_SOLVE_BYTES,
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
            Least squares, or Huber's robust loss by IRLS (from the least-squares
            solution; with ``sigma`` the recovery also restarts it from fits without the
            ranges it excluded, see ``recover``).
        huber_delta : float, optional
            Huber threshold (metres); default a robust per-problem scale estimate. With
            unequal per-pair ``sigma`` it is the threshold of the pairs at ``min sigma``,
            scaled by ``sigma_s / min sigma`` for the others (the estimate runs on the
            residuals scaled the other way).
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
            :meth:`coopdiag.RangingConfig.pair_sigma`). Unequal per-pair values weight the
            solve, ``w_s = (min sigma / sigma_s)^2`` (the maximum-likelihood fix, weighted
            least squares; docs/paper-notes.md L15). Enables the chi-square consistency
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
            cost (``recovered`` says where it did); with ``sigma``, a problem of at most
            32 robots whose chi-square passes in the test's upper 5 % tail, or passes with
            a range missing (NaN) and low redundancy (docs/paper-notes.md L25), is solved
            again from 4 random starts (16 when at most 2 equations are redundant,
            L26; drawn from ``seed``), the lowest cost kept and a
            distinct configuration of comparable cost making the robots it moves
            ambiguous (:func:`coopdiag.cooperation.recovery.restart_suspects`). Its
            cost is one more solve per start of the problems it retries, none for the
            others: on ``benchmarks/bench_integrity.py``'s random layouts it adds about
            30 % to the solve and its checks (18.5 -> 24.1 s for 344 000 problems, 1.3 %
            of them retried), several times the solve on layouts where most problems
            fail a check (nearly collinear partners everywhere: docs/paper-notes.md L23).
            With ``loss="huber"`` and ``sigma``, a problem with a trusted robot and a
            range excluded as an outlier is also solved again by the robust pass alone,
            from least-squares fits that leave out its excluded ranges, the largest one,
            or a trusted robot's best alternative exclusion (an outlier pulls the
            default start and the least-squares pass, and a group of robots with them,
            into another basin); kept by the truncated cost ``sum min(r^2 / sigma^2,
            z^2)``, a distinct configuration within the flip threshold making the
            robots it moves ambiguous
            (:func:`coopdiag.cooperation.inlier_restarts.restart_inliers`, docs/paper-notes.md
            L28: 2.3 -> 4.5 ms per problem on its Huber family, 2.3 -> 5.1 ms with
            per-pair sigma).
            ``recover=False`` skips it all (the checks and the statuses stay).
        starts : int
            Random restarts per problem (default 0): the lowest cost is kept and a
            distinct configuration of comparable cost makes the robots it moves
            ambiguous (:mod:`coopdiag.cooperation.recovery`; costs ``starts`` solves).
            The starts are drawn for the whole batch: a problem's result may depend on
            the batch it is solved in (the default ``starts=0`` does not).
        seed : int
            Seed of the random restarts.
        max_bytes : float
            Memory limit (bytes, > 0; ``float("inf")``: none). The solve's peak memory is
            estimated from the batch size, the team, the solver and the options
            (:func:`~coopdiag.cooperation._loc_limits.estimate_solve_bytes`, the
            recovery counted as if every problem were restarted) before anything is
            allocated. Above the limit a batch with ``sigma``, ``starts=0`` and no pass
            on the sparse solver is solved in chunks within it (the same result bit for
            bit: its problems are independent); any other is refused. Default
            :data:`~coopdiag.cooperation._loc_limits.MAX_SOLVE_BYTES` (2 GiB;
            docs/operations.md, "Limits").

        Returns
        -------
        LocalizationResult

        Raises
        ------
        DimensionError
            Wrong shapes; negative or infinite ranges (the message gives the pair);
            non-finite ``x0``.
        ArgumentError
            An option of the wrong type or out of range (method, loss, a tolerance, a
            count, a flag, sigma, false_alarm, max_dop, starts, seed, max_bytes);
            ``distances`` or ``x0`` that are not numbers (checked in
            :mod:`~coopdiag.cooperation._loc_options`; docs/architecture.md, "Errors").
        ResourceLimitError
            The estimated memory exceeds ``max_bytes`` and the batch cannot be solved in
            chunks (no ``sigma``: the noise is pooled over the batch; ``starts > 0``; the
            sparse solver); the message gives the estimate, the limit and the largest
            batch within it.
        """
        D = check_distances(distances, self.pairs)
        m, k = self.n_equations, self.n_robots
        opts = SolveOptions(
            method=method, max_iter=max_iter, tol=tol, loss=loss, huber_delta=huber_delta,
            covariance=covariance, two_phase=two_phase, cg_rtol=cg_rtol,
            cg_max_iter=cg_max_iter, false_alarm=false_alarm, max_dop=max_dop,
            recover=recover, starts=starts, seed=seed, max_bytes=max_bytes,
        )
        sig = check_sigma(sigma, m)
        batch_shape = D.shape[:-1]
        Df = D.reshape(-1, m)
        # before any (B, ...) array: the estimated peak memory against max_bytes (a
        # batch above it is refused, or solved in chunks where that is exact)
        B = Df.shape[0]
        chunk = check_solve_memory(self, B, opts, start=x0 is None, pooled=sig is None)
        X0 = check_start(x0, batch_shape, k)
        if chunk < B:
            parts = []
            for lo in range(0, B, chunk):
                Dc = Df[lo:lo + chunk]
                Xc = self.initial_guess(Dc) if X0 is None else X0[lo:lo + chunk]
                parts.append(self._solve_checked(Dc, Xc, sig, opts, (Dc.shape[0],)))
            return concatenate_results(parts, batch_shape)
        X = self.initial_guess(Df) if X0 is None else X0
        return self._solve_checked(Df, X, sig, opts, batch_shape)

    def _solve_checked(
        self, Df: FloatArray, X: FloatArray, sig: FloatArray | None, opts: SolveOptions,
        batch_shape: tuple[int, ...],
    ) -> LocalizationResult:
        """:meth:`solve` on checked input, for a caller that checks once (the engine).

        ``Df`` (B, m) ranges as :func:`check_distances` leaves them, ``X`` (B, k, 2) the
        start (overwritten: pass a copy), ``sig`` (m,) or None, ``opts`` the options,
        ``batch_shape`` the batch's shape (``prod == B``).
        """
        B = Df.shape[0]
        out = self._solve_flat(Df, X, sig, opts)
        if sig is None:
            sig = integrity.pooled_sigma(out["checks"], out["residual_rms"],
                                         out["check_args"][1], self.n_equations)
            if sig is not None:  # the checks again, at the batch's estimated noise
                Dz, Wc, unl, tmet, tl, blocks, amb = out["check_args"]
                out["checks"] = integrity.check(self, out["solved"], Dz, Wc, unl, tmet, sig,
                                                opts.false_alarm, opts.max_dop, tl, blocks, amb)
        recovered = np.zeros(B, dtype=bool)
        if opts.recover:
            recovered = recover_failed(self, Df, out, sig, opts)
            recovered |= restart_suspects(self, Df, out, sig, opts)
            recovered |= restart_inliers(self, Df, out, sig, opts)
        if opts.starts:
            recovered |= multi_start(self, Df, out, sig, opts)
        distrust_leaning(self, out, sig, opts)  # few-dof problems leaning on untrusted robots
        return assemble_localization_result(out, recovered, batch_shape, opts.method, self.solver,
                                            self.n_robots)

    def _solve_flat(
        self, Df: FloatArray, X: FloatArray, sig: FloatArray | None, opts: SolveOptions
    ) -> dict[str, Any]:
        """Solve and check the flat batch Df (B, m) from X (B, k, 2): arrays by name."""
        return solve_flat(self, Df, X, sig, opts)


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
    solver: str = "auto",
    backend: Literal["auto", "numpy", "numba"] = "auto",
    covariance: bool | None = None,
    two_phase: bool = True,
    sigma: float | ArrayLike | None = None,
    false_alarm: float = integrity.FALSE_ALARM,
    max_dop: float = integrity.MAX_DOP,
    recover: bool = True,
    starts: int = 0,
    seed: int = 0,
    cg_rtol: float = 1e-8,
    cg_max_iter: int = 500,
    max_bytes: float = MAX_SOLVE_BYTES,
    n_robots: int | None = None,
) -> LocalizationResult:
    """Estimate robot positions from ranges, batched (paper §5.3, docs/paper-notes.md L1).

    Minimizes ``sum_s w_s rho(||p_i - p_j|| - d_s)`` (``w_s = (min sigma / sigma_s)^2``
    with a per-pair ``sigma``, else 1; 0 for a dropped range) over the robot positions with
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
        paper's 12 equations: :func:`coopdiag.paper_pairs`. Without ``n_robots`` the
        team is robots ``0 .. k-1``, k from the highest robot node the pairs name: a
        last robot without any pair is not part of the problem (pass ``n_robots``).
    distances : array_like, shape (..., m)
        Measured ranges, any leading batch shape; NaN = not measured (dropout).
    x0 : array_like, shape (k, 2) or (..., k, 2), optional
        Start, e.g. ``np.ones((3, 2))`` (the paper's) or the previous solution. None: a
        deterministic start from the anchor ranges (linearized trilateration).
    method, max_iter, tol, loss, huber_delta
        The iteration (Gauss–Newton or Levenberg–Marquardt; step tolerance relative to
        ``1 + ||x||_inf``) and the loss (least squares, or Huber's robust loss against
        NLOS outliers): see :meth:`LocalizationProblem.solve`.
    solver : str
        Normal-equation solver: ``"auto"`` or a public name of the solver table
        (:mod:`coopdiag.cooperation.solvers`: ``"dense"``, ``"sparse"``, ``"iterative"``,
        or one registered since); auto = dense up to :data:`DENSE_MAX_ROBOTS` robots,
        sparse above; iterative = matrix-free preconditioned conjugate gradients.
    backend : {"auto", "numpy", "numba"}
        Compiled (numba) or numpy solver loops; auto = numba when it imports.
    covariance : bool, optional
        Compute the covariance (default: dense path only).
    two_phase : bool
        First minimize the squared-range residuals (wide basin), then the range residuals
        (default True; see the module notes).
    sigma, false_alarm, max_dop, recover, starts, seed
        Integrity checks, recovery and random restarts, see :meth:`LocalizationProblem.solve` and
        :mod:`coopdiag.cooperation.integrity`: ``sigma`` (range standard deviation, scalar
        or per pair) enables the chi-square consistency test (with ``loss="huber"``, on
        the inliers, and the recovery's restarts from fits without the excluded ranges:
        :func:`coopdiag.cooperation.inlier_restarts.restart_inliers`).
    cg_rtol, cg_max_iter
        The iterative solver's conjugate-gradient tolerance and iteration cap, see
        :meth:`LocalizationProblem.solve`.
    max_bytes : float
        Memory limit of the solve (bytes; default 2 GiB, ``float("inf")``: none): a batch
        whose estimated peak memory exceeds it is solved in chunks where that gives the
        same result (``sigma`` given), else refused before any work (see
        :meth:`LocalizationProblem.solve`; docs/operations.md, "Limits").
    n_robots : int, optional
        The number of robots k (default: from the pairs); a robot without enough ranges
        is then a :class:`~coopdiag.errors.NotLocalizableError`, never left out.

    Returns
    -------
    LocalizationResult
        positions (..., k, 2), covariance (..., 2k, 2k) per unit ``min(sigma)^2``,
        iterations, converged (...,), residual_rms (...,), unlocalizable (..., k) bool
        mask, ambiguous (..., k) bool mask, status (..., k) codes and trusted (..., k).

    Raises
    ------
    DimensionError
        Malformed input, negative or infinite ranges, a pair naming no node, a self-pair
        or an anchor-anchor pair.
    ArgumentError
        An option of the wrong type or out of range, or ``distances`` / ``x0`` that are
        not numbers (see :meth:`LocalizationProblem.solve`).
    DegenerateGeometryError
        Fewer than 3 anchors, or all anchors collinear/coincident.
    NotLocalizableError
        Fewer equations than unknowns, a robot with no path to any anchor (or too few
        partners), a rank-deficient range Jacobian at generic positions.
    ResourceLimitError
        The estimated memory of the batch exceeds ``max_bytes`` and it cannot be solved
        in chunks (the message gives the estimate, the limit and the largest batch
        within it).
    """
    x0_arr = None if x0 is None else as_real_array(x0, "x0")
    # the pairs say how many robots there are; an x0 of another count is x0's error
    problem = LocalizationProblem(anchors, pairs, n_robots, solver=solver, backend=backend)
    if x0_arr is not None and x0_arr.ndim >= 2 and x0_arr.shape[-2] != problem.n_robots:
        k = problem.n_robots
        raise DimensionError(
            f"x0 has shape {x0_arr.shape}: {x0_arr.shape[-2]} robot rows, but the pairs "
            f"name {k} robots; pass x0 of shape (..., {k}, 2)")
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
        cg_rtol=cg_rtol,
        cg_max_iter=cg_max_iter,
        max_bytes=max_bytes,
    )
