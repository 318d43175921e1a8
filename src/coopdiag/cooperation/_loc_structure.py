"""The structure of a localization problem: static checks, index arrays, geometry.

Built once per :class:`~coopdiag.cooperation.localization.LocalizationProblem`
(:func:`check_structure`, :func:`index_arrays`), used at every solve: the differences and
distances of the range equations (:func:`geometry`), the Jacobian directions with the
coincident-node rule (:func:`units`), the dense and sparse Jacobians, and the per-batch
structural tests under dropouts (:func:`degrees`, :func:`disconnected`,
:func:`flat_blocks`). Conventions: module notes of
:mod:`coopdiag.cooperation.localization`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from coopdiag.analysis.localizability import (
    NEAR_COLLINEAR,
    generic_positions,
    null_space_robots,
    range_jacobian,
    robot_name,
    structural_problems,
)
from coopdiag.analysis.mirror_groups import TWO_CUT_MAX_NODES, two_node_groups
from coopdiag.errors import NotLocalizableError

if TYPE_CHECKING:
    from coopdiag.cooperation.localization import LocalizationProblem

__all__ = [
    "COLLINEAR_CUT_MAX_NODES",
    "EXACT_CHUNK_BYTES",
    "EXACT_DOP_MAX_ROBOTS",
    "NULL_RTOL",
    "STATIC_RANK_MAX_ROBOTS",
    "check_structure",
    "collinear_attachments",
    "degrees",
    "dense_jacobian",
    "disconnected",
    "flat_blocks",
    "flexible",
    "geometry",
    "hanging",
    "index_arrays",
    "localizability_at",
    "sparse_covariance",
    "sparse_jacobian",
    "units",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]

#: Static generic-rank check at set-up only up to this many robots (dense SVD).
STATIC_RANK_MAX_ROBOTS = 200
#: Relative eigenvalue threshold of H = J^T J for the null space (singular values 1e-6).
NULL_RTOL = 1e-12
GOLDEN = math.pi * (3.0 - math.sqrt(5.0))


def check_structure(A: FloatArray, P: IntArray, k: int) -> None:
    """Refuse pairs that cannot determine the robots (NotLocalizableError, names them)."""
    a = A.shape[0]
    m = P.shape[0]
    if m < 2 * k:
        absent = k - np.unique(P[a <= P]).size
        if absent and int(P.max()) == a + k - 1:
            # often one wrong index, which made the robots run up to it
            p = int(np.argmax(P.max(axis=1)))
            raise NotLocalizableError(
                f"pairs: {absent} of the {k} robots appear in no pair; the largest node "
                f"index is {int(P.max())}, in pair {p} = {P[p].tolist()}, and without "
                f"n_robots the robots run up to it: check that index or pass n_robots "
                f"({k} robots need at least {2 * k} range equations, received {m})"
            )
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


def index_arrays(A: FloatArray, P: IntArray, k: int, dense: bool) -> dict[str, Any]:
    """The precomputed index data of a problem, by attribute name.

    ``_idx`` (index arrays by name; ``edges`` the distinct undirected edges and
    ``edge_of_pair`` each pair's, for the dynamic degrees), ``_end_inc`` (robot endpoints
    of the pairs), ``_dense_G`` (the signed robot incidence (m, k); (0, k) unless
    ``dense``), ``_dense_c`` (the anchors' part of ``p_i - p_j``), ``_static_ambiguous``
    and ``scale`` (the anchors' spread; 1 if they coincide).
    """
    a = A.shape[0]
    m = P.shape[0]
    rows = np.arange(m)
    isr0 = P[:, 0] >= a
    isr1 = P[:, 1] >= a
    # undirected distinct edges, for the dynamic degree of each robot
    und = np.sort(P, axis=1)
    uniq, edge_of_pair = np.unique(und, axis=0, return_inverse=True)
    idx = {
        "i": np.ascontiguousarray(P[:, 0]),
        "j": np.ascontiguousarray(P[:, 1]),
        "r0": rows[isr0],
        "c0": P[isr0, 0] - a,
        "r1": rows[isr1],
        "c1": P[isr1, 1] - a,
        "edge_of_pair": edge_of_pair.reshape(-1).astype(np.intp),
        "ri0": np.where(isr0, P[:, 0] - a, -1).astype(np.int64),
        "ri1": np.where(isr1, P[:, 1] - a, -1).astype(np.int64),
        "edges": uniq,
    }
    spread = float(np.max(np.ptp(A, axis=0)))
    # the signed robot incidence (m, k), dense: only for the dense solvers (O(m k))
    G = _incidence(idx, m, k) if dense else np.zeros((0, k))
    c = np.zeros((m, 2))
    c[~isr0] += A[P[~isr0, 0]]
    c[~isr1] -= A[P[~isr1, 1]]
    static_deg = np.bincount(uniq.ravel(), minlength=a + k)[a:]
    # robot endpoints of the pairs, for the multilateration start
    end_s = np.concatenate([rows[isr0], rows[isr1]])
    end_r = np.concatenate([P[isr0, 0] - a, P[isr1, 1] - a])
    end_p = np.concatenate([P[isr0, 1], P[isr1, 0]])
    idx["end_s"], idx["end_r"], idx["end_p"] = end_s, end_r, end_p
    end_inc = sp.csr_matrix(
        (np.ones(end_s.size), (end_r, np.arange(end_s.size))), shape=(k, end_s.size)
    )
    return {
        "_idx": idx, "_end_inc": end_inc, "_dense_G": G,
        "_dense_c": c, "_static_ambiguous": static_ambiguous(a, k, P, static_deg),
        "scale": spread if spread > 0 else 1.0,  # the floors scale with the layout
    }


def _incidence(idx: dict[str, Any], m: int, k: int) -> FloatArray:
    """The signed robot incidence (m, k) of the pairs: +1 first end, -1 second end."""
    G = np.zeros((m, k))
    G[idx["r0"], idx["c0"]] += 1.0
    G[idx["r1"], idx["c1"]] -= 1.0
    return G


def static_ambiguous(a: int, k: int, P: IntArray, deg: NDArray[np.int_]) -> BoolArray:
    """Robots with an exact mirror in every solve, (k,) bool: structurally ambiguous.

    A robot with 2 distinct range partners (``deg``), and every robot of a group attached
    to the rest of the network through 2 nodes (:func:`coopdiag.analysis.mirror_groups.
    two_node_groups`; docs/paper-notes.md L14): the reflection across the line of the 2
    nodes preserves every range whatever the positions. Above
    :data:`~coopdiag.analysis.mirror_groups.TWO_CUT_MAX_NODES` nodes (networkx's search
    not run) the compiled search of :func:`hanging` on the full network finds the same
    robots (docs/paper-notes.md L18).
    """
    amb = np.asarray(deg == 2, dtype=bool)
    groups = two_node_groups(a, k, P)
    if groups is None:  # above TWO_CUT_MAX_NODES: the compiled search, once at set-up
        from coopdiag.cooperation import _structure_numba

        every = np.ones((1, P.shape[0]), dtype=np.bool_)
        amb |= np.asarray(_structure_numba.hanging_on_two(
            every, np.ascontiguousarray(P[:, 0], dtype=np.int64),
            np.ascontiguousarray(P[:, 1], dtype=np.int64), a, k)[0], dtype=bool)
        return amb
    for C, _ in groups:  # set-up, over the groups
        amb[C] = True
    return amb


def geometry(problem: LocalizationProblem, X: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Differences ``p_i - p_j`` (B, m, 2) and distances (B, m) for positions X (B, k, 2)."""
    if problem._dense_G.size:
        # p_i - p_j = c + G X with the signed robot incidence G (m, k)
        diff = problem._dense_c + problem._dense_G @ X
        return diff, np.hypot(diff[..., 0], diff[..., 1])
    from coopdiag.cooperation import _structure_numba

    B, m = X.shape[0], problem.n_equations
    diff = np.empty((B, m, 2))
    dist = np.empty((B, m))
    _structure_numba.gather_geometry(problem.anchors, np.ascontiguousarray(X),
                                     problem._idx["i"], problem._idx["j"], diff, dist)
    return diff, dist


def units(problem: LocalizationProblem, diff: FloatArray, dist: FloatArray) -> FloatArray:
    """Unit directions of the range Jacobian; a fixed direction for coincident nodes."""
    tiny = 1e-12 * problem.scale
    if dist.min() <= tiny:
        close = dist <= tiny
        b, s = np.nonzero(close)
        ang = s * GOLDEN
        safe = np.where(close, 1.0, dist)
        u = diff / safe[..., None]
        u[b, s, 0] = np.cos(ang)
        u[b, s, 1] = np.sin(ang)
        return u
    return diff / dist[..., None]


def dense_jacobian(problem: LocalizationProblem, u: FloatArray) -> FloatArray:
    """The range Jacobians (B, m, 2k) from the directions u (B, m, 2)."""
    return _jacobian(problem._dense_G, u)


def _jacobian(G: FloatArray, u: FloatArray) -> FloatArray:
    """The range Jacobians (B, m, 2k) from the signed robot incidence G (m, k) and u."""
    B, m = u.shape[:2]
    J = G[None, :, :, None] * u[:, :, None, :]
    return J.reshape(B, m, 2 * G.shape[1])


def _eig_inverse(J: FloatArray, W: FloatArray, unloc: BoolArray
                 ) -> tuple[FloatArray, FloatArray]:
    """Eigenvectors and inverted eigenvalues of ``H = J^T W J`` (B, 2k, 2k), (B, 2k).

    The numerical null space (eigenvalues below :data:`NULL_RTOL` times the largest) is
    left out of the inverse (0) and makes the robots with a component in it
    unlocalizable (``unloc`` (B, k), in place).
    """
    evals, evecs = np.linalg.eigh((J * W[..., None]).transpose(0, 2, 1) @ J)
    small = evals <= NULL_RTOL * evals[:, -1:] + 1e-300  # (B, 2k)
    if small.any():
        nullw = np.sum((evecs**2) * small[:, None, :], axis=2)
        unloc |= nullw.reshape(J.shape[0], -1, 2).sum(-1) > 1e-6
    inv = np.where(small, 0.0, 1.0 / np.where(small, 1.0, evals))
    return evecs, inv


def sparse_jacobian(problem: LocalizationProblem, u: FloatArray) -> sp.csr_matrix:
    """The block-diagonal range Jacobian (B m, B 2k) of the batch."""
    B, m = u.shape[:2]
    n = 2 * problem.n_robots
    idx = problem._idx
    r0, c0, r1, c1 = idx["r0"], idx["c0"], idx["r1"], idx["c1"]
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


def flat_blocks(problem: LocalizationProblem, u: FloatArray, W: FloatArray) -> BoolArray:
    """Robots whose 2x2 diagonal block of ``H = J^T W J`` is singular, (B, k).

    ``lambda_min <= NULL_RTOL * lambda_max`` of ``sum_s w_s u_s u_s^T`` over the robot's
    equations (``lambda_min = det / lambda_max``). A necessary condition of
    localizability only (the dense path's null-space test is complete).
    """
    from coopdiag.cooperation import _structure_numba

    idx = problem._idx
    return np.asarray(_structure_numba.flat_blocks(
        np.ascontiguousarray(u), np.ascontiguousarray(W, dtype=np.float64), idx["ri0"],
        idx["ri1"], problem.n_robots, NULL_RTOL), dtype=bool)


def degrees(problem: LocalizationProblem, measured: BoolArray) -> NDArray[np.int_]:
    """Distinct measured partners per robot, (B, k)."""
    from coopdiag.cooperation import _structure_numba

    idx = problem._idx
    out = _structure_numba.degrees(np.ascontiguousarray(measured, dtype=np.bool_),
                                   idx["edge_of_pair"], idx["edges"], problem.n_anchors,
                                   problem.n_robots)
    return np.asarray(out, dtype=np.int_)


def disconnected(problem: LocalizationProblem, measured: BoolArray) -> BoolArray:
    """Robots without a measured path to an anchor, (B, k) (union-find, compiled)."""
    from coopdiag.cooperation import _structure_numba

    idx = problem._idx
    out = _structure_numba.disconnected(np.ascontiguousarray(measured, dtype=np.bool_),
                                        idx["i"], idx["j"], problem.n_anchors,
                                        problem.n_robots)
    return np.asarray(out, dtype=np.bool_)


def hanging(problem: LocalizationProblem, measured: BoolArray) -> BoolArray:
    """Robots hanging on at most 2 nodes under each problem's measured ranges, (B, k).

    The dropouts' counterpart of :func:`static_ambiguous` (an exact mirror of the
    measured ranges, compiled: :func:`~coopdiag.cooperation._structure_numba.
    hanging_on_two`), searched up to the same network size as the set-up's
    (:data:`coopdiag.analysis.mirror_groups.TWO_CUT_MAX_NODES` nodes; none flagged above).
    """
    from coopdiag.cooperation import _structure_numba

    B, k = measured.shape[0], problem.n_robots
    if problem.n_anchors + k > TWO_CUT_MAX_NODES:
        return np.zeros((B, k), dtype=bool)
    idx = problem._idx
    out = _structure_numba.hanging_on_two(np.ascontiguousarray(measured, dtype=np.bool_),
                                          idx["i"], idx["j"], problem.n_anchors, k)
    return np.asarray(out, dtype=np.bool_)


#: A measured range whose leverage in the generic range Jacobian is above this is a
#: bridge: without it the network flexes (leverage exactly 1 in exact arithmetic).
BRIDGE_LEVERAGE = 1.0 - 1e-8
#: Problems of a batch whose bridges are searched at once (bounds the (B, m, 2k) arrays).
_FLEX_CHUNK = 1024


def flexible(problem: LocalizationProblem, measured: BoolArray) -> BoolArray:
    """Robots that a flex of the measured network moves, (B, k): not redundantly rigid.

    A measured range whose removal leaves the network flexible (its leverage
    ``j_e^T (J^T J)^+ j_e`` in the range Jacobian J at generic positions is 1) lets the
    robots move along the flex ``(J^T J)^+ j_e``; generically the flex reaches a second
    configuration with every range the same (a network that is not redundantly rigid is
    not globally rigid, Hendrickson 1992; with :func:`hanging`'s 3-connectivity this is
    the generic test of Jackson and Jordán 2005), so those robots are ambiguous. The
    robots the flex moves are those with a component above ``1e-6`` of its largest.
    Searched up to :data:`~coopdiag.analysis.mirror_groups.TWO_CUT_MAX_NODES` nodes (none
    flagged above); the fully measured pattern is computed once per problem.
    """
    B, k = measured.shape[0], problem.n_robots
    if problem.n_anchors + k > TWO_CUT_MAX_NODES:
        return np.zeros((B, k), dtype=bool)
    fi = problem._flip_index
    J = fi.get("generic_jacobian")
    if J is None:
        J = range_jacobian(problem.anchors, generic_positions(problem.anchors, k),
                           problem.pairs)
        fi["generic_jacobian"] = J
    if measured.all():
        hit = fi.get("flexible_all")
        if hit is None:
            hit = _flexible(J, np.ones((1, J.shape[0]), dtype=bool), k)[0]
            fi["flexible_all"] = hit
        return np.broadcast_to(hit, (B, k)).copy()
    out = np.zeros((B, k), dtype=bool)
    for c in range(0, B, _FLEX_CHUNK):
        out[c:c + _FLEX_CHUNK] = _flexible(J, measured[c:c + _FLEX_CHUNK], k)
    return out


def _flexible(J: FloatArray, measured: BoolArray, k: int) -> BoolArray:
    """:func:`flexible` for one chunk: J (m, 2k) generic Jacobian, measured (B, m)."""
    Jb = J[None, :, :] * measured[:, :, None]  # (B, m, 2k), unmeasured rows 0
    G = np.matmul(Jb.transpose(0, 2, 1), Jb)
    lam, V = np.linalg.eigh(G)
    keep = lam > 1e-12 * np.maximum(lam[:, -1:], 1e-300)
    inv = np.where(keep, 1.0 / np.where(keep, lam, 1.0), 0.0)
    M = np.matmul(V * inv[:, None, :], V.transpose(0, 2, 1))  # (J^T J)^+, symmetric
    Mj = np.matmul(Jb, M)  # row e: the flex (J^T J)^+ j_e of range e, (B, m, 2k)
    lev = np.sum(Jb * Mj, axis=2)
    bridge = measured & (lev > BRIDGE_LEVERAGE)
    flex = np.abs(Mj).reshape(*Mj.shape[:2], k, 2).max(axis=3)  # (B, m, k)
    big = flex.max(axis=2, keepdims=True)
    moved = (flex > 1e-6 * big) & bridge[:, :, None]
    return np.asarray(moved.any(axis=1), dtype=bool)


#: Networks up to this many nodes get the dropouts' 3-node attachment search.
COLLINEAR_CUT_MAX_NODES = 40


def collinear_attachments(
    problem: LocalizationProblem, measured: BoolArray, X: FloatArray, unloc: BoolArray
) -> BoolArray:
    """Robots of a group attached through 3 nearly collinear nodes at X, (B, k).

    Under dropouts the set-up's flip groups (those of every pair) miss the groups the
    dropouts create; a group whose measured ranges go to 3 nodes on a line (margin below
    :data:`~coopdiag.analysis.localizability.NEAR_COLLINEAR`, the localizability report's
    "near-degenerate") reflects across it keeping them, nearly: ambiguous, as
    ``localizability`` calls such attachments (docs/paper-notes.md L16). Compiled:
    :func:`~coopdiag.cooperation._structure_numba.collinear_cuts`; up to
    :data:`COLLINEAR_CUT_MAX_NODES` nodes (none flagged above: the search costs
    ``O(n^2 (n + m))``, 1-2 ms per problem at 40 nodes, 30 ms at 105).
    """
    from coopdiag.cooperation import _structure_numba

    B, k = measured.shape[0], problem.n_robots
    if problem.n_anchors + k > COLLINEAR_CUT_MAX_NODES:
        return np.zeros((B, k), dtype=bool)
    nodes = np.concatenate([np.broadcast_to(problem.anchors, (B, problem.n_anchors, 2)),
                            np.where(unloc[..., None], 0.0, X)], axis=1)
    ok = ~unloc & np.all(np.isfinite(X), axis=2)
    idx = problem._idx
    out = _structure_numba.collinear_cuts(
        np.ascontiguousarray(measured, dtype=np.bool_), idx["i"], idx["j"],
        problem.n_anchors, k, np.ascontiguousarray(nodes, dtype=np.float64),
        np.ascontiguousarray(ok), NEAR_COLLINEAR)
    return np.asarray(out, dtype=np.bool_)


def sparse_covariance(
    problem: LocalizationProblem, u: FloatArray, W: FloatArray, unloc: BoolArray
) -> FloatArray:
    """``(J^T W J)^{-1}`` per problem (B, 2k, 2k); unlocalizable robots' rows masked out."""
    B = u.shape[0]
    n = 2 * problem.n_robots
    Js = sparse_jacobian(problem, u)
    # block diagonal: scatter its entries into the (B, n, n) blocks (a dense (B n, B n)
    # array would need 8 (B n)^2 bytes: 800 MB for 1000 problems of 5 robots)
    Hs = (Js.T @ (sp.diags(W.ravel()) @ Js)).tocoo()
    Hs.sum_duplicates()
    Hb = np.zeros((B, n, n))
    Hb[Hs.row // n, Hs.row % n, Hs.col % n] = Hs.data
    return _masked_inverse(Hb, unloc)


def _masked_inverse(Hb: FloatArray, unloc: BoolArray) -> FloatArray:
    """``H^{-1}`` per problem (B, n, n, overwritten) over the localizable robots' rows."""
    n = Hb.shape[1]
    cov = np.empty_like(Hb)
    mask2 = np.repeat(unloc, 2, axis=1)
    diag_idx = np.arange(n)
    Hb[mask2[:, :, None] | mask2[:, None, :]] = 0.0
    Hb[:, diag_idx, diag_idx] += mask2
    cov[:] = np.linalg.inv(Hb)
    return cov


def localizability_at(
    problem: LocalizationProblem, u: FloatArray, W: FloatArray, unloc: BoolArray,
    dense: bool, want_cov: bool, Wcov: FloatArray | None = None,
) -> tuple[FloatArray | None, FloatArray | None]:
    """Flag the robots the solution does not determine (in ``unloc``); the covariance.

    ``W`` (B, m) the measured mask; ``Wcov`` (B, m) the solve's per-pair weights
    ``(sigma_ref / sigma_s)^2`` on it, or None (unit weights): the covariance is then
    ``(J^T Wcov J)^{-1}`` (per unit ``sigma_ref^2``), while the null-space test and the
    eigendecomposition returned for the DOP stay those of ``J^T W J`` (docs/paper-notes.md L15).

    Dense: the numerical null space of ``H = J^T W J`` (eigenvalues below ``NULL_RTOL``
    times the largest); the robots' 2x2 blocks of ``H^{-1}`` (B, k, 3) are returned for
    the integrity checks' DOP (:func:`_dop_blocks`). Else the local 2x2-block test
    (:func:`flat_blocks`) and, up to :data:`EXACT_DOP_MAX_ROBOTS` robots, the robots'
    exact 2x2 blocks of ``H^{-1}`` (B, k, 3) for the DOP (:func:`_exact_blocks`).

    Returns
    -------
    covariance : ndarray (B, 2k, 2k) or None
    dop_blocks : ndarray (B, k, 3) or None
    """
    k = problem.n_robots
    cov: FloatArray | None = None
    if dense:
        J = dense_jacobian(problem, u)
        evecs, inv = _eig_inverse(J, W, unloc)
        if want_cov and Wcov is None:
            cov = (evecs * inv[:, None, :]) @ evecs.transpose(0, 2, 1)
        elif want_cov and Wcov is not None:
            cov = _masked_inverse(((J * Wcov[..., None]).transpose(0, 2, 1)) @ J, unloc)
        return cov, _dop_blocks(evecs, inv)
    # no (2k x 2k) eigendecomposition kept here: the local test on each robot's own 2x2
    # block of H (measured range directions all parallel: undetermined)
    unloc |= flat_blocks(problem, u, W)
    blocks = None
    if k <= EXACT_DOP_MAX_ROBOTS:  # the exact DOP blocks, as the dense path's
        blocks = _exact_blocks(problem, u, W, unloc)
    if want_cov:
        cov = sparse_covariance(problem, u, W if Wcov is None else Wcov, unloc)
    return cov, blocks


#: Up to this many robots the sparse and iterative paths compute each robot's exact 2x2
#: block of ``(J^T W J)^{-1}`` for the dilution of precision (docs/paper-notes.md L19).
EXACT_DOP_MAX_ROBOTS = 150
#: Bytes of the (chunk, m, 2k) Jacobians and (chunk, 2k, 2k) matrices of one chunk.
EXACT_CHUNK_BYTES = 64 * 2**20


def _exact_blocks(problem: LocalizationProblem, u: FloatArray, W: FloatArray,
                  unloc: BoolArray) -> FloatArray:
    """Each robot's 2x2 block [xx, xy, yy] of ``(J^T W J)^{-1}``, (B, k, 3).

    The dense path's eigendecomposition, chunked over the problems (at most
    :data:`EXACT_CHUNK_BYTES` at once) and reduced to the diagonal blocks at once: the
    null space (eigenvalues below :data:`NULL_RTOL` of the largest) makes its robots
    unlocalizable (``unloc``, in place) and is left out of the inverse.
    """
    B, m = W.shape
    k = problem.n_robots
    n = 2 * k
    fi = problem._flip_index
    G = fi.get("incidence")
    if G is None:  # once per problem
        G = fi["incidence"] = _incidence(problem._idx, m, k)
    out = np.empty((B, k, 3))
    step = max(1, EXACT_CHUNK_BYTES // (8 * (m * n + 2 * n * n)))
    for c in range(0, B, step):  # chunks of problems
        sl = slice(c, min(c + step, B))
        out[sl] = _dop_blocks(*_eig_inverse(_jacobian(G, u[sl]), W[sl], unloc[sl]))
    return out


def _dop_blocks(evecs: FloatArray, inv: FloatArray) -> FloatArray:
    """Each robot's 2x2 block [xx, xy, yy] of ``V diag(inv) V^T``, (B, k, 3)."""
    V = evecs.reshape(evecs.shape[0], -1, 2, evecs.shape[2])
    out = np.empty((*V.shape[:2], 3))
    out[:, :, 0] = np.einsum("brn,bn->br", V[:, :, 0] ** 2, inv)
    out[:, :, 1] = np.einsum("brn,brn,bn->br", V[:, :, 0], V[:, :, 1], inv)
    out[:, :, 2] = np.einsum("brn,bn->br", V[:, :, 1] ** 2, inv)
    return out

