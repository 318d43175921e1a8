# mypy: allow-untyped-defs
"""Compiled (numba) per-solve structure tests and geometry of the sparse/iterative paths.

The numbers of :mod:`coopdiag.cooperation._loc_structure`'s tests, computed in one pass
over the equations instead of ``scipy.sparse`` products and graph calls rebuilt at every
solve (the measured set changes from one ranging instant to the next as robots move in
and out of range, so a cache keyed on it would rarely hit):

* :func:`degrees`: distinct measured partners per robot (the measured distinct edges);
* :func:`disconnected`: robots without a measured path to an anchor (union–find over the
  nodes, the anchors joined);
* :func:`hanging_on_two`: robots of a group whose measured ranges to the rest go to at
  most 2 nodes (an exact mirror), by one depth-first search per removed node;
* :func:`measured_anchors`: the anchors with a measured range in each problem;
* :func:`gather_geometry`: the pair vectors and distances ``sqrt(dx^2 + dy^2)``;
* :func:`flat_blocks`: each robot's 2x2 block of ``J^T W J`` summed in the order of
  ``numpy.bincount`` over the equations where the robot is the first node, then over
  those where it is the second (the numbers of the numpy formulation, bit for bit).

Every result is the same number as the numpy/scipy formulation (pinned by
``tests/cooperation/test_structure_numba.py`` against it).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def degrees(measured, edge_of_pair, edges, a, k):  # pragma: no cover
    """Distinct measured partners per robot, (B, k) int64.

    ``edge_of_pair`` (m,): the distinct undirected edge of each pair; ``edges`` (E, 2)
    its nodes.
    """
    B, m = measured.shape
    E = edges.shape[0]
    deg = np.zeros((B, k), dtype=np.int64)
    ok = np.zeros(E, dtype=np.bool_)
    for b in range(B):
        ok[:] = False
        for s in range(m):
            if measured[b, s]:
                ok[edge_of_pair[s]] = True
        for e in range(E):
            if ok[e]:
                for c in range(2):
                    q = edges[e, c]
                    if q >= a:
                        deg[b, q - a] += 1
    return deg


@njit(cache=True, inline="always")
def _margin3(x0, y0, x1, y1, x2, y2):  # pragma: no cover
    """Collinearity margin sqrt(lambda_min / lambda_max) of 3 points' scatter."""
    cx = (x0 + x1 + x2) / 3.0
    cy = (y0 + y1 + y2) / 3.0
    sxx = (x0 - cx) ** 2 + (x1 - cx) ** 2 + (x2 - cx) ** 2
    syy = (y0 - cy) ** 2 + (y1 - cy) ** 2 + (y2 - cy) ** 2
    sxy = (x0 - cx) * (y0 - cy) + (x1 - cx) * (y1 - cy) + (x2 - cx) * (y2 - cy)
    half = 0.5 * (sxx + syy)
    root = math.sqrt(max(0.25 * (sxx - syy) ** 2 + sxy * sxy, 0.0))
    lmax = half + root
    return math.sqrt(max(half - root, 0.0) / lmax) if lmax > 0.0 else 0.0


