"""``[ranging] solver``: a solver of the localization table, chosen by the scenario, runs the
engine's fixes; ``"auto"`` keeps the engine's choice."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from coopdiag.cooperation import solvers
from coopdiag.cooperation.solvers import SOLVERS, sparse
from coopdiag.errors import ScenarioError
from coopdiag.simulation import Scenario
from coopdiag.simulation._ranging import localize_step, setup_ranging
from coopdiag.simulation.options import EngineOptions


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return Scenario.paper()


@pytest.mark.parametrize(("solver", "iterative", "chosen"), [
    ("auto", False, "auto"), ("auto", True, "iterative"),  # the engine's choice, as before
    ("sparse", False, "sparse"), ("dense", True, "dense"), ("iterative", False, "iterative"),
])
def test_the_section_names_the_engine_solver(paper: Scenario, solver: str, iterative: bool,
                                             chosen: str) -> None:
    s = paper.with_overrides({"ranging.solver": solver})
    assert s.ranging.localization_solver(iterative) == chosen


def test_the_default_is_auto_and_an_unknown_solver_is_refused_by_name(paper: Scenario) -> None:
    assert paper.ranging.solver == "auto"
    with pytest.raises(ScenarioError, match=r"ranging\.solver.*\"dense\".*\"sparse\""):
        paper.with_overrides({"ranging.solver": "chol"})
    with pytest.raises(ScenarioError, match=r"ranging\.solver"):
        paper.with_overrides({"ranging.solver": "reference"})  # internal: a fallback only


@pytest.mark.parametrize(("solver", "above", "problem_solver"), [
    ("auto", 8, "dense"), ("auto", 2, "iterative"), ("sparse", 8, "sparse"),
    ("dense", 2, "dense"),
])
def test_the_engine_problem_uses_it(paper: Scenario, solver: str, above: int,
                                    problem_solver: str) -> None:
    s = paper.with_overrides({"ranging.solver": solver})
    x = np.array([[2.0, 2.0], [5.0, 3.0], [7.0, 5.0]])  # the 3 robots in the field
    rg = setup_ranging(s, x, EngineOptions(iterative_above=above))
    assert rg.problem.solver == problem_solver


@pytest.fixture
def counted(monkeypatch: pytest.MonkeyPatch) -> Iterator[list[int]]:
    """A solver registered as one table entry (the sparse solve, counted)."""
    calls: list[int] = []

    def iterate(*args: Any) -> Any:
        calls.append(1)
        return sparse.iterate(*args)

    monkeypatch.setitem(SOLVERS, "counted", replace(SOLVERS["sparse"], name="counted",
                                                    iterate=iterate))
    assert "counted" in solvers.public_names()
    yield calls


def test_a_registered_solver_runs_the_engine_fixes(paper: Scenario, counted: list[int]) -> None:
    x = np.array([[2.0, 2.0], [5.0, 3.0], [7.0, 5.0]])
    fixes = []
    for solver in ("sparse", "counted"):
        s = paper.with_overrides({"ranging.solver": solver})
        rg = setup_ranging(s, x, EngineOptions())
        assert rg.problem.solver == solver
        rng = np.random.default_rng(5)
        fixes.append([localize_step(s, rg, x + 0.1 * k, 0.1 * k, rng)[0] for k in range(3)])
    assert len(counted) >= 3  # every fix went through the registered solver ...
    np.testing.assert_array_equal(fixes[0], fixes[1])  # ... which is the sparse solve
    assert np.all(np.isfinite(fixes[1]))
