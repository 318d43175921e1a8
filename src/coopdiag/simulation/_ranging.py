"""Engine stage: ranging and cooperative localization of a run (nothing O(R^2)).

Each robot's reference path (and start) fits in a disk (a circle's own; a polyline's
bounding disk); with ``EngineOptions.pair_margin`` for tracking errors, the candidate pairs
are the beacon-robot and robot-robot pairs whose disks can come within the communication
range, found with k-d trees. At each ranging instant only the candidates in range (and
sight) range. Where every pair is a candidate (the paper's team) this is every pair, in the
same order. A robot found outside its disk by more than the margin has its disk widened to
its position plus the margin and the candidates are recomputed (the set only grows; the
localization problem is rebuilt, O(m)), from the next fix on.

Up to ``EngineOptions.iterative_above`` robots: the dense batched solver, first fix from
``x0 = ones`` (the paper's), then warm-started. Above: the matrix-free iterative solver
(Gauss–Newton, block-Jacobi preconditioned conjugate gradients), warm-started from the
previous fix (the first from the known initial poses), one phase.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from coopdiag.cooperation._loc_options import SolveOptions
from coopdiag.cooperation.localization import LocalizationProblem
from coopdiag.cooperation.neighborhood import neighbors
from coopdiag.cooperation.ranging import RangingConfig, measure_ranges
from coopdiag.simulation.options import EngineOptions
from coopdiag.simulation.scenario import Scenario

__all__ = ["Ranging", "canonical", "columns", "localize_step", "range_pairs", "reach_disks",
           "setup_ranging"]

FloatArray = NDArray[np.float64]


@dataclass
class Ranging:
    """Ranging/localization state of a run (mutable: the warm start and the pairs evolve)."""

    beacons: FloatArray
    pairs: NDArray[np.int64]
    problem: LocalizationProblem
    config: RangingConfig
    last: FloatArray  # warm start (R, 2)
    first: bool
    iterative: bool  # large team: matrix-free CG solver, warm start from the known poses
    centers: FloatArray  # (R, 2) centre of each robot's reach disk
    reach: FloatArray  # (R,) its radius + pair_margin (widened when the robot leaves it)
    comm: float
    left: dict[int, float]  # robot -> first time it was outside its reach disk
    versions: list[NDArray[np.int64]]  # the candidate pairs, each time they grew
    options: EngineOptions
    solve_options: SolveOptions  # the solve's options, checked once
    status: NDArray[np.int8] | None = None  # integrity status of the last fix (R,)
    per_pairs: PairData | None = None  # of the current pairs (rebuilt when they grow)


@dataclass(frozen=True)
class PairData:
    """What a ranging instant needs of the candidate pairs, computed once per pair set."""

    version: int  # index in Ranging.versions
    p0: NDArray[np.intp]  # (m,) first node of each pair (contiguous)
    p1: NDArray[np.intp]  # (m,) second node
    sigma: FloatArray | None  # (m,) range standard deviations (the integrity checks)

    @classmethod
    def of(cls, rg: Ranging) -> PairData:
        """The data of ``rg.pairs`` (the last version)."""
        a = rg.beacons.shape[0]
        cfg = rg.config
        return cls(version=len(rg.versions) - 1,
                   p0=np.ascontiguousarray(rg.pairs[:, 0], dtype=np.intp),
                   p1=np.ascontiguousarray(rg.pairs[:, 1], dtype=np.intp),
                   sigma=cfg.pair_sigma(rg.pairs, a) if cfg.sigma > 0 else None)


def canonical(pairs: NDArray[np.int64], a: int) -> NDArray[np.int64]:
    """Distinct pairs, beacon-robot ones by (robot, beacon) first, then robot-robot by (i, j)."""
    u = np.unique(pairs, axis=0)
    br = u[:, 0] < a
    head = u[br][np.lexsort((u[br][:, 0], u[br][:, 1]))]
    return np.vstack([head, u[~br]]).astype(np.int64).reshape(-1, 2)


def columns(sub: NDArray[np.int64], full: NDArray[np.int64]) -> NDArray[np.intp]:
    """Row of each pair of ``sub`` in ``full`` (every pair of ``sub`` is in ``full``)."""
    width = int(max(sub.max(initial=0), full.max(initial=0))) + 1
    code_full = full[:, 0] * width + full[:, 1]
    order = np.argsort(code_full)
    pos = np.searchsorted(code_full[order], sub[:, 0] * width + sub[:, 1])
    return np.asarray(order[pos], dtype=np.intp)


def reach_disks(scn: Scenario, start: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Centre and radius of a disk containing each robot's reference path and start."""
    R = len(scn.robots)
    centers = np.empty((R, 2))
    radii = np.empty(R)
    for i, rc in enumerate(scn.robots):  # O(R), set-up only
        ref = rc.reference
        if ref.kind == "circle":
            centers[i] = ref.center
            radii[i] = ref.radius
        else:
            pts = np.asarray(ref.points, dtype=np.float64)
            centers[i] = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
            radii[i] = float(np.max(np.hypot(*(pts - centers[i]).T)))
    radii = np.maximum(radii, np.hypot(*(start - centers).T))
    return centers, radii


