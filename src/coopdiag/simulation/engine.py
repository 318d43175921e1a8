"""The team engine: plant, sensors, ranging, cooperative localization, UIO, FAFE, control.

Per integration step ``k`` (time ``t_k = k dt``), for every robot (docs/paper-notes.md):

1. **Sensors.** At the sensor rate the local outputs (``phi``, ``xQ_dot``, ``yQ_dot`` and, with
   the full set, the gyro ``phi_dot``) are sampled, ``y = C x + noise``, and held (ZOH).
2. **Position outputs.** At the ranging rate the robots within communication range and in
   line of sight range to each other and to the beacons, the cooperative localization is
   solved (warm-started from the previous fix; ``x0 = ones`` at the first fix, as the
   paper), and the fix becomes available ``latency`` later. Between fixes the position
   output is the last fix propagated with the measured velocities (dead reckoning):
   ``y_pos(t) = p_fix + int_{t_fix}^{t} v_meas``. A robot without a fix (no neighbours,
   unlocalizable) keeps dead-reckoning from its last fix and is flagged; before the first
   fix arrives it dead-reckons from its known initial pose.
3. **UIO + FAFE.** ``x_hat = z - L_y y``, ``e_y = C x_hat - y``,
   ``f_hat = -Psi (F(phi) e_y + xi)``; the residual ``r = lowpass(||e_y||)``.
4. **Control.** At the control rate (held in between), computed torque + PID on the
   reference from the measured state (or ``x_hat``, ``control.feedback``)
   (:mod:`coopdiag.simulation.controllers`); fault-tolerant mode subtracts ``f_hat``.
5. **Integration.** One RK4 step of the plant ``x' = f(x, u + f(t)) + D_x d(t)`` (input held,
   fault and disturbance at the stage times) and one RK4 step of the observers (16),
   (21)-(22) with ``y`` and ``u`` held.

Alarms (the residual's, and one per actuator on ``|f_hat_j|``), detection, isolation and
the metrics are evaluated from the stored series (:mod:`coopdiag.diagnosis`); the residual
itself is filtered online at every step. At set-up the observer's slowest mode is checked
(:func:`coopdiag.observers.settle_check`): a run shorter than its settling time gets a
note, a design slower than ``observer.max_settle`` is refused.

Two paths compute the same numbers: ``engine="numba"`` (default; a compiled loop over the
steps between two localization events, robots looped inside) and ``engine="numpy"`` (the
reference: numpy vectorized over robots, the models' nonlinear ``f`` and the observers'
``observer_rhs``). The one-time observer design (LMIs) is cached per (model, C, observer
parameters) within a process (:func:`clear_design_cache`).

Randomness: one ``numpy.random.Generator`` from the seed, drawn in a fixed order: for each
block of inputs (below) its disturbance noise then its sensor noise, then the ranging
instants of the block in time order; a pair out of range or sight draws nothing. A scenario
and a seed give a bit-identical run. (A small team's run is one block: disturbance noise,
sensor noise, then every ranging instant.)

Large teams (nothing O(R^2), in set-up or per step):

* **Range pairs.** Each robot's reference path (and start) fits in a disk (a circle's own;
  a polyline's bounding disk); with :data:`PAIR_MARGIN` for tracking errors, the candidate
  pairs are the beacon-robot and robot-robot pairs whose disks can come within the
  communication range, found with k-d trees. At each ranging instant only the candidates
  in range (and sight) range. Where every pair is a candidate (the paper's team) this is
  every pair, in the same order. A robot found outside its disk by more than the margin
  (e.g. a faulty robot drifting off its path) has its disk widened to its position plus
  the margin and the candidates are recomputed (the set only grows; the localization
  problem is rebuilt, O(m)), from the next fix on; the notes say when.
* **Localization.** Up to :data:`ITERATIVE_ABOVE` (8) robots: the dense batched solver
  (with its complete null-space test), first fix from ``x0 = ones`` (the paper's), then
  warm-started. Above: the matrix-free
  iterative solver (``LocalizationProblem(solver="iterative")``: Gauss–Newton, normal
  equations by block-Jacobi preconditioned conjugate gradients, O(m) per CG iteration),
  warm-started from the previous fix (the first from the known initial poses), one phase,
  tolerances :data:`ITERATIVE_TOL`, :data:`ITERATIVE_CG_RTOL`.
* **Memory.** References, faults, disturbances and sensor noise are generated in blocks of
  about :data:`BLOCK_VALUES` values per array (a small team: the whole run). Stored are the
  series every ``simulation.store_every`` steps (``(T, R, n)`` arrays, ``T = N /
  store_every + 1``), the fixes ``(K, R, 2)``, and the ranges ``(K, m)`` while
  ``K m <= RANGES_STORE_MAX``; beyond, ``SimulationResult.ranges``/``pairs`` hold robot 0's
  pairs only (a note says so). A 1000-robot, 100 s run with ``store_every = 10`` peaks at
  ~0.75 GB resident (docs/paper-notes.md, S12).
* **Kernel.** One compiled loop, robots inside; matrices stored once per robot model (a
  one-model team reads one set from cache), workspaces allocated once per call; no
  ``fastmath`` and no ``parallel`` (the run is bit-for-bit reproducible).
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from coopdiag.diagnosis.residuals import filter_gain, persistent_alarm
from coopdiag.diagnosis.thresholds import threshold_from_nominal
from coopdiag.errors import DimensionError, ScenarioError
from coopdiag.models.registry import output_matrix, robot_kind
from coopdiag.simulation.controllers import PIDGains, computed_torque, pid_gains, tracking_error
from coopdiag.simulation.divergence import tracking_divergence
from coopdiag.simulation.limits import scenario_warnings
from coopdiag.simulation.profiles import disturbance_signal, fault_signal
from coopdiag.simulation.result import SimulationResult
from coopdiag.simulation.scenario import ObserverConfig, Scenario
from coopdiag.simulation.trajectories import reference_arrays

__all__ = [
    "clear_design_cache",
    "learning_rate",
    "observer_design",
    "output_matrix",
    "simulate",
]

FloatArray = NDArray[np.float64]
ProgressCallback = Callable[[int, int], None]

#: Observer designs cached within the process: key -> design.
_DESIGN_CACHE: dict[tuple[Any, ...], Any] = {}


def clear_design_cache() -> None:
    """Forget the observer designs cached by :func:`observer_design`."""
    _DESIGN_CACHE.clear()


def _observers() -> Any:
    import coopdiag.observers as obs

    return obs


def _cooperation() -> Any:
    import coopdiag.cooperation as coop

    return coop


def _model_key(model: Any) -> tuple[Any, ...]:
    return (
        type(model).__name__,
        getattr(model, "coefficients_set", None),
        repr(getattr(model, "params", None)),
    )


def observer_design(model: Any, C: FloatArray, scenario: Scenario) -> tuple[Any, float]:
    """The robot's UIO + FAFE design, from the process cache or designed now.

    Parameters
    ----------
    model : robot model
    C : ndarray, shape (p, n)
    scenario : Scenario
        Its ``[observer]`` table gives the design parameters.

    Returns
    -------
    design : RobotObserverDesign
    seconds : float
        Design time (0.0 when cached).

    Raises
    ------
    UIOConditionError, InfeasibleLMIError, MissingMeasurementError, SolverError
        From :func:`coopdiag.observers.design_robot_observer` (e.g. the paper's outputs).
    """
    o = scenario.observer
    key = (
        _model_key(model),
        C.shape,
        C.tobytes(),
        o.sigma,
        o.mu,
        o.decay,
        None if o.poles is None else tuple(o.poles),
        o.n_phi,
        o.phidot_max,
    )
    if key in _DESIGN_CACHE:
        return _DESIGN_CACHE[key], 0.0
    t0 = _time.perf_counter()
    design = _observers().design_robot_observer(
        model,
        C,
        sigma=o.sigma,
        mu=o.mu,
        decay=o.decay,
        poles=None if o.poles is None else np.asarray(o.poles, dtype=np.float64),
        n_phi=o.n_phi,
        phidot_max=o.phidot_max,
    )
    seconds = _time.perf_counter() - t0
    _DESIGN_CACHE[key] = design
    return design, seconds


def learning_rate(design: Any, scenario: Scenario | ObserverConfig) -> FloatArray:
    """The FAFE learning rate ``Psi`` (r, r) of a design, from the ``[observer]`` table.

    ``psi_scaling = "none"``: ``Psi = psi I`` (or ``diag(psi)``). ``"normalized"``:
    ``Psi = diag(psi)^(1/2) H^-1 diag(psi)^(1/2)`` with
    ``H = mean over phi of N(phi)^T P N(phi)``, ``N(phi) = E B(phi)`` (the mean is taken on
    a uniform grid of 16 headings, exact for these second-order trigonometric polynomials).

    Parameters
    ----------
    design : RobotObserverDesign
    scenario : Scenario or ObserverConfig
        A scenario, or its (or a team file's) ``[observer]`` table.

    Returns
    -------
    ndarray, shape (r, r)
        Symmetric positive definite.
    """
    o = scenario if isinstance(scenario, ObserverConfig) else scenario.observer
    r = int(np.asarray(design.EB0).shape[1])
    psi = np.asarray(o.psi, dtype=np.float64) * np.ones(r)
    if o.psi_scaling == "none":
        return np.diag(psi)
    phis = 2.0 * np.pi * np.arange(16) / 16
    P = np.asarray(design.P, dtype=np.float64)
    H = np.zeros((r, r))
    for ph in phis:
        N = design.EB0 + np.cos(ph) * design.EBc + np.sin(ph) * design.EBs
        H += N.T @ P @ N
    H /= phis.size
    Hinv = np.linalg.inv(0.5 * (H + H.T))
    sq = np.sqrt(psi)
    out = sq[:, None] * Hinv * sq[None, :]
    return np.asarray(0.5 * (out + out.T), dtype=np.float64)


# ---------------------------------------------------------------------- set-up


@dataclass
class _Setup:
    """Everything fixed during a run (arrays stacked over robots)."""

    R: int
    n: int
    p: int
    r: int
    q: int
    N: int
    dt: float
    sensor_every: int
    control_every: int
    ranging_every: int
    latency_steps: int
    store_every: int
    models: list[Any]
    groups: list[tuple[Any, Any, NDArray[np.intp]]]  # (model, design, robot indices)
    gid: NDArray[np.int64]  # group of each robot; the matrices below are stacked per group
    A0: FloatArray
    A1: FloatArray
    B0: FloatArray
    Bc: FloatArray
    Bs: FloatArray
    Dx: FloatArray
    phi_i: int
    phidot_i: int
    C: FloatArray
    Psi: FloatArray
    M: FloatArray
    Ly: FloatArray
    Py0: FloatArray
    Py1: FloatArray
    EB0: FloatArray
    EBc: FloatArray
    EBs: FloatArray
    F0: FloatArray
    F1: FloatArray
    F2: FloatArray
    sigma: FloatArray
    phi_out: int
    phidot_out: int
    out_state: NDArray[np.int64]
    out_pos_axis: NDArray[np.int64]
    vel_out: NDArray[np.int64]
    noise_std: FloatArray
    gains: PIDGains
    u_max: float
    feedback_y: bool
    wrap_heading: bool
    lookahead: float
    alpha: float
    design_time: float
    notes: tuple[str, ...] = ()


def _prepare(scn: Scenario) -> _Setup:
    dt = scn.simulation.dt
    models = [rc.make_model() for rc in scn.robots]
    dims = {(int(m.n_states), int(m.n_inputs), int(m.Dx.shape[1])) for m in models}
    if len(dims) != 1:
        raise ScenarioError(
            "robots: every robot of a team must have the same numbers of states, inputs and "
            f"disturbances; received {sorted(dims)}. Use one model per scenario."
        )
    n, r, q = dims.pop()
    if n != 6:
        raise ScenarioError(f"robots: the engine needs 6-state robots, received {n} states")
    phi_i = int(models[0].phi_index)
    phidot_i = int(models[0].phidot_index)
    C = output_matrix(models[0], scn.sensors.outputs)
    p = C.shape[0]
    # observer designs (one per distinct model), cached within the process
    by_key: dict[tuple[Any, ...], list[int]] = {}
    for i, m in enumerate(models):
        by_key.setdefault(_model_key(m), []).append(i)
    groups: list[tuple[Any, Any, NDArray[np.intp]]] = []
    gid = np.zeros(len(models), dtype=np.int64)
    design_time = 0.0
    obs = _observers()
    for g, idx in enumerate(by_key.values()):
        model = models[idx[0]]
        design, secs = observer_design(model, C, scn)
        design_time += secs
        groups.append((model, design, np.asarray(idx, dtype=np.intp)))
        gid[idx] = g
    designs = [design for _, design, _ in groups]
    gmodels = [model for model, _, _ in groups]
    d0 = designs[int(gid[0])]
    psis = [learning_rate(design, scn) for design in designs]
    settle_notes: list[str] = []
    for (_, design, members), psi in zip(groups, psis, strict=True):
        obs.check_step_size(design, dt, psi)
        msg = obs.settle_check(design, psi, scn.observer.max_settle).warning(
            scn.simulation.duration)
        if msg is not None:
            settle_notes.append(msg if len(groups) == 1 else f"robots {members.tolist()}: {msg}")

    # one set of matrices per group (a team of one model shares one set, kept in cache)
    def stack(get: Callable[[Any], FloatArray]) -> FloatArray:
        return np.ascontiguousarray(np.stack([np.asarray(get(x), dtype=np.float64)
                                              for x in designs]))

    def stack_m(get: Callable[[Any], FloatArray]) -> FloatArray:
        return np.ascontiguousarray(np.stack([np.asarray(get(x), dtype=np.float64)
                                              for x in gmodels]))

    out_state = np.argmax(C, axis=1).astype(np.int64)
    out_pos_axis = np.where(out_state < 2, out_state, -1).astype(np.int64)
    vel_out = np.array([int(np.flatnonzero(out_state == 3)[0]),
                        int(np.flatnonzero(out_state == 4)[0])], dtype=np.int64)
    s = scn.sensors
    std_of = {2: s.phi_std, 3: s.velocity_std, 4: s.velocity_std, 5: s.phidot_std}
    noise_std = np.array([std_of.get(int(j), 0.0) for j in out_state], dtype=np.float64)
    lim = scn.control.torque_limit
    return _Setup(
        R=len(models), n=n, p=p, r=r, q=q, N=scn.n_steps, dt=dt,
        sensor_every=round(1.0 / (s.rate * dt)),
        control_every=round(1.0 / (scn.control.rate * dt)),
        ranging_every=round(1.0 / (scn.ranging.rate * dt)),
        latency_steps=round(scn.communication.latency / dt),
        store_every=scn.simulation.store_every,
        models=models, groups=groups, gid=gid,
        A0=stack_m(lambda m: m.A_parts()[0]), A1=stack_m(lambda m: m.A_parts()[1]),
        B0=stack_m(lambda m: m.B_affine()[0]), Bc=stack_m(lambda m: m.B_affine()[1]),
        Bs=stack_m(lambda m: m.B_affine()[2]), Dx=stack_m(lambda m: m.Dx),
        phi_i=phi_i, phidot_i=phidot_i,
        C=np.ascontiguousarray(np.asarray(d0.C, dtype=np.float64)),
        Psi=np.ascontiguousarray(np.stack(psis)),
        M=stack(lambda d: d.M), Ly=stack(lambda d: d.Ly), Py0=stack(lambda d: d.Py0),
        Py1=stack(lambda d: d.Py1), EB0=stack(lambda d: d.EB0), EBc=stack(lambda d: d.EBc),
        EBs=stack(lambda d: d.EBs), F0=stack(lambda d: d.F0), F1=stack(lambda d: d.F1),
        F2=stack(lambda d: d.F2),
        sigma=np.array([float(d.sigma) for d in designs]),
        phi_out=int(d0.phi_output),
        phidot_out=-1 if d0.phidot_output is None else int(d0.phidot_output),
        out_state=out_state, out_pos_axis=out_pos_axis, vel_out=vel_out, noise_std=noise_std,
        gains=pid_gains(scn.control.poles),
        u_max=math.inf if lim is None else float(lim),
        feedback_y=scn.control.feedback == "measurement",
        wrap_heading=scn.control.heading_error == "wrapped",
        lookahead=scn.control.lookahead if scn.heading_law() == "path" else 0.0,
        alpha=filter_gain(dt, scn.diagnosis.filter_time_constant),
        design_time=design_time,
        notes=tuple(settle_notes),
    )


# ---------------------------------------------------------------------- localization

#: Extra distance (m) around each robot's reference path (its bounding disk) within which
#: it is assumed to stay when the candidate range pairs are chosen at set-up.
PAIR_MARGIN = 1.0
#: Most range values kept in ``SimulationResult.ranges`` (fixes x pairs); beyond, only the
#: pairs of robot 0 are stored (the memory bound of large teams).
RANGES_STORE_MAX = 2_000_000
#: The inputs (references, faults, disturbances, sensor noise) are generated in blocks of
#: about this many values per (steps, robots, 6) array, not for the whole run at once.
BLOCK_VALUES = 1 << 20
#: Large teams (more than :data:`ITERATIVE_ABOVE` robots): Gauss–Newton step tolerance
#: (relative to ``1 + ||x||_inf``) and conjugate-gradient tolerance of the iterative
#: localization solver. Measured on a 1000-robot team (docs/paper-notes.md, L8): the fixes
#: differ from the exact centralized solution by < 1e-6 m (the CRLB is ~0.02 m).
ITERATIVE_TOL = 1e-6
ITERATIVE_CG_RTOL = 1e-4
#: Teams of more robots than this use the iterative localization solver. It is faster from
#: ~5 robots on (0.31 against 0.41 ms per fix at 10 robots, 0.36 against 1.25 at 30) and
#: has no (2k x 2k) eigendecomposition, whose multithreaded LAPACK call was measured at
#: 4.4 ms per fix for 20 robots when the two cores were shared with other work.
ITERATIVE_ABOVE = 8


@dataclass
class _Ranging:
    """Ranging/localization machinery of a run."""

    beacons: FloatArray
    pairs: NDArray[np.int64]
    problem: Any
    config: Any  # cooperation.RangingConfig
    last: FloatArray  # warm start (R, 2)
    first: bool
    iterative: bool  # large team: matrix-free CG solver, warm start from the known poses
    centers: FloatArray  # (R, 2) centre of each robot's reach disk
    reach: FloatArray  # (R,) its radius + PAIR_MARGIN (widened when the robot leaves it)
    comm: float
    left: dict[int, float]  # robot -> first time it was outside its reach disk
    versions: list[NDArray[np.int64]]  # the candidate pairs, each time they grew
    status: NDArray[np.int8] | None = None  # integrity status of the last fix (R,)
    sigma: FloatArray | None = None  # the pairs' range standard deviations (m,)
    sigma_version: int = -1  # index in versions of the pairs sigma belongs to


def _canonical(pairs: NDArray[np.int64], a: int) -> NDArray[np.int64]:
    """Distinct pairs, beacon-robot ones by (robot, beacon) first, then robot-robot by (i, j)."""
    u = np.unique(pairs, axis=0)
    br = u[:, 0] < a
    head = u[br][np.lexsort((u[br][:, 0], u[br][:, 1]))]
    return np.vstack([head, u[~br]]).astype(np.int64).reshape(-1, 2)


def _columns(sub: NDArray[np.int64], full: NDArray[np.int64]) -> NDArray[np.intp]:
    """Row of each pair of ``sub`` in ``full`` (every pair of ``sub`` is in ``full``)."""
    width = int(max(sub.max(initial=0), full.max(initial=0))) + 1
    code_full = full[:, 0] * width + full[:, 1]
    order = np.argsort(code_full)
    pos = np.searchsorted(code_full[order], sub[:, 0] * width + sub[:, 1])
    return np.asarray(order[pos], dtype=np.intp)


def _reach_disks(scn: Scenario, start: FloatArray) -> tuple[FloatArray, FloatArray]:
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


def _range_pairs(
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
        pairs = _canonical(np.vstack([pairs, extra]), a)
    return pairs


def _setup_ranging(scn: Scenario, x: FloatArray) -> _Ranging:
    """Candidate pairs from the robots' reach disks (k-d trees), the problem, the model."""
    coop = _cooperation()
    R = x.shape[0]
    beacons = np.asarray([b.position for b in scn.beacons], dtype=np.float64).reshape(-1, 2)
    centers, radii = _reach_disks(scn, x[:, :2])
    reach = radii + PAIR_MARGIN
    pairs = _range_pairs(beacons, centers, reach, scn.communication.range)
    iterative = R > ITERATIVE_ABOVE
    problem = coop.LocalizationProblem(beacons, pairs, R,
                                       solver="iterative" if iterative else "auto")
    rcfg = scn.ranging
    ranging_config = coop.RangingConfig(
        sigma=rcfg.sigma,
        bias=rcfg.bias,
        nlos_probability=rcfg.nlos_probability,
        nlos_scale=rcfg.nlos_scale,
        # a range is missing if the measurement drops out or its message is lost
        dropout=1.0 - (1.0 - rcfg.dropout) * (1.0 - scn.communication.loss),
        two_way=rcfg.two_way,
        two_way_anchors=rcfg.two_way_anchors,
        scale=rcfg.scale,
    )
    return _Ranging(beacons=beacons, pairs=pairs, problem=problem, config=ranging_config,
                    last=x[:, :2].copy() if iterative else np.ones((R, 2)), first=True,
                    iterative=iterative, centers=centers, reach=reach,
                    comm=float(scn.communication.range), left={}, versions=[pairs])


def _localize_step(
    scn: Scenario, rg: _Ranging, true_pos: FloatArray, t: float, rng: np.random.Generator
) -> tuple[FloatArray, NDArray[np.bool_], FloatArray]:
    """Range, then solve: (positions (R, 2) with NaN, ok (R,), ranges (m,))."""
    coop = _cooperation()
    R = true_pos.shape[0]
    a = rg.beacons.shape[0]
    nodes = np.vstack([rg.beacons, true_pos])
    p0, p1 = rg.pairs[:, 0], rg.pairs[:, 1]
    if scn.communication.obstacles:
        obstacles = [np.asarray(o, dtype=np.float64) for o in scn.communication.obstacles]
        nb = coop.neighbors(nodes, scn.communication.range, obstacles, sparse=True)
        linked = np.asarray(nb[p0, p1]).reshape(-1).astype(bool)
    else:  # the same rule as neighbors() without obstacles, on the candidate pairs only
        gap = nodes[p0] - nodes[p1]
        linked = np.hypot(gap[:, 0], gap[:, 1]) <= scn.communication.range
    ranges = np.full(rg.pairs.shape[0], np.nan)
    if linked.any():  # a pair out of range or sight draws nothing
        ranges[linked] = coop.measure_ranges(nodes, rg.pairs[linked], rg.config, rng,
                                             n_anchors=a)
    # the paper's start x0 = ones at a small team's first fix; a large team's first fix
    # starts from the known initial poses (rg.last at set-up): a non-convex problem of
    # thousands of unknowns started from one point would not converge
    x0 = np.ones((R, 2)) if rg.first and not rg.iterative else rg.last
    # the integrity checks (consistency needs the ranges' standard deviation)
    if rg.sigma_version != len(rg.versions):  # once per set of pairs
        rg.sigma = rg.config.pair_sigma(rg.pairs, a) if rg.config.sigma > 0 else None
        rg.sigma_version = len(rg.versions)
    sigma = rg.sigma
    if rg.iterative:
        res = rg.problem.solve(ranges, x0, method=scn.ranging.method, covariance=False,
                               two_phase=False, tol=ITERATIVE_TOL, cg_rtol=ITERATIVE_CG_RTOL,
                               sigma=sigma)
    else:
        res = rg.problem.solve(ranges, x0, method=scn.ranging.method, covariance=False,
                               sigma=sigma)
    pos = np.asarray(res.positions, dtype=np.float64).reshape(R, 2)
    status = np.asarray(res.status, dtype=np.int8).reshape(R)
    # per robot: an untrusted robot keeps its dead reckoning, the others take their fixes
    ok = np.asarray(res.trusted, dtype=bool).reshape(R) & np.all(np.isfinite(pos), axis=1)
    pos = np.where(ok[:, None], pos, np.nan)
    rg.last = np.where(ok[:, None], pos, rg.last)  # warm start from trusted fixes only
    rg.first = False
    rg.status = status
    gone = np.hypot(*(true_pos - rg.centers).T)
    out = np.flatnonzero(gone > rg.reach)
    if out.size:  # widen the robots' neighbourhoods: from the next fix on, all pairs range
        for i in out.tolist():
            rg.left.setdefault(i, t)
        rg.reach[out] = gone[out] + PAIR_MARGIN
        grown = _canonical(np.vstack([rg.pairs, _range_pairs(rg.beacons, rg.centers,
                                                             rg.reach, rg.comm)]), a)
        if grown.shape[0] > rg.pairs.shape[0]:
            rg.pairs = grown
            rg.versions.append(grown)
            rg.problem = coop.LocalizationProblem(
                rg.beacons, grown, R, solver="iterative" if rg.iterative else "auto")
    return pos, ok, ranges


# ---------------------------------------------------------------------- inputs in blocks


@dataclass
class _Block:
    """Inputs of the steps ``[kb, ke)``: references, faults, disturbances, sensor noise."""

    kb: int
    ke: int
    j0: int  # first sensor sample of the block
    ref_x: FloatArray  # (ke - kb, R, n)
    ref_a: FloatArray  # (ke - kb, R, 3)
    fault_half: FloatArray  # half steps 2 kb .. min(2 ke, 2 N)
    dist_half: FloatArray
    noise: FloatArray  # (samples, R, p)


def _disturbance_block(
    cfg: Any, R: int, q: int, t: FloatArray, rng: np.random.Generator,
    carry: dict[str, FloatArray],
) -> FloatArray:
    """:func:`disturbance_signal` on a block of the half-step grid, continued across blocks.

    The first block is :func:`disturbance_signal` itself (the same draws and operations).
    A later block starts at the previous block's last half step (shared), so its first
    noise sample is the carried one and the low-pass recursion continues from it:
    ``n_{j+1} = a n_j + sqrt(1 - a^2) w_j``.
    """
    if cfg.noise_std <= 0 or t.size == 0:
        return disturbance_signal(cfg, R, q, t, rng)
    from scipy.signal import lfilter

    base = disturbance_signal(cfg.model_copy(update={"amplitude": 1.0, "noise_std": 0.0}),
                              R, q, t, rng)
    h = float(t[1] - t[0]) if t.size > 1 else 1.0
    a = math.exp(-2.0 * math.pi * cfg.noise_bandwidth * h)
    if "n" not in carry:  # as disturbance_signal: stationary from the first sample
        w = rng.standard_normal((t.size, R, q))
        drive = w * math.sqrt(1.0 - a * a)
        drive[0] = w[0]
        n = lfilter([1.0], [1.0, -a], drive, axis=0)
    else:
        n = np.empty((t.size, R, q))
        n[0] = carry["n"]
        if t.size > 1:
            w = rng.standard_normal((t.size - 1, R, q))
            n[1:] = lfilter([1.0], [1.0, -a], w * math.sqrt(1.0 - a * a), axis=0,
                            zi=(a * carry["n"])[None])[0]
    carry["n"] = n[-1].copy()
    out = base
    out += cfg.noise_std * n
    return np.asarray(cfg.amplitude * out, dtype=np.float64)


def _make_block(
    scn: Scenario, S: _Setup, kb: int, ke: int, rng: np.random.Generator,
    carry: dict[str, FloatArray],
) -> _Block:
    """Generate the inputs of steps ``[kb, ke)``, drawing in the documented order."""
    dt, N = S.dt, S.N
    t_step = np.arange(kb, ke) * dt
    ref_x, ref_a = reference_arrays([rc.reference for rc in scn.robots], t_step,
                                    heading=scn.heading_law())
    h_end = min(2 * ke, 2 * N)
    t_half = np.arange(2 * kb, h_end + 1, dtype=np.float64) * (0.5 * dt)
    fault_half = fault_signal(scn.faults, S.R, S.r, t_half)
    dist_half = _disturbance_block(scn.disturbance, S.R, S.q, t_half, rng, carry)
    j0 = -(-kb // S.sensor_every)
    rows = max(0, (ke - 1) // S.sensor_every - j0 + 1)
    if np.any(S.noise_std > 0):
        noise = rng.standard_normal((rows, S.R, S.p)) * S.noise_std
    else:
        noise = np.zeros((rows, S.R, S.p))
    return _Block(kb=kb, ke=ke, j0=j0,
                  ref_x=np.ascontiguousarray(ref_x), ref_a=np.ascontiguousarray(ref_a),
                  fault_half=np.ascontiguousarray(fault_half),
                  dist_half=np.ascontiguousarray(dist_half),
                  noise=np.ascontiguousarray(noise))


# ---------------------------------------------------------------------- numpy path


def _numpy_steps(
    S: _Setup, k0: int, k1: int, blk: _Block, ftc: bool,
    st: dict[str, FloatArray], out: dict[str, FloatArray],
) -> int:
    """The reference path: the kernel's loop with numpy over robots (same order)."""
    obs = _observers()
    x, z, xi, y = st["x"], st["z"], st["xi"], st["y"]
    integ, resid, odo, fix, odo_fix = st["integ"], st["resid"], st["odo"], st["fix"], st["odo_fix"]
    pos_cols = np.flatnonzero(S.out_pos_axis >= 0)
    pos_ax = S.out_pos_axis[pos_cols]
    loc_cols = np.flatnonzero(S.out_pos_axis < 0)
    dt, half = S.dt, 0.5 * S.dt
    xh = np.empty((S.R, S.n))
    fh = np.empty((S.R, S.r))
    ey = np.empty((S.R, S.p))
    gid = S.gid
    A0, A1, B0, Bc, Bs = S.A0[gid], S.A1[gid], S.B0[gid], S.Bc[gid], S.Bs[gid]
    fault_half, dist_half, noise = blk.fault_half, blk.dist_half, blk.noise
    ref_x, ref_a = blk.ref_x, blk.ref_a

    def plant(xx: FloatArray, uu: FloatArray, ff: FloatArray, dd: FloatArray) -> FloatArray:
        der = np.empty_like(xx)
        for g, (model, _, idx) in enumerate(S.groups):  # a loop over robot *models*
            der[idx] = model.f(xx[idx], uu[idx] + ff[idx]) + dd[idx] @ S.Dx[g].T
        return der

    def observer(zz: FloatArray, xx: FloatArray, uu: FloatArray) -> tuple[FloatArray, FloatArray]:
        dz = np.empty_like(zz)
        dxi = np.empty_like(xx)
        for g, (_, design, idx) in enumerate(S.groups):
            dz[idx], dxi[idx], _, _ = obs.observer_rhs(design, S.Psi[g], zz[idx], xx[idx],
                                                       y[idx], uu[idx])
        return dz, dxi

    for k in range(k0, k1):
        kk = k - blk.kb
        y[:, pos_cols] = fix[:, pos_ax] + odo[:, pos_ax] - odo_fix[:, pos_ax]
        if k % S.sensor_every == 0:
            jn = k // S.sensor_every - blk.j0
            y[:, loc_cols] = x[:, S.out_state[loc_cols]] + noise[jn][:, loc_cols]
        for g, (_, design, idx) in enumerate(S.groups):
            xh[idx], ey[idx], fh[idx] = obs.observer_outputs(design, S.Psi[g], z[idx],
                                                             xi[idx], y[idx])
        resid += S.alpha * (np.linalg.norm(ey, axis=1) - resid)
        if k % S.control_every == 0:
            t_ctrl = S.control_every * dt
            xfb = y.copy() if S.feedback_y else xh
            u = computed_torque(xfb, ref_x[kk], ref_a[kk], integ, S.gains, A0, A1, B0, Bc, Bs,
                                S.phi_i, S.phidot_i, 0.5 * t_ctrl, S.wrap_heading,
                                S.lookahead)
            if ftc:
                u = u - fh
            u = np.clip(u, -S.u_max, S.u_max)
            st["uh"][:] = u
            integ += tracking_error(ref_x[kk], xfb, S.wrap_heading, S.lookahead) * t_ctrl
        else:
            u = st["uh"].copy()
        if k % S.store_every == 0:
            ks = k // S.store_every
            out["x"][ks] = x
            out["xh"][ks] = xh
            out["y"][ks] = y
            out["u"][ks] = u
            out["fh"][ks] = fh
            out["res"][ks] = resid
        if k >= S.N:
            continue
        f0, fm, f1 = fault_half[2 * kk], fault_half[2 * kk + 1], fault_half[2 * kk + 2]
        d0, dm, d1 = dist_half[2 * kk], dist_half[2 * kk + 1], dist_half[2 * kk + 2]
        try:
            k1x = plant(x, u, f0, d0)
            k2x = plant(x + half * k1x, u, fm, dm)
            k3x = plant(x + half * k2x, u, fm, dm)
            k4x = plant(x + dt * k3x, u, f1, d1)
            a1, b1 = observer(z, xi, u)
            a2, b2 = observer(z + half * a1, xi + half * b1, u)
            a3, b3 = observer(z + half * a2, xi + half * b2, u)
            a4, b4 = observer(z + dt * a3, xi + dt * b3, u)
        except DimensionError:  # a model refused a non-finite intermediate state
            return k + 1
        x += dt / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
        z += dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        xi += dt / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
        odo += y[:, S.vel_out] * dt
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(z)) and np.all(np.isfinite(xi))):
            return k + 1
    return -1


# ---------------------------------------------------------------------- main entry


def simulate(
    scenario: Scenario,
    *,
    seed: int | None = None,
    progress: bool | ProgressCallback = False,
    engine: Literal["numba", "numpy"] = "numba",
) -> SimulationResult:
    """Run a scenario: the whole pipeline of docs/paper-notes.md for every robot of the team.

    Parameters
    ----------
    scenario : Scenario
        The validated scenario.
    seed : int, optional
        Seed of the run's random generator; default the scenario's ``simulation.seed``.
    progress : bool or callable
        ``True`` shows a progress bar (rich) on a terminal; a callable is called as
        ``progress(steps_done, steps_total)`` after every localization interval.
    engine : {"numba", "numpy"}
        Compiled inner loop (default) or the pure-numpy reference path (same numbers).

    Returns
    -------
    SimulationResult
        See the module notes for what a large team's result holds (decimated series,
        ``ranges`` of robot 0's pairs only beyond :data:`RANGES_STORE_MAX` values).

    Raises
    ------
    ScenarioError
        If ``scenario`` is not a Scenario or its robots cannot form one team.
    UIOConditionError, InfeasibleLMIError, MissingMeasurementError
        If the observer cannot be designed for the chosen outputs (e.g. ``"paper"``).
    DimensionError
        If the step ``dt`` makes the discretized observer unstable, or on bad arguments.
    DegenerateGeometryError
        Fewer than 3 beacons, or collinear beacons (no localization possible).
    """
    if not isinstance(scenario, Scenario):
        raise ScenarioError(
            f"scenario: expected a coopdiag Scenario (Scenario.from_toml / .paper()), "
            f"received {type(scenario).__name__}"
        )
    if engine not in ("numba", "numpy"):
        raise DimensionError(f"engine: expected 'numba' or 'numpy', received {engine!r}")
    if seed is not None and not (isinstance(seed, (int, np.integer)) and seed >= 0):
        raise DimensionError(f"seed: expected a non-negative integer, received {seed!r}")
    run_seed = int(scenario.simulation.seed if seed is None else seed)
    S = _prepare(scenario)
    return _run(scenario, S, run_seed, progress, engine)


def _run(
    scn: Scenario,
    S: _Setup,
    run_seed: int,
    progress: bool | ProgressCallback,
    engine: str,
) -> SimulationResult:
    t_start = _time.perf_counter()
    rng = np.random.default_rng(run_seed)
    R, n, p, r, N, dt = S.R, S.n, S.p, S.r, S.N, S.dt
    T = N // S.store_every + 1
    out = {
        "x": np.full((T, R, n), np.nan), "xh": np.full((T, R, n), np.nan),
        "y": np.full((T, R, p), np.nan), "u": np.full((T, R, r), np.nan),
        "fh": np.full((T, R, r), np.nan), "res": np.full((T, R), np.nan),
        "ref": np.full((T, R, n), np.nan), "f": np.full((T, R, r), np.nan),
    }
    ranging_steps = list(range(0, N + 1, S.ranging_every))
    L = S.latency_steps
    # the kernel runs from one event (a ranging instant or a fix's arrival) to the next
    events = sorted(set(ranging_steps) | {k + L for k in ranging_steps if k + L <= N})
    event_ends = np.array([*events, N + 1])

    # inputs in blocks of steps (all of a small team's run in one block); a block ends on
    # an event, where the next one starts, so the noise carried across blocks continues
    # exactly (no overlap, nothing drawn twice)
    block_len = max(S.ranging_every, BLOCK_VALUES // max(R * n, 1))
    carry: dict[str, FloatArray] = {}

    def new_block(kb: int, k_need: int) -> _Block:
        want = max(k_need, kb + block_len)
        j = min(int(np.searchsorted(event_ends, want)), event_ends.size - 1)
        ke = min(N + 1, int(event_ends[j]))
        blk = _make_block(scn, S, kb, ke, rng, carry)
        first = -(-kb // S.store_every)
        ks = np.arange(first, (ke - 1) // S.store_every + 1)
        loc = ks * S.store_every - kb
        out["ref"][ks] = blk.ref_x[loc]
        out["f"][ks] = blk.fault_half[2 * loc]
        return blk

    blk = new_block(0, 1)

    # initial state: given, or on the reference at t = 0
    x = np.empty((R, n))
    for i, rc in enumerate(scn.robots):
        x[i] = rc.initial_state if rc.initial_state is not None else blk.ref_x[0, i]

    rg = _setup_ranging(scn, x)
    beacons, pairs = rg.beacons, rg.pairs
    store_all = len(ranging_steps) * pairs.shape[0] <= RANGES_STORE_MAX
    robot0 = beacons.shape[0]

    def kept_of(P: NDArray[np.int64]) -> NDArray[np.intp]:
        if store_all:
            return np.arange(P.shape[0])
        return np.flatnonzero((P[:, 0] == robot0) | (P[:, 1] == robot0))  # memory bound

    st: dict[str, FloatArray] = {
        "x": x,
        "z": np.zeros((R, n)),
        "xi": np.zeros((R, r)),
        "y": np.zeros((R, p)),
        "integ": np.zeros((R, 3)),
        "uh": np.zeros((R, r)),
        "resid": np.zeros(R),
        "odo": np.zeros((R, 2)),
        "fix": x[:, :2].copy(),  # known initial pose until the first fix arrives
        "odo_fix": np.zeros((R, 2)),
    }
    fix_time: list[float] = []
    fix_pos: list[FloatArray] = []
    fix_true: list[FloatArray] = []
    fix_ok: list[NDArray[np.bool_]] = []
    fix_status: list[Any] = []
    fix_ranges: list[tuple[int, FloatArray]] = []  # (pair-set version, stored ranges)
    pending: list[tuple[int, FloatArray, NDArray[np.bool_], FloatArray]] = []
    lost = np.zeros(R, dtype=np.int64)

    gain = scn.ranging.fix_gain

    def apply(pos: FloatArray, ok: NDArray[np.bool_], odo_snap: FloatArray) -> None:
        # dead-reckoned position at the fix's instant, corrected by gain * innovation
        pred = st["fix"][ok] + odo_snap[ok] - st["odo_fix"][ok]
        st["fix"][ok] = pred + gain * (pos[ok] - pred)
        st["odo_fix"][ok] = odo_snap[ok]

    bar, report = _progress(progress, N)
    stop = -1
    initialized = False
    one_time = 0.0
    try:
        for e_idx, k in enumerate(events):
            # fixes arriving now, then a new ranging instant
            while pending and pending[0][0] == k:
                _, pos, ok, snap = pending.pop(0)
                apply(pos, ok, snap)
            k_next = events[e_idx + 1] if e_idx + 1 < len(events) else N + 1
            if k_next > blk.ke:  # the next interval needs inputs beyond this block
                blk = new_block(k, k_next)
            if k % S.ranging_every == 0:
                t_loc = _time.perf_counter()
                version = len(rg.versions) - 1
                pos, ok, ranges = _localize_step(scn, rg, st["x"][:, :2].copy(), k * dt, rng)
                if k == 0:  # the first solve also loads the localization's compiled code
                    one_time += _time.perf_counter() - t_loc
                lost += ~ok
                fix_time.append(k * dt)
                fix_pos.append(pos)
                fix_true.append(st["x"][:, :2].copy())
                fix_ok.append(ok)
                fix_status.append(rg.status)
                fix_ranges.append((version, ranges[kept_of(rg.versions[version])]))
                if L == 0:
                    apply(pos, ok, st["odo"].copy())
                else:
                    pending.append((k + L, pos, ok, st["odo"].copy()))
            if not initialized:
                _initialize(S, st, blk.noise)
                initialized = True
                if engine == "numba":
                    # load (or compile) the kernel with an empty step range: a one-time cost
                    # per process, kept out of the run's wall time like the design
                    t_load = _time.perf_counter()
                    _advance(S, engine, k, k, blk, scn.control.fault_tolerant, st, out)
                    one_time += _time.perf_counter() - t_load
            stop = _advance(S, engine, k, k_next, blk, scn.control.fault_tolerant, st, out)
            if report is not None:
                report(min(k_next, N), N)
            if stop >= 0:
                break
    finally:
        if bar is not None:
            bar.stop()
    del blk

    notes: list[str] = [*scenario_warnings(scn), *S.notes]
    n_valid = T
    if stop >= 0:
        k_last = stop - 1
        n_valid = k_last // S.store_every + 1
    # a plant, observer or residual value that overflowed ends the series where it did
    n_stored = min(n_valid, (stop if stop >= 0 else N) // S.store_every + 1)
    bad = ~np.isfinite(out["res"][:n_stored])
    for key in ("x", "xh"):
        bad |= ~np.isfinite(out[key][:n_stored]).all(axis=2)
    if bad.any() or stop >= 0:
        j, i = np.argwhere(bad)[0] if bad.any() else (n_valid, -1)
        n_valid = min(n_valid, int(j))
        t_bad = stop * dt if i < 0 else float(j * S.store_every * dt)
        if i < 0:  # the step that overflowed was not stored: the fastest-growing robot
            i = int(np.argmax(np.nanmax(np.abs(out["x"][max(n_valid - 1, 0)]), axis=1)))
        notes.append(
            f"diverged at t = {t_bad:.4g} s (robot {int(i)}): the plant or an observer became "
            f"non-finite; the series end at t = {max(n_valid - 1, 0) * S.store_every * dt:.4g} s"
        )
    time_arr = np.arange(n_valid, dtype=np.float64) * float(S.store_every * dt)
    sl = slice(0, n_valid)
    state = out["x"][sl]
    wmax = np.nanmax(np.abs(state[:, :, S.phidot_i]), axis=0) if n_valid else np.zeros(R)
    for i in np.flatnonzero((wmax > scn.observer.phidot_max) | (lost > 0)).tolist():
        if wmax[i] > scn.observer.phidot_max:
            notes.append(
                f"robot {i}: |phi_dot| reached {wmax[i]:.4g} rad/s, outside the observer "
                f"design range |phi_dot| <= {scn.observer.phidot_max:g}"
            )
        if lost[i]:
            notes.append(_lost_fix_note(i, fix_status, fix_ok, len(fix_time)))
    for i, t_left in sorted(rg.left.items()):
        notes.append(
            f"robot {i}: at t = {t_left:.4g} s it was more than {PAIR_MARGIN:g} m outside "
            "the disk of its reference path for which its candidate range partners were "
            "chosen; from the next fix on its neighbourhood was widened to its position"
        )
    final = rg.pairs
    kept = kept_of(final)
    if not store_all:
        notes.append(
            f"ranges: stored for robot 0's {kept.size} pairs only ({final.shape[0]} candidate "
            f"pairs x {len(fix_time)} fixes exceed {RANGES_STORE_MAX:,} values); 'pairs' "
            "lists those"
        )
    diff_drive = [i for i, rc in enumerate(scn.robots) if not robot_kind(rc.model).holonomic]
    if diff_drive:
        law = scn.heading_law()
        how = ("they follow the path only approximately (lateral slip is not compensated)"
               if law == "path" else "with control.heading = 'reference' they cannot follow "
               "the path (set control.heading = 'path', the default for unicycle teams)")
        notes.append(
            f"robots {diff_drive} are differential-drive: the computed-torque + PID tracking "
            f"controller is designed for holonomic robots; {how}"
        )
    notes.extend(tracking_divergence(time_arr, state, out["ref"][sl], scn.diagnosis.startup))
    kf = int(np.searchsorted(np.asarray(fix_time), time_arr[-1] if n_valid else 0.0,
                             side="right"))
    residual = out["res"][sl]
    fault_estimate = out["fh"][sl]
    threshold, fault_threshold = _thresholds(scn, S, run_seed, engine)
    dts = S.store_every * dt
    alarm = persistent_alarm(residual, threshold, dts, scn.diagnosis.persistence)
    fault_alarm = persistent_alarm(np.abs(fault_estimate), fault_threshold, dts,
                                   scn.diagnosis.fault_persistence)
    m = kept.size
    # every fix's ranges in the columns of the final pairs (NaN: not a candidate yet)
    table = np.full((kf, m), np.nan)
    cols = [_columns(v[kept_of(v)], final[kept]) for v in rg.versions]
    for row, (version, values) in enumerate(fix_ranges[:kf]):
        table[row, cols[version]] = values
    return SimulationResult(
        time=time_arr,
        state=state,
        estimate=out["xh"][sl],
        reference=out["ref"][sl],
        output=out["y"][sl],
        input=out["u"][sl],
        fault=out["f"][sl],
        fault_estimate=fault_estimate,
        residual=residual,
        threshold=threshold,
        alarm=alarm,
        fix_time=np.asarray(fix_time[:kf], dtype=np.float64),
        fix_position=np.asarray(fix_pos[:kf], dtype=np.float64).reshape(-1, R, 2),
        fix_true=np.asarray(fix_true[:kf], dtype=np.float64).reshape(-1, R, 2),
        fix_converged=np.asarray(fix_ok[:kf], dtype=bool).reshape(-1, R),
        fix_status=np.asarray(fix_status[:kf], dtype=np.int64).reshape(-1, R),
        ranges=table,
        pairs=final[kept],
        beacons=beacons,
        state_names=tuple(getattr(S.models[0], "state_names", ())),
        output_names=tuple(
            str(np.asarray(getattr(S.models[0], "state_names", range(n)))[j])
            for j in S.out_state
        ),
        input_names=tuple(getattr(S.models[0], "input_names", ())),
        scenario=scn,
        seed=run_seed,
        wall_time_s=_time.perf_counter() - t_start - one_time,
        design_time_s=S.design_time + one_time,
        notes=tuple(notes),
        fault_threshold=fault_threshold,
        fault_alarm=fault_alarm,
    )


def _lost_fix_note(
    i: int, fix_status: list[Any], fix_ok: list[NDArray[np.bool_]], n_fix: int
) -> str:
    """Warning for robot ``i``'s rejected fixes, counted by integrity status (why)."""
    from coopdiag.cooperation import integrity as ig

    ok = np.array([v[i] for v in fix_ok], dtype=bool)
    st = np.array([-1 if s is None else int(s[i]) for s in fix_status], dtype=np.int64)
    why = {
        ig.NOT_CONVERGED: "not converged (the solver missed its tolerance)",
        ig.INCONSISTENT: "rejected as inconsistent (range residuals fail the chi-square "
        f"test at false-alarm {ig.FALSE_ALARM:g})",
        ig.AMBIGUOUS: "rejected as ambiguous (a mirror image fits within noise, or "
        f"dilution of precision above {ig.MAX_DOP:g})",
        ig.UNLOCALIZABLE: "unlocalizable (too few neighbours in range and sight to "
        "determine the position)",
    }
    parts = [f"{int(np.sum(~ok & (st == code)))} {text}" for code, text in why.items()
             if np.any(~ok & (st == code))]
    other = int(np.sum(~ok & ~np.isin(st, list(why))))
    if other:
        parts.append(f"{other} untrusted or non-finite")
    n_lost = int(np.sum(~ok))
    return (
        f"robot {i}: no position fix at {n_lost} of {n_fix} ranging instants: "
        f"{'; '.join(parts)}; it dead-reckoned from its last fix"
    )


def _initialize(S: _Setup, st: dict[str, FloatArray], noise: FloatArray) -> None:
    """Outputs at t = 0, ``x_hat0`` from them, ``z0 = x_hat0 + L_y y0``, ``xi0 = -F e_y0``."""
    x, y = st["x"], st["y"]
    pos = S.out_pos_axis >= 0
    y[:, pos] = st["fix"][:, S.out_pos_axis[pos]]
    y[:, ~pos] = x[:, S.out_state[~pos]] + noise[0][:, ~pos]
    xh0 = y @ np.linalg.pinv(S.C).T
    gid = S.gid
    st["z"][:] = xh0 + np.einsum("rij,rj->ri", S.Ly[gid], y)
    ey0 = xh0 @ S.C.T - y
    phi = y[:, S.phi_out]
    F = (S.F0[gid] + np.cos(phi)[:, None, None] * S.F1[gid]
         + np.sin(phi)[:, None, None] * S.F2[gid])
    st["xi"][:] = -np.einsum("rij,rj->ri", F, ey0)


def _advance(
    S: _Setup, engine: str, k0: int, k1: int, blk: _Block, ftc: bool,
    st: dict[str, FloatArray], out: dict[str, FloatArray],
) -> int:
    if engine == "numpy":
        return _numpy_steps(S, k0, k1, blk, ftc, st, out)
    from coopdiag.simulation._kernels import run_steps

    return int(
        run_steps(
            k0, k1, blk.kb, blk.j0, S.N, S.dt, S.sensor_every, S.store_every,
            S.control_every, S.gid,
            S.A0, S.A1, S.B0, S.Bc, S.Bs, S.Dx, S.phi_i, S.phidot_i,
            blk.fault_half, blk.dist_half,
            S.out_state, S.out_pos_axis, S.vel_out, blk.noise,
            S.M, S.Ly, S.C, S.Py0, S.Py1, S.EB0, S.EBc, S.EBs, S.F0, S.F1, S.F2, S.Psi,
            S.sigma, S.phi_out, S.phidot_out,
            blk.ref_x, blk.ref_a, S.gains.kp, S.gains.ki, S.gains.kd, ftc, S.u_max,
            S.feedback_y, S.wrap_heading, S.lookahead,
            S.alpha,
            st["x"], st["z"], st["xi"], st["y"], st["integ"], st["uh"], st["resid"], st["odo"],
            st["fix"], st["odo_fix"],
            out["x"], out["xh"], out["y"], out["u"], out["fh"], out["res"],
        )
    )


def _thresholds(
    scn: Scenario, S: _Setup, seed: int, engine: str
) -> tuple[FloatArray, FloatArray]:
    """Residual thresholds (R,) and per-actuator fault-estimate thresholds (R, r)."""
    d = scn.diagnosis
    nominal_needed = d.threshold == "nominal" or d.fault_threshold == "nominal"
    res = None
    if nominal_needed:
        # calibrate on a nominal run of the same scenario, another seed (documented)
        nominal = scn.with_overrides({"faults": [], "diagnosis.threshold": 1.0,
                                      "diagnosis.fault_threshold": 1.0})
        res = _run(nominal, _prepare(nominal), seed + 1, False, engine)

    def from_nominal(series: FloatArray, time: FloatArray) -> FloatArray:
        return threshold_from_nominal(
            series, time, rule=d.threshold_rule, k=d.threshold_k,
            quantile=d.threshold_quantile, margin=d.threshold_margin, startup=d.startup,
        )

    if d.threshold != "nominal":
        threshold = np.full(S.R, float(d.threshold))
    else:
        assert res is not None
        threshold = from_nominal(res.residual, res.time)
    if d.fault_threshold != "nominal":
        fault_threshold = np.broadcast_to(
            np.asarray(d.fault_threshold, dtype=np.float64), (S.R, S.r)).copy()
    else:
        assert res is not None
        fa = np.abs(res.fault_estimate)
        fault_threshold = from_nominal(fa.reshape(fa.shape[0], -1), res.time).reshape(S.R, S.r)
    return threshold, fault_threshold


def _progress(
    progress: bool | ProgressCallback, total: int
) -> tuple[Any, ProgressCallback | None]:
    if callable(progress):
        return None, progress
    if not progress:
        return None, None
    import sys

    if not sys.stderr.isatty():
        return None, None
    from rich.progress import Progress

    bar = Progress(transient=True)
    task = bar.add_task("simulating", total=total)
    bar.start()

    def report(done: int, tot: int) -> None:
        bar.update(task, completed=done)

    return bar, report
