"""Integrity of a localization fix: can each robot's position be trusted?

Checks run by :meth:`coopdiag.LocalizationProblem.solve` after the solve (see
``docs/paper-notes.md``, section "Localization integrity"), for every problem of a batch
at once, without a Python loop over problems or robots:

* **Consistency** (needs the range standard deviation ``sigma``): the weighted residual
  sum ``T = sum_s w_s r_s^2 / sigma_s^2`` over the measured equations is compared with the
  chi-square quantile ``chi2.ppf(1 - false_alarm, dof)``, ``dof = measured equations -
  2 * localizable robots`` (the problem's test), and each robot's share over its own
  equations with ``dof_r = n_r - 2`` (the robot's test; a robot-robot equation counts for
  both ends). ``dof <= 0``: nothing to test, the check passes.
* **Flip test** (mirror ambiguity): each robot is reflected across the best-fit line of
  its measured partners (their positions at the solution), then moved by a few
  Gauss–Newton iterations on its own 2 unknowns (the others held); the whole team is also
  reflected across the anchors' best-fit line and refined the same way (Jacobi). The
  cost gap ``G = T(flip) - T(solution)`` (chi-square units) is ``-2 log`` of the
  likelihood ratio of the two configurations: with equal prior odds the flip is the
  truth with probability ``1 / (1 + exp(G / 2))``, so below
  ``2 log((1 - false_alarm) / false_alarm)`` (13.8 at 1e-3; :func:`flip_threshold`) the
  robot is *ambiguous*. Robot groups attached to the rest through 2 or 3 nodes
  (:func:`cut_groups`, found at set-up) are reflected across the line of those nodes
  and refined the same way (a partial reflection of the network). A flip that refines
  back onto the solution (within 1e-3 of the reflection distance, or within 4 standard
  deviations ``4 sigma dop`` of it) is no alternative. A flip of lower cost (``G < -1``)
  means the solve ended in the wrong basin: the solver restarts from it (recovery).
* **Dilution of precision**: the robot's position standard deviation for unit range
  noise (largest eigenvalue of its 2x2 block of ``(J^T W J)^{-1}`` on the dense path, of
  the inverse of its own 2x2 block of ``J^T W J`` otherwise: a lower bound) above
  ``max_dop``: the geometry does not pin the position down at the noise level (near
  collinear partners); reported as *ambiguous*.
* **Per-robot convergence**: when the solver did not meet its tolerance, a robot whose
  own Gauss–Newton step at the solution is below ``1e-3`` of its standard deviation
  (``1e-3 sigma * dop``; without sigma the solver's step tolerance) is converged.

Without ``sigma`` no consistency test is run; the flip test measures the gap in units of
the residual variance estimate ``T_1 / max(dof, 1)`` (``T_1`` the unweighted residual
sum) floored at ``(1e-9 scale)^2``, and the dilution of precision is geometric (it needs
no sigma).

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

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components
from scipy.special import chdtri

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
    "not converged: the solver did not meet its tolerance",
    "inconsistent: the range residuals fail the chi-square test at the false-alarm level",
    "ambiguous: a mirror image fits within noise, or the geometry does not pin the "
    "position down (dilution of precision above max_dop)",
    "unlocalizable: the measurements do not determine the position",
)
#: Default false-alarm probability of the consistency and flip tests.
FALSE_ALARM = 1e-3
#: Default bound on a robot's position standard deviation per unit range noise.
MAX_DOP = 2.5
_FLIP_ITERS = 6
_SAME_RTOL = 1e-3
_SAME_NOISE = 4.0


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
    dop: FloatArray  # (B, k)
    inconsistent_problem: BoolArray  # (B,)


#: Largest anchored graph (anchors + robots) searched for 2- and 3-vertex cuts at set-up.
CUT_SEARCH_MAX_NODES = 40
#: Most robot groups kept for the group flip test (the smallest groups first).
MAX_GROUPS = 32


def cut_groups(
    n_anchors: int, n_robots: int, pairs: NDArray[np.intp]
) -> list[tuple[NDArray[np.intp], NDArray[np.intp]]]:
    """Robot groups attached to the rest of the network through 2 or 3 nodes.

    The anchors are joined into a clique (their distances are known). When removing the
    nodes ``S`` (2 or 3 of them) leaves a group ``C`` of at least 2 robots without a path
    to the remaining anchors, reflecting ``C`` across the line of ``S`` preserves every
    range when ``S`` is collinear (always for 2 nodes): a mirror ambiguity of the group,
    exact or near. Brute force over node sets up to :data:`CUT_SEARCH_MAX_NODES` nodes
    (above, none: the team-wide and single-robot flip tests still run); at most
    :data:`MAX_GROUPS` groups, the smallest first.

    Returns
    -------
    list of (robots of C, nodes of S)
    """
    from itertools import combinations

    a, k = n_anchors, n_robots
    n = a + k
    if n > CUT_SEARCH_MAX_NODES:
        return []
    adj = np.zeros((n, n), dtype=bool)
    adj[pairs[:, 0], pairs[:, 1]] = adj[pairs[:, 1], pairs[:, 0]] = True
    adj[:a, :a] = True
    seen: dict[tuple[int, ...], tuple[NDArray[np.intp], NDArray[np.intp]]] = {}
    for size in (2, 3):
        for S in combinations(range(n), size):
            if sum(c < a for c in S) == a:
                continue  # no anchor left: the team-wide flip (tested apart)
            keep = np.ones(n, dtype=bool)
            keep[list(S)] = False
            idx = np.flatnonzero(keep)
            _, lab = connected_components(sp.csr_matrix(adj[np.ix_(idx, idx)]), directed=False)
            anchor_labels = set(lab[idx < a].tolist())
            for c in set(lab.tolist()) - anchor_labels:
                C = idx[lab == c] - a
                key = tuple(C.tolist())
                if C.size >= 2 and key not in seen:
                    seen[key] = (C.astype(np.intp), np.asarray(S, dtype=np.intp))
    groups = sorted(seen.values(), key=lambda g: g[0].size)
    return groups[:MAX_GROUPS]


def _sum_by_robot(problem: LocalizationProblem, vals: FloatArray) -> FloatArray:
    """Sum (B, L, c) incidence values into (B, k, c) robot sums (one sparse product)."""
    B, L, c = vals.shape
    out = problem._end_inc @ vals.transpose(1, 0, 2).reshape(L, B * c)
    return np.asarray(out).reshape(problem.n_robots, B, c).transpose(1, 0, 2)


def flip_threshold(false_alarm: float) -> float:
    """Smallest cost gap (chi-square units) at which a mirror image is rejected.

    The gap ``G`` between two fitted configurations is ``-2 log`` of their likelihood
    ratio; with equal prior odds the posterior probability that the higher-cost one is
    the truth is ``1 / (1 + exp(G / 2))``, at most ``false_alarm`` when
    ``G >= 2 log((1 - false_alarm) / false_alarm)`` (13.8 at 1e-3).
    """
    return float(2.0 * np.log((1.0 - false_alarm) / false_alarm))


def _reflect(p: FloatArray, q: FloatArray, wq: FloatArray) -> FloatArray:
    """Reflect points p (..., 2) across the weighted best-fit line of points q (..., L, 2)."""
    n = np.maximum(wq.sum(axis=-1), 1e-300)
    c = (wq[..., None] * q).sum(axis=-2) / n[..., None]
    dq = q - c[..., None, :]
    sxx = (wq * dq[..., 0] ** 2).sum(-1)
    sxy = (wq * dq[..., 0] * dq[..., 1]).sum(-1)
    syy = (wq * dq[..., 1] ** 2).sum(-1)
    ang = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
    e = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    v = p - c
    return c + 2.0 * (v * e).sum(-1, keepdims=True) * e - v


class _Local:
    """Incidence view of a batch: robot ``end_r`` ranges partner node ``end_p``."""

    def __init__(self, problem: LocalizationProblem, Dz: FloatArray, Wn: FloatArray) -> None:
        idx = problem._idx
        self.p = problem
        self.a = problem.n_anchors
        self.s, self.r, self.q = idx["end_s"], idx["end_r"], idx["end_p"]
        self.d = Dz[:, self.s]  # (B, L)
        self.w = Wn[:, self.s]  # (B, L) weights / sigma^2

    def nodes(self, X: FloatArray) -> FloatArray:
        B = X.shape[0]
        nodes = np.empty((B, self.a + X.shape[1], 2))
        nodes[:, : self.a] = self.p.anchors
        nodes[:, self.a :] = X
        return nodes

    def parts(
        self, X: FloatArray, partners: FloatArray | None = None
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Unit vectors partner->robot (B, L, 2), residuals (B, L), distances (B, L)."""
        nodes = self.nodes(X)
        q = nodes[:, self.q] if partners is None else partners
        v = nodes[:, self.a + self.r] - q
        dist = np.hypot(v[..., 0], v[..., 1])
        tiny = 1e-12 * self.p.scale
        u = v / np.maximum(dist, tiny)[..., None]
        return u, dist - self.d, dist

    def blocks(self, X: FloatArray, partners: FloatArray | None = None) -> tuple[
        FloatArray, FloatArray, FloatArray
    ]:
        """Own 2x2 blocks (B, k, 3) [hxx, hxy, hyy], gradients (B, k, 2), costs (B, k)."""
        u, r, _ = self.parts(X, partners)
        w = self.w
        vals = np.concatenate(
            [
                (w * u[..., 0] ** 2)[..., None],
                (w * u[..., 0] * u[..., 1])[..., None],
                (w * u[..., 1] ** 2)[..., None],
                (w * r)[..., None] * u,
                (w * r * r)[..., None],
            ],
            axis=2,
        )
        S = _sum_by_robot(self.p, vals)
        return S[..., :3], S[..., 3:5], S[..., 5]

    def step(self, h: FloatArray, g: FloatArray) -> FloatArray:
        """Own Gauss–Newton step -H_rr^{-1} g_r (B, k, 2), 0 where the block is singular."""
        hxx, hxy, hyy = h[..., 0], h[..., 1], h[..., 2]
        det = hxx * hyy - hxy * hxy
        tr = hxx + hyy
        ok = det > 1e-12 * tr * tr + 1e-300
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        sx = -(hyy * g[..., 0] - hxy * g[..., 1]) * inv
        sy = -(-hxy * g[..., 0] + hxx * g[..., 1]) * inv
        return np.stack([sx, sy], axis=-1)


