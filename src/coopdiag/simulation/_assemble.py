"""Engine stage: result assembly — divergence, notes, thresholds, alarms, the result.

After the event loop, :func:`assemble_simulation_result` cuts the stored series where a
value overflowed, collects the run's notes (design range, lost fixes, widened
neighbourhoods, the stored ranges, differential-drive robots, tracking divergence),
calibrates the thresholds (on a nominal run of the same scenario, another seed, when
``"nominal"``), evaluates the alarms (:mod:`coopdiag.diagnosis`) and builds the
:class:`SimulationResult`.

Every pass over the series goes in chunks of robots (:func:`~coopdiag.simulation.stream.
robot_slices`): the whole team for a run in memory, chunks of about
``EngineOptions.chunk_values`` values for a streamed run (memory maps of its files, whose
alarms are written to files too). Everything computed here is per robot, so the chunks
give the same numbers as one pass.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coopdiag.diagnosis.residuals import persistent_alarm
from coopdiag.diagnosis.thresholds import threshold_from_nominal
from coopdiag.models.registry import robot_kind
from coopdiag.simulation._ranging import FixLog, Ranging, columns
from coopdiag.simulation._setup import Setup
from coopdiag.simulation._state import Series
from coopdiag.simulation._store import FixArrays
from coopdiag.simulation.divergence import divergence_advice, tracking_divergence
from coopdiag.simulation.limits import scenario_warnings
from coopdiag.simulation.options import EngineOptions
from coopdiag.simulation.result import SimulationResult
from coopdiag.simulation.scenario import Scenario
from coopdiag.simulation.stream import (
    SERIES_FILES,
    part,
    release_pages,
    robot_slices,
    write_manifest,
)

__all__ = ["assemble_simulation_result", "lost_fix_note", "thresholds"]

FloatArray = NDArray[np.float64]
#: Runs the nominal calibration scenario (same engine and options) with a seed.
NominalRun = Callable[[Scenario, int], SimulationResult]


def lost_fix_note(
    i: int, fix_status: Any, fix_ok: Any, n_fix: int, col: int | None = None
) -> str:
    """Warning for robot ``i``'s rejected fixes, counted by integrity status (why).

    ``fix_status``, ``fix_ok``: one (R,) entry per fix (a list; a status may be None), or
    (K, R') arrays whose column ``col`` (default ``i``) is robot ``i``'s (status -1: none).
    """
    from coopdiag.cooperation import integrity as ig

    if isinstance(fix_ok, np.ndarray):
        c = i if col is None else col
        ok = np.asarray(fix_ok[:, c], dtype=bool)
        st = np.asarray(fix_status[:, c], dtype=np.int64)
    else:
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

def thresholds(
    scn: Scenario, S: Setup, seed: int, nominal_run: NominalRun, values: int = 1 << 20
) -> tuple[FloatArray, FloatArray]:
    """Residual thresholds (R,) and per-actuator fault-estimate thresholds (R, r).

    ``values``: the chunk size (values) of a pass over a streamed nominal run.
    """
    d = scn.diagnosis
    nominal_needed = d.threshold == "nominal" or d.fault_threshold == "nominal"
    res = None
    if nominal_needed:
        # calibrate on a nominal run of the same scenario, another seed (documented)
        nominal = scn.with_overrides({"faults": [], "diagnosis.threshold": 1.0,
                                      "diagnosis.fault_threshold": 1.0})
        res = nominal_run(nominal, seed + 1)

    def from_nominal(series: FloatArray, time: FloatArray) -> FloatArray:
        return threshold_from_nominal(
            series, time, rule=d.threshold_rule, k=d.threshold_k,
            quantile=d.threshold_quantile, margin=d.threshold_margin, startup=d.startup,
        )

    if d.threshold != "nominal":
        threshold = np.full(S.R, float(d.threshold))
    else:
        assert res is not None
        threshold = np.empty(S.R)
        for sl in robot_slices(res.residual, values):
            threshold[sl] = from_nominal(part(res.residual, sl), res.time)
    if d.fault_threshold != "nominal":
        fault_threshold = np.broadcast_to(
            np.asarray(d.fault_threshold, dtype=np.float64), (S.R, S.r)).copy()
    else:
        assert res is not None
        fault_threshold = np.empty((S.R, S.r))
        for sl in robot_slices(res.fault_estimate, values):
            fa = np.abs(part(res.fault_estimate, sl))
            fault_threshold[sl] = from_nominal(fa.reshape(fa.shape[0], -1),
                                               res.time).reshape(-1, S.r)
    return threshold, fault_threshold


def _first_bad(out: Series, n_stored: int, values: int) -> tuple[int, int] | None:
    """The first (sample, robot) where the residual or a state is not finite, or None."""
    first: tuple[int, int] | None = None
    for sl in robot_slices(out.x, values):
        bad = ~np.isfinite(part(out.res, sl, n_stored))
        for series in (out.x, out.xh):
            bad |= ~np.isfinite(part(series, sl, n_stored)).all(axis=2)
        if bad.any():
            j, i = np.argwhere(bad)[0]
            cand = (int(j), int(i) + (sl.start or 0))
            first = cand if first is None else min(first, cand)
    return first


def _alarm_arrays(
    shape: tuple[int, int, int], directory: Path | None
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Residual (T, R) and per-actuator (T, R, r) alarms: in memory, or new .npy maps."""
    T, R, r = shape
    if directory is None:
        return np.zeros((T, R), dtype=bool), np.zeros((T, R, r), dtype=bool)
    from numpy.lib.format import open_memmap

    return (open_memmap(directory / "alarm.npy", mode="w+", dtype=np.bool_, shape=(T, R)),
            open_memmap(directory / "fault_alarm.npy", mode="w+", dtype=np.bool_,
                        shape=(T, R, r)))


def assemble_simulation_result(
    scn: Scenario, S: Setup, options: EngineOptions, out: Series, fx: FixArrays,
    rg: Ranging, fixes: FixLog, lost: NDArray[np.int64], stop: int, run_seed: int,
    nominal_run: NominalRun, t_start: float, one_time_s: float,
    directory: Path | None = None,
) -> SimulationResult:
    """The :class:`SimulationResult` of a run from its stored series and fixes.

    Parameters
    ----------
    scn, S, options
        The scenario, its set-up and the engine options of the run.
    out : Series
        The stored series (NaN beyond the last stored sample): arrays in memory, or
        read-only memory maps of a streamed run's files.
    fx : FixArrays
        The fixes (K, R, ...) (memory maps when streamed).
    rg : Ranging
        The ranging state at the end (final pairs, widened neighbourhoods).
    fixes : FixLog
        The fix log (its times and ranges).
    lost : ndarray of int64, shape (R,)
        Rejected fixes per robot.
    stop : int
        -1, or the first step whose result was not finite (the run stopped there).
    run_seed : int
    nominal_run : callable
        Runs a scenario with a seed (the nominal calibration of ``"nominal"`` thresholds).
    t_start, one_time_s : float
        ``time.perf_counter()`` at the run's start and its one-time costs (kernel load,
        first solve), excluded from ``wall_time_s`` (which includes the calibration run).
    directory : Path, optional
        A streamed run's folder: the alarms go there as files, with the manifest.
    """
    R, n, N, dt = S.R, S.n, S.N, S.dt
    values = options.chunk_values
    every = S.timing.store_every
    T = N // every + 1
    notes: list[str] = [*scenario_warnings(scn), *S.notes]
    n_valid = T
    if stop >= 0:
        k_last = stop - 1
        n_valid = k_last // every + 1
    # a plant, observer or residual value that overflowed ends the series where it did
    n_stored = min(n_valid, (stop if stop >= 0 else N) // every + 1)
    bad = _first_bad(out, n_stored, values)
    if bad is not None or stop >= 0:
        j, i = bad if bad is not None else (n_valid, -1)
        n_valid = min(n_valid, int(j))
        t_bad = stop * dt if i < 0 else float(j * every * dt)
        if i < 0:  # the step that overflowed was not stored: the fastest-growing robot
            i = int(np.argmax(np.nanmax(np.abs(np.asarray(out.x[max(n_valid - 1, 0)])),
                                        axis=1)))
        notes.append(
            f"diverged at t = {t_bad:.4g} s (robot {int(i)}): the plant or an observer became "
            f"non-finite; the series end at t = {max(n_valid - 1, 0) * every * dt:.4g} s"
        )
    time_arr = np.arange(n_valid, dtype=np.float64) * float(every * dt)
    threshold, fault_threshold = thresholds(scn, S, run_seed, nominal_run, values)
    dts = every * dt
    n_fix = len(fixes.time)
    alarm, fault_alarm = _alarm_arrays((n_valid, R, S.r), directory)
    phidot_i = S.plant.phidot_i
    tracking: list[str] = []
    for sl in robot_slices(out.x, values):
        r0 = sl.start or 0
        state = part(out.x, sl, n_valid)
        wmax = (np.nanmax(np.abs(state[:, :, phidot_i]), axis=0) if n_valid
                else np.zeros(state.shape[1]))
        lost_c = lost[sl]
        flagged = np.flatnonzero((wmax > scn.observer.phidot_max) | (lost_c > 0)).tolist()
        ok_c = part(fx.ok, sl, n_fix) if flagged else None
        status_c = part(fx.status, sl, n_fix) if flagged else None
        for c in flagged:
            if wmax[c] > scn.observer.phidot_max:
                notes.append(
                    f"robot {r0 + c}: |phi_dot| reached {wmax[c]:.4g} rad/s, outside the "
                    f"observer design range |phi_dot| <= {scn.observer.phidot_max:g}"
                )
            if lost_c[c]:
                notes.append(lost_fix_note(r0 + c, status_c, ok_c, n_fix, col=c))
        tracking.extend(tracking_divergence(
            time_arr, state, part(out.ref, sl, n_valid), scn.diagnosis.startup,
            advice=partial(divergence_advice, scn), first=r0))
        del state
        alarm[:, sl] = persistent_alarm(part(out.res, sl, n_valid), threshold[sl], dts,
                                        scn.diagnosis.persistence)
        fault_alarm[:, sl] = persistent_alarm(np.abs(part(out.fh, sl, n_valid)),
                                              fault_threshold[sl], dts,
                                              scn.diagnosis.fault_persistence)
        release_pages(alarm)
        release_pages(fault_alarm)
    for i, t_left in sorted(rg.left.items()):
        notes.append(
            f"robot {i}: at t = {t_left:.4g} s it was more than {options.pair_margin:g} m "
            "outside the disk of its reference path for which its candidate range partners "
            "were chosen; from the next fix on its neighbourhood was widened to its position"
        )
    final = rg.pairs
    kept = fixes.kept(final)
    if not fixes.store_all:
        notes.append(
            f"ranges: stored for robot 0's {kept.size} pairs only ({final.shape[0]} candidate "
            f"pairs x {n_fix} fixes exceed {options.ranges_store_max:,} values); "
            "'pairs' lists those"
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
    notes.extend(tracking)
    kf = int(np.searchsorted(np.asarray(fixes.time), time_arr[-1] if n_valid else 0.0,
                             side="right"))
    m = kept.size
    # every fix's ranges in the columns of the final pairs (NaN: not a candidate yet)
    table = np.full((kf, m), np.nan)
    cols = [columns(v[fixes.kept(v)], final[kept]) for v in rg.versions]
    for row, (version, values_k) in enumerate(fixes.ranges[:kf]):
        table[row, cols[version]] = values_k
    if directory is not None:
        release_pages(alarm)  # flushes the maps' last writes
        release_pages(fault_alarm)
        del alarm, fault_alarm
        alarm = np.load(directory / "alarm.npy", mmap_mode="r")
        fault_alarm = np.load(directory / "fault_alarm.npy", mmap_mode="r")
        files: dict[str, Any] = {stem: getattr(out, f) for f, stem in SERIES_FILES.items()}
        files.update(alarm=alarm, fault_alarm=fault_alarm, fix_time=fx.time,
                     fix_position=fx.position, fix_true=fx.true, fix_converged=fx.ok,
                     fix_status=fx.status)
        write_manifest(directory, files, robots=R, samples=n_valid, fixes=kf,
                       store_every=every, dt=dt, seed=run_seed)
    sl = slice(0, n_valid)
    model0 = S.models[0]
    return SimulationResult(
        time=time_arr,
        state=out.x[sl],
        estimate=out.xh[sl],
        reference=out.ref[sl],
        output=out.y[sl],
        input=out.u[sl],
        fault=out.f[sl],
        fault_estimate=out.fh[sl],
        residual=out.res[sl],
        threshold=threshold,
        alarm=alarm,
        fix_time=np.asarray(fx.time[:kf], dtype=np.float64),
        fix_position=fx.position[:kf],
        fix_true=fx.true[:kf],
        fix_converged=fx.ok[:kf],
        fix_status=fx.status[:kf],
        ranges=table,
        pairs=final[kept],
        beacons=rg.beacons,
        state_names=tuple(getattr(model0, "state_names", ())),
        output_names=tuple(
            str(np.asarray(getattr(model0, "state_names", range(n)))[j])
            for j in S.outputs.out_state
        ),
        input_names=tuple(getattr(model0, "input_names", ())),
        scenario=scn,
        seed=run_seed,
        wall_time_s=_time.perf_counter() - t_start - one_time_s,
        design_time_s=S.design_time + one_time_s,
        notes=tuple(notes),
        fault_threshold=fault_threshold,
        fault_alarm=fault_alarm,
    )
