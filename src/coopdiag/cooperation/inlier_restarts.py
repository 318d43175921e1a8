"""Huber fixes restarted from least-squares fits without their excluded ranges.

With ``loss="huber"`` and ``sigma``, :func:`restart_inliers` runs after the other
recoveries of :mod:`coopdiag.cooperation.recovery`: a problem with a trusted robot and an
excluded range (beyond the inlier threshold at its solution) is solved again by the
robust pass alone from least-squares fits that leave ranges out, as missing: every
excluded one, the largest, a trusted robot's best alternative exclusion. The default
start and the least-squares pass before the robust one use every range; an outlier pulls
them, and a group of robots with them, into another basin that the robust loss keeps
(docs/paper-notes.md L28). Kept and marked as the other recoveries do, by the truncated
cost of :func:`coopdiag.cooperation.recovery._cost`; a robot the adopted restart leaves
where it was keeps its old status.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from coopdiag.cooperation import exclusion, integrity
from coopdiag.cooperation.recovery import _cost, _restart

if TYPE_CHECKING:
    from coopdiag.cooperation._loc_options import SolveOptions
    from coopdiag.cooperation.localization import LocalizationProblem

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["INLIER_ITER_FACTOR", "INLIER_ROUNDS", "SWAP_RESTARTS", "restart_inliers"]

#: Rounds of :func:`restart_inliers` (the second on the problems the first changed) ...
INLIER_ROUNDS = 2
#: ... and its restarts from alternative exclusions per problem (the robots' lowest gaps).
SWAP_RESTARTS = 1
#: Its robust pass runs up to this many times ``max_iter`` iterations.
INLIER_ITER_FACTOR = 4


def restart_inliers(
    problem: LocalizationProblem,
    Df: FloatArray,
    out: dict[str, Any],
    sig: FloatArray | None,
    opts: SolveOptions,
) -> BoolArray:
    """Restart the Huber problems with an excluded range from fits without it (module notes).

    ``loss="huber"`` with ``sigma`` only. A problem with a trusted robot and a measured
    range beyond the inlier threshold at its solution (excluded:
    :func:`~coopdiag.cooperation.integrity.inliers`) is solved again, by the robust pass
    alone, from the least-squares fit of its ranges without (1) every excluded range and
    (2) the one of largest residual (when several are excluded), each fitted from its own
    trilateration start (:func:`~coopdiag.cooperation._loc_flat.inlier_fit`): the default
    start and the least-squares pass before the robust one use every range, so an outlier
    pulls them, and with it a group of robots, into another basin, where the robust loss
    stays (docs/paper-notes.md L28). As :func:`multi_start`, the lowest cost
    (:func:`_cost`, the truncated cost) replaces the solution when lower by more than
    :data:`IMPROVE`, and a distinct configuration within the flip threshold makes the
    robots it moves ambiguous. (3) For the trusted robot of lowest swap gap at an end of
    an excluded range (:data:`SWAP_RESTARTS` robots per problem), the excluded set with
    its best alternative exclusion (:func:`~coopdiag.cooperation.exclusion.swap_gaps`,
    found without the untrusted robots' ranges) in place of that range. Where an
    adopted restart lowers the cost by less than the flip threshold, a robot it leaves
    within noise of where it was ambiguous stays ambiguous. A problem that changed
    (solution or statuses) goes through :data:`INLIER_ROUNDS` such rounds (its
    exclusions and trust are new). Returns the problems whose solution was replaced,
    (B,) bool.
    """
    B = Df.shape[0]
    recovered = np.zeros(B, dtype=bool)
    if opts.loss != "huber" or sig is None:
        return recovered
    only = np.ones(B, dtype=bool)
    for _ in range(INLIER_ROUNDS):
        before = out["checks"].status.copy()
        now = _inlier_round(problem, Df, out, sig, opts, only)
        recovered |= now
        only = now | (out["checks"].status != before).any(axis=1)
        if not only.any():
            break
    return recovered


def _inlier_round(
    problem: LocalizationProblem, Df: FloatArray, out: dict[str, Any], sig: FloatArray,
    opts: SolveOptions, only: BoolArray,
) -> BoolArray:
    """One round of :func:`restart_inliers` on the problems ``only`` (B,) bool."""
    from coopdiag.cooperation._loc_flat import inlier_fit

    B = Df.shape[0]
    recovered = np.zeros(B, dtype=bool)
    chk: integrity.Integrity = out["checks"]
    measured = ~np.isnan(Df)
    _, dist = problem._geometry(out["solved"])
    res = np.where(measured, dist - np.where(measured, Df, 0.0), 0.0)
    z_res = np.abs(res) / sig
    idx = problem._idx
    unl = out["unlocalizable"]
    pad = np.concatenate([unl, np.zeros((B, 1), dtype=bool)], axis=1)
    placed = ~(pad[:, idx["ri0"]] | pad[:, idx["ri1"]])
    excluded = measured & placed & (integrity.inliers(res, sig, opts.false_alarm) == 0.0)
    rows = np.flatnonzero(only & excluded.any(axis=1) & (chk.status == integrity.OK).any(axis=1))
    if rows.size == 0:
        return recovered
    worst = np.zeros_like(excluded)
    worst[np.arange(B), np.argmax(np.where(excluded, z_res, -1.0), axis=1)] = True
    several = rows[excluded[rows].sum(axis=1) > 1]
    cands: list[tuple[BoolArray, NDArray[np.intp]]] = [
        (excluded[rows], rows), (worst[several], several)]
    cands += _swap_exclusions(problem, out, Df, res, excluded, rows, sig, opts)
    # the robust pass alone, from a start whose residuals give a tighter threshold: IRLS
    # near the kinks converges slowly (one case: 153 iterations; docs/paper-notes.md L28)
    solve_opts = dataclasses.replace(opts, two_phase=False, linear_pass=False,
                                     max_iter=INLIER_ITER_FACTOR * int(opts.max_iter))
    for keep_out, sel in cands:
        if sel.size == 0:
            continue
        X0 = inlier_fit(problem, Df[sel], ~keep_out, sig, opts)
        old_x, old_st = out["solved"][sel].copy(), chk.status[sel].copy()
        old_c = _cost(out, sig)[sel]
        now = _restart(problem, Df, out, sig, opts, sel, X0[None], solve_opts)
        a = np.flatnonzero(now[sel])
        _keep_doubts(problem, out, sel[a], old_x[a], old_st[a], old_c[a], sig, opts)
        recovered |= now
    return recovered


def _keep_doubts(
    problem: LocalizationProblem, out: dict[str, Any], rows: NDArray[np.intp],
    old_x: FloatArray, old_st: NDArray[np.int8], old_c: FloatArray, sig: FloatArray,
    opts: SolveOptions,
) -> None:
    """An adopted restart that leaves a robot where it was keeps it ambiguous.

    ``rows`` the replaced problems, ``old_x`` (R, k, 2), ``old_st`` (R, k) and ``old_c``
    (R,) their solutions, statuses and costs before: where the new cost is lower by less
    than the flip threshold, a robot within ``SAME_NOISE sigma dop`` of its old position
    (the same estimate) that was ambiguous there stays ambiguous: the other
    configuration found within the threshold of the old solution (a flip, an alternative
    exclusion) is then within twice the threshold of the new one, not ruled out by the
    restart (docs/paper-notes.md L28). An inconsistent or unconverged one is judged by
    the new solution's checks.
    """
    if rows.size == 0:
        return
    chk: integrity.Integrity = out["checks"]
    near = (old_c - _cost(out, sig)[rows]) < integrity.flip_threshold(opts.false_alarm)
    dop = chk.dop[rows]
    rad = np.maximum(integrity.SAME_NOISE * float(sig.max())
                     * np.where(np.isfinite(dop), dop, 0.0), 1e-9 * problem.scale)
    same = np.hypot(*(out["solved"][rows] - old_x).transpose(2, 0, 1)) <= rad
    st = chk.status[rows]
    back = same & near[:, None] & (st == integrity.OK) & (old_st == integrity.AMBIGUOUS)
    st[back] = old_st[back]
    chk.status[rows] = st


def _swap_exclusions(
    problem: LocalizationProblem, out: dict[str, Any], Df: FloatArray, res: FloatArray,
    excluded: BoolArray, rows: NDArray[np.intp], sig: FloatArray, opts: SolveOptions,
) -> list[tuple[BoolArray, NDArray[np.intp]]]:
    """The trusted robots' best alternative exclusions, as ranges to leave out.

    :func:`~coopdiag.cooperation.exclusion.swap_gaps` at the solution of the problems
    ``rows``, without the untrusted robots' ranges (they verify nothing), for the
    trusted robots: the excluded set with the swap's ``e`` back in and its ``t`` out.
    Returns ``(leave_out (R', m), rows (R',))`` per candidate slot ``c <``
    :data:`SWAP_RESTARTS` (the trusted robot with the ``c``-th lowest gap of each
    problem).
    """
    chk: integrity.Integrity = out["checks"]
    st = chk.status[rows]
    bad = st != integrity.OK
    measured = ~np.isnan(Df[rows])
    inl = measured & (integrity.inliers(res[rows], sig, opts.false_alarm) > 0.0)
    W = exclusion.drop_robots(problem, inl.astype(np.float64), bad)
    exc = excluded[rows] & (exclusion.drop_robots(problem, np.ones_like(W), bad) > 0.0)
    dop = chk.dop[rows]
    radius = np.maximum(integrity.SAME_NOISE * float(sig.max())
                        * np.where(np.isfinite(dop), dop, 0.0), 1e-9 * problem.scale)
    Dz = np.where(measured, Df[rows], 0.0)
    gap, _, swap = exclusion.swap_gaps(problem, out["solved"][rows], Dz, W, exc, sig, bad,
                                       radius)
    has = swap[..., 0] >= 0  # (R, k)
    order = np.argsort(np.where(has, gap, np.inf), axis=1, kind="stable")
    slot = np.empty_like(order)
    np.put_along_axis(slot, order, np.arange(order.shape[1])[None, :], axis=1)
    cands = []
    for c in range(min(SWAP_RESTARTS, int(has.sum(axis=1).max(initial=0)))):
        r_i, j_i = np.nonzero(has & (slot == c))
        leave = excluded[rows[r_i]].copy()
        leave[np.arange(r_i.size), swap[r_i, j_i, 0]] = False
        leave[np.arange(r_i.size), swap[r_i, j_i, 1]] = True
        cands.append((leave, rows[r_i]))
    return cands
