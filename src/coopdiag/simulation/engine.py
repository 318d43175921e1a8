"""The team engine: plant, sensors, ranging, cooperative localization, UIO, FAFE, control.

Per integration step ``k`` (time ``t_k = k dt``), for every robot (SPEC §1):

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

Alarms, detection, isolation and the metrics are evaluated from the stored series
(:mod:`coopdiag.diagnosis`); the residual itself is filtered online at every step.

Two paths compute the same numbers: ``engine="numba"`` (default; a compiled loop over the
steps between two localization events, robots looped inside) and ``engine="numpy"`` (the
reference: numpy vectorized over robots, the models' nonlinear ``f`` and the observers'
``observer_rhs``). The one-time observer design (LMIs) is cached per (model, C, observer
parameters) within a process (:func:`clear_design_cache`).

Randomness: one ``numpy.random.Generator`` from the seed, drawn in a fixed order
(disturbance noise, sensor noise, then every ranging instant in time order), so a scenario
and a seed give a bit-identical run.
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
from coopdiag.models import Omni3
from coopdiag.simulation.controllers import PIDGains, computed_torque, heading_error, pid_gains
from coopdiag.simulation.profiles import disturbance_signal, fault_signal
from coopdiag.simulation.result import SimulationResult
from coopdiag.simulation.scenario import RobotConfig, Scenario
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


def _make_model(cfg: RobotConfig) -> Any:
    if cfg.model == "omni3":
        return Omni3(cfg.coefficients)
    from coopdiag.models import Unicycle

    return Unicycle()


def _model_key(model: Any) -> tuple[Any, ...]:
    return (
        type(model).__name__,
        getattr(model, "coefficients_set", None),
        repr(getattr(model, "params", None)),
    )


def output_matrix(model: Any, outputs: Literal["full", "paper"]) -> FloatArray:
    """The output matrix ``C`` of a robot: localized positions + its local sensors.

    Parameters
    ----------
    model : robot model
        Six states ``[xQ, yQ, phi, xQ_dot, yQ_dot, phi_dot]``.
    outputs : {"full", "paper"}
        ``"full"``: all six states (``C = I6``); ``"paper"``: positions and the paper's
        ``[phi, xQ_dot, yQ_dot]`` (no gyro; SPEC §2 item 5: no UIO/FAFE then).

    Returns
    -------
    ndarray, shape (p, 6)
    """
    n = int(model.n_states)
    states = list(range(n)) if outputs == "full" else [0, 1, 2, 3, 4]
    C = np.zeros((len(states), n))
    C[np.arange(len(states)), states] = 1.0
    return C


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


def learning_rate(design: Any, scenario: Scenario) -> FloatArray:
    """The FAFE learning rate ``Psi`` (r, r) of a design, from the ``[observer]`` table.

    ``psi_scaling = "none"``: ``Psi = psi I`` (or ``diag(psi)``). ``"normalized"``:
    ``Psi = diag(psi)^(1/2) H^-1 diag(psi)^(1/2)`` with
    ``H = mean over phi of N(phi)^T P N(phi)``, ``N(phi) = E B(phi)`` (the mean is taken on
    a uniform grid of 16 headings, exact for these second-order trigonometric polynomials).

    Parameters
    ----------
    design : RobotObserverDesign
    scenario : Scenario

    Returns
    -------
    ndarray, shape (r, r)
        Symmetric positive definite.
    """
    o = scenario.observer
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
    designs: list[Any]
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


def _prepare(scn: Scenario) -> _Setup:
    dt = scn.simulation.dt
    models = [_make_model(rc) for rc in scn.robots]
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
    designs: list[Any] = [None] * len(models)
    design_time = 0.0
    obs = _observers()
    for idx in by_key.values():
        model = models[idx[0]]
        design, secs = observer_design(model, C, scn)
        design_time += secs
        groups.append((model, design, np.asarray(idx, dtype=np.intp)))
        for i in idx:
            designs[i] = design
    d0 = designs[0]
    psis = {id(design): learning_rate(design, scn) for _, design, _ in groups}
    for _, design, _ in groups:
        obs.check_step_size(design, dt, psis[id(design)])

    def stack(get: Callable[[Any], FloatArray]) -> FloatArray:
        return np.ascontiguousarray(np.stack([np.asarray(get(x), dtype=np.float64)
                                              for x in designs]))

    def stack_m(get: Callable[[Any], FloatArray]) -> FloatArray:
        return np.ascontiguousarray(np.stack([np.asarray(get(x), dtype=np.float64)
                                              for x in models]))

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
        models=models, groups=groups, designs=designs,
        A0=stack_m(lambda m: m.A_parts()[0]), A1=stack_m(lambda m: m.A_parts()[1]),
        B0=stack_m(lambda m: m.B_affine()[0]), Bc=stack_m(lambda m: m.B_affine()[1]),
        Bs=stack_m(lambda m: m.B_affine()[2]), Dx=stack_m(lambda m: m.Dx),
        phi_i=phi_i, phidot_i=phidot_i,
        C=np.ascontiguousarray(np.asarray(d0.C, dtype=np.float64)),
        Psi=np.ascontiguousarray(np.stack([psis[id(d)] for d in designs])),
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
        lookahead=scn.control.lookahead if scn.control.heading == "path" else 0.0,
        alpha=filter_gain(dt, scn.diagnosis.filter_time_constant),
        design_time=design_time,
    )


# ---------------------------------------------------------------------- localization


@dataclass
class _Ranging:
    """Ranging/localization machinery of a run."""

    beacons: FloatArray
    pairs: NDArray[np.int64]
    problem: Any
    config: Any  # cooperation.RangingConfig
    last: FloatArray  # warm start (R, 2)
    first: bool


def _all_pairs(a: int, R: int) -> NDArray[np.int64]:
    """Every beacon-robot pair, then every robot-robot pair (node indices)."""
    rows = [(b, a + i) for i in range(R) for b in range(a)]
    rows += [(a + i, a + j) for i in range(R) for j in range(i + 1, R)]
    return np.asarray(rows, dtype=np.int64).reshape(-1, 2)


def _localize_step(
    scn: Scenario, rg: _Ranging, true_pos: FloatArray, rng: np.random.Generator
) -> tuple[FloatArray, NDArray[np.bool_], FloatArray]:
    """Range, then solve: (positions (R, 2) with NaN, ok (R,), ranges (m,))."""
    coop = _cooperation()
    R = true_pos.shape[0]
    nodes = np.vstack([rg.beacons, true_pos])
    if scn.communication.obstacles:
        obstacles = [np.asarray(o, dtype=np.float64) for o in scn.communication.obstacles]
        nb = np.asarray(coop.neighbors(nodes, scn.communication.range, obstacles), dtype=bool)
        linked = nb[rg.pairs[:, 0], rg.pairs[:, 1]]
    else:  # the same rule as neighbors() without obstacles, on the range pairs only
        gap = nodes[rg.pairs[:, 0]] - nodes[rg.pairs[:, 1]]
        linked = np.hypot(gap[:, 0], gap[:, 1]) <= scn.communication.range
    ranges = coop.measure_ranges(nodes, rg.pairs, rg.config, rng, n_anchors=rg.beacons.shape[0])
    ranges = np.where(linked, np.asarray(ranges, dtype=np.float64), np.nan)
    x0 = np.ones((R, 2)) if rg.first else rg.last
    res = rg.problem.solve(ranges, x0, method=scn.ranging.method, covariance=False)
    pos = np.asarray(res.positions, dtype=np.float64).reshape(R, 2)
    unloc = np.asarray(res.unlocalizable, dtype=bool).reshape(R)
    ok = ~unloc & np.all(np.isfinite(pos), axis=1)
    if not bool(np.asarray(res.converged)) and not np.any(unloc):
        ok[:] = False  # the solver itself failed: trust no robot of this fix
    pos = np.where(ok[:, None], pos, np.nan)
    rg.last = np.where(ok[:, None], pos, rg.last)
    rg.first = False
    return pos, ok, ranges


# ---------------------------------------------------------------------- numpy path


def _numpy_steps(
    S: _Setup, k0: int, k1: int, fault_half: FloatArray, dist_half: FloatArray,
    noise: FloatArray, ref_x: FloatArray, ref_a: FloatArray, ftc: bool,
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

    def plant(xx: FloatArray, uu: FloatArray, ff: FloatArray, dd: FloatArray) -> FloatArray:
        der = np.empty_like(xx)
        for model, _, idx in S.groups:  # a loop over robot *models*, not robots
            der[idx] = model.f(xx[idx], uu[idx] + ff[idx]) + dd[idx] @ S.Dx[idx[0]].T
        return der

    def observer(zz: FloatArray, xx: FloatArray, uu: FloatArray) -> tuple[FloatArray, FloatArray]:
        dz = np.empty_like(zz)
        dxi = np.empty_like(xx)
        for _, design, idx in S.groups:
            dz[idx], dxi[idx], _, _ = obs.observer_rhs(design, S.Psi[idx[0]], zz[idx], xx[idx],
                                                       y[idx], uu[idx])
        return dz, dxi

    for k in range(k0, k1):
        y[:, pos_cols] = fix[:, pos_ax] + odo[:, pos_ax] - odo_fix[:, pos_ax]
        if k % S.sensor_every == 0:
            y[:, loc_cols] = x[:, S.out_state[loc_cols]] + noise[k // S.sensor_every][:, loc_cols]
        for _, design, idx in S.groups:
            xh[idx], ey[idx], fh[idx] = obs.observer_outputs(design, S.Psi[idx[0]], z[idx],
                                                             xi[idx], y[idx])
        resid += S.alpha * (np.linalg.norm(ey, axis=1) - resid)
        if k % S.control_every == 0:
            t_ctrl = S.control_every * dt
            xfb = y.copy() if S.feedback_y else xh
            u = computed_torque(xfb, ref_x[k], ref_a[k], integ, S.gains, S.A0, S.A1, S.B0,
                                S.Bc, S.Bs, S.phi_i, S.phidot_i, 0.5 * t_ctrl, S.wrap_heading,
                                S.lookahead)
            if ftc:
                u = u - fh
            u = np.clip(u, -S.u_max, S.u_max)
            st["uh"][:] = u
            e_p = ref_x[k, :, :3] - xfb[:, :3]
            e_p[:, 2] = heading_error(ref_x[k], xfb, S.wrap_heading, S.lookahead)
            integ += e_p * t_ctrl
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
        f0, fm, f1 = fault_half[2 * k], fault_half[2 * k + 1], fault_half[2 * k + 2]
        d0, dm, d1 = dist_half[2 * k], dist_half[2 * k + 1], dist_half[2 * k + 2]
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
    """Run a scenario: the whole pipeline of SPEC §1 for every robot of the team.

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

    Raises
    ------
    ScenarioError
        If ``scenario`` is not a Scenario or its robots cannot form one team.
    UIOConditionError, InfeasibleLMIError, MissingMeasurementError
        If the observer cannot be designed for the chosen outputs (e.g. ``"paper"``).
    DimensionError
        If the step ``dt`` makes the discretized observer unstable, or on bad arguments.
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
    t_half = np.arange(2 * N + 1) * (0.5 * dt)
    t_step = t_half[::2]
    ref_x, ref_a = reference_arrays([rc.reference for rc in scn.robots], t_step,
                                    heading=scn.control.heading)
    ref_x = np.ascontiguousarray(ref_x)
    ref_a = np.ascontiguousarray(ref_a)
    fault_half = np.ascontiguousarray(fault_signal(scn.faults, R, r, t_half))
    dist_half = np.ascontiguousarray(disturbance_signal(scn.disturbance, R, S.q, t_half, rng))
    n_sensor = N // S.sensor_every + 1
    noise = np.zeros((n_sensor, R, p))
    if np.any(S.noise_std > 0):
        noise = rng.standard_normal((n_sensor, R, p)) * S.noise_std
    noise = np.ascontiguousarray(noise)

    # initial state: given, or on the reference at t = 0
    x = np.empty((R, n))
    for i, rc in enumerate(scn.robots):
        x[i] = rc.initial_state if rc.initial_state is not None else ref_x[0, i]

    # ranging / localization
    coop = _cooperation()
    beacons = np.asarray([b.position for b in scn.beacons], dtype=np.float64).reshape(-1, 2)
    pairs = _all_pairs(beacons.shape[0], R)
    problem = coop.LocalizationProblem(beacons, pairs, R)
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
    )
    rg = _Ranging(beacons=beacons, pairs=pairs, problem=problem, config=ranging_config,
                  last=np.ones((R, 2)), first=True)
    ranging_steps = list(range(0, N + 1, S.ranging_every))
    L = S.latency_steps

    T = N // S.store_every + 1
    out = {
        "x": np.full((T, R, n), np.nan), "xh": np.full((T, R, n), np.nan),
        "y": np.full((T, R, p), np.nan), "u": np.full((T, R, r), np.nan),
        "fh": np.full((T, R, r), np.nan), "res": np.full((T, R), np.nan),
    }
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
    fix_ranges: list[FloatArray] = []
    pending: list[tuple[int, FloatArray, NDArray[np.bool_], FloatArray]] = []
    lost = np.zeros(R, dtype=np.int64)

    gain = scn.ranging.fix_gain

    def apply(pos: FloatArray, ok: NDArray[np.bool_], odo_snap: FloatArray) -> None:
        # dead-reckoned position at the fix's instant, corrected by gain * innovation
        pred = st["fix"][ok] + odo_snap[ok] - st["odo_fix"][ok]
        st["fix"][ok] = pred + gain * (pos[ok] - pred)
        st["odo_fix"][ok] = odo_snap[ok]

    events = sorted(set(ranging_steps) | {k + L for k in ranging_steps if k + L <= N})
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
            if k % S.ranging_every == 0:
                t_loc = _time.perf_counter()
                pos, ok, ranges = _localize_step(scn, rg, st["x"][:, :2].copy(), rng)
                if k == 0:  # the first solve also loads the localization's compiled code
                    one_time += _time.perf_counter() - t_loc
                lost += ~ok
                fix_time.append(k * dt)
                fix_pos.append(pos)
                fix_true.append(st["x"][:, :2].copy())
                fix_ok.append(ok)
                fix_ranges.append(ranges)
                if L == 0:
                    apply(pos, ok, st["odo"].copy())
                else:
                    pending.append((k + L, pos, ok, st["odo"].copy()))
            if not initialized:
                _initialize(S, st, noise)
                initialized = True
                if engine == "numba":
                    # load (or compile) the kernel with an empty step range: a one-time cost
                    # per process, kept out of the run's wall time like the design
                    t_load = _time.perf_counter()
                    _advance(S, engine, k, k, fault_half, dist_half, noise, ref_x, ref_a,
                             scn.control.fault_tolerant, st, out)
                    one_time += _time.perf_counter() - t_load
            k_next = events[e_idx + 1] if e_idx + 1 < len(events) else N + 1
            stop = _advance(S, engine, k, k_next, fault_half, dist_half, noise, ref_x, ref_a,
                            scn.control.fault_tolerant, st, out)
            if report is not None:
                report(min(k_next, N), N)
            if stop >= 0:
                break
    finally:
        if bar is not None:
            bar.stop()

    notes: list[str] = []
    n_valid = T
    if stop >= 0:
        k_last = stop - 1
        n_valid = k_last // S.store_every + 1
        notes.append(
            f"the run stopped at t = {stop * dt:.4g} s: a state became non-finite (the plant "
            f"or an observer diverged); the series end at t = {k_last * dt:.4g} s"
        )
    time_arr = np.arange(n_valid, dtype=np.float64) * float(S.store_every * dt)
    sl = slice(0, n_valid)
    state = out["x"][sl]
    wmax = np.nanmax(np.abs(state[:, :, S.phidot_i]), axis=0) if n_valid else np.zeros(R)
    for i in range(R):
        if wmax[i] > scn.observer.phidot_max:
            notes.append(
                f"robot {i}: |phi_dot| reached {wmax[i]:.4g} rad/s, beyond the verified range "
                f"|phi_dot| <= {scn.observer.phidot_max:g} (the heading turns "
                f"{wmax[i] * dt:.2g} rad per step): the observer's identities still hold (M "
                "is constant, K1 scheduled with phi_dot), but measurements held over a step "
                "bias x_hat and f_hat at such rates"
            )
        if lost[i]:
            notes.append(
                f"robot {i}: no position fix at {int(lost[i])} of {len(fix_time)} ranging "
                "instants (too few neighbours in range and sight, or a failed solve); it "
                "dead-reckoned from its last fix"
            )
    diff_drive = [i for i, rc in enumerate(scn.robots) if rc.model == "unicycle"]
    if diff_drive:
        notes.append(
            f"robots {diff_drive} are differential-drive: the computed-torque + PID tracking "
            "controller is designed for holonomic robots; with control.heading = 'path' they "
            "follow the path only approximately (lateral slip is not compensated)"
        )
    kf = int(np.searchsorted(np.asarray(fix_time), time_arr[-1] if n_valid else 0.0,
                             side="right"))
    residual = out["res"][sl]
    threshold = _thresholds(scn, S, residual, time_arr, run_seed, engine)
    alarm = persistent_alarm(residual, threshold, S.store_every * dt, scn.diagnosis.persistence)
    m = pairs.shape[0]
    return SimulationResult(
        time=time_arr,
        state=state,
        estimate=out["xh"][sl],
        reference=ref_x[:: S.store_every][sl].copy(),
        output=out["y"][sl],
        input=out["u"][sl],
        fault=fault_half[::2][:: S.store_every][sl].copy(),
        fault_estimate=out["fh"][sl],
        residual=residual,
        threshold=threshold,
        alarm=alarm,
        fix_time=np.asarray(fix_time[:kf], dtype=np.float64),
        fix_position=np.asarray(fix_pos[:kf], dtype=np.float64).reshape(-1, R, 2),
        fix_true=np.asarray(fix_true[:kf], dtype=np.float64).reshape(-1, R, 2),
        fix_converged=np.asarray(fix_ok[:kf], dtype=bool).reshape(-1, R),
        ranges=np.asarray(fix_ranges[:kf], dtype=np.float64).reshape(-1, m),
        pairs=pairs,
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
    )


