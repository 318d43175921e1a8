"""The flat solve of a localization problem: solve a batch (B, m), flag, check.

:meth:`coopdiag.LocalizationProblem.solve` validates and reshapes its input, then calls
:func:`solve_flat` (the recovery and the random restarts call it again on their starts):
the structural tests under dropouts, the passes of the damped Gauss–Newton iteration on
the solver of the table (:mod:`coopdiag.cooperation.solvers`), the residuals, the
localizability test and covariance (:mod:`~coopdiag.cooperation._loc_structure`), then
the integrity checks. Conventions: module notes of
:mod:`coopdiag.cooperation.localization`.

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
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy.special import chdtri

from coopdiag.cooperation import exclusion, integrity
from coopdiag.cooperation._loc_options import SolveOptions
from coopdiag.cooperation._loc_structure import (
    collinear_attachments,
    degrees,
    disconnected,
    flexible,
    hanging,
    localizability_at,
)
from coopdiag.cooperation.reliance import recheck_without_untrusted
from coopdiag.cooperation.solvers import SOLVERS, Pass
from coopdiag.cooperation.solvers.rule import PHASE1_TOL

if TYPE_CHECKING:
    from coopdiag.cooperation.localization import LocalizationProblem

__all__ = ["inlier_fit", "pair_weights", "solve_flat"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def pair_weights(sig: FloatArray | None) -> FloatArray | None:
    """Weights ``(sigma_ref / sigma_s)^2``, ``sigma_ref = min sigma``, of a per-pair sigma (m,).

    None without sigma or when every pair has the same sigma (the weights would all be
    exactly 1: the unweighted solve, bit for bit).
    """
    if sig is None or bool(np.all(sig == sig[0])):
        return None
    return np.asarray((float(np.min(sig)) / sig) ** 2, dtype=np.float64)


def inlier_fit(
    problem: LocalizationProblem, Df: FloatArray, keep: BoolArray, sig: FloatArray | None,
    opts: SolveOptions,
) -> FloatArray:
    """The least-squares fit of the ranges ``keep`` (B, m) only, from their own start.

    The ranges left out are treated as missing: the trilateration start
    (:meth:`~coopdiag.LocalizationProblem.initial_guess` with them NaN), then the two
    passes of :func:`solve_flat` (squared ranges, then ranges; weighted by a per-pair
    ``sig``) on the others. No checks. Returns the positions (B, k, 2); a robot the kept
    ranges do not place stays near its start. The start of the recovery's inlier
    restarts (:func:`coopdiag.cooperation.inlier_restarts.restart_inliers`).
    """
    measured = keep & ~np.isnan(Df)
    Dn = np.where(measured, Df, np.nan)
    X = problem.initial_guess(Dn)
    W = measured.astype(np.float64)
    Ws = W if (wts := pair_weights(sig)) is None else W * wts
    Dz = np.where(measured, Df, 0.0)
    run = Pass(opts.gauss_newton, int(opts.max_iter), float(opts.tol),
               cg_rtol=float(opts.cg_rtol), cg_max_iter=int(opts.cg_max_iter),
               cg_count=np.zeros(Df.shape[0], dtype=np.int_))
    X, _, _ = problem._iterate(X, Dz, Ws, replace(run, tol=PHASE1_TOL, squared=True))
    X, _, _ = problem._iterate(X, Dz, Ws, run)
    return X


def solve_flat(
    problem: LocalizationProblem, Df: FloatArray, X: FloatArray, sig: FloatArray | None,
    opts: SolveOptions,
) -> dict[str, Any]:
    """Solve and check the flat batch Df (B, m) from X (B, k, 2): arrays by name.

    Returns the positions (NaN where unlocalizable), covariance, iterations, convergence,
    residual RMS, the ``unlocalizable`` and ``ambiguous`` masks, ``robust_cost`` (Huber
    with sigma: ``sum min(r^2 / sigma^2, z^2)``, compared across starts; else None), the
    CG iterations, the
    integrity checks (``checks``), the checked solution (``solved``, unlocalizable robots
    at 0) and the checks' arguments (``check_args``, to run them again at another sigma).
    """
    B, m = Df.shape
    k = problem.n_robots
    measured = ~np.isnan(Df)
    unloc = np.zeros((B, k), dtype=bool)
    if measured.all():
        W = np.ones((B, m))
        Dz = Df
        ambiguous = np.broadcast_to(problem._static_ambiguous, (B, k)) | flexible(
            problem, measured)
    else:
        # dynamic structure: dropouts can leave robots undetermined
        W = measured.astype(np.float64)
        Dz = np.where(measured, Df, 0.0)
        deg = degrees(problem, measured)
        # two-node mirrors: those of every pair (set-up) and those the dropouts make
        ambiguous = ((deg == 2) | problem._static_ambiguous | hanging(problem, measured)
                     | flexible(problem, measured))
        unloc |= deg < 2
        unloc |= disconnected(problem, measured)
    # per-pair noise: the maximum-likelihood fix is weighted least squares (docs/paper-notes.md
    # L15); W stays the measured mask for the integrity checks (they divide by sigma^2)
    Ws = W if (wts := pair_weights(sig)) is None else W * wts

    use_dense = SOLVERS[problem.solver].dense
    iters = np.zeros(B, dtype=np.int_)
    cg_count = np.zeros(B, dtype=np.int_)
    run = Pass(opts.gauss_newton, int(opts.max_iter), float(opts.tol),
               cg_rtol=float(opts.cg_rtol), cg_max_iter=int(opts.cg_max_iter),
               cg_count=cg_count)
    if opts.two_phase:
        X, iters, _ = problem._iterate(X, Dz, Ws, replace(run, tol=PHASE1_TOL, squared=True))
    if opts.loss != "huber" or opts.linear_pass:
        X, it1, conv = problem._iterate(X, Dz, Ws, run)
        iters = iters + it1
    if opts.loss == "huber":
        _, dist = problem._geometry(X)
        r = np.abs(dist - Dz)
        if opts.huber_delta is None:
            rr = np.where(measured, r if wts is None else r * np.sqrt(wts), np.nan)
            with np.errstate(all="ignore"):
                med = np.nanmedian(np.where(np.all(~measured, axis=1)[:, None], 0, rr), 1)
            delta = np.maximum(1.345 * 1.4826 * med, 1e-9 * problem.scale)
        else:
            delta = np.full(B, float(opts.huber_delta))
        if wts is not None:
            # per-pair noise: the threshold c sigma_s / sigma_ref of each pair, i.e. the
            # cost sum_s sigma_ref^2 rho_c(r_s / sigma_s) (docs/paper-notes.md L15)
            delta = delta[:, None] / np.sqrt(wts)
        X, it2, conv = problem._iterate(X, Dz, Ws, replace(run, delta=delta))
        iters = iters + it2

    diff, dist = problem._geometry(X)
    res = np.where(measured, dist - Dz, 0.0)
    n_meas = np.maximum(measured.sum(axis=1), 1)
    rms = np.sqrt(np.sum(res**2, axis=1) / n_meas)

    want_cov = use_dense if opts.covariance is None else bool(opts.covariance)
    u = problem._units(diff, dist)
    cov, dop_blocks = localizability_at(problem, u, W, unloc, use_dense, want_cov,
                                 None if wts is None else Ws)

    tolerance_met = conv.copy()
    Xs = np.where(unloc[..., None], 0.0, X)
    if not measured.all():  # the groups the dropouts hang on 3 nodes on a line
        ambiguous |= collinear_attachments(problem, measured, X, unloc)
    Wc = W
    hub: tuple[NDArray[np.intp], BoolArray, BoolArray] | None = None
    structural, unloc_chk = ambiguous, unloc
    if opts.loss == "huber" and sig is not None:
        # the test matching the robust loss: on the inlier set (docs/paper-notes.md L9),
        # with the structure and the DOP of the inliers (L24)
        Wc = W * integrity.inliers(res, sig, opts.false_alarm)
        excluded = measured & (Wc == 0.0)
        rows = np.flatnonzero(excluded.any(axis=1))
        if rows.size:
            lost, mirror, Win = exclusion.inlier_structure(problem, Wc[rows], X[rows],
                                                           unloc[rows])
            unl = unloc[rows] | lost
            _, blocks = localizability_at(problem, u[rows], Win, unl, use_dense, False)
            lost |= unl & ~unloc[rows]  # the inliers' directions leave a null space
            Win = exclusion.drop_robots(problem, Win, lost)
            if dop_blocks is not None and blocks is not None:
                dop_blocks = dop_blocks.copy()
                dop_blocks[rows] = blocks
            Wc = Wc.copy()
            Wc[rows] = Win
            structural, unloc_chk = ambiguous.copy(), unloc.copy()
            structural[rows] |= mirror & ~lost
            unloc_chk[rows] |= lost  # out of the tests and of dof, as unlocalizable robots
            # the exclusions to verify: those of the robots the inliers still place
            hub = (rows, exclusion.drop_robots(problem, excluded[rows], lost) > 0.0, lost)
    robust = None
    if opts.loss == "huber" and sig is not None:
        # the cost compared across starts: sum min(r^2 / sigma^2, z^2), every measured range
        # (an excluded one costs z^2: comparable whatever the inlier set; L24)
        z2 = float(chdtri(1.0, opts.false_alarm))
        robust = np.sum(np.where(measured, np.minimum((res / sig) ** 2, z2), 0.0), axis=1)
    chk = integrity.check(problem, Xs, Dz, Wc, unloc_chk, tolerance_met, sig,
                          opts.false_alarm, opts.max_dop, opts.tol, dop_blocks, structural)
    if hub is not None and sig is not None:
        _unverified_exclusions(problem, chk, Xs, Dz, Wc, sig, opts, tolerance_met, *hub,
                               unloc[hub[0]])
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
        "robust_cost": robust,
        "ambiguous": ambiguous, "cg": cg_count, "checks": chk, "solved": Xs,
        "check_args": (Dz, Wc, unloc.copy(), tolerance_met, opts.tol, dop_blocks,
                       ambiguous.copy()),
    }


def _unverified_exclusions(
    problem: LocalizationProblem, chk: integrity.Integrity, Xs: FloatArray, Dz: FloatArray,
    Wc: FloatArray, sig: FloatArray, opts: SolveOptions, tolerance_met: BoolArray,
    rows: NDArray[np.intp], excluded: BoolArray, lost: BoolArray, skip: BoolArray,
) -> None:
    """Distrust the robots of the problems ``rows`` whose Huber exclusion is not verified.

    ``lost`` (R, k): placed by excluded ranges only (inconsistent: the checks, which left
    them out, called them unlocalizable, but their position is finite); a robot with an
    alternative exclusion within the flip threshold (:func:`exclusion.swap_gaps`) is
    ambiguous. Then a range to an untrusted robot verifies nothing: the checks run again
    on the problems where a trusted robot has one, without the untrusted robots' ranges,
    and a trusted robot they fail takes their status (docs/paper-notes.md L24). ``skip``
    (R, k): robots not tried (nor those already untrusted). Updates ``chk.status``.
    """
    fa = opts.false_alarm
    st = chk.status[rows]
    st[lost] = integrity.INCONSISTENT  # the checks called them unlocalizable
    dop = chk.dop[rows]
    radius = np.maximum(integrity.SAME_NOISE * float(sig.max())
                        * np.where(np.isfinite(dop), dop, 0.0), 1e-9 * problem.scale)
    Xr, Dr, Wr = Xs[rows], Dz[rows], Wc[rows]
    gap, _, _ = exclusion.swap_gaps(problem, Xr, Dr, Wr, excluded, sig,
                                    skip | lost | (st != integrity.OK), radius)
    st[(gap < integrity.flip_threshold(fa)) & (st == integrity.OK)] = integrity.AMBIGUOUS
    recheck_without_untrusted(problem, Xr, Dr, Wr, skip, st, tolerance_met[rows], sig, opts)
    chk.status[rows] = st