def range_pairs(
    beacons: FloatArray, centers: FloatArray, reach: FloatArray, comm: float
) -> NDArray[np.int64]:
    """Candidate range pairs: the nodes that can come within ``comm`` during the run.

    A beacon and robot ``i`` are candidates when ``|b - c_i| <= comm + reach_i``, robots
    ``i < j`` when ``|c_i - c_j| <= comm + reach_i + reach_j`` (``c``, ``reach``: the robots'
    disks, margin included). Found with k-d trees (O(R log R + pairs)). Order: every
    beacon-robot pair by (robot, beacon), then robot-robot pairs by (i, j) — for a team
    where every pair is a candidate, the order of "every pair" (the paper's 3 + 3).
    """
    from scipy.spatial import cKDTree

    a = beacons.shape[0]
    R = centers.shape[0]
    rows: list[NDArray[np.int64]] = []
    if a:
        hits = cKDTree(beacons).query_ball_point(centers, r=comm + reach, return_sorted=True)
        cnt = np.fromiter((len(h) for h in hits), dtype=np.int64, count=R)
        rob = np.repeat(np.arange(R, dtype=np.int64), cnt)
        bea = np.fromiter((b for h in hits for b in h), dtype=np.int64, count=int(cnt.sum()))
        rows.append(np.column_stack([bea, a + rob]))
    hits = cKDTree(centers).query_ball_point(centers, r=comm + reach + reach.max(),
                                             return_sorted=True)
    cnt = np.fromiter((len(h) for h in hits), dtype=np.int64, count=R)
    ii = np.repeat(np.arange(R, dtype=np.int64), cnt)
    jj = np.fromiter((j for h in hits for j in h), dtype=np.int64, count=int(cnt.sum()))
    keep = jj > ii
    ii, jj = ii[keep], jj[keep]
    gap = np.hypot(*(centers[ii] - centers[jj]).T)
    keep = gap <= comm + reach[ii] + reach[jj]
    rows.append(np.column_stack([a + ii[keep], a + jj[keep]]))
    pairs = np.vstack(rows).astype(np.int64).reshape(-1, 2)
    # a robot no candidate pair could ever localize ranges to every beacon (those out of
    # range stay unmeasured): it is then flagged at each fix instead of failing the set-up
    deg = np.bincount(pairs.ravel(), minlength=a + R)[a:]
    lonely = np.flatnonzero(deg < 3)
    if lonely.size and a:
        extra = np.column_stack([np.tile(np.arange(a), lonely.size),
                                 a + np.repeat(lonely, a)]).astype(np.int64)
        pairs = canonical(np.vstack([pairs, extra]), a)
    return pairs


