"""Integrity of a localization fix: can each robot's position be trusted?

Checks run by :meth:`coopdiag.LocalizationProblem.solve` after the solve (see
``docs/paper-notes.md``, section "Localization integrity"), for every problem of a batch
at once; the per-robot sums and the flip tests run in one compiled pass
(``_flip_numba.py``, decided in ``_check_numba.py``), the rest is vectorized numpy:

* **Consistency** (needs the range standard deviation ``sigma``): the weighted residual
  sum ``T = sum_s w_s r_s^2 / sigma_s^2`` over the measured equations is compared with the
  chi-square quantile ``chi2.ppf(1 - false_alarm, dof)``, ``dof = measured equations -
  2 * localizable robots`` (the problem's test), and each robot's share over its own
  equations with ``dof_r = n_r - 2`` at ``false_alarm / k`` (the robot's test, Bonferroni
  over the k localizable robots; a robot-robot equation counts for both ends). A failed
  problem test marks every robot of the problem inconsistent (a robot in a wrong basin
  often fits its own equations while the excess shows on its neighbours'); a failed
  robot test marks that robot. ``dof <= 0``: nothing to test, the check passes.
* **Flip test** (mirror ambiguity): each robot is reflected across the best-fit line of
  its measured partners (their positions at the solution), then moved by a few
  Gauss–Newton iterations on its own 2 unknowns (the others held); the whole team is also
  reflected across the anchors' best-fit line and refined the same way (Jacobi). The
  cost gap ``G = T(flip) - T(solution)`` (chi-square units) is ``-2 log`` of the
  likelihood ratio of the two configurations: with equal prior odds the flip is the
  truth with probability ``1 / (1 + exp(G / 2))``, so below
  ``2 log((1 - false_alarm) / false_alarm)`` (13.8 at 1e-3; :func:`flip_threshold`) the
  robot is *ambiguous*. A group of robots attached to the rest through exactly 2 nodes
  is a mirror that keeps every range: all such groups are found at set-up and their
  robots are ambiguous in every solve (docs/paper-notes.md L14). Groups attached through
  3 nodes, or through 4+ nodes whose anchors are nearly collinear
  (:func:`~coopdiag.analysis.mirror_groups.cut_groups`,
  ranked: the first 32 always, the next up to :data:`LATE_GROUPS_MAX` (256 in all) when
  their attachment's margin at the solution is at most :data:`SMALL_GROUP_SCREEN`; any
  beyond reported by a ``LocalizabilityWarning``; docs/paper-notes.md L23) are
  reflected across the line of those nodes and refined the same way (a partial
  reflection of the network). A flip that refines back onto the solution
  (within 1e-3 of the reflection distance, or within 4 standard deviations
  ``4 sigma dop`` of it) is no alternative. A flip of lower cost (``G < -1``)
  means the solve ended in the wrong basin: the solver restarts from it (recovery).
  Screen: a single-robot or team flip is refined only when the points it reflects
  across have a collinearity margin ``sqrt(lambda_min / lambda_max)`` at most
  :data:`FLIP_SCREEN` (0.25); across well-spread points the reflection lies in no basin
  of the cost (measured with ``benchmarks/bench_integrity.py --quick``: the screen left
  the random layouts' figures unchanged and halved the checks' cost).
  *Pair lines* (docs/paper-notes.md L12): a robot with 3 to :data:`PAIR_MAX` measured
  partners whose margin is at most :data:`PAIR_SCREEN` is also reflected across the
  line of each *pair* of its partners (the other intersection of those two range
  circles) and refined on its own cost; the lowest-cost refined point that converged
  (last step below 0.1 of its own standard deviation) farther than 4 of them is its
  flip when lower than the best-fit line's, or when that one came back. A group with a
  3-node attachment is also reflected across each pair of those nodes' line; a group
  flip that moved and whose gap is below :data:`GROUP_POLISH_GAP` is refined again with
  every robot free (the group's other configuration moves its neighbours too, by many
  sigma: docs/paper-notes.md L17) and kept when lower and converged, or already within
  the flip threshold (L23). A group flip within
  the flip threshold makes its members *and every robot it moved* ambiguous; the
  lowest-cost group flip is a recovery start when lower than the solution (``G < -1``).
  Likewise (docs/paper-notes.md L13) a single-robot flip that moved
  with a gap between the flip threshold and :data:`POLISH_GAP` (the robot's other
  minimum moves its partners too), and a robot outside the pair search (more than
  :data:`PAIR_MAX` partners, or margin above :data:`PAIR_SCREEN`) is reflected across its
  partners' best-fit line up to a margin of :data:`SOLO_SCREEN` (0.3).
  *Small groups* (docs/paper-notes.md L17, L22): every connected set of 2 to 4 robots whose
  attachment holds at most one anchor
  (:func:`~coopdiag.analysis.mirror_groups.small_groups`, at most 64, networks up to 64
  nodes)
  is flipped too when its attachment's margin *at the solution* is at most
  :data:`SMALL_GROUP_SCREEN` (0.3): the set-up screen sees only the anchors' positions.
* **Dilution of precision**: the robot's position standard deviation for unit range
  noise (largest eigenvalue of its 2x2 block of ``(J^T W J)^{-1}`` on the dense path and,
  up to ``_loc_structure.EXACT_DOP_MAX_ROBOTS`` (150) robots, on the sparse and iterative
  ones (docs/paper-notes.md L19); of the inverse of its own 2x2 block of ``J^T W J``
  above: a lower bound) above
  ``max_dop``: the geometry does not pin the position down at the noise level (near
  collinear partners); reported as *ambiguous*.
* **Per-robot convergence**: when the solver did not meet its tolerance, a robot whose
  own Gauss–Newton step at the solution is below :data:`CONVERGED_STEP` (``1e-2``) of
  its standard deviation (``1e-2 sigma * dop``; without sigma the solver's step
  tolerance) is converged: near a beacon Gauss–Newton converges linearly (ratio up to
  ~0.95 per iteration), the distance left to the minimum is then at most ~20 steps,
  0.2 standard deviations (the RMSE grows by < 2 %).

Without ``sigma``: in a batch of at least :data:`POOL_MIN` problems with redundancy the
noise is estimated (:func:`pooled_sigma`) and every check runs at the estimate; in a
smaller batch no consistency test is run, the flip test measures the gap in units of the
residual variance estimate ``T_1 / max(dof, 1)`` (``T_1`` the unweighted residual sum)
floored at ``(1e-9 scale)^2``, and the dilution of precision is geometric (it needs no
sigma). With the Huber loss the consistency test runs on the inliers (:func:`inliers`),
and an exclusion the data cannot verify is not trusted (:mod:`coopdiag.cooperation.exclusion`).

Status codes (per problem and per robot; the problem's status is the most severe of its
robots'):

====  =================  ==========================================================
code  name               meaning
====  =================  ==========================================================
0     ``ok``             every check passed: trusted
1     ``not_converged``  the solver did not meet its tolerance for this robot
2     ``inconsistent``   the residuals fail the chi-square test (outlier, bias, wrong
                         basin not recovered)
3     ``ambiguous``      a mirror image fits within noise, or the geometry's dilution
                         of precision exceeds ``max_dop``
4     ``unlocalizable``  the measurements do not determine the position (NaN)
====  =================  ==========================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy.special import chdtri

from coopdiag.analysis.flips import collinearity_margin
from coopdiag.analysis.mirror_groups import (
    ANALYSIS_MAX_GROUPS,
    MAX_GROUPS,
    cut_groups,
    small_groups,
)

if TYPE_CHECKING:
    from coopdiag.cooperation.localization import LocalizationProblem

__all__ = [
    "AMBIGUOUS",
    "FALSE_ALARM",
    "INCONSISTENT",
    "MAX_DOP",
    "NOT_CONVERGED",
    "OK",
    "STATUS_MESSAGES",
    "STATUS_NAMES",
    "UNLOCALIZABLE",
    "rejection_counts",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

OK, NOT_CONVERGED, INCONSISTENT, AMBIGUOUS, UNLOCALIZABLE = 0, 1, 2, 3, 4
#: Name of each status code (index = code).
STATUS_NAMES: tuple[str, ...] = (
    "ok", "not_converged", "inconsistent", "ambiguous", "unlocalizable",
)
#: One-line message of each status code (index = code).
STATUS_MESSAGES: tuple[str, ...] = (
    "ok: every integrity check passed",
    "not converged: the solver did not meet its tolerance (convergence is slow near a "
    "beacon or with partners nearly on a line: raise max_iter, or start x0 nearer)",
    "inconsistent: the range residuals fail the chi-square test at the false-alarm level "
    "(an outlier range: try loss='huber', or sigma below the real range noise)",
    "ambiguous: a mirror image fits within noise, or the geometry does not pin the "
    "position down (dilution of precision above max_dop), or (loss='huber') another "
    "choice of the outlier range fits as well: add a range to a partner off the line of "
    "the others",
    "unlocalizable: the measurements do not determine the position (a robot needs "
    "ranges to 3 partners not on one line, with a path to the anchors)",
)
#: Default false-alarm probability of the consistency and flip tests.
FALSE_ALARM = 1e-3
#: Default bound on a robot's position standard deviation per unit range noise.
MAX_DOP = 2.5
_FLIP_ITERS = 6
#: A flip is refined only across points (partners, anchors, attachment nodes) whose
#: collinearity margin ``sqrt(lambda_min / lambda_max)`` is at most this: across
#: well-spread points the reflection is far from any basin of the cost.
FLIP_SCREEN = 0.25
#: A robot outside the pair search is reflected across its partners' best-fit line when
#: their margin is at most this (else at most :data:`FLIP_SCREEN`; docs/paper-notes.md L13).
SOLO_SCREEN = 0.3
_SAME_RTOL = 1e-3
#: A robot whose own Gauss–Newton step is below this many position standard deviations
#: (``sigma dop``) is converged when the solver stopped short (docs/paper-notes.md L11).
CONVERGED_STEP = 1e-2
#: Radius of "the same position" in position standard deviations (``sigma dop``).
SAME_NOISE = 4.0
#: A robot with 3 to this many measured partners is also reflected across the line of
#: each pair of its partners ...
PAIR_MAX = 5
#: ... and whose partners' collinearity margin is at most this (docs/paper-notes.md L12).
PAIR_SCREEN = 0.5
_PAIR_ITERS = 4
#: A group flip whose gap (chi-square units) is below this is refined again with every
#: robot free (docs/paper-notes.md L12).
POLISH_GAP = 40.0
_POLISH_ITERS = 18
#: A group flip is refined with every robot free below this gap instead (docs/paper-notes.md
#: L17: a group's other configuration can move its neighbours by many sigma).
GROUP_POLISH_GAP = 200.0
#: A small group (:func:`~coopdiag.analysis.mirror_groups.small_groups`) is flipped only
#: when its attachment's collinearity margin at the solution is at most this
#: (docs/paper-notes.md L17).
SMALL_GROUP_SCREEN = 0.3
#: Groups attached through 3 or more nodes kept at set-up beyond the 2-node ones: the first
#: :data:`~coopdiag.analysis.mirror_groups.MAX_GROUPS` by rank always flipped, the others
#: screened at the solution as the small groups (docs/paper-notes.md L23).
LATE_GROUPS_MAX = ANALYSIS_MAX_GROUPS


@dataclass(frozen=True)
class Integrity:
    """Per-problem and per-robot results of the checks (internal, stacked over a batch)."""

    status: NDArray[np.int8]  # (B, k)
    chi2: FloatArray  # (B,) NaN without sigma
    dof: NDArray[np.int_]  # (B,)
    chi2_threshold: FloatArray  # (B,) NaN without sigma or dof <= 0
    flip_gap: FloatArray  # (B, k) chi-square units, +inf: no alternative
    flip_positions: FloatArray  # (B, k, 2) the refined flipped positions
    global_gap: FloatArray  # (B,)
    global_positions: FloatArray  # (B, k, 2)
    group_gap: FloatArray  # (B,) the lowest group flip's gap that moved, +inf: none
    group_positions: FloatArray  # (B, k, 2) that flip's refined configuration
    dop: FloatArray  # (B, k)
    inconsistent_problem: BoolArray  # (B,)


def flip_index(
    anchors: FloatArray, n_robots: int, pairs: NDArray[np.intp], idx: dict[str, Any]
) -> dict[str, Any]:
    """Index arrays of the compiled flip tests, built once per problem.

    Each robot's equations and partner nodes (CSR ``ptr``, ``eqs``, ``parts``), the
    equations' nodes (``pi``, ``pj``), the anchors' best-fit line (``line``: centroid,
    direction), the anchor-robot equations and their anchor (``anchor_eqs``,
    ``anchor_of_eq``: each problem's measured anchors) and the groups of
    :func:`~coopdiag.analysis.mirror_groups.cut_groups` and
    :func:`~coopdiag.analysis.mirror_groups.small_groups` (CSR ``gptr``/``grob`` robots,
    ``sptr``/``snodes`` attachment nodes, ``member`` (G, k) bool, ``gscreen`` (G,) the
    margin screen at the solution, ``inf`` for the set-up groups).
    """
    k = n_robots
    end_s, end_r, end_p = idx["end_s"], idx["end_r"], idx["end_p"]
    order = np.argsort(end_r, kind="stable")
    ptr = np.concatenate([[0], np.cumsum(np.bincount(end_r, minlength=k))]).astype(np.int64)
    a = anchors.shape[0]
    anchor_eqs = np.flatnonzero((pairs[:, 0] < a) | (pairs[:, 1] < a))  # anchor-robot
    c = anchors.mean(axis=0)
    _, _, vt = np.linalg.svd(anchors - c)
    groups = cut_groups(anchors.shape[0], k, pairs, anchors, max_groups=LATE_GROUPS_MAX)
    n_set = len(groups)
    # every 2-node group and the first MAX_GROUPS others by rank are always flipped; the
    # rest of the ranked ones, like the small groups, when nearly collinear at the solution
    n_always = min(n_set, sum(S.size == 2 for _, S in groups) + MAX_GROUPS)
    groups = groups + small_groups(anchors.shape[0], k, pairs, groups)
    gscreen = np.full(len(groups), np.inf)
    gscreen[n_always:] = SMALL_GROUP_SCREEN
    member = np.zeros((len(groups), k), dtype=bool)
    for g, (C, _) in enumerate(groups):  # set-up, over the groups
        member[g, C] = True

    def csr(parts: list[NDArray[np.intp]]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        lens = [p.size for p in parts]
        flat = np.concatenate(parts).astype(np.int64) if parts else np.zeros(0, np.int64)
        return np.concatenate([[0], np.cumsum(lens)]).astype(np.int64), flat

    gptr, grob = csr([C for C, _ in groups])
    sptr, snodes = csr([S for _, S in groups])
    return {
        "ptr": ptr,
        "eqs": np.ascontiguousarray(end_s[order], dtype=np.int64),
        "parts": np.ascontiguousarray(end_p[order], dtype=np.int64),
        "pi": np.ascontiguousarray(pairs[:, 0], dtype=np.int64),
        "pj": np.ascontiguousarray(pairs[:, 1], dtype=np.int64),
        "line": np.array([c[0], c[1], vt[0, 0], vt[0, 1]]),
        "line_margin": collinearity_margin(anchors),
        "anchor_eqs": anchor_eqs,
        "anchor_of_eq": np.where(pairs[anchor_eqs, 0] < a, pairs[anchor_eqs, 0],
                                 pairs[anchor_eqs, 1]),
        "gptr": gptr, "grob": grob, "sptr": sptr, "snodes": snodes, "member": member,
        "gscreen": gscreen,
    }



def _team_lines(problem: LocalizationProblem, W: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Each problem's team reflection line (B, 4) and its anchors' margin (B,).

    The best-fit line of the anchors with a measured range in the problem (all of them,
    the set-up's line, when every anchor is measured or fewer than 2 are): an anchor
    without a measured range does not hold the team, whose mirror across the others'
    line then fits the same ranges (docs/paper-notes.md L21).
    """
    from coopdiag.cooperation import _structure_numba

    fi = problem._flip_index
    B = W.shape[0]
    a = problem.n_anchors
    lines = np.broadcast_to(fi["line"], (B, 4)).copy()
    margins = np.full(B, float(fi["line_margin"]))
    anc = _structure_numba.measured_anchors(np.ascontiguousarray(W, dtype=np.float64),
                                            fi["anchor_eqs"], fi["anchor_of_eq"], a)
    rows = np.flatnonzero((anc.sum(axis=1) >= 2) & ~anc.all(axis=1))
    if rows.size:
        w = anc[rows].astype(np.float64)
        A = problem.anchors
        c = (w @ A) / w.sum(axis=1, keepdims=True)  # (R, 2)
        d = A[None, :, :] - c[:, None, :]  # (R, a, 2)
        S = np.einsum("ra,rai,raj->rij", w, d, d)
        lam, vec = np.linalg.eigh(S)  # ascending
        lines[rows, :2] = c
        lines[rows, 2:] = vec[:, :, 1]
        margins[rows] = np.sqrt(np.maximum(lam[:, 0], 0.0) / np.maximum(lam[:, 1], 1e-300))
    return lines, margins


def flip_threshold(false_alarm: float) -> float:
    """Smallest cost gap (chi-square units) at which a mirror image is rejected.

    The gap ``G`` between two fitted configurations is ``-2 log`` of their likelihood
    ratio; with equal prior odds the posterior probability that the higher-cost one is
    the truth is ``1 / (1 + exp(G / 2))``, at most ``false_alarm`` when
    ``G >= 2 log((1 - false_alarm) / false_alarm)`` (13.8 at 1e-3).
    """
    return 2.0 * math.log((1.0 - false_alarm) / false_alarm)


def _thresholds(
    problem: LocalizationProblem, false_alarm: float, W: FloatArray, unloc: BoolArray
) -> tuple[FloatArray, FloatArray]:
    """Chi-square thresholds by dof, cached per problem and false-alarm level.

    ``(m + 1,)`` the problem's ``chi2.ppf(1 - false_alarm, dof)`` (index dof, NaN at 0);
    ``(k + 1, L + 1)`` a robot's at ``false_alarm / n_loc`` (index [n_loc, dof_r], L the
    most equations of a robot; Bonferroni over the n_loc localizable robots). Filled
    lazily: the entries the batch's ``(W, unloc)`` can read (its problems' dof and
    localizable counts), each computed once (a full table costs ``m + k L`` quantiles).
    """
    fi = problem._flip_index
    key = f"thresholds {float(false_alarm)!r}"
    hit = fi.get(key)
    if hit is not None and hit[4]:
        return hit[0], hit[1]
    m, k = problem.n_equations, problem.n_robots
    if hit is None:
        L = int(np.max(np.diff(fi["ptr"]), initial=0))
        hit = [np.full(m + 1, np.nan), np.full((k + 1, L + 1), np.inf),
               np.zeros(m + 1, dtype=bool), np.zeros(k + 1, dtype=bool), False]
        fi[key] = hit
    tab, tab_r, done, done_r = hit[:4]
    if tab.size + tab_r.size <= _FULL_TABLE:  # small: every entry at once, then no work
        dof: NDArray[np.int_] = np.arange(m + 1)
        nloc: NDArray[np.int_] = np.arange(k + 1)
        hit[4] = True
    else:
        nloc = k - np.count_nonzero(unloc, axis=1)
        dof = np.count_nonzero(W > 0.0, axis=1) - 2 * nloc
    need = dof[dof > 0]
    need = need[~done[need]]
    if need.size:  # (the unique ones: only when there are any, the steady state has none)
        need = np.unique(need)
        tab[need] = chdtri(need, false_alarm)
        done[need] = True
    rows = np.maximum(nloc, 1)
    rows = rows[~done_r[rows]]
    if rows.size:
        rows = np.unique(rows)
        dr = np.arange(tab_r.shape[1])[None, :]
        tab_r[rows] = np.where(dr > 0, chdtri(np.maximum(dr, 1), false_alarm / rows[:, None]),
                               np.inf)
        done_r[rows] = True
    return tab, tab_r  # row 0 is never read (the kernel reads row max(n_loc, 1))


#: Threshold tables up to this many entries are filled whole at the first check.
_FULL_TABLE = 4096


_NO_BLOCKS = np.zeros((0, 0, 3))


def check(
    problem: LocalizationProblem,
    X: FloatArray,
    Dz: FloatArray,
    W: FloatArray,
    unloc: BoolArray,
    tolerance_met: BoolArray,
    sigma: FloatArray | None,
    false_alarm: float,
    max_dop: float,
    tol: float,
    dop_blocks: FloatArray | None,
    structural: BoolArray | None = None,
) -> Integrity:
    """Run every check on solutions X (B, k, 2, finite: unlocalizable robots at 0).

    ``W`` (B, m) is the measured mask as weights, ``dop_blocks`` the robots' 2x2 blocks
    (B, k, 3) of ``(J^T W J)^{-1}`` when known (the dense path; the sparse paths up to
    ``_loc_structure.EXACT_DOP_MAX_ROBOTS`` robots), else None (each robot's own block
    bounds them); ``sigma`` (m,) or None. One compiled pass
    (``_check_numba.check_all``) computes every per-robot sum, flip and decision. The
    equations of an unlocalizable robot are left out of every test (its position is
    not determined: the tests would read its placeholder); ``structural`` (B, k), the
    robots with an exact mirror of the measured ranges (2 partners, a group hanging on 2
    nodes), are ambiguous whatever the flips found (an ``ok`` becomes ``ambiguous``).
    """
    from coopdiag.cooperation import _check_numba

    Xs = np.ascontiguousarray(X)  # NaN-free: the unlocalizable robots at 0 (caller)
    have_sigma = sigma is not None
    W = np.ascontiguousarray(W, dtype=np.float64)
    if unloc.any():
        idx = problem._idx
        pad = np.concatenate([unloc, np.zeros((unloc.shape[0], 1), dtype=bool)], axis=1)
        W = np.where(pad[:, idx["ri0"]] | pad[:, idx["ri1"]], 0.0, W)  # ri = -1: anchor
    Wn = W / (sigma * sigma) if sigma is not None else W
    fi = problem._flip_index
    thr_tab, thr_r_tab = _thresholds(problem, false_alarm, W, unloc)
    blocks = _NO_BLOCKS if dop_blocks is None else np.ascontiguousarray(dop_blocks)
    (status, T, dof, thr, gap, Yb, ggap, Ygb, qgap, Yqb, dop,
     bad_problem) = _check_numba.check_all(
        problem.anchors, Xs, np.ascontiguousarray(Dz), np.ascontiguousarray(Wn), W,
        fi["pi"], fi["pj"], fi["ptr"], fi["eqs"], fi["parts"], _FLIP_ITERS, *_team_lines(
            problem, W), fi["gptr"], fi["grob"], fi["sptr"], fi["snodes"],
        1e-12 * problem.scale, FLIP_SCREEN, fi["member"], np.ascontiguousarray(unloc),
        np.ascontiguousarray(tolerance_met), have_sigma, blocks, thr_tab,
        thr_r_tab,
        flip_threshold(false_alarm), float(max_dop), 1e-9 * problem.scale,
        (1e-9 * problem.scale) ** 2, float(tol), SAME_NOISE, CONVERGED_STEP, PAIR_MAX,
        _PAIR_ITERS, PAIR_SCREEN, POLISH_GAP, _POLISH_ITERS, flip_threshold(false_alarm),
        SOLO_SCREEN, GROUP_POLISH_GAP, fi["gscreen"],
    )
    if structural is not None:
        status = np.where(structural & (status == OK), np.int8(AMBIGUOUS), status)
    return Integrity(
        status=status,
        chi2=T,
        dof=dof.astype(np.int_),
        chi2_threshold=thr,
        flip_gap=gap,
        flip_positions=Yb,
        global_gap=ggap,
        global_positions=Ygb,
        group_gap=qgap,
        group_positions=Yqb,
        dop=dop,
        inconsistent_problem=bad_problem,
    )


#: Fewest problems with redundancy (dof > 0) of a batch for the noise estimate without sigma.
POOL_MIN = 30


def pooled_sigma(
    chk: Integrity, rms: FloatArray, W: FloatArray, m: int
) -> FloatArray | None:
    """Range standard deviation estimated from a batch's residuals (``sigma=None``).

    ``sigma^2 = median_b(T1_b / chi2.ppf(0.5, dof_b))`` over the problems with
    ``dof_b > 0`` (``T1_b`` the unweighted residual sum): the problems share one noise
    level, and the median ignores a minority of problems in a wrong basin or with
    outliers (up to half). None when fewer than :data:`POOL_MIN` problems have
    redundancy: a problem's own residuals cannot test themselves.

    Returns
    -------
    ndarray (m,) or None
    """
    dof = chk.dof
    use = dof > 0
    if int(use.sum()) < POOL_MIN:
        return None
    n_meas = W.sum(axis=1)
    T1 = (rms * rms * np.maximum(n_meas, 1))[use]
    ratio = T1 / chdtri(dof[use].astype(np.float64), 0.5)
    s2 = float(np.median(ratio))
    if not s2 > 0.0:
        return None
    return np.full(m, math.sqrt(s2))


def inliers(res: FloatArray, sigma: FloatArray, false_alarm: float) -> FloatArray:
    """1 for the equations whose residual is within ``z sigma``, 0 beyond (Huber loss).

    ``z = sqrt(chi2.ppf(1 - false_alarm, 1))`` (3.29 at 1e-3): a Gaussian range is beyond
    with probability ``false_alarm``; beyond it, the robust loss has down-weighted the
    range as an outlier, and the consistency test runs on the others.
    """
    z = math.sqrt(float(chdtri(1.0, false_alarm)))
    return np.asarray(np.abs(res) <= z * sigma, dtype=np.float64)


def problem_status(status: NDArray[np.int8]) -> NDArray[np.int8]:
    """The most severe robot status of each problem, (...,) from (..., k)."""
    return np.asarray(status.max(axis=-1), dtype=np.int8)


def messages(codes: NDArray[Any]) -> NDArray[np.str_]:
    """Message of each status code (same shape)."""
    return np.asarray(STATUS_MESSAGES, dtype=np.str_)[np.asarray(codes, dtype=np.intp)]


def rejection_counts(status: NDArray[Any]) -> dict[str, Any]:
    """Fixes rejected per robot and why, for metrics.json.

    Parameters
    ----------
    status : array_like of int, shape (K, R)
        Status code of every robot at every fix (:data:`STATUS_NAMES`).

    Returns
    -------
    dict
        ``fixes_rejected`` (int, all robots), ``fixes_rejected_by_reason`` (dict status
        name -> count, every non-ok status), ``per_robot_fixes_rejected`` (list of int, per
        robot) and ``per_robot_fixes_rejected_by_reason`` (dict status name -> list).
    """
    s = np.asarray(status, dtype=np.int64)
    if s.ndim != 2:
        s = s.reshape(-1, s.shape[-1]) if s.ndim else s.reshape(0, 0)
    by_robot = {
        STATUS_NAMES[c]: [int(v) for v in (s == c).sum(axis=0)]
        for c in range(1, len(STATUS_NAMES))
    }
    per = [int(v) for v in (s != OK).sum(axis=0)]
    return {
        "fixes_rejected": int(sum(per)),
        "fixes_rejected_by_reason": {name: int(sum(v)) for name, v in by_robot.items()},
        "per_robot_fixes_rejected": per,
        "per_robot_fixes_rejected_by_reason": by_robot,
    }
