"""What a scenario will cost before it runs, and settings that make a run meaningless.

:func:`estimate_run` is a pure function of the scenario: it counts what the engine
(:mod:`coopdiag.simulation.engine`) allocates and does, and turns the counts into bytes and
seconds with per-item costs measured on this project's development machine (see
docs/operations.md, "Limits"). It is an order-of-magnitude guard, not a
benchmark: its job is to refuse a ``duration = 1e6`` or a 10 000-robot team *before* the
engine allocates tens of gigabytes or runs for a day, with the estimate and the limit.

:func:`scenario_warnings` lists settings that are valid but make (part of) a run
meaningless, e.g. a fault that starts after the run ends; the engine returns them in
``SimulationResult.notes`` and the command line prints them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from coopdiag.simulation.options import EngineOptions
from coopdiag.simulation.scenario import Scenario

__all__ = ["RunEstimate", "estimate_run", "format_bytes", "format_seconds", "is_injected",
           "never_injected", "range_pair_count", "scenario_warnings"]

#: Bytes per stored robot-sample: 3 (T, R, 6) state-like series, the output (6), three
#: (T, R, 3) input/fault series and the residual, float64, x3 for the copies made by the
#: metrics and the netCDF writer.
_BYTES_PER_STORED = 8 * (3 * 6 + 6 + 3 * 3 + 1) * 3
#: Bytes per robot and fix kept in memory: position and true position (2 + 2 float64) in
#: the fix log, and the copies that stack them.
_BYTES_PER_FIX = 2 * 3 * 8
#: Python objects per fix in the fix log, whatever the team: its time, the ranges' tuple
#: and array, the four (R, ...) arrays' headers (streamed: only the first two are kept).
_BYTES_PER_FIX_ENTRY = 650
_BYTES_PER_FIX_ENTRY_STREAMED = 200
#: Streamed: the (K, R) integrity status the metrics count at once (int64).
_BYTES_PER_FIX_STATUS = 8
#: Streamed: values of ``EngineOptions.chunk_values`` held at once per pass over the files
#: (a chunk of robots of every series read, its copies and the metrics' intermediates).
_STREAM_PASS_VALUES = 40
#: Bytes per generated input value (references, faults at half steps, disturbances,
#: sensor noise: about 30 values per robot-step) in the engine's input blocks.
_BYTES_PER_BLOCK_STEP = 8 * 30
#: The engine's default limits: inputs in blocks of ``block_values`` values per array,
#: ranges beyond ``ranges_store_max`` values limited to robot 0's pairs.
_ENGINE = EngineOptions()
#: Bytes per obstacle vertex: the parsed TOML, the validated model and the shapely
#: geometry each hold a copy.
_BYTES_PER_VERTEX = 400
#: Bytes per phi grid point of the FAFE LMI (cvxpy canonicalization; peak RSS 372 MB at
#: 24 points, 581 MB at 400: 0.55 MB per point).
_BYTES_PER_PHI = 2**19
#: Interpreter, numpy, numba, cvxpy and the compiled kernels.
_BASE_BYTES = 400 * 2**20
#: Seconds per robot-step of the engine (plant, observer, controller), and per ranging
#: instant: per candidate range pair (ranging, the localization's Jacobian and solve, the
#: integrity test) and per robot (its fix, the fused-position update), plus a fixed
#: part. Fitted by benchmarks/bench_limits.py on the development machine (2 cores,
#: docs/operations.md, "Limits"); the per-pair cost is what a dense team pays: before it
#: was counted, a 300-robot team with every robot in range was estimated 19x too fast.
#: Fitted (non-negative least squares on the relative error) over 7 shapes, 3 to 300
#: robots, 12 to 81 150 pairs, sparse and dense: every estimate within 0.47-1.32 x the
#: measured time (the machine was shared and loaded; the paper team's 100 s run, measured
#: alone at 0.43-0.51 s, is estimated at ~2 s).
_S_PER_ROBOT_STEP = 16e-6
_S_PER_PAIR_FIX = 1.8e-6
_S_PER_ROBOT_FIX = 0.0
_S_PER_FIX = 1.6e-3
#: Seconds per floating-point operation of the localization problem's set-up rank check
#: (an SVD of the m x 2R range Jacobian, about 4 m (2R)^2 operations, for teams of at most
#: ``STATIC_RANK_MAX_ROBOTS`` robots; coopdiag.cooperation.localization).
_S_PER_SETUP_FLOP = 4.8e-9
#: Observer design time ``base + a n_phi + b n_phi^2`` (measured 24 points: 1.5 s, 96: 4.3 s,
#: 400: 47 s; the interior-point solve grows faster than linearly).
_S_DESIGN_BASE = 0.6
_S_PER_PHI = 0.035
_S_PER_PHI2 = 2e-4
#: Seconds per obstacle vertex and ranging instant (line-of-sight test with an STRtree
#: built at each instant: 4.4-5.0 us per vertex measured for 100..10 000 triangles).
_S_PER_VERTEX_INSTANT = 5e-6


@dataclass(frozen=True)
class RunEstimate:
    """Estimated peak memory and time of one run of a scenario.

    Attributes
    ----------
    memory_bytes : int
        Peak resident memory of a process running it (bytes).
    seconds : float
        Wall time of the run, the observer design included (s).
    steps, stored_samples, robots, ranging_instants, obstacle_vertices, n_phi : int
        The counts the estimate is made of.
    range_pairs : int
        Candidate range pairs (:func:`range_pair_count`).
    run_seconds : float
        The part of ``seconds`` after the observer design (what
        ``SimulationResult.wall_time_s`` measures).
    memory_advice, time_advice : str
        The setting that lowers the largest term of the memory (time) estimate, the term
        and its share, e.g. ``"lower observer.n_phi (the observer design's n_phi =
        200,000: 100 % of it)"``.
    """

    memory_bytes: int
    seconds: float
    steps: int
    stored_samples: int
    robots: int
    ranging_instants: int
    obstacle_vertices: int
    n_phi: int
    range_pairs: int = 0
    run_seconds: float = 0.0
    memory_advice: str = "shorten the run or raise simulation.store_every"
    time_advice: str = "shorten the run"

    def describe(self) -> str:
        """One line: the estimate and what it is made of."""
        return (f"about {format_bytes(self.memory_bytes)} and {format_seconds(self.seconds)} "
                f"per run ({format_count(self.steps)} steps x {format_count(self.robots)} "
                f"robots, {format_count(self.range_pairs)} range pairs x "
                f"{format_count(self.ranging_instants)} ranging instants, "
                f"{format_count(self.stored_samples)} stored samples, n_phi = "
                f"{format_count(self.n_phi)}, {format_count(self.obstacle_vertices)} "
                "obstacle vertices)")


def format_count(n: float) -> str:
    """``n`` with thousands separators, or in scientific notation from 1e12 on."""
    return f"{n:,.0f}" if abs(n) < 1e12 else f"{n:.3g}"


def format_bytes(n: float) -> str:
    """``n`` bytes as a short text (``"1.5 GB"``; powers of 1000)."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if abs(n) >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} B"