def setup_ranging(scn: Scenario, x: FloatArray, options: EngineOptions) -> Ranging:
    """Candidate pairs from the robots' reach disks (k-d trees), the problem, the model."""
    R = x.shape[0]
    beacons = np.asarray([b.position for b in scn.beacons], dtype=np.float64).reshape(-1, 2)
    centers, radii = reach_disks(scn, x[:, :2])
    reach = radii + options.pair_margin
    pairs = range_pairs(beacons, centers, reach, scn.communication.range)
    iterative = options.iterative_above < R
    problem = LocalizationProblem(beacons, pairs, R,
                                       solver=scn.ranging.localization_solver(iterative))
    # a range is missing if the measurement drops out or its message is lost
    ranging_config = scn.ranging.measurement_model(scn.communication.loss)
    return Ranging(beacons=beacons, pairs=pairs, problem=problem, config=ranging_config,
                    last=x[:, :2].copy() if iterative else np.ones((R, 2)), first=True,
                    iterative=iterative, centers=centers, reach=reach,
                    comm=float(scn.communication.range), left={}, versions=[pairs],
                   options=options, solve_options=solve_options(scn, iterative, options))


def solve_options(scn: Scenario, iterative: bool, options: EngineOptions) -> SolveOptions:
    """The options of every solve of a run, checked once (``LocalizationProblem.solve``'s).

    The covariance is not computed; a large team's iterative solver runs one phase at
    ``options.iterative_tol`` / ``iterative_cg_rtol`` (warm-started), a small team's dense
    solver the defaults (two phases).
    """
    if iterative:
        return SolveOptions(method=scn.ranging.method, covariance=False, two_phase=False,
                            tol=options.iterative_tol, cg_rtol=options.iterative_cg_rtol)
    return SolveOptions(method=scn.ranging.method, covariance=False)


def localize_step(
    scn: Scenario, rg: Ranging, true_pos: FloatArray, t: float, rng: np.random.Generator
) -> tuple[FloatArray, NDArray[np.bool_], FloatArray]:
    """Range, then solve: (positions (R, 2) with NaN, ok (R,), ranges (m,))."""
    from coopdiag.cooperation import _ranging_numba

    R = true_pos.shape[0]
    a = rg.beacons.shape[0]
    if rg.per_pairs is None or rg.per_pairs.version != len(rg.versions) - 1:
        rg.per_pairs = PairData.of(rg)  # once per set of pairs
    pp = rg.per_pairs
    nodes = np.vstack([rg.beacons, true_pos])
    if scn.communication.obstacles:
        obstacles = [np.asarray(o, dtype=np.float64) for o in scn.communication.obstacles]
        nb = neighbors(nodes, scn.communication.range, obstacles, sparse=True)
        linked = np.asarray(nb[pp.p0, pp.p1]).reshape(-1).astype(bool)
        n_linked = int(linked.sum())
    else:  # the same rule as neighbors() without obstacles, on the candidate pairs only
        linked = np.empty(rg.pairs.shape[0], dtype=np.bool_)
        n_linked = _ranging_numba.link(nodes, pp.p0, pp.p1, float(scn.communication.range),
                                       linked)
    ranges = np.full(rg.pairs.shape[0], np.nan)
    sigma = pp.sigma
    if n_linked:  # a pair out of range or sight draws nothing
        sel = np.flatnonzero(linked)
        # a two-way pair that lost one direction has the one-way sigma (not sigma / sqrt 2)
        halves = pp.sigma is not None and rg.config.dropout > 0 and rg.config.two_way
        dirs = np.empty(sel.size, dtype=np.int8) if halves else None
        # (np.take: the rows of rg.pairs[sel], ten times faster than the fancy index)
        ranges[sel] = measure_ranges(nodes, np.take(rg.pairs, sel, axis=0), rg.config,
                                          rng, n_anchors=a, directions=dirs)
        if dirs is not None and pp.sigma is not None and np.any(dirs == 1):
            sigma = pp.sigma.copy()
            one = sel[dirs == 1]
            sigma[one] = rg.config.sigma
    # the paper's start x0 = ones at a small team's first fix; a large team's first fix
    # starts from the known initial poses (rg.last at set-up): a non-convex problem of
    # thousands of unknowns started from one point would not converge
    x0 = np.ones((R, 2)) if rg.first and not rg.iterative else rg.last
    # LocalizationProblem.solve with the run's options (checked once, at set-up) and the
    # pairs' sigma (the integrity checks' consistency test needs it)
    res = rg.problem._solve_checked(ranges[None], np.array(x0, dtype=np.float64)[None],
                                    sigma, rg.solve_options, ())
    pos = np.asarray(res.positions, dtype=np.float64).reshape(R, 2)
    status = np.asarray(res.status, dtype=np.int8).reshape(R)
    # per robot: an untrusted robot keeps its dead reckoning, the others take their fixes
    ok = (np.asarray(res.trusted, dtype=bool).reshape(R) & np.isfinite(pos[:, 0])
          & np.isfinite(pos[:, 1]))
    pos = np.where(ok[:, None], pos, np.nan)
    rg.last = np.where(ok[:, None], pos, rg.last)  # warm start from trusted fixes only
    rg.first = False
    rg.status = status
    gone = np.hypot(*(true_pos - rg.centers).T)
    out = np.flatnonzero(gone > rg.reach)
    if out.size:  # widen the robots' neighbourhoods: from the next fix on, all pairs range
        for i in out.tolist():
            rg.left.setdefault(i, t)
        rg.reach[out] = gone[out] + rg.options.pair_margin
        grown = canonical(np.vstack([rg.pairs, range_pairs(rg.beacons, rg.centers,
                                                             rg.reach, rg.comm)]), a)
        if grown.shape[0] > rg.pairs.shape[0]:
            rg.pairs = grown
            rg.versions.append(grown)
            rg.problem = LocalizationProblem(
                rg.beacons, grown, R, solver=scn.ranging.localization_solver(rg.iterative))
    return pos, ok, ranges