@njit(cache=True)
def _cut_dfs(n, ptr, tgt, eid, anc, rm, rma, seen, disc, low, it, up, stack, order, mark,
             test, p, pos, ok, near):  # pragma: no cover
    """Depth-first search from node 0 (the anchors joined) without the nodes ``rm``
    (bool, n) and the edges of the anchors ``rma`` (bool, a): ``seen`` the nodes reached.
    At every robot node ``par`` whose removal cuts a subtree off (an articulation point,
    Tarjan's low points): without ``test`` the subtree -> ``mark``; with ``test`` only
    when ``par`` is localizable (``ok[par - 1]``) and it lies with the two points ``p``
    (4,: x0, y0, x1, y1) on a line, margin below ``near`` (``pos`` (n, 2) the robot nodes'
    positions)."""
    for q in range(n):
        seen[q] = False
    seen[0] = True
    disc[0] = 0
    low[0] = 0
    it[0] = ptr[0]
    up[0] = -1
    order[0] = 0
    count = 1
    top = 0
    stack[0] = 0
    while top >= 0:
        q = stack[top]
        advanced = False
        while it[q] < ptr[q + 1]:
            e = it[q]
            it[q] += 1
            t = tgt[e]
            if rm[t] or (anc[e] >= 0 and rma[anc[e]]):
                continue
            if eid[e] == up[q]:
                continue  # the edge we came by (a parallel edge is another edge)
            if seen[t]:
                low[q] = min(low[q], disc[t])
                continue
            seen[t] = True
            disc[t] = count
            low[t] = count
            order[count] = t
            count += 1
            it[t] = ptr[t]
            up[t] = eid[e]
            top += 1
            stack[top] = t
            advanced = True
            break
        if advanced:
            continue
        top -= 1
        if top >= 0:
            par = stack[top]
            low[par] = min(low[par], low[q])
            if par != 0 and low[q] >= disc[par]:
                # removing robot node par cuts q's subtree off: the nodes discovered since
                # q (q is finishing, so every one of them is its descendant)
                if test and not (ok[par - 1] and _margin3(
                        p[0], p[1], p[2], p[3], pos[par, 0], pos[par, 1]) < near):
                    continue
                for i in range(disc[q], count):
                    mark[order[i]] = True
    return count


@njit(cache=True)
def _measured_graph(measured_b, pi, pj, a, n, ptr, tgt, eid, anc, fill):  # pragma: no cover
    """The measured ranges as a CSR graph: node 0 the anchors joined, robot r node 1 + r;
    ``anc`` the anchor of an edge to node 0 (else -1), ``eid`` its range."""
    m = pi.shape[0]
    ptr[:] = 0
    for s in range(m):
        if measured_b[s] and (pi[s] >= a or pj[s] >= a):
            ptr[(0 if pi[s] < a else pi[s] - a + 1) + 1] += 1
            ptr[(0 if pj[s] < a else pj[s] - a + 1) + 1] += 1
    for q in range(n):
        ptr[q + 1] += ptr[q]
        fill[q] = ptr[q]
    for s in range(m):
        if measured_b[s] and (pi[s] >= a or pj[s] >= a):
            x = 0 if pi[s] < a else pi[s] - a + 1
            y = 0 if pj[s] < a else pj[s] - a + 1
            an = pi[s] if pi[s] < a else (pj[s] if pj[s] < a else -1)
            tgt[fill[x]] = y
            eid[fill[x]] = s
            anc[fill[x]] = an
            fill[x] += 1
            tgt[fill[y]] = x
            eid[fill[y]] = s
            anc[fill[y]] = an
            fill[y] += 1


@njit(cache=True)
def _graph_work(n, m, a):  # pragma: no cover
    """Work arrays of :func:`_measured_graph` and :func:`_cut_dfs` (n nodes, m ranges)."""
    ptr = np.zeros(n + 1, dtype=np.int64)
    tgt = np.empty(2 * m, dtype=np.int64)
    eid = np.empty(2 * m, dtype=np.int64)
    anc = np.empty(2 * m, dtype=np.int64)
    fill = np.empty(n, dtype=np.int64)
    rm = np.zeros(n, dtype=np.bool_)
    rma = np.zeros(max(a, 1), dtype=np.bool_)
    seen = np.zeros(n, dtype=np.bool_)
    mark = np.zeros(n, dtype=np.bool_)
    disc = np.zeros(n, dtype=np.int64)
    low = np.zeros(n, dtype=np.int64)
    it = np.zeros(n, dtype=np.int64)
    up = np.zeros(n, dtype=np.int64)
    stack = np.zeros(n, dtype=np.int64)
    order = np.zeros(n, dtype=np.int64)
    return (ptr, tgt, eid, anc, fill, rm, rma, seen, mark, disc, low, it, up, stack,
            order)


