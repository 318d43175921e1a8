"""Robot neighbourhood test (paper §4.1): communication range and line of sight.

Two nodes (beacons or robots) are neighbours iff their distance is at most the
communication range and, when obstacles are given, the segment between them meets no
obstacle. Candidate pairs come from a k-d tree (``scipy.spatial.cKDTree.query_pairs``, no
O(k^2) Python loop); the line-of-sight test is one vectorized shapely 2 call (an
``STRtree`` of the obstacles queried with the array of segments, predicate
``"intersects"``). A segment that merely touches an obstacle's boundary counts as blocked
(conservative), and so does a segment with an endpoint inside an obstacle.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.sparse as sp
import shapely
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from coopdiag._validation import as_matrix
from coopdiag.errors import ArgumentError, DimensionError

__all__ = ["neighbor_pairs", "neighbors"]

IntArray = NDArray[np.intp]


def _obstacle_geometries(obstacles: Any) -> list[shapely.Geometry]:
    """Normalize obstacles to a list of shapely geometries."""
    if isinstance(obstacles, shapely.Geometry):
        return [obstacles]
    if not isinstance(obstacles, Sequence) and not isinstance(obstacles, np.ndarray):
        raise ArgumentError(
            "obstacles: expected a shapely geometry or a sequence of polygons (shapely "
            f"geometries or (n, 2) vertex arrays), received {type(obstacles).__name__}"
        )
    geoms: list[shapely.Geometry] = []
    for i, ob in enumerate(obstacles):
        if isinstance(ob, shapely.Geometry):
            geoms.append(ob)
            continue
        verts = as_matrix(ob, f"obstacles[{i}]", cols=2)
        if verts.shape[0] < 3:
            raise DimensionError(
                f"obstacles[{i}]: expected a polygon with at least 3 vertices, received "
                f"{verts.shape[0]}"
            )
        geoms.append(shapely.Polygon(verts))
    return geoms


def neighbor_pairs(
    positions: ArrayLike, comm_range: float, obstacles: Any = None
) -> IntArray:
    """Pairs ``(i, j)``, ``i < j``, of nodes that are neighbours (paper §4.1).

    Parameters
    ----------
    positions : array_like, shape (k, 2)
        Positions of all nodes (beacons and robots, in the caller's order).
    comm_range : float
        Communication range (m), > 0; a pair at distance ``<= comm_range`` qualifies.
    obstacles : shapely geometry or sequence, optional
        Polygons (shapely geometries, or ``(n, 2)`` vertex arrays) blocking line of sight.

    Returns
    -------
    ndarray of intp, shape (p, 2)
        Sorted lexicographically.

    Raises
    ------
    DimensionError
        Positions not a finite (k, 2) array, a non-positive or non-finite range, or
        obstacles of the wrong type.
    ArgumentError
        A non-positive or non-finite range.
    """
    X = as_matrix(positions, "positions", cols=2)
    r = float(comm_range)
    if not (np.isfinite(r) and r > 0):
        raise ArgumentError(f"comm_range: expected a positive finite number, received {r!r}")
    pairs = cKDTree(X).query_pairs(r, output_type="ndarray").astype(np.intp)
    if pairs.size == 0:
        return np.zeros((0, 2), dtype=np.intp)
    if obstacles is not None:
        geoms = _obstacle_geometries(obstacles)
        if geoms:
            segs = shapely.linestrings(np.stack([X[pairs[:, 0]], X[pairs[:, 1]]], axis=1))
            tree = shapely.STRtree(geoms)
            hit = tree.query(segs, predicate="intersects")
            blocked = np.zeros(pairs.shape[0], dtype=bool)
            blocked[hit[0]] = True
            pairs = pairs[~blocked]
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    return np.asarray(pairs[order], dtype=np.intp)


def neighbors(
    positions: ArrayLike,
    comm_range: float,
    obstacles: Any = None,
    *,
    sparse: bool = False,
) -> NDArray[np.bool_] | sp.csr_matrix:
    """Communication graph of a team (paper §4.1, docs/architecture.md).

    Parameters
    ----------
    positions : array_like, shape (k, 2)
        Positions of all nodes (beacons and robots, in the caller's order).
    comm_range : float
        Communication range (m): nodes at distance ``<= comm_range`` are neighbours.
    obstacles : shapely geometry or sequence, optional
        Obstacles (shapely polygons or ``(n, 2)`` vertex arrays): a pair is neighbours
        only with line of sight (the segment meets no obstacle).
    sparse : bool
        Return a ``scipy.sparse`` CSR matrix (large teams) instead of a dense array.

    Returns
    -------
    ndarray of bool, shape (k, k), or scipy.sparse.csr_matrix
        Symmetric adjacency with a False diagonal.

    Raises
    ------
    DimensionError
        See :func:`neighbor_pairs`.
    """
    X = as_matrix(positions, "positions", cols=2)
    k = X.shape[0]
    pairs = neighbor_pairs(X, comm_range, obstacles)
    if sparse:
        rows = np.concatenate([pairs[:, 0], pairs[:, 1]])
        cols = np.concatenate([pairs[:, 1], pairs[:, 0]])
        adj = sp.csr_matrix(
            (np.ones(rows.size, dtype=bool), (rows, cols)), shape=(k, k), dtype=bool
        )
        adj.sort_indices()
        return adj
    dense = np.zeros((k, k), dtype=bool)
    dense[pairs[:, 0], pairs[:, 1]] = True
    dense[pairs[:, 1], pairs[:, 0]] = True
    return dense
