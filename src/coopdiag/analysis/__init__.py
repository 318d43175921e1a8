"""coopdiag.analysis: observability (and localizability) of robots and teams."""

from coopdiag.analysis.localizability import LocalizabilityReport, PaperRuleReport, localizability
from coopdiag.analysis.observability import (
    KalmanDecomposition,
    LPVObservabilityReport,
    ObservabilityReport,
    default_observability_tol,
    kalman_decomposition,
    lpv_observability,
    observability,
    observability_matrix,
    pbh_unobservable_modes,
    robot_observability,
)

__all__ = [
    "KalmanDecomposition",
    "LPVObservabilityReport",
    "LocalizabilityReport",
    "ObservabilityReport",
    "PaperRuleReport",
    "default_observability_tol",
    "kalman_decomposition",
    "localizability",
    "lpv_observability",
    "observability",
    "observability_matrix",
    "pbh_unobservable_modes",
    "robot_observability",
]