@dataclass
class FixLog:
    """The fixes of a run, one entry per ranging instant, in time order."""

    time: list[float]
    position: list[FloatArray]  # (R, 2), NaN where rejected
    true: list[FloatArray]  # (R, 2) the true positions at the instant
    ok: list[NDArray[np.bool_]]  # (R,) accepted
    status: list[NDArray[np.int8] | None]  # (R,) integrity status (or None)
    ranges: list[tuple[int, FloatArray]]  # (pair-set version, stored ranges)
    store_all: bool  # every pair's ranges kept (else robot 0's pairs only)
    robot0: int  # node index of robot 0 (the number of beacons)
    rows_kept: dict[int, NDArray[np.intp]] = field(default_factory=dict)  # per version

    @classmethod
    def empty(cls, store_all: bool, robot0: int) -> FixLog:
        """No fix yet."""
        return cls([], [], [], [], [], [], store_all, robot0)

    def kept(self, pairs: NDArray[np.int64]) -> NDArray[np.intp]:
        """Rows of ``pairs`` whose ranges are stored (all, or robot 0's: the memory bound)."""
        if self.store_all:
            return np.arange(pairs.shape[0])
        return np.flatnonzero((pairs[:, 0] == self.robot0) | (pairs[:, 1] == self.robot0))

    def add(self, t: float, rg: Ranging, version: int, pos: FloatArray,
            true: FloatArray, ok: NDArray[np.bool_], ranges: FloatArray) -> None:
        """Record the fix of instant ``t`` (ranges measured on pair-set ``version``)."""
        self.time.append(t)
        self.position.append(pos)
        self.true.append(true)
        self.ok.append(ok)
        self.status.append(rg.status)
        if self.store_all:
            self.ranges.append((version, ranges.copy()))  # ranges[kept]: every row
            return
        rows = self.rows_kept.get(version)
        if rows is None:  # once per pair set, not per instant
            rows = self.rows_kept[version] = self.kept(rg.versions[version])
        self.ranges.append((version, ranges[rows]))
