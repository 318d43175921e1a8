"""The error hierarchy: every error is a CoopdiagError; shape/value errors are ValueErrors."""

import numpy as np
import pytest

import coopdiag as cd


@pytest.mark.parametrize(
    "exc",
    [
        cd.ArgumentError,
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


def test_argument_and_dimension_errors_are_distinct() -> None:
    # docs/architecture.md "Errors": an option value is not a shape; neither subclasses the other
    assert not issubclass(cd.ArgumentError, cd.DimensionError)
    assert not issubclass(cd.DimensionError, cd.ArgumentError)


_ANCHORS = np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 9.0]])
_PAIRS = np.array([[0, 3], [1, 3], [2, 3]])
_RANGES = np.linalg.norm(_ANCHORS - [4.0, 3.0], axis=1)


@pytest.mark.parametrize(
    ("call", "exc"),
    [
        (lambda: cd.localize(_ANCHORS, _PAIRS, _RANGES, solver="fast"), cd.ArgumentError),
        (lambda: cd.observability(np.eye(2), np.eye(2), tol=-1.0), cd.ArgumentError),
        (lambda: cd.Omni3("printed"), cd.ArgumentError),
        (lambda: cd.observability(np.eye(2), np.eye(3)), cd.DimensionError),
    ],
)
def test_option_values_and_shapes_raise_their_own_error(call: object, exc: type[Exception]) -> None:
    with pytest.raises(exc):
        call()  # type: ignore[operator]
