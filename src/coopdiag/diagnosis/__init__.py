"""coopdiag.diagnosis: residuals, thresholds, detection, isolation, identification, metrics."""

from coopdiag.diagnosis.detection import (
    alarm_episodes,
    count_false_alarms,
    detection_time,
    identify,
    isolate,
    settle_time,
)
from coopdiag.diagnosis.metrics import METRIC_KEYS, FaultWindow, compute_metrics
from coopdiag.diagnosis.residuals import (
    filter_gain,
    filter_residual,
    output_error_norm,
    persistent_alarm,
)
from coopdiag.diagnosis.thresholds import threshold_from_nominal

__all__ = [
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
    "output_error_norm",
    "persistent_alarm",
    "settle_time",
    "threshold_from_nominal",
]