def _refine(
    loc: _Local, X: FloatArray, Y: FloatArray, team_cost: Any | None = None
) -> tuple[FloatArray, FloatArray]:
    """A few own-block Gauss–Newton steps from Y, keeping the best point met.

    Without ``team_cost`` the partners stay at X and the costs are each robot's own
    (B, k); with it (a callable (B, k, 2) -> (B,)) all robots move together (Jacobi) and
    the cost is the team's, (B,).
    """
    partners = loc.nodes(X)[:, loc.q] if team_cost is None else None
    best = Y.copy()
    h, g, c = loc.blocks(Y, partners)
    cost = c if team_cost is None else team_cost(Y)
    for _ in range(_FLIP_ITERS):
        Y = Y + loc.step(h, g)
        h, g, c = loc.blocks(Y, partners)
        cn = c if team_cost is None else team_cost(Y)
        better = cn < cost
        sel = better[..., None] if team_cost is None else better[:, None, None]
        best = np.where(sel, Y, best)
        cost = np.where(better, cn, cost)
    return best, cost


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
    cov_blocks: FloatArray | None,
) -> Integrity:
    """Run every check on solutions X (B, k, 2); see the module notes.

    ``W`` (B, m) is the measured mask as weights, ``cov_blocks`` (B, k, 2, 2) the robots'
    blocks of ``(J^T W J)^{-1}`` when known (dense path), ``sigma`` (m,) or None.
    """
    B, k = X.shape[:2]
    Xs = np.where(unloc[..., None], 0.0, X)  # NaN-free for the arithmetic
    have_sigma = sigma is not None
    Wn = W / (sigma * sigma) if sigma is not None else W
    loc = _Local(problem, Dz, Wn)
    h, g, c_own = loc.blocks(Xs)
    _, dist_full = problem._geometry(Xs)
    res = np.where(W > 0, dist_full - Dz, 0.0)
    T = np.sum(Wn * res * res, axis=1)  # (B,)
    n_meas = W.astype(bool).sum(axis=1)
    dof = n_meas - 2 * (~unloc).sum(axis=1)
    n_own = _sum_by_robot(problem, (loc.w > 0).astype(np.float64)[..., None])[..., 0]
    if have_sigma:
        unit = np.ones(B)
    else:
        s2 = np.sum(W * res * res, axis=1) / np.maximum(dof, 1)
        unit = np.maximum(s2, (1e-9 * problem.scale) ** 2)
    # dilution of precision (per unit range noise, unit weights: geometric)
    if cov_blocks is not None:
        cxx, cxy, cyy = cov_blocks[..., 0, 0], cov_blocks[..., 0, 1], cov_blocks[..., 1, 1]
    else:
        hu = h if not have_sigma else _Local(problem, Dz, W).blocks(Xs)[0]
        det = hu[..., 0] * hu[..., 2] - hu[..., 1] ** 2
        pos = det > 1e-12 * (hu[..., 0] + hu[..., 2]) ** 2 + 1e-300
        safe = np.where(pos, det, 1.0)
        cxx = np.where(pos, hu[..., 2] / safe, np.inf)
        cyy = np.where(pos, hu[..., 0] / safe, np.inf)
        cxy = np.where(pos, -hu[..., 1] / safe, 0.0)
    finite = np.isfinite(cxx) & np.isfinite(cyy)
    cxx, cyy, cxy = (np.where(finite, v, 0.0) for v in (cxx, cyy, cxy))
    lam = 0.5 * (cxx + cyy) + np.sqrt(0.25 * (cxx - cyy) ** 2 + cxy * cxy)
    dop = np.where(finite, np.sqrt(np.maximum(lam, 0.0)), np.inf)
    # range noise scale (B,): the largest sigma, or the residual estimate without sigma
    s_ref = (np.sqrt(np.max(W / np.where(W > 0, Wn, 1.0), axis=1)) if have_sigma
             else np.sqrt(unit))
    # a flip that refines back to within this radius of the solution is no alternative
    radius = _SAME_NOISE * s_ref[:, None] * np.where(np.isfinite(dop), dop, 0.0)
    radius = np.where(unloc, np.inf, radius)  # an unmeasured robot cannot move back
    # consistency
    if have_sigma:
        safe_dof = np.maximum(dof, 1)
        thr = np.where(dof > 0, chdtri(safe_dof, false_alarm), np.nan)
        bad_problem = (dof > 0) & (thr < T)
        dof_r = n_own - 2
        thr_r = np.where(dof_r > 0, chdtri(np.maximum(dof_r, 1), false_alarm), np.inf)
        bad_robot = (dof_r > 0) & (c_own > thr_r)
        spread = bad_problem & ~bad_robot.any(axis=1)
        incons = (bad_robot & bad_problem[:, None]) | spread[:, None]
    else:
        thr = np.full(B, np.nan)
        T = np.full(B, np.nan)
        bad_problem = np.zeros(B, dtype=bool)
        incons = np.zeros((B, k), dtype=bool)
    # flip test: each robot across its partners' line, partners held
    nodes = loc.nodes(Xs)
    qpos = nodes[:, loc.q]  # (B, L, 2)
    L = loc.s.size
    # per-robot weighted line fit: scatter each robot's incidences into (B, k, Lmax)
    deg = np.bincount(loc.r, minlength=k)
    Lmax = int(deg.max(initial=1))
    order = np.argsort(loc.r, kind="stable")
    slot = np.empty(L, dtype=np.intp)
    starts = np.concatenate([[0], np.cumsum(deg)[:-1]])
    slot[order] = np.arange(L) - np.repeat(starts, deg)
    Q = np.zeros((B, k, Lmax, 2))
    WQ = np.zeros((B, k, Lmax))
    Q[:, loc.r, slot] = qpos
    WQ[:, loc.r, slot] = (loc.w > 0).astype(np.float64)
    Y = _reflect(Xs, Q, WQ)
    jump = np.hypot(*(Y - Xs).transpose(2, 0, 1))
    Yb, c_flip = _refine(loc, Xs, Y)
    same = np.hypot(*(Yb - Xs).transpose(2, 0, 1)) <= np.maximum(
        _SAME_RTOL * jump + 1e-12 * problem.scale, radius
    )
    gap = np.where(same, np.inf, (c_flip - c_own) / unit[:, None])

    def team_cost(Z: FloatArray) -> FloatArray:
        _, dz = problem._geometry(Z)
        return np.asarray(np.sum(Wn * np.where(W > 0, dz - Dz, 0.0) ** 2, axis=1))

    # the whole team across the anchors' line, refined together
    A = problem.anchors
    Yg = _reflect(Xs, np.broadcast_to(A, (B, 1, *A.shape)), np.ones((B, 1, A.shape[0])))
    Ygb, Tg = _refine(loc, Xs, Yg, team_cost)
    gjump = np.hypot(*(Yg - Xs).transpose(2, 0, 1)).max(axis=1)
    gsame = np.all(np.hypot(*(Ygb - Xs).transpose(2, 0, 1)) <= np.maximum(
        _SAME_RTOL * gjump[:, None] + 1e-12 * problem.scale, radius), axis=1)
    T0 = np.sum(Wn * res * res, axis=1)
    ggap = np.where(gsame, np.inf, (Tg - T0) / unit)
    gap_min = flip_threshold(false_alarm)
    ambiguous = (gap < gap_min) | (ggap < gap_min)[:, None] | (dop > max_dop)
    if problem._groups:
        ggrp = _group_gaps(problem, loc, Xs, Dz, W, Wn, T0, unit, radius)
        ambiguous |= ggrp < gap_min
    # per-robot convergence where the solver stopped short
    st = loc.step(h, g)
    snorm = np.hypot(st[..., 0], st[..., 1])
    if have_sigma:
        stol = 1e-3 * s_ref[:, None] * np.maximum(dop, 1.0)
    else:
        stol = tol * (1.0 + np.abs(Xs).reshape(B, -1).max(axis=1))[:, None]
    not_conv = ~tolerance_met[:, None] & (snorm > stol)
    status = np.zeros((B, k), dtype=np.int8)
    status[ambiguous] = AMBIGUOUS
    status[incons] = INCONSISTENT
    status[not_conv] = NOT_CONVERGED
    status[unloc] = UNLOCALIZABLE
    return Integrity(
        status=status,
        chi2=T if have_sigma else np.full(B, np.nan),
        dof=dof.astype(np.int_),
        chi2_threshold=thr,
        flip_gap=gap,
        flip_positions=Yb,
        global_gap=ggap,
        global_positions=Ygb,
        dop=dop,
        inconsistent_problem=bad_problem,
    )