@njit(cache=True)
def _on_two_anchors(n, ptr, tgt, anc, base, flag, comp, first, second, stack
                    ):  # pragma: no cover
    """Flag the robots cut off the anchors when some 2 anchors are removed (in place).

    With the 2 anchors ``x, y`` removed a robot loses every path to the other anchors
    exactly when no robot of its robot-robot component ranges to an anchor other than
    ``x`` or ``y``: the components (one pass) whose ranged anchors are at most 2 distinct
    ones. ``O(n + m)`` instead of a search per pair of anchors (``a^2 / 2`` of them).
    """
    comp[:] = -1
    for s0 in range(1, n):
        if comp[s0] >= 0:
            continue
        comp[s0] = s0
        first[s0] = -1
        second[s0] = -1
        many = False
        top = 0
        stack[top] = s0
        top += 1
        while top > 0:
            top -= 1
            u = stack[top]
            for e in range(ptr[u], ptr[u + 1]):
                w = tgt[e]
                if w == 0:  # a range to an anchor: count the distinct ones
                    x = anc[e]
                    if first[s0] < 0 or first[s0] == x:
                        first[s0] = x
                    elif second[s0] < 0 or second[s0] == x:
                        second[s0] = x
                    else:
                        many = True
                elif comp[w] < 0:
                    comp[w] = s0
                    stack[top] = w
                    top += 1
        if many:
            first[s0] = -2  # 3 or more anchors: no pair of them cuts it off
    for q in range(1, n):
        if base[q] and first[comp[q]] >= 0 and second[comp[q]] >= 0:
            flag[q] = True


@njit(cache=True)
def hanging_on_two(measured, pi, pj, a, k):  # pragma: no cover
    """Robots of a group hanging on at most 2 nodes under the measured ranges, (B, k) bool.

    For every node pair ``{u, v}`` (not both of 2 anchors: the team-wide flip), the robots
    reached from the anchors (joined) before and not after removing ``u`` and ``v`` form
    groups whose only measured ranges to the rest go to ``u`` or ``v``: reflected across
    the line of ``u`` and ``v`` they keep every measured range (an exact mirror, docs/
    paper-notes.md L14), or they turn about one of them. Robots with 2 measured partners
    are among them. One depth-first search per removed robot or anchor finds the second
    node of every pair as an articulation point (Tarjan), pairs of anchors by the
    robot-robot components' ranged anchors (:func:`_on_two_anchors`): ``O((k + a) (n +
    m))`` per problem.
    """
    B, m = measured.shape
    n = k + 1  # node 0: the anchors joined; robot r: node 1 + r
    out = np.zeros((B, k), dtype=np.bool_)
    (ptr, tgt, eid, anc, fill, rm, rma, seen, mark, disc, low, it, up, stack,
     order) = _graph_work(n, m, a)
    flag = np.zeros(n, dtype=np.bool_)
    base = np.zeros(n, dtype=np.bool_)
    comp = np.empty(n, dtype=np.int64)
    first = np.empty(n, dtype=np.int64)
    second = np.empty(n, dtype=np.int64)
    no_pos = np.zeros((1, 2))
    no_ok = np.zeros(1, dtype=np.bool_)
    p = np.zeros(4)
    for b in range(B):
        _measured_graph(measured[b], pi, pj, a, n, ptr, tgt, eid, anc, fill)
        rm[:] = False
        rma[:] = False
        mark[:] = False
        _cut_dfs(n, ptr, tgt, eid, anc, rm, rma, seen, disc, low, it, up, stack, order,
                 mark, False, p, no_pos, no_ok, 0.0)
        base[:] = seen
        flag[:] = mark  # hanging on one robot
        for v in range(1, n):  # a robot removed, then any other robot (or none)
            if not base[v]:
                continue
            rm[v] = True
            mark[:] = False
            _cut_dfs(n, ptr, tgt, eid, anc, rm, rma, seen, disc, low, it, up, stack, order,
                 mark, False, p, no_pos, no_ok, 0.0)
            rm[v] = False
            for q in range(1, n):
                if q != v and base[q] and (mark[q] or not seen[q]):
                    flag[q] = True
        for x in range(a):  # an anchor removed, then any robot (or none)
            rma[x] = True
            mark[:] = False
            _cut_dfs(n, ptr, tgt, eid, anc, rm, rma, seen, disc, low, it, up, stack, order,
                 mark, False, p, no_pos, no_ok, 0.0)
            for q in range(1, n):
                if base[q] and (mark[q] or not seen[q]):
                    flag[q] = True
            rma[x] = False
        if a > 2:  # two anchors removed (with 2 anchors: the team flip, tested apart)
            _on_two_anchors(n, ptr, tgt, anc, base, flag, comp, first, second, stack)
        for r in range(k):
            out[b, r] = flag[r + 1]
    return out


