"""coopdiag.analysis: observability (and localizability) of robots and teams."""

from coopdiag.analysis.localizability import (
    FlipGroup,
    LocalizabilityReport,
    PaperRuleReport,
    localizability,
)
from coopdiag.analysis.lpv import LPVObservabilityReport, lpv_observability, robot_observability
from coopdiag.analysis.observability import (
    KalmanDecomposition,
    ObservabilityReport,
    default_observability_tol,
    kalman_decomposition,
    observability,
    observability_matrix,
    pbh_unobservable_modes,
)
from coopdiag.analysis.staircase import Staircase, coupling_components, observability_staircase
from coopdiag.analysis.team import global_observability, local_observability

__all__ = [
    "FlipGroup",
    "KalmanDecomposition",
    "LPVObservabilityReport",
    "LocalizabilityReport",
    "ObservabilityReport",
    "PaperRuleReport",
    "Staircase",
    "coupling_components",
    "default_observability_tol",
    "global_observability",
    "kalman_decomposition",
    "local_observability",
    "localizability",
    "lpv_observability",
    "observability",
    "observability_matrix",
    "observability_staircase",
    "pbh_unobservable_modes",
    "robot_observability",
]
