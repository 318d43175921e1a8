# mypy: allow-untyped-defs
"""Compiled (numba) decisions of :mod:`coopdiag.cooperation.integrity`, in one pass.

:func:`check_all` runs the flip tests (:func:`coopdiag.cooperation._flip_numba.flips`)
and then, per problem and robot, every check the status is made of: the chi-square
consistency of the problem and of each robot (Bonferroni), the dilution of precision, the
single-robot, team and group flip gaps (a group flip within the threshold makes its
members and every robot it moved ambiguous; docs/paper-notes.md L17), the per-robot
convergence where the solver stopped short.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from coopdiag.cooperation._distance import dist2d
from coopdiag.cooperation._flip_numba import flips


@njit(cache=True)
def check_all(
    A, X, D, WN, W, pi, pj, ptr, eqs, parts, iters, line, line_margin, gptr, grob, sptr,
    snodes, tiny, screen, member, unloc, tol_met, have_sigma, cov_blocks,
    thr_tab, thr_r_tab, gap_min, max_dop, floor, unit_floor, tol, same_noise, conv_step, pair_max,
    pair_iters, pair_screen, polish_gap, polish_iters, solo_lo, solo_screen,
    grp_polish_gap, gscreen,
):  # pragma: no cover
    """:func:`flips`, then every per-robot decision of ``integrity.check`` in one pass.

    Extra parameters: member (G, k) group membership; unloc (B, k); tol_met (B,);
    have_sigma; cov_blocks (B, k, 3): each robot's 2x2 block [xx, xy, yy] of
    ``(J^T W J)^{-1}`` (B = 0: use the inverse of each robot's own 2x2 block of
    ``J^T W J``, a lower bound); thr_tab (m + 1,):
    the problem's chi-square threshold by dof; thr_r_tab (k + 1, L + 1): a robot's
    threshold by [localizable robots, dof_r]; floor: distance floor of "refines back";
    unit_floor: floor of the residual variance without sigma; same_noise: the "refines
    back" radius in standard deviations; conv_step: a robot whose own Gauss–Newton step
    is below ``conv_step sigma dop`` is converged (with sigma); pair_max, pair_iters: the
    pair-line flips of :func:`flips`.

    Returns
    -------
    status (B, k) int8, T (B,), dof (B,), thr (B,), gap (B, k), flip_pos (B, k, 2),
    ggap (B,), team_pos (B, k, 2), qgap (B,), qpos (B, k, 2): the lowest gap of a group
    flip that moved (+inf: none) and its configuration, dop (B, k), bad_problem (B,).
    """
    (own, flip_pos, flip_cost, team0, team_pos, team_cost, grp_pos, grp_cost, blocks,
     unit_blocks, unit0) = flips(A, X, D, WN, W, pi, pj, ptr, eqs, parts, iters, line,
                          line_margin, gptr, grob, sptr, snodes, tiny, screen, unloc,
                          have_sigma, unit_floor, pair_max, pair_iters, same_noise, floor,
                          pair_screen, polish_gap, polish_iters, solo_lo,
                          solo_screen, grp_polish_gap, gscreen)
    B, k = X.shape[0], X.shape[1]
    m = pi.shape[0]
    G = gptr.shape[0] - 1
    use_blocks = cov_blocks.shape[0] > 0
    status = np.zeros((B, k), dtype=np.int8)
    T = np.empty(B)
    dof = np.zeros(B, dtype=np.int64)
    thr = np.empty(B)
    gap = np.empty((B, k))
    ggap = np.empty(B)
    dop = np.empty((B, k))
    bad_problem = np.zeros(B, dtype=np.bool_)
    rad = np.empty(k)
    amb = np.zeros(k, dtype=np.bool_)
    qmoved = np.zeros(k, dtype=np.bool_)
    qgap = np.empty(B)
    qpos = np.empty((B, k, 2))
    for b in range(B):
        Xb = X[b]
        nloc = 0
        for r in range(k):
            if not unloc[b, r]:
                nloc += 1
        n_meas = 0
        s2max = 0.0
        for s in range(m):
            if W[b, s] > 0.0:
                n_meas += 1
                if have_sigma and WN[b, s] > 0.0:
                    s2max = max(s2max, W[b, s] / WN[b, s])
        dof_b = n_meas - 2 * nloc
        dof[b] = dof_b
        if have_sigma:
            unit = 1.0
            s_ref = math.sqrt(s2max)
            T[b] = team0[b]
        else:
            unit = max(unit0[b] / max(dof_b, 1), unit_floor)
            s_ref = math.sqrt(unit)
            T[b] = np.nan
        # consistency (problem)
        bad = False
        if have_sigma and dof_b > 0:
            thr[b] = thr_tab[dof_b]
            bad = thr[b] < T[b]
        else:
            thr[b] = np.nan
        bad_problem[b] = bad
        xmax = 0.0
        for r in range(k):
            xmax = max(xmax, abs(Xb[r, 0]), abs(Xb[r, 1]))
        gsame = True
        for r in range(k):
            # dilution of precision (per unit range noise)
            if use_blocks:
                cxx, cxy, cyy = cov_blocks[b, r, 0], cov_blocks[b, r, 1], cov_blocks[b, r, 2]
                fin = math.isfinite(cxx) and math.isfinite(cyy)
            else:
                hxx, hxy, hyy = unit_blocks[b, r, 0], unit_blocks[b, r, 1], unit_blocks[b, r, 2]
                det = hxx * hyy - hxy * hxy
                fin = det > 1e-12 * (hxx + hyy) ** 2 + 1e-300
                if fin:
                    cxx = hyy / det
                    cyy = hxx / det
                    cxy = -hxy / det
                else:
                    cxx = cyy = cxy = 0.0
            if fin:
                lam = 0.5 * (cxx + cyy) + math.sqrt(0.25 * (cxx - cyy) ** 2 + cxy * cxy)
                dop_r = math.sqrt(max(lam, 0.0))
            else:
                dop_r = np.inf
            dop[b, r] = dop_r
            if unloc[b, r]:
                rad[r] = np.inf
            else:
                rad[r] = max(same_noise * s_ref * (dop_r if fin else 0.0), floor)
            # single-robot flip
            back = dist2d(flip_pos[b, r, 0] - Xb[r, 0], flip_pos[b, r, 1] - Xb[r, 1])
            gap[b, r] = np.inf if back <= rad[r] else (flip_cost[b, r] - own[b, r]) / unit
            gb = dist2d(team_pos[b, r, 0] - Xb[r, 0], team_pos[b, r, 1] - Xb[r, 1])
            if gb > rad[r]:
                gsame = False
        ggap[b] = np.inf if gsame else (team_cost[b] - team0[b]) / unit
        for r in range(k):
            amb[r] = gap[b, r] < gap_min or ggap[b] < gap_min or dop[b, r] > max_dop
        # group flips: a distinct refined configuration within the threshold makes its
        # members and every robot it moved (the neighbours the polish moved) ambiguous; the
        # lowest-cost one is kept (a recovery start when lower than the solution's)
        qgap[b] = np.inf
        qpos[b] = Xb
        for gi in range(G):
            qsame = True
            for r in range(k):
                qb = dist2d(grp_pos[b, gi, r, 0] - Xb[r, 0], grp_pos[b, gi, r, 1] - Xb[r, 1])
                qmoved[r] = qb > rad[r]
                if qmoved[r]:
                    qsame = False
            if qsame:
                continue
            g = (grp_cost[b, gi] - team0[b]) / unit
            if g < gap_min:
                for r in range(k):
                    if qmoved[r] or member[gi, r]:
                        amb[r] = True
            if g < qgap[b]:
                qgap[b] = g
                qpos[b] = grp_pos[b, gi]
        for r in range(k):
            # consistency (robot, Bonferroni over the localizable robots)
            dof_r = int(blocks[b, r, 5]) - 2
            incons = bad
            if have_sigma and dof_r > 0 and own[b, r] > thr_r_tab[max(nloc, 1), dof_r]:
                incons = True
            # per-robot convergence where the solver stopped short
            nc = False
            if not tol_met[b]:
                hxx, hxy, hyy = blocks[b, r, 0], blocks[b, r, 1], blocks[b, r, 2]
                gx, gy = blocks[b, r, 3], blocks[b, r, 4]
                det = hxx * hyy - hxy * hxy
                tr = hxx + hyy
                if det > 1e-12 * tr * tr + 1e-300:
                    sx = -(hyy * gx - hxy * gy) / det
                    sy = -(-hxy * gx + hxx * gy) / det
                else:
                    sx = sy = 0.0
                sn = dist2d(sx, sy)
                stol = (conv_step * s_ref * max(dop[b, r], 1.0) if have_sigma
                        else tol * (1.0 + xmax))
                nc = sn > stol
            code = 0
            if amb[r]:
                code = 3
            if incons:
                code = 2
            if nc:
                code = 1
            if unloc[b, r]:
                code = 4
            status[b, r] = code
    return (status, T, dof, thr, gap, flip_pos, ggap, team_pos, qgap, qpos, dop, bad_problem)
