"""LMI layer: solver status mapping, default solver, infeasibility certificates."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import coopdiag as cd
from coopdiag.observers import lmi


class _FakeProblem:
    """Stands in for a cvxpy Problem whose solve ends with a given status."""

    def __init__(self, status: str) -> None:
        self.status = status
        self.solver_stats = SimpleNamespace(solver_name="FAKE", solve_time=0.01)
        self.used_solver: str | None = None

    def solve(self, solver: str) -> None:
        self.used_solver = solver


@pytest.mark.parametrize(
    ("status", "error"),
    [
        ("infeasible", cd.InfeasibleLMIError),
        ("infeasible_inaccurate", cd.InfeasibleLMIError),
        ("optimal_inaccurate", cd.SolverError),  # SCS's false positives are refused
        ("unbounded", cd.SolverError),
        ("user_limit", cd.SolverError),
    ],
)
def test_status_mapping(status: str, error: type[Exception]) -> None:
    with pytest.raises(error, match=status):
        lmi._solve(_FakeProblem(status), "CLARABEL", "test problem")  # type: ignore[arg-type]


def test_optimal_accepted_and_default_solver_is_clarabel() -> None:
    prob = _FakeProblem("optimal")
    status, name, st, _ = lmi._solve(prob, lmi.DEFAULT_SOLVER, "x")  # type: ignore[arg-type]
    assert (status, name, st) == ("optimal", "FAKE", 0.01)
    assert prob.used_solver == "CLARABEL"
    assert lmi.DEFAULT_SOLVER == "CLARABEL"


def test_certified_infeasible_decay_lmi() -> None:
    # x' = x with C = 0: no gain moves the unstable eigenvalue; Clarabel certifies it
    with pytest.raises(cd.InfeasibleLMIError, match="infeasible"):
        lmi.solve_decay_gain([np.array([[1.0]])], np.array([[0.0]]), 0.5)


def test_fafe_lmi_infeasible_for_too_fast_M() -> None:
    """With M = -lam I and C = I the (E F_x) directions need lam < 4 sigma (by hand:
    Schur complement of Xi with G -> 0 gives -2 lam + lam^2 / (2 sigma) < 0)."""
    N = np.array([[1.0], [0.0]])
    C = np.eye(2)
    ok = lmi.solve_fafe([-1.0 * np.eye(2)], [N], np.ones((1, 1)), C, sigma=1.0, mu=1.0)
    assert ok.status == "optimal"
    with pytest.raises(cd.InfeasibleLMIError):
        lmi.solve_fafe([-6.0 * np.eye(2)], [N], np.ones((1, 1)), C, sigma=1.0, mu=1.0)


def test_negative_offset_rejected() -> None:
    with pytest.raises(cd.ArgumentError, match="offset"):
        lmi.solve_decay_gain([-np.eye(1)], np.eye(1), 0.1, offset=-1.0)
