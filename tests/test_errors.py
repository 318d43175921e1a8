"""The error hierarchy: every error is a CoopdiagError; shape/value errors are ValueErrors."""

import pytest

import coopdiag as cd


@pytest.mark.parametrize(
    "exc",
    [
        cd.DimensionError,
        cd.NotObservableError,
        cd.NotLocalizableError,
        cd.DegenerateGeometryError,
        cd.UIOConditionError,
        cd.MissingMeasurementError,
        cd.ScenarioError,
        cd.IntegrityError,
        cd.SchedulerError,
    ],
)
def test_value_errors(exc: type[Exception]) -> None:
    assert issubclass(exc, cd.CoopdiagError)
    assert issubclass(exc, ValueError)


@pytest.mark.parametrize("exc", [cd.InfeasibleLMIError, cd.SolverError, cd.FolderLockedError])
def test_solver_errors_are_not_value_errors(exc: type[Exception]) -> None:
    assert issubclass(exc, cd.CoopdiagError)
    assert not issubclass(exc, ValueError)


def test_degenerate_geometry_is_a_localization_error() -> None:
    assert issubclass(cd.DegenerateGeometryError, cd.NotLocalizableError)
