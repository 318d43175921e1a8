"""The SPEC §7 targets of the paper scenario, checked against a run's metrics.

Each :class:`Target` names a ``metrics.json`` key, a comparison and a bound. For the demo
the top-level keys already come from the right run (SPEC §6: the nominal run for false
alarms, the nominal fault-estimate size and the fused position error; the faulty run for
the fault keys; the fault-tolerant run for the tracking error), so the targets read the
top level. A metric that is ``null`` (e.g. no fault in the run) is reported as "n/a".
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

__all__ = ["PAPER_TARGETS", "Target", "TargetCheck", "evaluate_targets"]

Op = Literal["<=", "==", "is", "info"]


@dataclass(frozen=True)
class Target:
    """One target of SPEC §7.

    Parameters
    ----------
    key : str
        ``metrics.json`` key.
    description : str
        What the target says, for the report.
    op : {"<=", "==", "is", "info"}
        Comparison; ``"info"`` shows the value next to ``bound`` without pass/fail.
    bound : float or bool or int
        The bound (or the expected value).
    source : str
        Which run the value comes from in the demo.
    """

    key: str
    description: str
    op: Op
    bound: float | int | bool
    source: str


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


#: SPEC §7, paper scenario (physical coefficients, full sensor set, f1 = 5 from 40 s).
PAPER_TARGETS: tuple[Target, ...] = (
    Target("fault_detected", "fault detected", "is", True, "faulty"),
    Target("fault_detection_delay_s", "detection within 0.5 s", "<=", 0.5, "faulty"),
    Target("isolated_actuator", "isolated to actuator 0", "==", 0, "faulty"),
    Target("fault_estimate_settle_5pct_s", "f̂ within 5 % of the fault in ≤ 4 s", "<=", 4.0,
           "faulty"),
    Target("false_alarms", "no false alarm", "==", 0, "nominal"),
    Target("nominal_fault_estimate_max", "max |f̂| without fault ≤ 0.1 (with noise)", "<=", 0.1,
           "nominal"),
    Target("position_estimate_max_error_m", "fused position error ≤ 0.1 m (fault-free time after "
           "5 s)", "<=", 0.1, "nominal"),
    Target("tracking_error_max_m", "tracking error after the fault ≤ 1 m (fault-"
           "tolerant control)", "<=", 1.0, "faulty_ftc"),
    Target("localization_rmse_m", "snapshot localization RMSE ≈ 0.06 m (σ = 0.05 m)", "info",
           0.06, "nominal"),
)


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
        A ``metrics.json`` object (top-level scalars are read).
    targets : tuple of Target
        Default :data:`PAPER_TARGETS`.

    Returns
    -------
    list of TargetCheck
        One per target, in order.
    """
    return [TargetCheck(t, metrics.get(t.key), _verdict(t, metrics.get(t.key))) for t in targets]
