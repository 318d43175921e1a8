"""The paper's targets of the paper scenario, checked against a run's metrics.

Each :class:`Target` names a ``metrics.json`` key, a comparison and a bound. For the demo
the top-level keys already come from the right run (docs/outputs.md: the nominal run for false
alarms, the nominal fault-estimate size and the fused position error; the faulty run for
the fault keys; the fault-tolerant run for the tracking error), so the targets read the
top level. A metric that is ``null`` is reported as "n/a".

Any other run gets only the targets that apply to it (:func:`targets_for_run`): the
fault-free ones always; per injected fault, one row set read from ``metrics["faults"][i]``
(a key ``"faults[i].<entry key>"``); the tracking target only with fault-tolerant control
and a fault; and the paper's numeric bounds with a verdict only for the paper scenario
(elsewhere as information).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Literal

if TYPE_CHECKING:
    from coopdiag.simulation.scenario import FaultConfig

__all__ = ["PAPER_TARGETS", "Target", "TargetCheck", "evaluate_targets", "metric_value",
           "targets_for_run"]

Op = Literal["<=", "==", "is", "info"]


@dataclass(frozen=True)
class Target:
    """One target (the README's targets table).

    Parameters
    ----------
    key : str
        ``metrics.json`` key.
    description : str
        What the target says, for the report.
    op : {"<=", "==", "is", "info"}
        Comparison; ``"info"`` shows the value next to ``bound`` without pass/fail.
    bound : float or bool or int or str
        The bound (or the expected value); a str (``"info"`` rows only) is shown as is.
    source : str
        Which run the value comes from in the demo.
    unit : str
        Unit of the value and the bound (``""``: a count or a flag).
    """

    key: str
    description: str
    op: Op
    bound: float | int | bool | str
    source: str
    unit: str = ""


@dataclass(frozen=True)
class TargetCheck:
    """A target with the measured value and the verdict.

    Parameters
    ----------
    target : Target
        The target.
    value : Any
        The measured value (``None`` when the run has no such metric).
    passed : bool or None
        ``None`` for "n/a" and for informative targets.
    """

    target: Target
    value: Any
    passed: bool | None


#: The paper's targets, paper scenario (physical coefficients, full sensor set, f1 = 5 from 40 s).
PAPER_TARGETS: tuple[Target, ...] = (
    Target("fault_detected", "fault detected", "is", True, "faulty"),
    Target("fault_detection_delay_s", "detection within 0.5 s", "<=", 0.5, "faulty", "s"),
    Target("isolated_actuator", "isolated to actuator 0", "==", 0, "faulty"),
    Target("fault_estimate_settle_5pct_s", "f̂ within 5 % of the fault in ≤ 4 s", "<=", 4.0,
           "faulty", "s"),
    Target("false_alarms", "no false alarm", "==", 0, "nominal"),
    Target("nominal_fault_estimate_max", "max |f̂| without fault ≤ 0.1 (with noise)", "<=", 0.1,
           "nominal", "N·m"),
    Target("position_estimate_max_error_m", "fused position error ≤ 0.1 m (fault-free time after "
           "5 s)", "<=", 0.1, "nominal", "m"),
    Target("tracking_error_max_m", "tracking error after the fault ≤ 1 m (fault-"
           "tolerant control)", "<=", 1.0, "faulty_ftc", "m"),
    Target("localization_rmse_m", "snapshot localization RMSE ≈ 0.06 m (σ = 0.05 m)", "info",
           0.06, "nominal", "m"),
)

_FAULT_FREE_KEYS = ("false_alarms", "nominal_fault_estimate_max",
                    "position_estimate_max_error_m", "localization_rmse_m")


def targets_for_run(
    faults: Sequence[FaultConfig], fault_tolerant: bool, source: str = "this run",
    paper_scenario: bool = True, duration: float = math.inf, persistence: float = 0.0,
) -> tuple[Target, ...]:
    """The targets that apply to one run (not the demo's three).

    Parameters
    ----------
    faults : sequence of FaultConfig
        The run's injected faults (``robot``, ``actuator``, ``kind``, ``start``), in the
        order of ``metrics["faults"]``.
    fault_tolerant : bool
        Whether the run used fault-tolerant control.
    source : str
        The run's label.
    paper_scenario : bool
        The run is the paper scenario (up to its seed, storage and fault-tolerant
        control; see :func:`~coopdiag.report.output.is_paper_scenario`). Otherwise the
        paper's numeric bounds (``<=``: residual size, position error, detection delay,
        settling, tracking) were not set for it: those rows are shown as ``info`` beside
        the paper's bound, without a verdict; the checks that hold for any scenario (no
        false alarm, detected, isolated correctly) keep theirs.
    duration : float
        The run's duration (s). A fault starting at or after it is never injected
        (:func:`~coopdiag.simulation.limits.never_injected`): it gets one ``info`` row
        saying so (value: its start, bound: the run's end) instead of pass/fail rows, and
        counts as no fault for the tracking target.
    persistence : float
        The shortest persistence of the run's alarms (s,
        :func:`~coopdiag.simulation.limits.alarm_persistence`). A fault starting less
        than that before the end cannot raise an alarm
        (:func:`~coopdiag.simulation.limits.can_alarm`): it gets one ``info`` row saying
        so instead of its detection and isolation rows.

    Returns
    -------
    tuple of Target
        The fault-free targets of :data:`PAPER_TARGETS`; per fault ``i``: detected,
        detection within 0.5 s, isolated correctly, and (when the kind has a
        :attr:`~coopdiag.diagnosis.fault_kinds.FaultKind.settle_target`: abrupt or
        intermittent; a ramp's settling includes its ramp time) the estimate within 5 % in 4 s, keys
        ``"faults[i].<entry key>"``; the tracking target if ``fault_tolerant`` and a fault.
    """
    by_key = {t.key: t for t in PAPER_TARGETS}
    out = [replace(by_key[k], source=source) for k in _FAULT_FREE_KEYS[:3]]
    from coopdiag.diagnosis.fault_kinds import fault_kind
    from coopdiag.simulation.limits import can_alarm, is_injected

    injected = [is_injected(f.start, duration) for f in faults]
    for i, f in enumerate(faults):
        tag = f"fault {i} (robot {f.robot}, actuator {f.actuator}, {f.kind}, {f.start:g} s)"
        if not injected[i]:
            out.append(Target(f"faults[{i}].start", f"{tag}: not injected (starts at or "
                              "after the end of the run): no fault to grade", "info",
                              f"end {duration:g}", source, "s"))
            continue
        if not can_alarm(f.start, duration, persistence):
            out.append(Target(f"faults[{i}].start", f"{tag}: starts less than the alarms' "
                              f"persistence ({persistence:g} s) before the end of the run: "
                              "no alarm can rise, detection not graded", "info",
                              f"end {duration:g}", source, "s"))
            continue
        out += [
            Target(f"faults[{i}].detected", f"{tag}: detected", "is", True, source),
            Target(f"faults[{i}].detection_delay_s", f"{tag}: detection within 0.5 s", "<=",
                   0.5, source, "s"),
            Target(f"faults[{i}].isolated_correctly", f"{tag}: isolated to actuator "
                   f"{f.actuator}", "is", True, source),
        ]
        what = fault_kind(f.kind).settle_target
        if what is not None:
            out.append(Target(f"faults[{i}].settle_5pct_s", f"{tag}: f̂ within 5 % in ≤ 4 s "
                              f"of {what}", "<=", 4.0, source, "s"))
    if any(injected) and fault_tolerant:
        out.append(replace(by_key["tracking_error_max_m"], source=source))
    out.append(replace(by_key["localization_rmse_m"], source=source))
    if not paper_scenario:
        out = [replace(t, op="info", description=f"{t.description} (the paper scenario's "
                       "bound)") if t.op == "<=" else t for t in out]
    return tuple(out)


def metric_value(metrics: Mapping[str, Any], key: str) -> Any:
    """A top-level metric, or ``"faults[i].<entry key>"`` from ``metrics["faults"]``.

    Returns None when the key (or the fault) is absent.
    """
    m = _FAULT_KEY.fullmatch(key)
    if m is None:
        return metrics.get(key)
    faults = metrics.get("faults") or []
    i = int(m.group(1))
    return faults[i].get(m.group(2)) if i < len(faults) else None


_FAULT_KEY = re.compile(r"faults\[(\d+)\]\.(\w+)")


def _verdict(t: Target, v: Any) -> bool | None:
    if t.op == "info" or v is None:
        return None
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if t.op == "is":
        return bool(v) is bool(t.bound)
    if t.op == "==":
        return bool(v == t.bound)
    return bool(float(v) <= float(t.bound))


def evaluate_targets(
    metrics: Mapping[str, Any], targets: tuple[Target, ...] = PAPER_TARGETS
) -> list[TargetCheck]:
    """Check ``metrics`` against ``targets``.

    Parameters
    ----------
    metrics : mapping
        A ``metrics.json`` object (top-level scalars, and ``faults`` entries for keys
        ``"faults[i].<entry key>"``, see :func:`metric_value`).
    targets : tuple of Target
        Default :data:`PAPER_TARGETS`.

    Returns
    -------
    list of TargetCheck
        One per target, in order.
    """
    values = [metric_value(metrics, t.key) for t in targets]
    return [TargetCheck(t, v, _verdict(t, v)) for t, v in zip(targets, values, strict=True)]