def _initialize(S: _Setup, st: dict[str, FloatArray], noise: FloatArray) -> None:
    """Outputs at t = 0, ``x_hat0`` from them, ``z0 = x_hat0 + L_y y0``, ``xi0 = -F e_y0``."""
    x, y = st["x"], st["y"]
    pos = S.out_pos_axis >= 0
    y[:, pos] = st["fix"][:, S.out_pos_axis[pos]]
    y[:, ~pos] = x[:, S.out_state[~pos]] + noise[0][:, ~pos]
    xh0 = y @ np.linalg.pinv(S.C).T
    st["z"][:] = xh0 + np.einsum("rij,rj->ri", S.Ly, y)
    ey0 = xh0 @ S.C.T - y
    phi = y[:, S.phi_out]
    F = S.F0 + np.cos(phi)[:, None, None] * S.F1 + np.sin(phi)[:, None, None] * S.F2
    st["xi"][:] = -np.einsum("rij,rj->ri", F, ey0)


def _advance(
    S: _Setup, engine: str, k0: int, k1: int, fault_half: FloatArray, dist_half: FloatArray,
    noise: FloatArray, ref_x: FloatArray, ref_a: FloatArray, ftc: bool,
    st: dict[str, FloatArray], out: dict[str, FloatArray],
) -> int:
    if engine == "numpy":
        return _numpy_steps(S, k0, k1, fault_half, dist_half, noise, ref_x, ref_a, ftc, st, out)
    from coopdiag.simulation._kernels import run_steps

    return int(
        run_steps(
            k0, k1, S.N, S.dt, S.sensor_every, S.store_every, S.control_every,
            S.A0, S.A1, S.B0, S.Bc, S.Bs, S.Dx, S.phi_i, S.phidot_i, fault_half, dist_half,
            S.out_state, S.out_pos_axis, S.vel_out, noise,
            S.M, S.Ly, S.C, S.Py0, S.Py1, S.EB0, S.EBc, S.EBs, S.F0, S.F1, S.F2, S.Psi,
            S.sigma, S.phi_out, S.phidot_out,
            ref_x, ref_a, S.gains.kp, S.gains.ki, S.gains.kd, ftc, S.u_max, S.feedback_y,
            S.wrap_heading, S.lookahead,
            S.alpha,
            st["x"], st["z"], st["xi"], st["y"], st["integ"], st["uh"], st["resid"], st["odo"],
            st["fix"], st["odo_fix"],
            out["x"], out["xh"], out["y"], out["u"], out["fh"], out["res"],
        )
    )


def _thresholds(
    scn: Scenario, S: _Setup, residual: FloatArray, time_arr: FloatArray, seed: int,
    engine: str,
) -> FloatArray:
    d = scn.diagnosis
    if d.threshold != "nominal":
        return np.full(S.R, float(d.threshold))
    # calibrate on a nominal run of the same scenario, another seed (documented)
    nominal = scn.with_overrides({"faults": [], "diagnosis.threshold": 1.0})
    res = _run(nominal, _prepare(nominal), seed + 1, False, engine)
    return threshold_from_nominal(
        res.residual, res.time, rule=d.threshold_rule, k=d.threshold_k,
        quantile=d.threshold_quantile, margin=d.threshold_margin, startup=d.startup,
    )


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