@njit(cache=True)
def collinear_cuts(measured, pi, pj, a, k, nodes, ok, near):  # pragma: no cover
    """Robots of a group attached through 3 nearly collinear nodes, (B, k) bool.

    ``nodes`` (B, a + k, 2): the anchors, then the solution; ``ok`` (B, k) the localizable
    robots (a robot's position counts only then); ``near``: the margin below which 3 nodes
    are on a line (the group reflected across it keeps its ranges to them, nearly). For
    every pair of removed nodes (robots or anchors) the third node of each 3-node cut is
    an articulation point of the rest (:func:`_cut_dfs`); 3 anchors are removed together.
    ``O((k + a)^2 (n + m))`` per problem.
    """
    B, m = measured.shape
    n = k + 1
    out = np.zeros((B, k), dtype=np.bool_)
    (ptr, tgt, eid, anc, fill, rm, rma, seen, mark, disc, low, it, up, stack,
     order) = _graph_work(n, m, a)
    base = np.zeros(n, dtype=np.bool_)
    pos = np.zeros((n, 2))
    p = np.zeros(4)
    nt = k + a  # removable: robots 0..k-1, then anchors
    for b in range(B):
        _measured_graph(measured[b], pi, pj, a, n, ptr, tgt, eid, anc, fill)
        for r in range(k):
            pos[r + 1, 0] = nodes[b, a + r, 0]
            pos[r + 1, 1] = nodes[b, a + r, 1]
        rm[:] = False
        rma[:] = False
        _cut_dfs(n, ptr, tgt, eid, anc, rm, rma, seen, disc, low, it, up, stack, order,
                 mark, False, p, pos, ok[b], near)
        base[:] = seen
        for i in range(nt):
            if i < k and not (ok[b, i] and base[i + 1]):
                continue
            for j in range(i + 1, nt):
                if j < k and not (ok[b, j] and base[j + 1]):
                    continue
                if i >= k and a == 2:
                    continue  # both anchors removed: nothing left to reach
                for t, q in ((0, i), (2, j)):
                    if q < k:
                        p[t] = nodes[b, a + q, 0]
                        p[t + 1] = nodes[b, a + q, 1]
                    else:
                        p[t] = nodes[b, q - k, 0]
                        p[t + 1] = nodes[b, q - k, 1]
                # a third node on the line of these two is needed: most pairs have none
                line = False
                for r in range(k):
                    if r != i and r != j and ok[b, r] and _margin3(
                            p[0], p[1], p[2], p[3], pos[r + 1, 0], pos[r + 1, 1]) < near:
                        line = True
                        break
                if not line:
                    continue
                for q in (i, j):
                    if q < k:
                        rm[q + 1] = True
                    else:
                        rma[q - k] = True
                mark[:] = False
                _cut_dfs(n, ptr, tgt, eid, anc, rm, rma, seen, disc, low, it, up, stack, order,
                 mark, True, p, pos, ok[b], near)
                rm[:] = False
                rma[:] = False
                for q in range(1, n):
                    if base[q] and mark[q]:
                        out[b, q - 1] = True
        for x in range(a):  # three anchors on a line
            for y in range(x + 1, a):
                for z in range(y + 1, a):
                    if a == 3 or _margin3(nodes[b, x, 0], nodes[b, x, 1], nodes[b, y, 0],
                                          nodes[b, y, 1], nodes[b, z, 0],
                                          nodes[b, z, 1]) >= near:
                        continue
                    rma[x] = True
                    rma[y] = True
                    rma[z] = True
                    _cut_dfs(n, ptr, tgt, eid, anc, rm, rma, seen, disc, low, it, up, stack, order,
                 mark, False, p, pos, ok[b], near)
                    rma[:] = False
                    for q in range(1, n):
                        if base[q] and not seen[q]:
                            out[b, q - 1] = True
    return out


