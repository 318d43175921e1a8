"""coopdiag.diagnosis: residuals, thresholds, detection, isolation, identification, metrics."""

from coopdiag.diagnosis.detection import (
    alarm_episodes,
    count_false_alarms,
    detection_time,
    identify,
    isolate,
    isolate_channels,
    rising_edges,
    settle_time,
)
from coopdiag.diagnosis.identification import on_amplitude, ramp_slope
from coopdiag.diagnosis.metrics import (
    FAULT_ENTRY_KEYS,
    METRIC_KEYS,
    FaultWindow,
    compute_metrics,
)
from coopdiag.diagnosis.residuals import (
    filter_gain,
    filter_residual,
    output_error_norm,
    persistent_alarm,
)
from coopdiag.diagnosis.thresholds import threshold_from_nominal

__all__ = [
    "FAULT_ENTRY_KEYS",
    "METRIC_KEYS",
    "FaultWindow",
    "alarm_episodes",
    "compute_metrics",
    "count_false_alarms",
    "detection_time",
    "filter_gain",
    "filter_residual",
    "identify",
    "isolate",
    "isolate_channels",
    "on_amplitude",
    "output_error_norm",
    "persistent_alarm",
    "ramp_slope",
    "rising_edges",
    "settle_time",
    "threshold_from_nominal",
]
