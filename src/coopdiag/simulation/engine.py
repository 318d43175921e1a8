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
steps between two localization events, for every robot) and ``engine="numpy"`` (the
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
  a polyline's bounding disk); with ``EngineOptions.pair_margin`` for tracking errors, the candidate
  pairs are the beacon-robot and robot-robot pairs whose disks can come within the
  communication range, found with k-d trees. At each ranging instant only the candidates
  in range (and sight) range. Where every pair is a candidate (the paper's team) this is
  every pair, in the same order. A robot found outside its disk by more than the margin
  (e.g. a faulty robot drifting off its path) has its disk widened to its position plus
  the margin and the candidates are recomputed (the set only grows; the localization
  problem is rebuilt, O(m)), from the next fix on; the notes say when.
* **Localization.** Up to ``EngineOptions.iterative_above`` (8) robots: the dense batched solver
  (with its complete null-space test), first fix from ``x0 = ones`` (the paper's), then
  warm-started. Above: the matrix-free
  iterative solver (``LocalizationProblem(solver="iterative")``: Gauss–Newton, normal
  equations by block-Jacobi preconditioned conjugate gradients, O(m) per CG iteration),
  warm-started from the previous fix (the first from the known initial poses), one phase,
  tolerances ``EngineOptions.iterative_tol``, ``iterative_cg_rtol``.
* **Memory.** References, faults, disturbances and sensor noise are generated in blocks of
  about ``EngineOptions.block_values`` values per array (a small team: the whole run);
  while a block runs, the next one's draw-free inputs (references, faults, a noise-free
  disturbance) are computed on one worker thread (one more block of them in memory; the
  draws stay on the run's thread, in order: docs/architecture.md). Stored are the series
  every ``simulation.store_every`` steps (``(T, R, n)`` arrays, ``T = N / store_every +
  1``), the fixes ``(K, R, 2)``, and the ranges ``(K, m)`` while ``K m <=
  EngineOptions.ranges_store_max``; beyond, ``SimulationResult.ranges``/``pairs``
  hold robot 0's pairs only (a note says so). A 1000-robot, 100 s run with
  ``store_every = 10`` peaks at ~0.75 GB resident (docs/paper-notes.md, S12).
  ``simulate(..., stream=target)`` writes the series, fixes and alarms to ``.npy`` files
  in chunks of time instead (:mod:`coopdiag.simulation.stream`; one chunk of
  ``EngineOptions.chunk_values`` values per series in memory, the kernel writing into it
  at shifted steps, :mod:`~coopdiag.simulation._store`); the assembly and the metrics
  read the files in chunks of robots. The same numbers bit for bit.
* **Kernel.** One compiled loop per interval between two events, robots outside and steps
  inside (the robots do not interact between events); matrices stored once per robot model
  (a one-model team reads one set from cache), one workspace per robot and call; on all
  cores (numba ``prange`` over robots, ``EngineOptions.parallel``) or one, the same numbers
  bit for bit; no ``fastmath``.

Stages, one module each (docs/architecture.md): observer design and its cache
(:mod:`~coopdiag.simulation._design`), team set-up (:mod:`~coopdiag.simulation._setup`),
ranging and localization (:mod:`~coopdiag.simulation._ranging`), input blocks
(:mod:`~coopdiag.simulation._inputs`), the compiled kernel
(:mod:`~coopdiag.simulation._kernels`) and the numpy reference path
(:mod:`~coopdiag.simulation._numpy_path`), result assembly
(:mod:`~coopdiag.simulation._assemble`); the typed structures they pass
(:mod:`~coopdiag.simulation._state`); this module: the event loop.
"""

from __future__ import annotations

import shutil
import time as _time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path, PurePath
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from coopdiag._validation import check_seed
from coopdiag.errors import ArgumentError, ScenarioError
from coopdiag.simulation import _inputs, _ranging
from coopdiag.simulation._assemble import assemble_simulation_result
from coopdiag.simulation._design import (
    clear_design_cache,
    learning_rate,
    observer_design,
    output_matrix,
)
from coopdiag.simulation._numpy_path import initialize, numpy_steps
from coopdiag.simulation._setup import Setup, prepare
from coopdiag.simulation._state import Block, Series, TeamState, Timing
from coopdiag.simulation._store import Store, chunk_rows
from coopdiag.simulation.options import EngineOptions
from coopdiag.simulation.result import SimulationResult
from coopdiag.simulation.scenario import Scenario
from coopdiag.simulation.stream import Folder, StreamTarget

__all__ = [
    "EngineOptions",
    "clear_design_cache",
    "learning_rate",
    "observer_design",
    "output_matrix",
    "simulate",
]

FloatArray = NDArray[np.float64]
ProgressCallback = Callable[[int, int], None]


def simulate(
    scenario: Scenario,
    *,
    seed: int | None = None,
    progress: bool | ProgressCallback = False,
    engine: Literal["numba", "numpy"] = "numba",
    options: EngineOptions | None = None,
    stream: StreamTarget | None = None,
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
    options : EngineOptions, optional
        The engine's limits (memory bounds, large-team solver, parallel kernel); default
        ``EngineOptions()``. None changes the run's numbers.
    stream : StreamTarget, optional
        Stream the stored series, fixes and alarms to ``.npy`` files in ``stream.open()``
        in chunks of time of about ``options.chunk_values`` values per series, instead of
        keeping them in memory (:mod:`coopdiag.simulation.stream`; e.g. a
        :class:`coopdiag.io.atomic.OutputTransaction`, which publishes the folder as a
        whole when its ``with`` block ends and removes it on an error). The result's
        arrays are then read-only memory maps of those files; the same numbers as in
        memory, bit for bit.

    Returns
    -------
    SimulationResult
        See the module notes for what a large team's result holds (decimated series,
        ``ranges`` of robot 0's pairs only beyond ``options.ranges_store_max`` values).

    Raises
    ------
    ScenarioError
        If ``scenario`` is not a Scenario or its robots cannot form one team.
    UIOConditionError, InfeasibleLMIError, MissingMeasurementError
        If the observer cannot be designed for the chosen outputs (e.g. ``"paper"``).
    DimensionError
        If the step ``dt`` makes the discretized observer unstable.
    ArgumentError
        On bad arguments (``engine``, ``seed``, ``options``, ``stream``).
    DegenerateGeometryError
        Fewer than 3 beacons, or collinear beacons (no localization possible).
    """
    if not isinstance(scenario, Scenario):
        raise ScenarioError(
            f"scenario: expected a coopdiag Scenario (Scenario.from_toml / .paper()), "
            f"received {type(scenario).__name__}"
        )
    if engine not in ("numba", "numpy"):
        raise ArgumentError(f"engine: expected 'numba' or 'numpy', received {engine!r}")
    if seed is not None:
        check_seed(seed)
    if options is None:
        options = EngineOptions()
    elif not isinstance(options, EngineOptions):
        raise ArgumentError(
            f"options: expected an EngineOptions, received {type(options).__name__}")
    directory = None
    if stream is not None:
        if isinstance(stream, (str, PurePath)):
            raise ArgumentError(
                f"stream: expected a target with open() -> directory, received the path "
                f"{str(stream)!r}; pass coopdiag.io.atomic.OutputTransaction({str(stream)!r}) "
                "(published as a whole when its `with` block ends)")
        if not isinstance(stream, StreamTarget):
            raise ArgumentError(
                f"stream: expected an object with open() -> directory (e.g. "
                f"coopdiag.io.atomic.OutputTransaction), received {type(stream).__name__}")
        directory = Path(stream.open())
        if not directory.is_dir() or any(directory.iterdir()):
            raise ArgumentError(f"stream: {directory} is not an empty directory; stream into "
                                "a new output folder (OutputTransaction)")
    run_seed = int(scenario.simulation.seed if seed is None else seed)
    return _run(scenario, prepare(scenario), run_seed, progress, engine, options, directory)


def _run(
    scn: Scenario,
    S: Setup,
    run_seed: int,
    progress: bool | ProgressCallback,
    engine: str,
    options: EngineOptions,
    directory: Path | None = None,
) -> SimulationResult:
    """The event loop: ranging instants and fix arrivals, the kernel in between."""
    t_start = _time.perf_counter()
    rng = np.random.default_rng(run_seed)
    R, n, p, r, N, dt = S.R, S.n, S.p, S.r, S.N, S.dt
    every = S.timing.store_every
    T = N // every + 1
    ranging_steps = list(range(0, N + 1, S.ranging_every))
    rows = T if directory is None else chunk_rows(T, R, n, S.timing, options.chunk_values)
    parallel = options.use_parallel(R)
    L = S.latency_steps
    # the kernel runs from one event (a ranging instant or a fix's arrival) to the next
    events = sorted(set(ranging_steps) | {k + L for k in ranging_steps if k + L <= N})
    event_ends = np.array([*events, N + 1])

    # inputs in blocks of steps (all of a small team's run in one block); a block ends on
    # an event, where the next one starts, so the noise carried across blocks continues
    # exactly (no overlap, nothing drawn twice)
    block_len = max(S.ranging_every, options.block_values // max(R * n, 1))
    carry: dict[str, Any] = {}  # what a block of inputs leaves to the next

    def block_end(kb: int, k_need: int) -> int:
        want = max(k_need, kb + block_len)
        j = min(int(np.searchsorted(event_ends, want)), event_ends.size - 1)
        return min(N + 1, int(event_ends[j]))

    def new_block(kb: int, k_need: int) -> Block:
        return _inputs.make_block(scn, S, kb, block_end(kb, k_need), rng, carry)

    # the next block's inputs that draw nothing (references, faults, a noise-free
    # disturbance) are computed on a second thread while this block runs (numpy releases
    # the GIL); its random draws stay here, in the documented order
    threads: list[ThreadPoolExecutor] = []

    def prefetch(kb: int) -> None:
        if kb > N:
            return
        k_need = int(event_ends[min(int(np.searchsorted(event_ends, kb, side="right")),
                                    event_ends.size - 1)])
        if not threads:
            threads.append(ThreadPoolExecutor(1, thread_name_prefix="coopdiag-inputs"))
        carry["ahead"] = threads[0].submit(_inputs.fixed_inputs, scn, S, kb,
                                           block_end(kb, k_need), carry["refs"])

    blk = new_block(0, 1)

    # initial state: given, or on the reference at t = 0
    x = np.empty((R, n))
    for i, rc in enumerate(scn.robots):
        x[i] = rc.initial_state if rc.initial_state is not None else blk.ref_x[0, i]

    rg = _ranging.setup_ranging(scn, x, options)
    store_all = len(ranging_steps) * rg.pairs.shape[0] <= options.ranges_store_max
    fixes = _ranging.FixLog.empty(store_all, robot0=rg.beacons.shape[0])
    st = TeamState.initial(x, p, r)  # the fix: the known initial pose until the first one
    pending: list[tuple[int, FloatArray, NDArray[np.bool_], FloatArray]] = []
    lost = np.zeros(R, dtype=np.int64)
    gain = scn.ranging.fix_gain

    def apply(pos: FloatArray, ok: NDArray[np.bool_], odo_snap: FloatArray) -> None:
        # dead-reckoned position at the fix's instant, corrected by gain * innovation;
        # computed for every robot (the same operations), kept where the fix is accepted
        pred = st.fix + odo_snap - st.odo_fix
        keep = ok[:, None]
        np.copyto(st.fix, pred + gain * (pos - pred), where=keep)
        np.copyto(st.odo_fix, odo_snap, where=keep)

    bar, report = _progress(progress, N)
    stop = -1
    initialized = False
    one_time = 0.0
    # created last before the loop: a parallel run's buffer is filled on a thread that a
    # failure (the except below) stops
    store = Store(T, R, n, p, r, S.timing, rows, directory, len(ranging_steps), parallel)
    try:
        prefetch(blk.ke)
        for e_idx, k in enumerate(events):
            # fixes arriving now, then a new ranging instant
            while pending and pending[0][0] == k:
                _, pos, ok, snap = pending.pop(0)
                apply(pos, ok, snap)
            k_next = events[e_idx + 1] if e_idx + 1 < len(events) else N + 1
            if k_next > blk.ke:  # the next interval needs inputs beyond this block
                blk = new_block(k, k_next)
                prefetch(blk.ke)
            if k % S.ranging_every == 0:
                t_loc = _time.perf_counter()
                version = len(rg.versions) - 1
                true = st.x[:, :2].copy()
                pos, ok, ranges = _ranging.localize_step(scn, rg, true.copy(), k * dt, rng)
                if k == 0:  # the first solve also loads the localization's compiled code
                    one_time += _time.perf_counter() - t_loc
                lost += ~ok
                fixes.add(k * dt, rg, version, pos, true, ok, ranges)
                if L == 0:
                    apply(pos, ok, st.odo.copy())
                else:
                    pending.append((k + L, pos, ok, st.odo.copy()))
            if not initialized:
                initialize(S, st, blk.noise)
                initialized = True
                if engine == "numba":
                    # load (or compile) the kernel with an empty step range: a one-time cost
                    # per process, kept out of the run's wall time like the design
                    t_load = _time.perf_counter()
                    _advance(S, engine, parallel, k, k, blk, st, store.buf, S.timing)
                    one_time += _time.perf_counter() - t_load
            stop = _advance_stored(S, engine, parallel, k, k_next, blk, st, store, fixes)
            if report is not None:
                report(min(k_next, N), N)
            if stop >= 0:
                break
        del blk
        series, fix_arrays = store.finish(fixes)
    except BaseException:
        store.close()
        raise
    finally:
        for pool in threads:
            pool.shutdown(wait=True, cancel_futures=True)
        if bar is not None:
            bar.stop()

    def nominal_run(nominal: Scenario, seed: int) -> SimulationResult:
        sub = None if directory is None else Folder(directory / NOMINAL_DIR).open()
        return _run(nominal, prepare(nominal), seed, False, engine, options, sub)

    try:
        return assemble_simulation_result(scn, S, options, series, fix_arrays, rg, fixes, lost,
                                          stop, run_seed, nominal_run, t_start, one_time,
                                          directory)
    finally:
        if directory is not None:  # the calibration run's files: only its thresholds count
            shutil.rmtree(directory / NOMINAL_DIR, ignore_errors=True)


#: Sub-folder of a streamed run where its nominal calibration run streams (then removed).
NOMINAL_DIR = "nominal-calibration"


def _advance_stored(
    S: Setup, engine: str, parallel: bool, k0: int, k1: int, blk: Block, st: TeamState,
    store: Store, fixes: _ranging.FixLog,
) -> int:
    """Steps ``[k0, k1)`` into the store's chunks (a full chunk is flushed, then reused).

    The interval is cut at the chunk boundaries; each piece runs in the chunk's shifted
    steps (:meth:`Store.shifted`). -1, or the first non-finite step + 1 (run steps).
    """
    k = k0
    while k < k1:
        c, b = store.step0, min(k1, store.step_end)
        tm, sblk = store.shifted(blk)
        store.ready(b)
        stop = _advance(S, engine, parallel, k - c, b - c, sblk, st, store.buf, tm)
        store.store_inputs(blk, k, b)
        if stop >= 0:
            return stop + c
        k = b
        if k == store.step_end:
            store.flush(fixes)
    return -1


def _advance(
    S: Setup, engine: str, parallel: bool, k0: int, k1: int, blk: Block, st: TeamState,
    out: Series, timing: Timing,
) -> int:
    """Steps ``[k0, k1)`` on the chosen path; -1, or the first non-finite step + 1."""
    if engine == "numpy":
        sS = S if timing is S.timing else replace(S, timing=timing)
        return numpy_steps(sS, k0, k1, blk, st, out)
    from coopdiag.simulation._kernels import run_steps, run_steps_parallel

    kernel = run_steps_parallel if parallel else run_steps
    return int(kernel(k0, k1, timing, S.plant, S.observer, S.outputs, S.control, S.gid,
                      blk, st, out))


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
