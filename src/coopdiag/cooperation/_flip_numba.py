# mypy: allow-untyped-defs
"""Compiled (numba) flip tests of :mod:`coopdiag.cooperation.integrity`.

For every problem of a batch: each robot reflected across the weighted best-fit line of
its measured partners and refined by Gauss–Newton on its own 2 unknowns (partners held);
the whole team reflected across a given line and refined together (Jacobi: every robot
takes its own Gauss–Newton step at once); each robot group reflected across the best-fit
line of its attachment nodes (a 3-node attachment: also each pair of them) and refined
the same way (the other robots held), then, when it moved and its gap is small, with
every robot free; a robot with few partners also across each pair of partners' line
(:mod:`~coopdiag.cooperation._pair_numba`). The best point met and its cost are
returned; a refinement stops early once an iteration lowers the cost by less than 1e-4
of it (docs/paper-notes.md L9, L12). Loops over problems, robots and equations run in
compiled code (the numpy version of the same arithmetic cost more than the solve).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from coopdiag.cooperation._distance import dist2d
from coopdiag.cooperation._flip_numba_core import _SETTLED, _jacobi, _own, _step
from coopdiag.cooperation._pair_numba import CONVERGED as PAIR_CONVERGED
from coopdiag.cooperation._pair_numba import pair_flip


@njit(cache=True, inline="always")
def _reflect_line(px, py, cx, cy, ex, ey, out):  # pragma: no cover
    vx = px - cx
    vy = py - cy
    t = 2.0 * (vx * ex + vy * ey)
    out[0] = cx + t * ex - vx
    out[1] = cy + t * ey - vy


@njit(cache=True)
def _fit_line(xs, ys, n, out, screen):  # pragma: no cover
    """Best-fit line of n points: out = [cx, cy, ex, ey]; returns the collinearity margin.

    The direction is computed unless the margin is above ``screen`` (pass ``np.inf``
    to always have it): above, the caller does not use it.
    """
    cx = 0.0
    cy = 0.0
    for i in range(n):
        cx += xs[i]
        cy += ys[i]
    cx /= max(n, 1)
    cy /= max(n, 1)
    sxx = 0.0
    sxy = 0.0
    syy = 0.0
    for i in range(n):
        dx = xs[i] - cx
        dy = ys[i] - cy
        sxx += dx * dx
        sxy += dx * dy
        syy += dy * dy
    half = 0.5 * (sxx + syy)
    root = math.sqrt(max(0.25 * (sxx - syy) ** 2 + sxy * sxy, 0.0))
    lmax = half + root
    lmin = max(half - root, 0.0)
    # collinearity margin: sqrt(lambda_min / lambda_max) of the points' scatter
    margin = math.sqrt(lmin / lmax) if lmax > 0.0 else 0.0
    if not margin > screen:
        ang = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
        out[0] = cx
        out[1] = cy
        out[2] = math.cos(ang)
        out[3] = math.sin(ang)
    return margin


#: A freed group flip not yet converged after a round of ``polish_iters`` iterations, still
#: descending and less than ``ROUND_GAP`` flip thresholds above the solution, is refined
#: again, up to this many rounds (docs/paper-notes.md L17).
POLISH_ROUNDS = 3
ROUND_GAP = 2.0


@njit(cache=True)
def flips(
    A, X, D, WN, W, pi, pj, ptr, eqs, parts, iters, line, line_margin, gptr, grob, sptr,
    snodes, tiny, screen, unloc, have_sigma, unit_floor, pair_max, pair_iters, same_noise,
    floor, pair_screen, polish_gap, polish_iters, solo_lo,
    solo_screen, grp_polish_gap, gscreen,
):  # pragma: no cover
    """The flip tests for every problem of the batch.

    Parameters
    ----------
    A : (a, 2) anchors; X : (B, k, 2) solutions; D, WN : (B, m) ranges and weights
    (``w / sigma^2``, 0 = unmeasured); W : (B, m) unit weights (1 measured, 0 not);
    pi, pj : (m,) node indices of each equation;
    ptr (k + 1,), eqs (L,), parts (L,): each robot's equations and partner nodes (CSR);
    iters : refinement iterations; line : (B, 4) centroid and direction of each problem's
    team reflection line (the best-fit line of its measured anchors); gptr, grob : the
    groups' robots (CSR); sptr, snodes : the groups' attachment nodes (CSR); line_margin
    (B,) : the collinearity margin of those anchors; tiny :
    distance floor of the unit vectors; screen : a single-robot or team flip is refined
    only when the points it reflects across have a collinearity margin
    ``sqrt(lambda_min / lambda_max)`` of their scatter at most ``screen`` (else it
    returns the solution itself: no alternative), or at most ``solo_screen`` for a
    single robot outside the pair search below; group flips are always refined;
    unloc (B, k) unlocalizable robots; have_sigma: WN carries ``1 / sigma^2`` (else the
    noise unit is the residual variance estimate, floored at ``unit_floor``); a robot
    with 3 to ``pair_max`` measured partners and a margin at most ``pair_screen`` is also
    reflected across each pair of partners' line and refined (``pair_iters`` iterations,
    :func:`_pair_numba.pair_flip`): the lowest-cost converged minimum farther than
    ``same_noise`` of its own standard deviations (at least ``floor``) replaces the line
    flip when lower or when the line flip came back; a group flip whose members moved
    beyond that radius with a gap below ``grp_polish_gap`` (noise units) is refined again for
    ``polish_iters`` iterations with every robot free, kept when lower and each member's
    own step is below ``_pair_numba.CONVERGED`` of the radius; a single-robot flip that
    moved beyond the radius with a gap in ``[solo_lo, polish_gap)`` is refined the same way
    (every robot free, kept when lower and the robot's own step is below that fraction);
    gscreen (G,): a group whose attachment's margin at the solution is above its entry
    is not flipped (``inf``: always flipped).

    Returns
    -------
    own (B, k) cost of each robot's equations at X; flip_pos (B, k, 2), flip_cost (B, k):
    the refined single-robot flips and their own costs; team0 (B,) the team cost at X;
    team_pos (B, k, 2), team_cost (B,): the refined team flip; grp_pos (B, G, k, 2),
    grp_cost (B, G): the refined group flips; blocks (B, k, 6): each robot's own 2x2
    block of ``J^T WN J`` [hxx, hxy, hyy], gradient [gx, gy] and number of measured
    equations at X; unit_blocks (B, k, 3): the block with unit weights W; unit0 (B,): the
    team cost at X with the unit weights W.

    Notes
    -----
    At the solution each equation's distance is computed once (``hypot``: most of the
    work) and shared by both of its robots and the team costs; positions are read from
    a node array ``[anchors; robots]`` in the loops (no helper call per equation). The
    sums are those of the straightforward per-robot loops, in the same order.
    """
    B, k = X.shape[0], X.shape[1]
    a = A.shape[0]
    m = pi.shape[0]
    G = gptr.shape[0] - 1
    own = np.zeros((B, k))
    blocks = np.zeros((B, k, 6))  # [hxx, hxy, hyy, gx, gy] (weights wn) and n_r
    unit_blocks = np.zeros((B, k, 3))  # [hxx, hxy, hyy] with unit weights
    flip_pos = np.zeros((B, k, 2))
    flip_cost = np.zeros((B, k))
    team0 = np.zeros(B)
    unit0 = np.zeros(B)
    team_pos = np.zeros((B, k, 2))
    team_cost = np.zeros(B)
    grp_pos = np.zeros((B, G, k, 2))
    grp_cost = np.zeros((B, G))
    Lmax = 1
    for r in range(k):
        Lmax = max(Lmax, ptr[r + 1] - ptr[r])
    for gi in range(G):
        Lmax = max(Lmax, sptr[gi + 1] - sptr[gi])
    xs = np.empty(Lmax)
    ys = np.empty(Lmax)
    H = np.empty((k, 5))  # the refinements' blocks
    eq = np.empty(m, dtype=np.int64)  # the equations a refinement moves
    ln = np.empty(4)
    p2 = np.empty(2)
    acc = np.empty(6)
    one = np.empty(2)
    pout = np.empty(3)
    radr = np.empty(k)
    every = np.ones(k, dtype=np.bool_)
    gbest = np.empty((k, 2))
    best = np.empty((k, 2))
    move = np.zeros(k, dtype=np.bool_)
    NX = np.empty((a + k, 2))  # the nodes at the solution
    NY = np.empty((a + k, 2))  # the nodes of a flip being refined
    NX[:a] = A
    NY[:a] = A
    dist0 = np.zeros(m)
    term0 = np.zeros(m)
    for b in range(B):
        Xb = X[b]
        d = D[b]
        wn = WN[b]
        wu = W[b]
        NX[a:] = Xb
        # each equation's distance and team-cost term at the solution
        t0 = 0.0
        t1 = 0.0
        for s in range(m):
            w = wn[s]
            w1 = wu[s]
            if w == 0.0 and w1 == 0.0:
                continue
            i = pi[s]
            j = pj[s]
            dist0[s] = dist2d(NX[i, 0] - NX[j, 0], NX[i, 1] - NX[j, 1])
            res = dist0[s] - d[s]
            if w != 0.0:
                term0[s] = w * res * res
                t0 += term0[s]
            if w1 != 0.0:
                t1 += w1 * res * res
        team0[b] = t0
        unit0[b] = t1
        unit_b = 1.0  # the noise variance unit of WN (with sigma: WN = W / sigma^2)
        if not have_sigma:
            nloc = 0
            for r in range(k):
                if not unloc[b, r]:
                    nloc += 1
            n_meas = 0
            for s in range(m):
                if wu[s] != 0.0:
                    n_meas += 1
            unit_b = max(t1 / max(n_meas - 2 * nloc, 1), unit_floor)
        # each robot's own sums at the solution; the single-robot flips, partners held
        for r in range(k):
            px = Xb[r, 0]
            py = Xb[r, 1]
            for e in range(6):
                acc[e] = 0.0
            uxx = 0.0
            uxy = 0.0
            uyy = 0.0
            n = 0
            for li in range(ptr[r], ptr[r + 1]):
                s = eqs[li]
                w = wn[s]
                w1 = wu[s]
                if w == 0.0 and w1 == 0.0:
                    continue
                q = parts[li]
                qx = NX[q, 0]
                qy = NX[q, 1]
                vx = px - qx
                vy = py - qy
                dist = dist0[s]  # = hypot(vx, vy): the equation's distance
                dd = max(dist, tiny)
                ux = vx / dd
                uy = vy / dd
                if w != 0.0:
                    xs[n] = qx
                    ys[n] = qy
                    n += 1
                    res = dist - d[s]
                    acc[0] += w * ux * ux
                    acc[1] += w * ux * uy
                    acc[2] += w * uy * uy
                    acc[3] += w * res * ux
                    acc[4] += w * res * uy
                    acc[5] += w * res * res
                if w1 != 0.0:
                    uxx += w1 * ux * ux
                    uxy += w1 * ux * uy
                    uyy += w1 * uy * uy
            own[b, r] = acc[5]
            for e in range(5):
                blocks[b, r, e] = acc[e]
            blocks[b, r, 5] = n
            unit_blocks[b, r, 0] = uxx
            unit_blocks[b, r, 1] = uxy
            unit_blocks[b, r, 2] = uyy
            bx, by, bc = px, py, acc[5]  # well-spread partners: no mirror basin
            margin = _fit_line(xs, ys, n, ln, solo_screen)
            paired = 3 <= n <= pair_max and margin <= pair_screen
            if margin <= screen or (margin <= solo_screen and not paired):
                _reflect_line(px, py, ln[0], ln[1], ln[2], ln[3], p2)
                _own(r, p2[0], p2[1], NX, ptr, eqs, parts, d, wn, tiny, acc)
                bx, by, bc = p2[0], p2[1], acc[5]
                for _ in range(iters):
                    _step(acc, one)
                    p2[0] += one[0]
                    p2[1] += one[1]
                    _own(r, p2[0], p2[1], NX, ptr, eqs, parts, d, wn, tiny, acc)
                    if acc[5] < bc:
                        done = bc - acc[5] <= _SETTLED * bc
                        bx, by, bc = p2[0], p2[1], acc[5]
                        if done:
                            break
            # "the same position": within same_noise of its own standard deviations
            hxx, hxy, hyy = blocks[b, r, 0], blocks[b, r, 1], blocks[b, r, 2]
            lmin = 0.5 * (hxx + hyy) - math.sqrt(0.25 * (hxx - hyy) ** 2 + hxy * hxy)
            rad = max(same_noise * math.sqrt(unit_b / lmin), floor) if lmin > 0.0 else math.inf
            radr[r] = rad
            if paired and not unloc[b, r] and lmin > 0.0:
                # the reflections across each pair of partners' line (_pair_numba)
                pair_flip(r, px, py, xs, ys, n, NX, ptr, eqs, parts, d, wn, tiny,
                          pair_iters, rad, acc, one, pout)
                if pout[2] < math.inf and (
                        pout[2] < bc or dist2d(bx - px, by - py) <= rad):
                    bx, by, bc = pout[0], pout[1], pout[2]
            gap_r = (bc - own[b, r]) / unit_b
            if (solo_lo <= gap_r < polish_gap and not unloc[b, r]
                    and dist2d(bx - px, by - py) > rad):
                # every robot freed: the robot's other minimum moves its partners too
                NY[a:] = Xb
                NY[a + r, 0] = bx
                NY[a + r, 1] = by
                c2 = _jacobi(NY, every, a, d, wn, pi, pj, polish_iters, tiny, best, H, eq, one,
                             term0)
                if c2 - t0 < bc - own[b, r]:
                    NY[a:] = best
                    _own(r, best[r, 0], best[r, 1], NY, ptr, eqs, parts, d, wn, tiny, acc)
                    _step(acc, one)
                    if dist2d(one[0], one[1]) <= PAIR_CONVERGED * rad:
                        bx, by, bc = best[r, 0], best[r, 1], own[b, r] + (c2 - t0)
            flip_pos[b, r, 0] = bx
            flip_pos[b, r, 1] = by
            flip_cost[b, r] = bc
        # the whole team across the given line
        if line_margin[b] > screen:
            team_pos[b] = Xb
            team_cost[b] = team0[b]
        else:
            for r in range(k):
                _reflect_line(Xb[r, 0], Xb[r, 1], line[b, 0], line[b, 1], line[b, 2],
                              line[b, 3], p2)
                NY[a + r, 0] = p2[0]
                NY[a + r, 1] = p2[1]
                move[r] = True
            team_cost[b] = _jacobi(NY, move, a, d, wn, pi, pj,
                                   iters, tiny, best, H, eq, one, term0)
            team_pos[b] = best
        # the groups across their attachment nodes' line; a 3-node attachment also
        # across each pair of its nodes' line (the lowest-cost distinct result is kept)
        for gi in range(G):
            n = 0
            for li in range(sptr[gi], sptr[gi + 1]):
                q = snodes[li]
                xs[n] = NX[q, 0]
                ys[n] = NX[q, 1]
                n += 1
            if gscreen[gi] < np.inf and _fit_line(xs, ys, n, ln, gscreen[gi]) > gscreen[gi]:
                grp_cost[b, gi] = t0  # screened at the solution: no alternative
                grp_pos[b, gi] = Xb
                continue
            move[:] = False
            for li in range(gptr[gi], gptr[gi + 1]):
                move[grob[li]] = True
            distinct = False
            for line_i in range(4 if n == 3 else 1):
                if line_i == 0:
                    _fit_line(xs, ys, n, ln, np.inf)  # groups are few: always refined
                else:
                    i, j = (0, 0, 1)[line_i - 1], (1, 2, 2)[line_i - 1]
                    ex, ey = xs[j] - xs[i], ys[j] - ys[i]
                    ln_len = dist2d(ex, ey)
                    if ln_len <= tiny:
                        continue
                    ln[0], ln[1], ln[2], ln[3] = xs[i], ys[i], ex / ln_len, ey / ln_len
                NY[a:] = Xb
                for li in range(gptr[gi], gptr[gi + 1]):
                    r = grob[li]
                    _reflect_line(Xb[r, 0], Xb[r, 1], ln[0], ln[1], ln[2], ln[3], p2)
                    NY[a + r, 0] = p2[0]
                    NY[a + r, 1] = p2[1]
                c = _jacobi(NY, move, a, d, wn, pi, pj, iters, tiny, best, H, eq,
                            one, term0)
                far = False
                for li in range(gptr[gi], gptr[gi + 1]):
                    r = grob[li]
                    if dist2d(best[r, 0] - Xb[r, 0], best[r, 1] - Xb[r, 1]) > radr[r]:
                        far = True
                if far and (c - t0) / unit_b < grp_polish_gap:
                    # every robot freed: the group's minimum moves its neighbours too;
                    # kept when lower and a minimum (each member's own step < 0.025 rad)
                    NY[a:] = best
                    gbest[:, :] = best
                    ok = False
                    c_prev = c
                    for _round in range(POLISH_ROUNDS):
                        c2 = _jacobi(NY, every, a, d, wn, pi, pj, polish_iters, tiny, best,
                                     H, eq, one, term0)
                        NY[a:] = best
                        if not c2 < c_prev:
                            ok = False
                            break
                        ok = True
                        for li in range(gptr[gi], gptr[gi + 1]):
                            r = grob[li]
                            _own(r, best[r, 0], best[r, 1], NY, ptr, eqs, parts, d, wn, tiny,
                                 acc)
                            _step(acc, one)
                            if not dist2d(one[0], one[1]) <= PAIR_CONVERGED * radr[r]:
                                ok = False
                        if ok or not (c2 - t0) / unit_b < ROUND_GAP * solo_lo:
                            break  # converged, or too far above the solution to matter
                        c_prev = c2
                    if ok or (c2 - t0) / unit_b < solo_lo:
                        # a minimum, or a configuration within the flip threshold already:
                        # the descent from it can only end lower (docs/paper-notes.md L23)
                        c = c2
                    else:
                        best[:, :] = gbest
                if line_i == 0 or (far and (not distinct or c < grp_cost[b, gi])):
                    grp_cost[b, gi] = c
                    grp_pos[b, gi] = best
                    distinct = far
    return (own, flip_pos, flip_cost, team0, team_pos, team_cost, grp_pos, grp_cost, blocks,
            unit_blocks, unit0)
