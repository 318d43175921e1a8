"""coopdiag: cooperative fault diagnosis of multi-robot teams.

The public API is re-exported here, once; see ``__all__``.
"""

from coopdiag.analysis import (
    KalmanDecomposition,
    LPVObservabilityReport,
    ObservabilityReport,
    kalman_decomposition,
    lpv_observability,
    observability,
    observability_matrix,
    pbh_unobservable_modes,
    robot_observability,
)
from coopdiag.errors import (
    CoopdiagError,
    DegenerateGeometryError,
    DimensionError,
    InfeasibleLMIError,
    MissingMeasurementError,
    NotLocalizableError,
    NotObservableError,
    ScenarioError,
    SolverError,
    UIOConditionError,
)
from coopdiag.models import (
    LargeScaleSystem,
    LinearModel,
    Omni3,
    Omni3Params,
    Unicycle,
    UnicycleParams,
)

__version__ = "0.1.0"

__all__ = [
    "CoopdiagError",
    "DegenerateGeometryError",
    "DimensionError",
    "InfeasibleLMIError",
    "KalmanDecomposition",
    "LPVObservabilityReport",
    "LargeScaleSystem",
    "LinearModel",
    "MissingMeasurementError",
    "NotLocalizableError",
    "NotObservableError",
    "ObservabilityReport",
    "Omni3",
    "Omni3Params",
    "ScenarioError",
    "SolverError",
    "UIOConditionError",
    "Unicycle",
    "UnicycleParams",
    "__version__",
    "kalman_decomposition",
    "lpv_observability",
    "observability",
    "observability_matrix",
    "pbh_unobservable_modes",
    "robot_observability",
]