def _group_gaps(
    problem: LocalizationProblem,
    loc: _Local,
    Xs: FloatArray,
    Dz: FloatArray,
    W: FloatArray,
    Wn: FloatArray,
    T0: FloatArray,
    unit: FloatArray,
    radius: FloatArray,
) -> FloatArray:
    """Smallest cost gap (B, k) of the refined reflections of the robot groups."""
    B, k = Xs.shape[:2]
    groups = problem._groups
    G = len(groups)
    nodes = loc.nodes(Xs)
    Y = np.repeat(Xs[:, None], G, axis=1)  # (B, G, k, 2)
    mask = np.zeros((G, k), dtype=bool)
    for g, (C, S) in enumerate(groups):  # the groups (set-up), not the robots
        mask[g, C] = True
        q = nodes[:, S]  # (B, |S|, 2)
        Y[:, g, C] = _reflect(Xs[:, C], q[:, None], np.ones((B, 1, S.size)))
    jump = np.hypot(*(Y - Xs[:, None]).transpose(3, 0, 1, 2)).max(axis=2)  # (B, G)
    Yf = Y.reshape(B * G, k, 2)
    rep = np.repeat(np.arange(B), G)
    sub = _Local(problem, Dz[rep], Wn[rep])
    Wr, Wnr, Dr = W[rep], Wn[rep], Dz[rep]
    mk = np.tile(mask, (B, 1))[..., None]

    def team_cost(Z: FloatArray) -> FloatArray:
        _, dz = problem._geometry(Z)
        return np.asarray(np.sum(Wnr * np.where(Wr > 0, dz - Dr, 0.0) ** 2, axis=1))

    best = Yf.copy()
    h, g_, _ = sub.blocks(Yf)
    cost = team_cost(Yf)
    for _ in range(_FLIP_ITERS):
        Yf = Yf + np.where(mk, sub.step(h, g_), 0.0)
        h, g_, _ = sub.blocks(Yf)
        cn = team_cost(Yf)
        better = cn < cost
        best = np.where(better[:, None, None], Yf, best)
        cost = np.where(better, cn, cost)
    back = np.hypot(*(best.reshape(B, G, k, 2) - Xs[:, None]).transpose(3, 0, 1, 2))
    same = np.all(back <= np.maximum(_SAME_RTOL * jump[..., None] + 1e-12 * problem.scale,
                                     radius[:, None]), axis=2)
    gap = np.where(same, np.inf, (cost.reshape(B, G) - T0[:, None]) / unit[:, None])
    # each robot: the smallest gap of the groups it belongs to
    per = np.where(mask[None], gap[..., None], np.inf)  # (B, G, k)
    return np.asarray(per.min(axis=1))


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
