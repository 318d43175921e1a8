"""The result of one team simulation (contract simulation <-> io/report/cli).

Shapes: T stored samples, R robots, n states, p outputs, r inputs (= fault channels),
K localization fixes, m range pairs, a beacons.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from coopdiag.cooperation.integrity import rejection_counts
from coopdiag.diagnosis.fault_windows import FaultWindow
from coopdiag.diagnosis.metrics import compute_metrics, merge_robot_metrics
from coopdiag.simulation.stream import part, robot_slices

if TYPE_CHECKING:
    from coopdiag.simulation.scenario import Scenario

__all__ = ["SimulationResult"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Time series of a team run, its localization fixes, and its metrics.

    A streamed run's (``simulate(..., stream=...)``) series, alarms and fixes are
    read-only memory maps of its ``.npy`` files (:mod:`coopdiag.simulation.stream`);
    :meth:`metrics` reads them in chunks of robots.

    Attributes
    ----------
    time : ndarray, shape (T,)
        Stored sample times (s).
    state : ndarray, shape (T, R, n)
        True states ``[xQ, yQ, phi, xQ_dot, yQ_dot, phi_dot]``.
    estimate : ndarray, shape (T, R, n)
        UIO state estimate ``x_hat``.
    reference : ndarray, shape (T, R, n)
        Reference state (position, heading, their rates).
    output : ndarray, shape (T, R, p)
        Measured outputs ``y`` fed to the observers (positions from localization and dead
        reckoning, local sensors with noise).
    input : ndarray, shape (T, R, r)
        Commanded torques applied to the plant (the fault adds to them).
    fault : ndarray, shape (T, R, r)
        Injected actuator faults ``f(t)``.
    fault_estimate : ndarray, shape (T, R, r)
        FAFE estimate ``f_hat`` (21)-(22).
    residual : ndarray, shape (T, R)
        Filtered norm of the output error ``||x_hat C^T - y||``.
    threshold : ndarray, shape (R,)
        Detection threshold of each robot's residual.
    alarm : ndarray of bool, shape (T, R)
        Residual above threshold for at least the persistence time.
    fix_time : ndarray, shape (K,)
        Instants of the cooperative-localization fixes.
    fix_position : ndarray, shape (K, R, 2)
        Snapshot solutions (NaN where a robot could not be localized).
    fix_true : ndarray, shape (K, R, 2)
        True positions at those instants.
    fix_converged : ndarray of bool, shape (K, R)
        Whether the robot's fix was accepted: it passed every integrity check
        (``LocalizationResult.trusted``).
    ranges : ndarray, shape (K, m)
        Measured (two-way averaged) ranges, NaN when not measured (out of range or sight,
        dropped, or a pair that became a candidate only after a robot's neighbourhood
        was widened). For large teams, when K·m would exceed 2·10⁶ values, only robot 0's
        pairs are kept (a note in ``notes`` says so).
    pairs : ndarray of int, shape (m, 2)
        Node indices into ``[beacons..., robots...]`` of each stored range (the
        candidate pairs of the team, or robot 0's only, as for ``ranges``).
    beacons : ndarray, shape (a, 2)
        Beacon positions.
    state_names, output_names, input_names : tuple of str
    scenario : Scenario
        The validated scenario that was run.
    seed : int
        The seed actually used.
    wall_time_s : float
        Wall-clock time of the run, without the one-time costs of ``design_time_s``.
    design_time_s : float
        One-time set-up: the observer design (0 when it came from the process cache),
        loading or compiling the numba kernel, and the first localization solve (which
        loads the localization's compiled code); about 0 after the first run in a process
        but for the first solve (~1 ms).
    fix_status : ndarray of int, shape (K, R), or None
        Integrity status of each robot at each fix (codes of
        :mod:`coopdiag.cooperation.integrity`: 0 ok, 1 not_converged, 2 inconsistent,
        3 ambiguous, 4 unlocalizable); None for results loaded from older files.
    notes : tuple of str
        Things a reader must know about this run (e.g. phi_dot left the observer's design
        range, a robot lost all its neighbours, the run stopped on a non-finite state, the
        observer settles more slowly than the run lasts); ``metrics()["warnings"]``.
    fault_threshold : ndarray, shape (R, r), optional
        Threshold of each robot's and actuator's ``|f_hat_j|`` (``[diagnosis]
        fault_threshold``).
    fault_alarm : ndarray of bool, shape (T, R, r), optional
        Per-actuator alarms: ``|f_hat_j|`` above its threshold for at least
        ``fault_persistence``. A result built without them (not by the engine) is
        isolated by the argmax rule, and its metrics' warnings say so.
    """

    time: FloatArray
    state: FloatArray
    estimate: FloatArray
    reference: FloatArray
    output: FloatArray
    input: FloatArray
    fault: FloatArray
    fault_estimate: FloatArray
    residual: FloatArray
    threshold: FloatArray
    alarm: BoolArray
    fix_time: FloatArray
    fix_position: FloatArray
    fix_true: FloatArray
    fix_converged: BoolArray
    ranges: FloatArray
    pairs: IntArray
    beacons: FloatArray
    state_names: tuple[str, ...]
    output_names: tuple[str, ...]
    input_names: tuple[str, ...]
    scenario: Scenario
    seed: int
    wall_time_s: float
    design_time_s: float = 0.0
    notes: tuple[str, ...] = field(default_factory=tuple)
    fault_threshold: FloatArray | None = None
    fault_alarm: BoolArray | None = None
    fix_status: IntArray | None = None

    @property
    def n_robots(self) -> int:
        """Number of robots R."""
        return int(self.state.shape[1])

    def fault_windows(self) -> list[FaultWindow]:
        """The scenario's faults as :class:`~coopdiag.diagnosis.metrics.FaultWindow`.

        Returns
        -------
        list of FaultWindow
            Ordered as in the scenario; ``end`` is the run's end when the fault has none.
        """
        t_end = float(self.time[-1]) if self.time.size else 0.0
        return [
            FaultWindow(
                robot=f.robot,
                actuator=f.actuator,
                start=f.start,
                end=f.end if f.end is not None else max(t_end, f.start),
                magnitude=f.magnitude,
                kind=f.kind,
                ramp_time=f.ramp_time,
                period=f.period,
                duty=f.duty,
            )
            for f in self.scenario.faults
        ]

    def metrics(self, chunk_values: int = 1 << 20) -> dict[str, Any]:
        """The metrics of docs/outputs.md (JSON-ready: numbers, booleans, None and lists).

        A streamed result (memory maps, :mod:`coopdiag.simulation.stream`) is read in
        chunks of robots of about ``chunk_values`` values per series (the same metrics,
        :func:`~coopdiag.diagnosis.metrics.merge_robot_metrics`); one in memory in one pass.

        Returns
        -------
        dict
            Top-level scalars (errors: maxima over robots; fault keys: the faulty robot,
            i.e. the robot of the first fault), ``faults`` (one entry per injected fault),
            ``warnings`` (the run's notes, one string each) and ``per_robot`` lists of the
            scalar keys. With the fixes' integrity status: ``fixes_rejected`` (fixes not
            accepted, all robots) and ``fixes_rejected_<status>`` for ``not_converged``,
            ``inconsistent``, ``ambiguous``, ``unlocalizable`` (sums; per robot in
            ``per_robot``). See :func:`coopdiag.diagnosis.metrics.compute_metrics` for the
            definitions.
        """
        d = self.scenario.diagnosis
        warnings = list(self.notes)
        isolation = d.isolation
        if self.fault_alarm is None and isolation == "channels":
            isolation = "mean_abs"
            warnings.append(
                "diagnosis: this result has no per-actuator alarms (fault_alarm), so faults "
                "were isolated by the argmax rule (largest mean |f_hat|), not per actuator"
            )
        windows = self.fault_windows()
        slices = robot_slices(self.state, chunk_values)

        def chunk(sl: slice) -> dict[str, Any]:
            r0 = sl.start or 0
            fth = self.fault_threshold
            return compute_metrics(
                time=self.time,
                state=part(self.state, sl),
                estimate=part(self.estimate, sl),
                reference=part(self.reference, sl),
                fault=part(self.fault, sl),
                fault_estimate=part(self.fault_estimate, sl),
                alarm=part(self.alarm, sl),
                fault_alarm=None if self.fault_alarm is None else part(self.fault_alarm, sl),
                fix_position=part(self.fix_position, sl),
                fix_true=part(self.fix_true, sl),
                fix_converged=part(self.fix_converged, sl),
                faults=[replace(w, robot=w.robot - r0) for w in windows
                        if sl.start <= w.robot < sl.stop] if len(slices) > 1 else windows,
                startup=d.startup,
                recovery_time=d.recovery_time,
                isolation_window=d.isolation_window,
                isolation=isolation,
                settle_tolerance=d.settle_tolerance,
                fault_threshold=fth if fth is None or len(slices) == 1 else np.asarray(fth)[sl],
                fault_persistence=d.fault_persistence,
            )

        if len(slices) == 1:
            m = chunk(slices[0])
        else:
            m = merge_robot_metrics([(sl.start or 0, chunk(sl)) for sl in slices], windows)
        if self.fix_status is not None:
            # fixes rejected by the localization integrity checks, per robot and why
            # (metrics.json holds scalars at the top level: one key per reason)
            counts = rejection_counts(np.asarray(self.fix_status))
            m["fixes_rejected"] = counts["fixes_rejected"]
            m["per_robot"]["fixes_rejected"] = counts["per_robot_fixes_rejected"]
            for why, n in counts["fixes_rejected_by_reason"].items():
                m[f"fixes_rejected_{why}"] = n
                m["per_robot"][f"fixes_rejected_{why}"] = (
                    counts["per_robot_fixes_rejected_by_reason"][why]
                )
        notes = m.pop("_fault_notes", None) or [None] * len(m["faults"])
        for i, (e, note) in enumerate(zip(m["faults"], notes, strict=True)):
            if note:  # the grading's notes (diagnosis.fault_metrics)
                warnings.append(f"diagnosis: fault {i} (robot {e['robot']}, actuator "
                                f"{e['actuator']}, from {e['start']:g} s): {note}")
        per = m.pop("per_robot")
        m["warnings"] = warnings
        m["per_robot"] = per
        return m
