"""The range network of a team: its input checks and structure (nodes, pairs, partners).

Conventions of :mod:`coopdiag.analysis.localizability` (that module's docstring): nodes
``[anchors..., robots...]``, ``pairs`` an ``(m, 2)`` array of node indices. Used by the
localizability analysis and by cooperative localization; importable from
:mod:`coopdiag.analysis.localizability` too.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components

from coopdiag._validation import check_int
from coopdiag.errors import ArgumentError, DegenerateGeometryError, DimensionError

__all__ = [
    "COLLINEAR_RTOL",
    "GENERIC_SEED",
    "check_anchor_geometry",
    "generic_positions",
    "null_space_robots",
    "robot_name",
    "structural_problems",
    "validate_pairs",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: Seed of the generic positions used when ``positions`` is not given.
GENERIC_SEED = 20170505
#: Relative tolerance on the anchors' second singular value for collinearity.
COLLINEAR_RTOL = 1e-9


def robot_name(robot: int, n_anchors: int) -> str:
    """Return ``"robot r (node a+r)"`` for messages."""
    return f"robot {robot} (node {n_anchors + robot})"


def check_anchor_geometry(anchors: FloatArray) -> None:
    """Raise :class:`DegenerateGeometryError` unless 3 anchors are non-collinear.

    Parameters
    ----------
    anchors : ndarray, shape (a, 2)
        Anchor (beacon) positions, validated finite.

    Raises
    ------
    DegenerateGeometryError
        Fewer than 3 anchors, or all anchors collinear/coincident: the second singular
        value of the centred anchor matrix is at most ``COLLINEAR_RTOL`` times the spread,
        or the spread (its first singular value) is at most ``COLLINEAR_RTOL`` times
        ``max(1 m, largest |coordinate|)`` (anchors within a nanometre of each other are
        one point, whatever their shape). Then a reflection (or a rotation) of the whole
        network preserves every range.
    """
    a = anchors.shape[0]
    if a < 3:
        raise DegenerateGeometryError(
            f"anchors: expected at least 3 non-collinear anchors, received {a}; with fewer, "
            "a reflection (or rotation) of the team preserves every range. Add anchors."
        )
    centred = anchors - anchors.mean(axis=0)
    s = np.linalg.svd(centred, compute_uv=False)
    size = max(1.0, float(np.abs(anchors).max()))
    if s[0] <= COLLINEAR_RTOL * size or s[1] <= COLLINEAR_RTOL * s[0]:
        if s[0] <= COLLINEAR_RTOL * size:
            raise DegenerateGeometryError(
                f"anchors: expected 3 non-collinear anchors, received {a} coincident anchors "
                f"(all within {s[0]:.3g} m of {anchors[0].tolist()}); they coincide, so a "
                "rotation about that point preserves every range. Move two anchors apart, "
                "off one line."
            )
        raise DegenerateGeometryError(
            f"anchors: expected 3 non-collinear anchors, received {a} collinear anchors "
            f"(singular values of the centred anchors {s.tolist()}); a reflection across "
            "their line preserves every range. Move one anchor off the line."
        )


def validate_pairs(
    pairs: ArrayLike, n_anchors: int, n_robots: int | None = None
) -> tuple[IntArray, int]:
    """Validate range pairs and infer the number of robots.

    Parameters
    ----------
    pairs : array_like, shape (m, 2)
        Integer node indices into ``[anchors..., robots...]``.
    n_anchors : int
        Number of anchors.
    n_robots : int, optional
        Number of robots; default ``max(pairs) + 1 - n_anchors``.

    Returns
    -------
    pairs : ndarray of intp, shape (m, 2)
    n_robots : int

    Raises
    ------
    DimensionError
        Not an (m, 2) array, an index that names no node, a self-pair, or an
        anchor-anchor pair (it carries no information about robots).
    ArgumentError
        Indices that are not integers (strings, ``0.5``); ``n_robots`` not an
        integer >= 1.
    """
    if n_robots is not None:
        check_int(n_robots, "n_robots", low=1)
    if pairs is None or isinstance(pairs, (str, bytes)):
        raise ArgumentError(f"pairs: expected an (m, 2) integer array of node indices, "
                            f"received {pairs!r}")
    arr = np.asarray(pairs)
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] == 0:
        raise DimensionError(
            f"pairs: expected a non-empty (m, 2) integer array of node indices, received "
            f"shape {arr.shape}"
        )
    if arr.dtype.kind not in "iu":
        if arr.dtype.kind == "f" and np.all(np.isfinite(arr)) and np.all(arr == np.round(arr)):
            arr = arr.astype(np.intp)
        else:  # the wrong type (docs/architecture.md, "Errors")
            raise ArgumentError(
                f"pairs: expected integer node indices, received dtype {arr.dtype}"
                + ("" if arr.dtype.kind != "f" else
                   f" with non-integer or non-finite values (e.g. "
                   f"{float(arr[~(arr == np.round(arr))][0])!r})")
            )
    arr = arr.astype(np.intp, copy=True)
    if n_robots is None:
        n_robots = int(arr.max()) + 1 - n_anchors
        if n_robots < 1:
            raise DimensionError(
                f"pairs: expected indices of robots (>= {n_anchors}, after the {n_anchors} "
                f"anchors), received max index {int(arr.max())}"
            )
    n_nodes = n_anchors + n_robots
    bad = np.flatnonzero(np.any((arr < 0) | (arr >= n_nodes), axis=1))
    if bad.size:
        p = int(bad[0])
        raise DimensionError(
            f"pairs: expected node indices in [0, {n_nodes}) ({n_anchors} anchors + "
            f"{n_robots} robots), received pair {p} = {arr[p].tolist()}"
        )
    selfp = np.flatnonzero(arr[:, 0] == arr[:, 1])
    if selfp.size:
        p = int(selfp[0])
        raise DimensionError(
            f"pairs: expected two different nodes per pair, received pair {p} = "
            f"{arr[p].tolist()}"
        )
    aa = np.flatnonzero(np.all(arr < n_anchors, axis=1))
    if aa.size:
        p = int(aa[0])
        raise DimensionError(
            f"pairs: expected at least one robot per pair, received anchor-anchor pair {p} "
            f"= {arr[p].tolist()} (anchor distances are known; drop the pair)"
        )
    return arr, n_robots


def generic_positions(anchors: FloatArray, n_robots: int, seed: int = GENERIC_SEED) -> FloatArray:
    """Seeded random robot positions in the anchors' bounding box, enlarged by 50 %.

    Parameters
    ----------
    anchors : ndarray, shape (a, 2)
    n_robots : int
    seed : int

    Returns
    -------
    ndarray, shape (n_robots, 2)
    """
    lo = anchors.min(axis=0)
    hi = anchors.max(axis=0)
    widest = float(np.max(hi - lo))
    # scale-free: each side at least 5 % of the widest (1 m when the anchors coincide)
    span = np.maximum(hi - lo, 0.05 * widest if widest > 0 else 1.0)
    centre = 0.5 * (lo + hi)
    rng = np.random.default_rng(seed)
    return np.asarray(centre + (rng.random((n_robots, 2)) - 0.5) * 1.5 * span, dtype=np.float64)


def _partners(P: IntArray, node: int) -> IntArray:
    """Distinct range partners of ``node``."""
    return np.unique(np.concatenate([P[P[:, 0] == node, 1], P[P[:, 1] == node, 0]]))


def _edge_graph(n_nodes: int, pairs: IntArray) -> sp.csr_matrix:
    data = np.ones(pairs.shape[0])
    g = sp.coo_matrix((data, (pairs[:, 0], pairs[:, 1])), shape=(n_nodes, n_nodes))
    return (g + g.T).tocsr()


def structural_problems(
    n_anchors: int, n_robots: int, pairs: IntArray
) -> tuple[list[tuple[int, str]], list[int]]:
    """Robots that cannot be localized for a structural (graph) reason, and mirror robots.

    Parameters
    ----------
    n_anchors, n_robots : int
    pairs : ndarray of int, shape (m, 2)
        Validated pairs.

    Returns
    -------
    problems : list of (robot, reason)
        Robots with no path to any anchor, or with fewer than 2 distinct range partners.
    mirror : list of int
        Robots with exactly 2 distinct range partners (a mirror image across the line
        through the partners preserves their ranges).
    """
    n_nodes = n_anchors + n_robots
    und = np.sort(pairs, axis=1)
    und = np.unique(und, axis=0)
    deg = np.bincount(und.ravel(), minlength=n_nodes)[n_anchors:]
    # anchors joined into one component (their distances are known)
    extra = np.column_stack([np.zeros(max(n_anchors - 1, 0), np.intp), np.arange(1, n_anchors)])
    g = _edge_graph(n_nodes, np.vstack([und, extra]) if extra.size else und)
    _, labels = connected_components(g, directed=False)
    anchor_label = labels[0]
    problems: list[tuple[int, str]] = []
    mirror: list[int] = []
    for ri in np.flatnonzero((labels[n_anchors:] != anchor_label) | (deg < 2)):
        r = int(ri)
        if deg[r] == 0:
            why = "appears in no range pair"
        elif labels[n_anchors + r] != anchor_label:
            why = "has no path of range pairs to any anchor"
        else:
            why = f"has only {int(deg[r])} range partner (needs at least 2 for 2 unknowns)"
        problems.append((r, why))
    bad = {r for r, _ in problems}
    mirror = [int(r) for r in np.flatnonzero(deg == 2) if int(r) not in bad]
    return problems, mirror


def null_space_robots(
    J: FloatArray, rank: int, n_robots: int, rtol: float = 1e-6
) -> list[int]:
    """Robots with a non-negligible component in the null space of ``J``.

    Parameters
    ----------
    J : ndarray, shape (m, 2k)
    rank : int
        Numerical rank of ``J``.
    n_robots : int
    rtol : float
        A robot is named when the norm of its 2 rows of the null-space basis exceeds
        ``rtol`` (the basis has orthonormal columns).

    Returns
    -------
    list of int
    """
    if rank >= 2 * n_robots:
        return []
    _, _, vt = np.linalg.svd(J, full_matrices=True)
    null = vt[rank:].T.reshape(n_robots, 2, -1)
    weight = np.sqrt(np.sum(null**2, axis=(1, 2)))
    return [int(r) for r in np.flatnonzero(weight > rtol)]