@njit(cache=True, inline="always")
def _root(parent, q):  # pragma: no cover
    while parent[q] != q:
        parent[q] = parent[parent[q]]
        q = parent[q]
    return q


@njit(cache=True)
def disconnected(measured, pi, pj, a, k):  # pragma: no cover
    """Robots without a measured path to an anchor, (B, k) bool (anchors joined)."""
    B, m = measured.shape
    n = a + k
    out = np.zeros((B, k), dtype=np.bool_)
    parent = np.empty(n, dtype=np.int64)
    for b in range(B):
        for q in range(n):
            parent[q] = q
        for q in range(1, a):
            parent[q] = 0
        for s in range(m):
            if measured[b, s]:
                x = _root(parent, pi[s])
                y = _root(parent, pj[s])
                if x != y:
                    parent[max(x, y)] = min(x, y)
        r0 = _root(parent, 0)
        for r in range(k):
            out[b, r] = _root(parent, a + r) != r0
    return out


@njit(cache=True)
def measured_anchors(W, anchor_eqs, anchor_of_eq, a):  # pragma: no cover
    """(B, a) bool: anchor ``anchor_of_eq[e]`` is measured where ``W[b, anchor_eqs[e]] > 0``."""
    B = W.shape[0]
    out = np.zeros((B, a), dtype=np.bool_)
    for b in range(B):
        for e in range(anchor_eqs.shape[0]):
            if W[b, anchor_eqs[e]] > 0.0:
                out[b, anchor_of_eq[e]] = True
    return out


@njit(cache=True)
def gather_geometry(A, X, pi, pj, diff, dist):  # pragma: no cover
    """``p_i - p_j`` -> diff (B, m, 2) and ``sqrt(dx^2 + dy^2)`` -> dist (B, m)."""
    B, k = X.shape[0], X.shape[1]
    a = A.shape[0]
    m = pi.shape[0]
    N = np.empty((a + k, 2))
    N[:a] = A
    for b in range(B):
        N[a:] = X[b]
        for s in range(m):
            i = pi[s]
            j = pj[s]
            dx = N[i, 0] - N[j, 0]
            dy = N[i, 1] - N[j, 1]
            diff[b, s, 0] = dx
            diff[b, s, 1] = dy
            dist[b, s] = math.sqrt(dx * dx + dy * dy)


@njit(cache=True)
def flat_blocks(u, W, ri0, ri1, k, null_rtol):  # pragma: no cover
    """Robots whose 2x2 block of ``J^T W J`` is singular, (B, k) bool (module notes)."""
    B, m = W.shape
    first = np.zeros((B, k, 3))  # sums over the equations where the robot is node i
    second = np.zeros((B, k, 3))  # ... node j
    for b in range(B):
        for s in range(m):
            w = W[b, s]
            ux = u[b, s, 0]
            uy = u[b, s, 1]
            xx = w * ux * ux
            xy = w * ux * uy
            yy = w * uy * uy
            r = ri0[s]
            if r >= 0:
                first[b, r, 0] += xx
                first[b, r, 1] += xy
                first[b, r, 2] += yy
            r = ri1[s]
            if r >= 0:
                second[b, r, 0] += xx
                second[b, r, 1] += xy
                second[b, r, 2] += yy
    out = np.zeros((B, k), dtype=np.bool_)
    for b in range(B):
        for r in range(k):
            hxx = first[b, r, 0] + second[b, r, 0]
            hxy = first[b, r, 1] + second[b, r, 1]
            hyy = first[b, r, 2] + second[b, r, 2]
            lam_max = 0.5 * (hxx + hyy) + math.sqrt(0.25 * (hxx - hyy) ** 2 + hxy * hxy)
            det = hxx * hyy - hxy * hxy
            out[b, r] = det <= null_rtol * lam_max * lam_max
    return out
