"""coopdiag: cooperative fault diagnosis of multi-robot teams.

The public API is re-exported here, once; see ``__all__``.
"""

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
from coopdiag.models import Omni3, Omni3Params

__version__ = "0.1.0"

__all__ = [
    "CoopdiagError",
    "DegenerateGeometryError",
    "DimensionError",
    "InfeasibleLMIError",
    "MissingMeasurementError",
    "NotLocalizableError",
    "NotObservableError",
    "Omni3",
    "Omni3Params",
    "ScenarioError",
    "SolverError",
    "UIOConditionError",
    "__version__",
]
