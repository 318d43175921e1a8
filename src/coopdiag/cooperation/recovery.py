"""Multi-start search for other minima of the range cost (docs/paper-notes.md L9).

The integrity checks of :mod:`coopdiag.cooperation.integrity` look for a mirror image of
each robot, of the team and of the robot groups behind 2- and 3-node cuts. A solve can
also stop in a wrong local minimum where a *rigid group* of robots sits in another
configuration that fits the ranges about as well (measured on random layouts with 3-5
beacons: most of the far robots still trusted; see the paper notes). No local test finds
those; restarts from random points do. ``LocalizationProblem.solve(..., starts=n,
seed=s)`` solves every problem again from ``n`` random starts (uniform over the anchors'
bounding box grown by a quarter of its size), batched, and then per problem:

* the lowest cost is kept when it is lower than the solution's by more than 1 (chi-square
  units; ``recovered``);
* every other start that ends at a distinct configuration (a robot farther than
  ``4 sigma dop`` from the kept solution) with a cost gap below
  :func:`~coopdiag.cooperation.integrity.flip_threshold` makes the robots it moved
  *ambiguous* (another position of comparable cost exists: the data do not determine
  them).

The cost is ``n`` solves: an opt-in for cold starts (the team engine, warm-started from
the last trusted fix, does not use it).

Two recoveries run by default (``recover=True``): :func:`recover` restarts a problem that
failed a check (an inconsistent robot, a flip of lower cost) from its flipped and
trilateration starts; :func:`restart_suspects` restarts one that *passed* its
chi-square test in the upper tail (above the ``1 - SUSPECT_LEVEL`` quantile, 5 %) from
:data:`SUSPECT_STARTS` random points, up to :data:`SUSPECT_MAX_ROBOTS` robots, kept and
marked as above (docs/paper-notes.md L22): a solve in a wrong basin fits worse than the
truth's minimum, so its chi-square sits in the tail while still under the threshold.
A problem with dropouts (a NaN range) and at most as many redundant equations as
unknowns (:data:`SUSPECT_REDUNDANCY`) is restarted so too, wherever its chi-square lies
(docs/paper-notes.md L25): the set-up's group flips are those of every candidate pair and
miss the groups the dropouts hang on 3 or more nodes, whose other configuration can fit as
well as the solution or better. A problem with at most :data:`SUSPECT_FEW_DOF` redundant
equations, measured or not, is restarted from :data:`SUSPECT_FEW_STARTS` random points
wherever its chi-square lies (docs/paper-notes.md L26): one or two spare equations cannot
tell a wrong basin from the truth's by the chi-square, and 4 starts miss the other minima.
Under the null hypothesis 5 % of the problems are restarted (measured with
``benchmarks/bench_integrity.py``, 344 000 problems: ``solve`` with the recovery 18.0 ->
22.2 s, of which the solves alone 13.5 s).

With ``loss="huber"`` and ``sigma`` a third runs last,
:func:`coopdiag.cooperation.inlier_restarts.restart_inliers` (docs/paper-notes.md L28).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy.special import chdtri

from coopdiag.cooperation import integrity

if TYPE_CHECKING:
    from coopdiag.cooperation._loc_options import SolveOptions
    from coopdiag.cooperation.localization import LocalizationProblem

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["IMPROVE", "SUSPECT_FEW_DOF", "SUSPECT_FEW_STARTS", "SUSPECT_LEVEL",
           "SUSPECT_MAX_ROBOTS", "SUSPECT_REDUNDANCY", "SUSPECT_STARTS", "adopt",
           "mark_alternatives", "multi_start", "recover", "restart_suspects"]

#: A restart replaces the solution when its cost is lower by more than this (chi2 units).
IMPROVE = 1.0
#: A problem whose chi-square passes the test but exceeds its ``1 - SUSPECT_LEVEL``
#: quantile is restarted (:func:`restart_suspects`): a wrong basin fits worse than the
#: truth's, so its chi-square sits in the tail (docs/paper-notes.md L22) ...
SUSPECT_LEVEL = 0.05
#: ... from this many random points ...
SUSPECT_STARTS = 4
#: A problem with a missing (NaN) range is restarted so too, wherever its chi-square
#: lies, when its redundancy ``dof`` is at most this many times its unknowns ``2 n_loc``
#: (docs/paper-notes.md L25: a group the dropouts create fits another configuration
#: within noise only where few ranges hold it; the engine's neighbourhoods, 2.3-3.3, not).
SUSPECT_REDUNDANCY = 1.0
#: A problem with at most this many redundant equations (``dof``) is restarted wherever
#: its chi-square lies, dropouts or not ...
SUSPECT_FEW_DOF = 2
#: ... from this many random points (docs/paper-notes.md L26: 4 leave 17 of 1474 far
#: robots trusted at 50 % dropouts, 16 leave 2).
SUSPECT_FEW_STARTS = 16
#: ... when it has at most this many robots (random starts do not reach a large team's
#: other minima; the team engine warm-starts them from the last trusted fix).
SUSPECT_MAX_ROBOTS = 32


def adopt(out: dict[str, Any], src: dict[str, Any], rows_src: NDArray[Any],
          dst: NDArray[Any]) -> None:
    """Copy problems ``rows_src`` of the solve ``src`` into rows ``dst`` of ``out``."""
    for key, val in src.items():
        if key == "checks":
            for f in dataclasses.fields(integrity.Integrity):
                getattr(out["checks"], f.name)[dst] = getattr(val, f.name)[rows_src]
        elif (val is not None and out[key] is not None
              and key not in ("iterations", "check_args")):
            out[key][dst] = val[rows_src]


def _cost(o: dict[str, Any], sig: FloatArray | None) -> FloatArray:
    """The cost compared across starts: chi2 with sigma, else the residual sum.

    Huber with sigma: ``sum_s min(r_s^2 / sigma_s^2, z^2)`` over every measured range
    (``robust_cost``; ``z`` the inlier threshold): the inliers' chi-square would make a
    start that excludes more ranges look cheaper (docs/paper-notes.md L24).
    """
    if sig is not None and o.get("robust_cost") is not None:  # Huber (docs/paper-notes.md L24)
        return np.asarray(o["robust_cost"], dtype=np.float64)
    if sig is not None:
        return np.asarray(o["checks"].chi2, dtype=np.float64)
    n_meas = np.asarray(o["check_args"][1]).sum(axis=1)
    rms = np.asarray(o["residual_rms"], dtype=np.float64)
    cost: FloatArray = rms**2 * np.maximum(n_meas, 1)
    return cost


def multi_start(
    problem: LocalizationProblem,
    Df: FloatArray,
    out: dict[str, Any],
    sig: FloatArray | None,
    opts: SolveOptions,
) -> BoolArray:
    """Restart every problem of ``out`` from ``opts.starts`` random points (module notes).

    Updates ``out`` in place (the kept solutions, the ambiguous robots' status) and
    returns the problems whose solution was replaced, (B,) bool.
    """
    B, _ = Df.shape
    n_starts = int(opts.starts)
    rng = np.random.default_rng(int(opts.seed))
    lo, hi = _start_box(problem)
    X0 = rng.uniform(lo, hi, (n_starts * B, problem.n_robots, 2))
    return _restart(problem, Df, out, sig, opts, np.arange(B), X0.reshape(n_starts, B, -1, 2))


def restart_suspects(
    problem: LocalizationProblem,
    Df: FloatArray,
    out: dict[str, Any],
    sig: FloatArray | None,
    opts: SolveOptions,
) -> BoolArray:
    """Restart the problems that pass the consistency test in its upper tail (module notes).

    A problem of at most :data:`SUSPECT_MAX_ROBOTS` robots with a trusted robot whose
    chi-square exceeds the ``1 - SUSPECT_LEVEL`` quantile (but not the test's threshold),
    or that passes its test with a range missing (NaN: the flip groups, those of every
    candidate pair, do not see the measured network's; docs/paper-notes.md L25) and a
    redundancy ``dof`` of at most :data:`SUSPECT_REDUNDANCY` times its unknowns, is
    solved again from :data:`SUSPECT_STARTS` random points, the same for every
    problem (drawn from ``opts.seed``, so a problem's result does not depend on its
    batch), in chunks of at most ``B / SUSPECT_STARTS`` problems (the memory of the
    batch); one with ``dof`` of at most :data:`SUSPECT_FEW_DOF` (dropouts or not) from
    :data:`SUSPECT_FEW_STARTS` random points (L26); as :func:`multi_start`, the lowest
    cost is kept and a configuration of comparable cost makes the robots it moves
    ambiguous. Returns the problems whose solution was replaced, (B,) bool.
    """
    B = Df.shape[0]
    recovered = np.zeros(B, dtype=bool)
    chk: integrity.Integrity = out["checks"]
    k = problem.n_robots
    if sig is None or k > SUSPECT_MAX_ROBOTS:
        return recovered
    dof = chk.dof.astype(np.float64)
    with np.errstate(invalid="ignore"):
        tail = chdtri(np.maximum(dof, 1.0), SUSPECT_LEVEL)
        # dropouts: the set-up's group flips are those of every candidate pair, blind to
        # the groups the dropouts create; restarted at low redundancy (L25)
        n_loc = k - np.count_nonzero(out["unlocalizable"], axis=1)
        dropped = np.isnan(Df).any(axis=1) & (dof <= SUSPECT_REDUNDANCY * 2 * n_loc)
        few = dof <= SUSPECT_FEW_DOF  # too few spare equations to judge a basin (L26)
        rows = np.flatnonzero((dof > 0) & ((chk.chi2 > tail) | dropped | few)
                              & ~(chk.chi2 > chk.chi2_threshold)
                              & (chk.status == integrity.OK).any(axis=1))
    if rows.size == 0:
        return recovered
    lo, hi = _start_box(problem)
    for rr, n in ((rows[~few[rows]], SUSPECT_STARTS), (rows[few[rows]], SUSPECT_FEW_STARTS)):
        if rr.size == 0:
            continue
        X0 = np.random.default_rng(int(opts.seed)).uniform(lo, hi, (n, 1, k, 2))
        step = max(1, B // n)
        for c in range(0, rr.size, step):
            part = rr[c:c + step]
            X0p = np.repeat(X0, part.size, axis=1)  # a writable copy: the solve works in place
            recovered |= _restart(problem, Df, out, sig, opts, part, X0p)
    return recovered


def _start_box(problem: LocalizationProblem) -> tuple[FloatArray, FloatArray]:
    """The random starts' box: the anchors' bounding box grown by a quarter of its size."""
    A = problem.anchors
    lo, hi = A.min(axis=0), A.max(axis=0)
    grow = 0.25 * (hi - lo)
    return lo - grow, hi + grow


def _restart(
    problem: LocalizationProblem,
    Df: FloatArray,
    out: dict[str, Any],
    sig: FloatArray | None,
    opts: SolveOptions,
    rows: NDArray[np.intp],
    X0: FloatArray,
    solve_opts: SolveOptions | None = None,
) -> BoolArray:
    """Solve the problems ``rows`` of ``out`` again from ``X0`` (n, R, k, 2); keep the best.

    The lowest cost replaces the solution when lower by more than :data:`IMPROVE`; every
    configuration met (the old solution included) of comparable cost makes the robots it
    moves ambiguous (:func:`mark_alternatives`). ``solve_opts``: the options of the
    solves from ``X0`` (default ``opts`` with ``two_phase=True``). Returns (B,) bool: the
    replaced ones.
    """
    B = Df.shape[0]
    n_starts, R, k = X0.shape[0], rows.size, problem.n_robots
    if solve_opts is None:
        solve_opts = dataclasses.replace(opts, two_phase=True)
    o = problem._solve_flat(np.tile(Df[rows], (n_starts, 1)), X0.reshape(n_starts * R, k, 2),
                            sig, solve_opts)
    unit = _unit(problem, out, sig)[rows]
    c0 = _cost(out, sig)[rows]
    cs = _cost(o, sig).reshape(n_starts, R)
    same_unloc = np.all(o["unlocalizable"].reshape(n_starts, R, k) == out["unlocalizable"][rows],
                        axis=2)
    cs = np.where(same_unloc & np.isfinite(cs), cs, np.inf)
    Ys = o["solved"].reshape(n_starts, R, k, 2)
    j = np.argmin(cs, axis=0)
    cj = cs[j, np.arange(R)]
    better = cj < c0 - IMPROVE * unit
    recovered = np.zeros(B, dtype=bool)
    recovered[rows[better]] = True
    old = out["solved"][rows]
    src = np.flatnonzero(better)
    if src.size:
        adopt(out, o, j[src] * R + src, rows[src])
    # every configuration met (the old solution included), against the kept one
    C = np.concatenate([cs, c0[None]], axis=0)  # (n + 1, R)
    Y = np.concatenate([Ys, old[None]], axis=0)
    mark_alternatives(problem, out, Y, C, rows, unit, sig, opts.false_alarm)
    out["iterations"][rows] += o["iterations"].reshape(n_starts, R).sum(axis=0)
    return recovered


def _unit(problem: LocalizationProblem, out: dict[str, Any], sig: FloatArray | None
          ) -> FloatArray:
    """The noise unit of the cost gaps: 1 with sigma, else the residual-variance estimate."""
    if sig is not None:
        return np.ones(out["solved"].shape[0])
    unit: FloatArray = np.maximum(_cost(out, None) / np.maximum(out["checks"].dof, 1),
                                  (1e-9 * problem.scale) ** 2)
    return unit


def mark_alternatives(
    problem: LocalizationProblem,
    out: dict[str, Any],
    Y: FloatArray,
    C: FloatArray,
    rows: NDArray[np.intp],
    unit: FloatArray,
    sig: FloatArray | None,
    false_alarm: float,
) -> None:
    """Make ambiguous the robots another configuration of comparable cost moves.

    ``Y`` (n, R, k, 2) configurations met for the problems ``rows`` (R,) of ``out``
    (restarts, the solution a recovery replaced) with costs ``C`` (n, R), against the
    kept solutions ``out["solved"][rows]``: a robot that one of them moves farther than
    ``4 sigma dop`` (its own standard deviation) at a cost gap ``(C - kept) / unit``
    below :func:`~coopdiag.cooperation.integrity.flip_threshold` is ambiguous (the data
    do not tell the two apart). ``unit`` (R,): the noise unit of the gaps. Updates
    ``out["checks"].status`` in place.
    """
    chk: integrity.Integrity = out["checks"]
    ck = _cost(out, sig)[rows]
    s_ref = np.sqrt(unit) if sig is None else np.full(rows.size, float(sig.max()))
    dop = chk.dop[rows]
    rad = np.maximum(integrity.SAME_NOISE * s_ref[:, None] * np.where(
        np.isfinite(dop), dop, 0.0), 1e-9 * problem.scale)  # (R, k)
    moved = np.hypot(*(Y - out["solved"][rows]).transpose(3, 0, 1, 2)) > rad  # (n, R, k)
    close = (C - ck) / unit < integrity.flip_threshold(false_alarm)
    amb = np.any(moved & close[..., None], axis=0) & ~out["unlocalizable"][rows]
    st = chk.status[rows]
    st[amb & (st == integrity.OK)] = integrity.AMBIGUOUS
    chk.status[rows] = st


def recover(
    problem: LocalizationProblem,
    Df: FloatArray,
    out: dict[str, Any],
    sig: FloatArray | None,
    opts: SolveOptions,
) -> BoolArray:
    """Restart the problems that failed a check; keep the lowest cost (in ``out``).

    Starts: the solution with its inconsistent robots and those with a flip of lower
    cost replaced by their refined mirror images; the whole team's refined reflection
    across the anchors' line; the lowest-cost refined group flip (every robot free:
    docs/paper-notes.md L17); the trilateration start
    (:meth:`~coopdiag.LocalizationProblem.initial_guess`), with and without the two-circle
    placement. A replaced solution whose cost is within the flip threshold of the kept one
    is an alternative the data do not rule out: the robots it places elsewhere are
    ambiguous (:func:`mark_alternatives`; docs/paper-notes.md L17).
    """
    chk: integrity.Integrity = out["checks"]
    B = Df.shape[0]
    recovered = np.zeros(B, dtype=bool)
    # the problems to recover, each by its own statuses and gaps (after the Huber
    # exclusion pass too: a batch-wide gate computed before it made a problem recovered
    # only when another of its batch needed it)
    st = chk.status
    flip = np.isfinite(chk.flip_gap) & (chk.flip_gap < -1.0)
    glob = np.isfinite(chk.global_gap) & (chk.global_gap < -1.0)
    grp = np.isfinite(chk.group_gap) & (chk.group_gap < -1.0)
    bad = st == integrity.INCONSISTENT
    need = np.flatnonzero(bad.any(axis=1) | flip.any(axis=1) | glob | grp)
    if need.size == 0:
        return recovered
    Dn = Df[need]
    swap = (flip | bad)[need]
    c1 = np.where(swap[..., None], chk.flip_positions[need], out["solved"][need])
    c2 = chk.global_positions[need]
    c3 = chk.group_positions[need]
    cands = [
        problem._solve_flat(np.concatenate([Dn, Dn, Dn]), np.concatenate([c1, c2, c3]), sig,
                            dataclasses.replace(opts, two_phase=False)),
        problem._solve_flat(np.concatenate([Dn, Dn]),
                            np.concatenate([problem.initial_guess(Dn),
                                            problem.initial_guess(Dn, two_circles=False)]),
                            sig, dataclasses.replace(opts, two_phase=True)),
    ]
    n = need.size
    rows = [(0, j) for j in range(3)] + [(1, j) for j in range(2)]

    old_x = out["solved"][need].copy()
    base = _cost(out, sig)[need]
    base_unloc = out["unlocalizable"][need].sum(axis=1)
    best = base.copy()
    pick = np.full(n, -1)
    extra_iters = np.zeros(n, dtype=np.int_)
    for c_idx, (ci, j) in enumerate(rows):
        o = cands[ci]
        sl = slice(j * n, (j + 1) * n)
        cc = _cost(o, sig)[sl]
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
    done = need[recovered[need]]
    if done.size:  # the replaced solution, when close in cost, is an alternative
        at = np.searchsorted(need, done)
        mark_alternatives(problem, out, old_x[at][None], base[at][None], done,
                          _unit(problem, out, sig)[done], sig, opts.false_alarm)
    return recovered


# ------------------------------------------------------------------ internals