def format_seconds(s: float) -> str:
    """``s`` seconds as a short text (``"2.5 h"``)."""
    if s >= 86400:
        return f"{s / 86400:.3g} days"
    if s >= 3600:
        return f"{s / 3600:.3g} h"
    if s >= 60:
        return f"{s / 60:.3g} min"
    return f"{s:.2g} s"


def range_pair_count(scenario: Scenario, options: EngineOptions | None = None) -> int:
    """The number of candidate range pairs the engine will range, counted without listing them.

    The engine's rule (:mod:`coopdiag.simulation.engine`, "Range pairs"; the code in
    ``simulation/_ranging.py``): beacon ``b`` and robot ``i`` are candidates when
    ``|b - c_i| <= comm + reach_i``, robots ``i < j`` when
    ``|c_i - c_j| <= comm + reach_i + reach_j`` (``c``, ``reach``: the disk holding each
    robot's path and start, plus ``options.pair_margin``, default ``EngineOptions()``'s).
    Counted with
    k-d trees and ``return_length`` (O(R log R) memory, whatever the number of pairs); the
    robot pairs with the largest reach for ``reach_j``, an upper bound that is exact when
    every robot has the same reach (a team of equal circles).

    Parameters
    ----------
    scenario : Scenario
    options : EngineOptions, optional
        The run's engine options (default ``EngineOptions()``).

    Returns
    -------
    int
        Beacon-robot plus robot-robot candidate pairs.
    """
    from scipy.spatial import cKDTree

    from coopdiag.simulation._ranging import reach_disks
    from coopdiag.simulation.trajectories import reference_arrays

    x_ref, _ = reference_arrays([r.reference for r in scenario.robots], np.array([0.0]))
    start = np.array(x_ref[0, :, :2], dtype=np.float64)
    for i, r in enumerate(scenario.robots):
        if r.initial_state is not None:
            start[i] = r.initial_state[:2]
    centers, radii = reach_disks(scenario, start)
    reach = radii + (options or _ENGINE).pair_margin
    comm = float(scenario.communication.range)
    beacons = np.asarray([b.position for b in scenario.beacons], dtype=np.float64)
    n = 0
    if beacons.size:
        n += int(np.sum(cKDTree(beacons.reshape(-1, 2)).query_ball_point(
            centers, r=comm + reach, return_length=True)))
    within = cKDTree(centers).query_ball_point(centers, r=comm + reach + reach.max(),
                                               return_length=True)
    n += (int(np.sum(within)) - len(centers)) // 2  # each pair twice, and i with itself
    return n


