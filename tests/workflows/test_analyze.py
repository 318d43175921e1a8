"""``analyze_scenario`` and ``load_scenario``: what ``coopdiag analyze`` prints, as data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coopdiag.analysis import robot_observability
from coopdiag.errors import ArgumentError, ScenarioError
from coopdiag.io.scenario_file import scenario_to_toml
from coopdiag.models.registry import output_sets
from coopdiag.simulation.inspection import model_groups
from coopdiag.simulation.scenario import Scenario
from coopdiag.workflows import analyze_scenario, load_scenario


def test_the_paper_scenario() -> None:
    sc = Scenario.paper()
    an = analyze_scenario(sc)
    (label, model, robots), = model_groups(sc)
    (g,) = an.groups
    assert (g.label, g.robots, an.outputs) == (label, tuple(robots), sc.sensors.outputs)
    assert [s.name for s in g.output_sets] == [n for n, _, _ in output_sets(model)]
    for s, (_, _, C) in zip(g.output_sets, output_sets(model), strict=True):
        assert s.observability.min_rank == robot_observability(model, C).min_rank
    ranks = {s.name: s.observability.min_rank for s in g.output_sets}
    assert ranks["paper"] == 4 and ranks["augmented"] == 6  # the paper's split (5)-(8)
    sp = g.split
    names = set(model.state_names)
    assert set(sp.observable_states) | set(sp.unobservable_states) == names
    assert len(sp.unobservable_states) == 2 and sp.observable_rank == sp.n_observable == 4
    np.testing.assert_allclose(sp.unobservable_modes, 0.0, atol=1e-9)  # integrators
    used = next(s for s in g.output_sets if s.name == an.outputs)
    assert used.observers.fafe_exists  # the scenario runs: its observers exist
    loc = an.localizability
    assert loc.report is not None and loc.n_robots == sc.n_robots
    assert loc.report.n_unknowns == 2 * sc.n_robots
    assert loc.beacons.shape == (len(sc.beacons), 2)


def test_load_scenario_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "none.toml")
    with pytest.raises(ScenarioError, match="is a directory"):
        load_scenario(tmp_path)
    p = tmp_path / "line.toml"
    line = [{"position": [0.0, 0.0]}, {"position": [5.0, 0.0]}, {"position": [10.0, 0.0]}]
    p.write_text(scenario_to_toml(Scenario.paper().with_overrides({"beacons": line})))
    with pytest.raises(ScenarioError, match=rf"^{p}: beacons: "):
        load_scenario(p)
    assert load_scenario(p, check_anchors=False).beacons[2].position[0] == 10.0


@pytest.mark.parametrize(("call", "match"), [
    (lambda: analyze_scenario("x.toml"),  # type: ignore[arg-type]
     r"^scenario: expected a coopdiag Scenario .*str; read the file with "
     r"coopdiag.workflows.load_scenario\('x.toml'\)"),
    (lambda: load_scenario(3),  # type: ignore[arg-type]
     r"^path: expected a path \(str or pathlib.Path\), received int 3"),
    (lambda: load_scenario(None),  # type: ignore[arg-type]
     r"^path: expected a path"),
])
def test_wrong_argument_types_name_the_argument(call: object, match: str) -> None:
    with pytest.raises(ArgumentError, match=match):
        call()  # type: ignore[operator]
