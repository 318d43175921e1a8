"""Range measurement model (paper §5.3) and range-pair helpers.

A measured range is ``d = scale ||p_i - p_j|| + bias + sigma * n + o`` with ``n ~ N(0, 1)`` and
a non-line-of-sight excess ``o ~ Exp(nlos_scale)`` with probability ``nlos_probability``
(else 0); a measurement is lost (NaN) with probability ``dropout``; a negative result is
clipped to 0 (a range is never negative). With ``two_way`` both ``d_ij`` and ``d_ji`` are
drawn independently and averaged, ``(d_ij + d_ji)/2``, as in the paper (§5.3); if one of
the two is lost the other is used. By default averaging applies to robot-robot pairs only
(a beacon is passive: ``two_way_anchors=False``), which needs ``n_anchors``; without
``n_anchors`` every pair is treated as robot-robot. Every draw comes from the caller's
``numpy.random.Generator``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation import as_real_array, check_flag, check_number
from coopdiag.analysis.localizability import validate_pairs
from coopdiag.errors import ArgumentError, DimensionError

__all__ = [
    "RangingConfig",
    "measure_ranges",
    "paper_pairs",
    "range_pairs_from_adjacency",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


@dataclass(frozen=True)
class RangingConfig:
    """Parameters of the range measurement model.

    Parameters
    ----------
    sigma : float
        Standard deviation of the Gaussian range noise (m), >= 0. Paper scenario: 0.05.
    bias : float
        Constant range bias (m).
    nlos_probability : float
        Probability in [0, 1] that a measurement has a non-line-of-sight excess.
    nlos_scale : float
        Mean (m) of the exponential NLOS excess, > 0.
    dropout : float
        Probability in [0, 1) that a one-way measurement is lost (NaN).
    two_way : bool
        Measure ``d_ij`` and ``d_ji`` independently and average them (paper §5.3).
    two_way_anchors : bool
        Also average beacon-robot pairs (beacons that range actively).
    scale : float
        Range scale error (> 0; 1 = none): the true distance is multiplied by it.

    Raises
    ------
    ArgumentError
        A parameter of the wrong type (a string for a number, anything but a bool for a
        flag) or out of range; the message names it.
    """

    sigma: float = 0.05
    bias: float = 0.0
    nlos_probability: float = 0.0
    nlos_scale: float = 0.5
    dropout: float = 0.0
    two_way: bool = True
    two_way_anchors: bool = False
    scale: float = 1.0

    def __post_init__(self) -> None:
        check_number(self.sigma, "sigma", low=0.0)
        check_number(self.scale, "scale", low=0.0, low_open=True)
        check_number(self.bias, "bias")
        check_number(self.nlos_probability, "nlos_probability", low=0.0, high=1.0)
        check_number(self.nlos_scale, "nlos_scale", low=0.0, low_open=True)
        check_number(self.dropout, "dropout", low=0.0, high=1.0, high_open=True)
        check_flag(self.two_way, "two_way")
        check_flag(self.two_way_anchors, "two_way_anchors")

    def two_way_mask(self, pairs: ArrayLike, n_anchors: int | None = None) -> NDArray[np.bool_]:
        """Which pairs are averaged over two directions.

        Parameters
        ----------
        pairs : array_like of int, shape (m, 2)
        n_anchors : int, optional
            Number of anchors (nodes ``0 .. n_anchors-1``). None: all pairs robot-robot.

        Returns
        -------
        ndarray of bool, shape (m,)
        """
        pr = np.asarray(pairs)
        if not self.two_way:
            return np.zeros(pr.shape[0], dtype=bool)
        if n_anchors is None or self.two_way_anchors:
            return np.ones(pr.shape[0], dtype=bool)
        # column by column: a reduction along the short axis is ten times slower
        return np.asarray((pr[:, 0] >= n_anchors) & (pr[:, 1] >= n_anchors), dtype=np.bool_)

    def pair_sigma(self, pairs: ArrayLike, n_anchors: int | None = None) -> FloatArray:
        """Effective Gaussian standard deviation of each pair (for :func:`coopdiag.crlb`).

        Parameters
        ----------
        pairs : array_like of int, shape (m, 2)
        n_anchors : int, optional
            As in :meth:`two_way_mask`.

        Returns
        -------
        ndarray, shape (m,)
            ``sigma / sqrt(2)`` for averaged pairs, ``sigma`` otherwise (NLOS and dropout
            not included).
        """
        mask = self.two_way_mask(pairs, n_anchors)
        return np.where(mask, self.sigma / np.sqrt(2.0), self.sigma)


def measure_ranges(
    positions: ArrayLike,
    pairs: ArrayLike,
    config: RangingConfig | np.random.Generator | None = None,
    rng: np.random.Generator | None = None,
    *,
    n_anchors: int | None = None,
    directions: NDArray[np.int8] | None = None,
    **overrides: Any,
) -> FloatArray:
    """Simulate range measurements between nodes, vectorized over a leading batch.

    Parameters
    ----------
    positions : array_like, shape (..., n, 2)
        True positions of all nodes ``[anchors..., robots...]``; leading dims are a batch
        (e.g. time samples).
    pairs : array_like of int, shape (m, 2)
        Node index pairs (:func:`paper_pairs`, :func:`range_pairs_from_adjacency`).
    config : RangingConfig or numpy.random.Generator, optional
        Model parameters (default ``RangingConfig()``). A Generator here is taken as
        ``rng`` (so ``measure_ranges(pos, pairs, rng, sigma=...)`` also works).
    rng : numpy.random.Generator
        Source of every random draw (required).
    n_anchors : int, optional
        Number of anchors, so that beacon ranges stay one-way (see the module notes).
    directions : ndarray of int8, shape (..., m), optional
        Filled with the number of directions each range averages: 2 for a two-way pair
        with both directions received, 1 for one direction (a one-way pair, or a two-way
        pair that lost one: its standard deviation is ``sigma``, not
        :meth:`RangingConfig.pair_sigma`'s ``sigma / sqrt(2)``), 0 when lost.
    **overrides
        Fields of :class:`RangingConfig` replacing those of ``config``.

    Returns
    -------
    ndarray, shape (..., m)
        Ranges (m), NaN where lost.

    Raises
    ------
    DimensionError
        Wrong shapes, non-finite positions, a pair that names no node.
    ArgumentError
        No Generator, an unknown override, a parameter of the wrong type or out of
        range, positions that are not numbers.
    """
    if isinstance(config, np.random.Generator):
        if rng is not None:
            raise ArgumentError("rng: received two Generators (config and rng); pass one")
        config, rng = None, config
    if not isinstance(rng, np.random.Generator):
        raise ArgumentError(
            f"rng: expected a numpy.random.Generator (np.random.default_rng(seed)), received "
            f"{type(rng).__name__}"
        )
    cfg = RangingConfig() if config is None else config
    if not isinstance(cfg, RangingConfig):
        raise ArgumentError(
            f"config: expected a RangingConfig, received {type(cfg).__name__}"
        )
    if overrides:
        names = {f.name for f in dataclasses.fields(RangingConfig)}
        unknown = sorted(set(overrides) - names)
        if unknown:
            raise ArgumentError(
                f"measure_ranges: unknown parameters {unknown}; expected some of {sorted(names)}"
            )
        cfg = dataclasses.replace(cfg, **overrides)
    X = as_real_array(positions, "positions")
    if X.ndim < 2 or X.shape[-1] != 2 or X.shape[-2] == 0:
        raise DimensionError(
            f"positions: expected shape (..., n_nodes, 2), received shape {X.shape}"
        )
    if not np.all(np.isfinite(X)):
        raise DimensionError("positions: expected finite values, received NaN or inf")
    n_nodes = X.shape[-2]
    pr = np.asarray(pairs)
    if pr.ndim != 2 or pr.shape[1] != 2:
        raise DimensionError(f"pairs: expected an (m, 2) integer array, received {pr.shape}")
    bad = np.zeros(0, dtype=np.intp)
    if pr.size and (pr.min() < 0 or pr.max() >= n_nodes):  # then which one
        bad = np.flatnonzero(np.any((pr < 0) | (pr >= n_nodes), axis=1))
    if bad.size:
        raise DimensionError(
            f"pairs: expected node indices in [0, {n_nodes}), received pair {int(bad[0])} = "
            f"{pr[bad[0]].tolist()}"
        )
    pr = pr.astype(np.intp)
    want = (*X.shape[:-2], pr.shape[0])
    if directions is not None and (not isinstance(directions, np.ndarray)
                                   or directions.dtype != np.int8
                                   or directions.shape != want):
        raise ArgumentError(
            f"directions: expected an int8 array of shape {want} to fill, received "
            f"{getattr(directions, 'dtype', type(directions).__name__)} "
            f"{getattr(directions, 'shape', '')}"
        )
    return _simulate(X, pr[:, 0], pr[:, 1], cfg, rng, cfg.two_way_mask(pr, n_anchors),
                     directions)


def _simulate(
    X: FloatArray, p0: NDArray[np.intp], p1: NDArray[np.intp], cfg: RangingConfig,
    rng: np.random.Generator, two: NDArray[np.bool_],
    directions: NDArray[np.int8] | None = None,
) -> FloatArray:
    """The draws and the model of :func:`measure_ranges`, on checked input (no checks).

    ``X`` (..., n, 2) finite positions, ``p0``, ``p1`` (m,) the pairs' valid node
    indices, ``two`` (m,) :meth:`RangingConfig.two_way_mask`, ``directions`` (..., m)
    int8 or None: filled with the directions each range averages. The draws (normal, NLOS
    uniform, NLOS excess, loss uniform; shape (..., m, 2) each, in that order) are
    numpy's; the arithmetic is one compiled pass (:mod:`~coopdiag.cooperation._ranging_numba`).
    """
    from coopdiag.cooperation import _ranging_numba

    lead = X.shape[:-2]
    m = p0.shape[0]
    Xf = np.ascontiguousarray(X.reshape(-1, X.shape[-2], 2), dtype=np.float64)
    true = np.empty((Xf.shape[0], m))
    _ranging_numba.true_ranges(Xf, np.ascontiguousarray(p0, dtype=np.intp),
                               np.ascontiguousarray(p1, dtype=np.intp), true)
    shape = (*lead, m, 2)
    noise = rng.standard_normal(shape)
    nlos_u = rng.random(shape)
    excess = rng.exponential(cfg.nlos_scale, shape)
    lost_u = rng.random(shape)
    out = np.empty((Xf.shape[0], m))
    flat = (Xf.shape[0], m, 2)
    _ranging_numba.model(true, noise.reshape(flat), nlos_u.reshape(flat),
                         excess.reshape(flat), lost_u.reshape(flat), float(cfg.scale),
                         float(cfg.bias), float(cfg.sigma), float(cfg.nlos_probability),
                         float(cfg.dropout), np.ascontiguousarray(two, dtype=np.bool_), out,
                         used := np.empty((Xf.shape[0], m), dtype=np.int8))
    if directions is not None:
        directions[...] = used.reshape(directions.shape)
    return out.reshape(*lead, m)


def paper_pairs(n_beacons: int = 3, n_robots: int = 3) -> IntArray:
    """The paper's range equations, all of them (docs/paper-notes.md L1).

    Nodes are numbered ``[beacons..., robots...]``. Order: the robot pairs first
    ``(r_i, r_j)``, ``i < j``, then beacon-major ``(b, r)``: for the paper's 3 + 3 this is
    d_r1r2, d_r1r3, d_r2r3, d_b1r1, d_b1r2, d_b1r3, d_b2r1, d_b2r2, d_b2r3, d_b3r1, d_b3r2,
    d_b3r3 — the paper's list of §5.3 with the missing d_b1r3 inserted and its 10th line
    (labelled d_b3r1, but using robot 2) as d_b3r2: 3 x 3 + C(3, 2) = 12 equations.

    Parameters
    ----------
    n_beacons : int
    n_robots : int

    Returns
    -------
    ndarray of intp, shape (n_robots (n_robots - 1) / 2 + n_beacons n_robots, 2)

    Raises
    ------
    ArgumentError
        Negative counts or no robot.
    """
    if n_beacons < 0 or n_robots < 1:
        raise ArgumentError(
            f"paper_pairs: expected n_beacons >= 0 and n_robots >= 1, received {n_beacons}, "
            f"{n_robots}"
        )
    a = int(n_beacons)
    rr = [(a + i, a + j) for i in range(n_robots) for j in range(i + 1, n_robots)]
    br = [(b, a + r) for b in range(a) for r in range(n_robots)]
    return np.asarray(rr + br, dtype=np.intp).reshape(-1, 2)


def range_pairs_from_adjacency(adjacency: ArrayLike | sp.spmatrix, n_anchors: int) -> IntArray:
    """Range pairs ``(i, j)``, ``i < j``, from a neighbour graph, without anchor-anchor pairs.

    Parameters
    ----------
    adjacency : array_like of bool, shape (n, n), or scipy.sparse matrix
        Neighbour graph of all nodes ``[anchors..., robots...]`` (e.g. from
        :func:`coopdiag.neighbors`); only the upper triangle is read.
    n_anchors : int
        Number of anchors.

    Returns
    -------
    ndarray of intp, shape (p, 2)
        Sorted lexicographically; ready for :func:`coopdiag.localize` (after
        :func:`validate_pairs`-style checks there).

    Raises
    ------
    DimensionError
        Not a square matrix, or ``n_anchors`` out of range.
    ArgumentError
        ``n_anchors`` out of range.
    """
    if sp.issparse(adjacency):
        coo = sp.triu(sp.coo_matrix(adjacency), k=1).tocoo()
        n = coo.shape[0]
        if coo.shape[0] != coo.shape[1]:
            raise DimensionError(f"adjacency: expected a square matrix, received {coo.shape}")
        keep = coo.data != 0
        i, j = coo.row[keep], coo.col[keep]
    else:
        A = np.asarray(adjacency)
        if A.ndim != 2 or A.shape[0] != A.shape[1]:
            raise DimensionError(f"adjacency: expected a square matrix, received {A.shape}")
        n = A.shape[0]
        i, j = np.nonzero(np.triu(A != 0, k=1))
    if not 0 <= int(n_anchors) <= n:
        raise ArgumentError(f"n_anchors: expected 0..{n}, received {n_anchors!r}")
    keep2 = j >= n_anchors
    pairs = np.column_stack([i[keep2], j[keep2]]).astype(np.intp)
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    out = pairs[order]
    if out.shape[0]:
        validate_pairs(out, int(n_anchors), n - int(n_anchors))
    return out