def estimate_run(scenario: Scenario, *, stream: bool = False,
                 options: EngineOptions | None = None) -> RunEstimate:
    """Estimate the peak memory and the wall time of one run, without running it.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario.
    stream : bool
        The run streams its series to disk (``simulate(..., stream=...)``,
        :mod:`coopdiag.simulation.stream`): the stored samples and the fixes count for one
        chunk (``EngineOptions.chunk_values``) and the passes over the files in chunks of
        robots, not for the whole run.
    options : EngineOptions, optional
        The run's engine options (default ``EngineOptions()``): its input block, chunk,
        stored-ranges and pair-margin sizes enter the estimate.

    Returns
    -------
    RunEstimate
        Memory grows with stored samples x robots (streamed: one chunk), the input
        blocks, the fixes (streamed: one chunk's and the (K, R) status the metrics count)
        and ranges, the obstacle vertices and ``n_phi``; time with steps x robots, ranging
        instants x (range pairs and robots), ``n_phi`` and the obstacle vertices x ranging
        instants.
    """
    sim = scenario.simulation
    R = scenario.n_robots
    N = max(1, round(sim.duration / sim.dt))
    T = N // sim.store_every + 1
    every = max(1, round(1.0 / (scenario.ranging.rate * sim.dt)))
    K = N // every + 1
    eo = options or _ENGINE
    pairs = range_pair_count(scenario, eo)
    V = sum(len(o) for o in scenario.communication.obstacles)
    n_phi = scenario.observer.n_phi
    block_steps = min(N + 1, max(every, eo.block_values // max(6 * R, 1)))
    models = len({r.model for r in scenario.robots})
    phi = f"the observer design's n_phi = {format_count(n_phi)}"
    stored = T * R * _BYTES_PER_STORED
    fixes = K * R * _BYTES_PER_FIX
    stored_advice = "shorten the run or raise simulation.store_every"
    if stream:  # one chunk of samples and of fixes, and the passes in chunks of robots
        rows = min(T, max(1, eo.chunk_values // max(6 * R, 1)))
        stored = rows * R * _BYTES_PER_STORED + _STREAM_PASS_VALUES * eo.chunk_values * 8
        fixes = (min(K, rows * sim.store_every // every + 1) * R * _BYTES_PER_FIX
                 + K * R * _BYTES_PER_FIX_STATUS)
        stored_advice = "use fewer robots"
    mem_terms = {  # term: (bytes, what it is and the setting that lowers it)
        "stored": (stored, "the stored samples (steps / store_every x robots"
                   f"{'; streamed: one chunk' if stream else ''})", stored_advice),
        "blocks": (block_steps * R * _BYTES_PER_BLOCK_STEP, "the input blocks (robots)",
                   "use fewer robots"),
        "fixes": (fixes + K * (_BYTES_PER_FIX_ENTRY_STREAMED if stream
                               else _BYTES_PER_FIX_ENTRY),
                  "the position fixes (ranging instants x robots)",
                  "lower ranging.rate or shorten the run"),
        "ranges": (min(K * pairs, eo.ranges_store_max) * 8, "the stored ranges (range "
                   "pairs x ranging instants)", "lower ranging.rate or communication.range"),
        "obstacles": (V * _BYTES_PER_VERTEX, "the obstacle vertices",
                      "simplify communication.obstacles"),
        "n_phi": (n_phi * _BYTES_PER_PHI * models, phi, "lower observer.n_phi"),
    }
    memory = _BASE_BYTES + sum(v[0] for v in mem_terms.values())
    from coopdiag.cooperation.localization import STATIC_RANK_MAX_ROBOTS

    setup_flops = 4.0 * pairs * (2 * R) ** 2 if R <= STATIC_RANK_MAX_ROBOTS else 0.0
    time_terms = {
        "steps": (N * R * _S_PER_ROBOT_STEP, "the steps x robots", "shorten the run, raise "
                  "simulation.dt or use fewer robots"),
        "setup": (setup_flops * _S_PER_SETUP_FLOP, "the set-up rank check (range pairs x "
                  "robots^2)", "use fewer robots or a shorter communication.range"),
        "fixes": (K * (_S_PER_FIX + pairs * _S_PER_PAIR_FIX + R * _S_PER_ROBOT_FIX),
                  "the localization (ranging instants x range pairs)",
                  "lower ranging.rate or communication.range"),
        "obstacles": (V * K * _S_PER_VERTEX_INSTANT, "the line-of-sight tests (obstacle "
                      "vertices x ranging instants)", "simplify communication.obstacles or "
                      "lower ranging.rate"),
        "design": ((_S_DESIGN_BASE + n_phi * _S_PER_PHI + n_phi**2 * _S_PER_PHI2) * models,
                   phi, "lower observer.n_phi"),
    }
    run = sum(v[0] for k, v in time_terms.items() if k != "design")
    total = run + time_terms["design"][0]
    return RunEstimate(int(memory), float(total), N, T, R, K, V, n_phi, pairs, float(run),
                       _advice(mem_terms, memory), _advice(time_terms, total))


def _advice(terms: Mapping[str, tuple[float, str, str]], total: float) -> str:
    """The largest term, its share of ``total`` and its fix."""
    value, what, fix = max(terms.values(), key=lambda v: v[0])
    return f"{fix} ({what}: {100 * value / total:.0f} % of it)"


def never_injected(scenario: Scenario) -> tuple[int, ...]:
    """Indices of the scenario's faults that start at or after the end of the run.

    The engine injects a fault from the first step at or after its ``start``; the last
    step is before ``duration``, so such a fault never acts: the run is fault-free as far
    as that fault goes (its targets are not graded, see docs/outputs.md).

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    tuple of int
        Positions in ``scenario.faults``.
    """
    end = scenario.simulation.duration
    return tuple(k for k, f in enumerate(scenario.faults) if not is_injected(f.start, end))


def is_injected(start: float, duration: float) -> bool:
    """Whether a fault starting at ``start`` (s) acts in a run of ``duration`` (s)."""
    return start < duration


def can_alarm(start: float, duration: float, persistence: float) -> bool:
    """Whether an alarm can rise for a fault starting at ``start`` before the run ends.

    An alarm needs its signal above the threshold for ``persistence`` seconds in a row
    (:func:`~coopdiag.diagnosis.residuals.alarm`), so the earliest one rises at
    ``start + persistence``; it must come before the end of the run.

    Parameters
    ----------
    start, duration : float
        The fault's onset and the run's duration (s).
    persistence : float
        The shortest persistence of the alarms that can detect it (s): the residual's or
        the actuators' (``diagnosis.persistence``, ``diagnosis.fault_persistence``).

    Returns
    -------
    bool
    """
    return start + persistence < duration


def alarm_persistence(scenario: Scenario) -> float:
    """The shortest persistence (s) of the scenario's alarms (residual or actuator)."""
    d = scenario.diagnosis
    return float(min(d.persistence, d.fault_persistence))


def scenario_warnings(scenario: Scenario) -> tuple[str, ...]:
    """Settings that are valid but make a run (or part of it) meaningless.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    tuple of str
        One sentence each, naming the setting and what happens: ``store_every`` above the
        number of steps (only t = 0 is stored), a fault that starts at or after the end of
        the run (never injected) or too close to it for an alarm to rise, a fault shorter
        than one step (its effect does not follow its length), a latency at least the
        run's duration (no fix ever arrives).
    """
    sim = scenario.simulation
    N = round(sim.duration / sim.dt)
    out: list[str] = []
    if sim.store_every > N:
        out.append(f"simulation.store_every = {sim.store_every} exceeds the {N} steps of the "
                   "run: only t = 0 is stored, the series and the metrics say nothing")
    late = alarm_persistence(scenario)
    for k, f in enumerate(scenario.faults):
        if not is_injected(f.start, sim.duration):
            out.append(f"faults.{k}.start = {f.start:g} s is not before the end of the run "
                       f"({sim.duration:g} s): the fault is never injected (graded as "
                       "fault-free)")
        elif not can_alarm(f.start, sim.duration, late):
            out.append(f"faults.{k}.start = {f.start:g} s leaves {sim.duration - f.start:g} s "
                       f"before the end of the run, not more than the alarms' persistence "
                       f"({late:g} s): no alarm can rise for it (its detection is not "
                       "graded); start it earlier or lengthen simulation.duration")
        if f.end is not None and f.end - f.start < sim.dt * (1.0 - 1e-9):
            out.append(f"faults.{k} lasts {f.end - f.start:g} s, less than one step "
                       f"(simulation.dt = {sim.dt:g} s): the integrator sees it only at its "
                       "sample points within a step, so its effect does not follow its "
                       "length; make it last at least one step or reduce simulation.dt")
    lat = scenario.communication.latency
    if lat >= sim.duration:
        out.append(f"communication.latency = {lat:g} s is not shorter than the run "
                   f"({sim.duration:g} s): no position fix ever reaches the observers")
    return tuple(out)
