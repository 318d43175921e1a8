"""Scenario validation: the paper file, package data, one line per problem."""

from pathlib import Path

import pytest
from pydantic import ValidationError

from coopdiag.diagnosis.fault_kinds import fault_kind_names
from coopdiag.errors import ArgumentError, ScenarioError
from coopdiag.models.registry import choices_text, robot_kind, robot_kind_names
from coopdiag.simulation.scenario import (
    FaultConfig,
    RangingSection,
    RobotConfig,
    Scenario,
    SensorConfig,
    SimulationConfig,
)

ROOT = Path(__file__).resolve().parents[2]


def test_package_copy_is_identical_to_scenarios_paper():
    shipped = ROOT / "src" / "coopdiag" / "data" / "paper.toml"
    assert shipped.read_bytes() == (ROOT / "scenarios" / "paper.toml").read_bytes()


def test_paper_scenario_content():
    s = Scenario.paper()
    assert s == Scenario.from_toml(ROOT / "scenarios" / "paper.toml")
    assert s.n_robots == 3 and s.n_steps == 10_000
    assert [b.position for b in s.beacons] == [(0.0, 0.0), (5.0, 8.0), (10.0, 0.0)]
    assert all(r.reference.radius == 4.0 for r in s.robots)
    (f,) = s.faults
    assert (f.robot, f.actuator, f.kind, f.magnitude, f.start) == (0, 0, "abrupt", 5.0, 40.0)
    assert s.ranging.sigma == 0.05 and s.sensors.outputs == "full"


def test_other_shipped_scenario_loads():
    s = Scenario.from_toml(ROOT / "scenarios" / "five_robots_obstacles.toml")
    assert s.n_robots == 5 and len(s.communication.obstacles) == 2
    assert s.faults[0].kind == "ramp"


def test_every_problem_listed_once():
    data = {
        "robots": [{"model": "tank", "reference": {"kind": "circle", "radius": -1, "foo": 1}}],
        "ranging": {"sigma": -0.1},
        "colour": "red",
    }
    with pytest.raises(ScenarioError) as exc:
        Scenario.from_dict(data, source="bad.toml")
    lines = str(exc.value).splitlines()
    assert lines[0] == "bad.toml: 5 problems"
    text = "\n".join(lines[1:])
    # the simulated kinds the message lists are the registry's
    assert 'robots.0.model: "tank"' in text and choices_text(robot_kind_names("dynamic")) in text
    assert "robots.0.reference.radius: -1" in text and "greater than 0" in text
    assert "robots.0.reference.foo: unknown key" in text and "radius" in text
    assert "ranging.sigma: -0.1" in text
    assert "colour: unknown key" in text and "simulation" in text


@pytest.mark.parametrize("value, shown, allowed", [
    (True, "true", 'a valid number or "nominal"'),
    ("lots", '"lots"', 'a valid number or "nominal"'),
    ([1.0], "[1.0]", 'a valid number or "nominal"'),
])
def test_a_union_key_gives_one_problem_in_toml_terms(value, shown, allowed):
    # one problem at diagnosis.threshold, not one per member of the union with
    # pydantic's internal tags (constrained-float, literal['nominal'])
    with pytest.raises(ScenarioError) as exc:
        Scenario.paper().with_overrides({"diagnosis.threshold": value})
    lines = str(exc.value).splitlines()
    assert lines[1:] == [
                     f"  diagnosis.threshold: {shown} — input should be {allowed}"]


def test_a_bad_list_member_is_named_by_its_index():
    with pytest.raises(ScenarioError) as exc:
        Scenario.paper().with_overrides({"diagnosis.fault_threshold": [1.0, "x", 0.5]})
    text = str(exc.value)
    assert 'diagnosis.fault_threshold.1: "x" — input should be a valid number' in text
    assert "constrained" not in text and "list[" not in text


def test_cross_checks():
    s = Scenario.paper()
    with pytest.raises(ScenarioError) as exc:
        s.with_overrides({"faults.0.robot": 3, "ranging.rate": 7.0, "faults.0.end": 100.0,
                          "sensors.outputs": "paper"})
    text = str(exc.value)
    assert "faults.0.robot: 3" in text and "0..2" in text
    assert "ranging.rate: 7.0" in text and "whole multiple" in text
    assert "control.feedback" in text
    with pytest.raises(ScenarioError, match=r"faults\.0: .*end .* must be after start"):
        s.with_overrides({"faults.0.end": 10.0})
    with pytest.raises(ScenarioError, match=r"actuators 0\.\.2"):
        s.with_overrides({"faults.0.actuator": 3})


def test_overrides_and_frozen():
    s = Scenario.paper()
    ftc = s.with_overrides(control__fault_tolerant=True)
    assert ftc.control.fault_tolerant and not s.control.fault_tolerant
    assert s.nominal().faults == []
    assert s.with_overrides({"robots.1.coefficients": "paper"}).robots[1].coefficients == "paper"
    with pytest.raises(ScenarioError, match="no key 'nope'"):
        s.with_overrides({"control.nope": 1})
    with pytest.raises(ScenarioError, match="index 7"):
        s.with_overrides({"robots.7.model": "omni3"})
    with pytest.raises(ValidationError, match="Instance is frozen"):
        s.control.fault_tolerant = True  # type: ignore[misc]


def test_file_errors(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read"):
        Scenario.from_toml(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[simulation\ndt = 0.01\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        Scenario.from_toml(bad)
    wrong = tmp_path / "wrong.toml"
    wrong.write_text("[[robots]]\n[simulation]\ndt = 'fast'\n")
    with pytest.raises(ScenarioError, match=r'simulation\.dt: "fast"'):
        Scenario.from_toml(wrong)


CONSTRUCTORS = [
    (lambda: Scenario(robots=3), "Scenario", r"robots: 3 — input should be a valid list"),
    (lambda: Scenario.model_validate({"robots": 3}), "Scenario", r"robots: 3"),
    (lambda: SensorConfig(outputs="gps"), "SensorConfig", r'outputs: "gps"'),
    (lambda: FaultConfig(kind="spike"), "FaultConfig", r'kind: "spike"'),
    (lambda: RobotConfig(model="tank"), "RobotConfig", r'model: "tank"'),
    (lambda: RangingSection(sigma="0.1"), "RangingSection", r'sigma: "0.1"'),
    (lambda: SimulationConfig.model_validate({"dt": 0.01, "nope": 1}), "SimulationConfig",
     r"nope: unknown key \(value 1\); allowed keys: dt, "),
]


@pytest.mark.parametrize(("build", "name", "line"), CONSTRUCTORS,
                         ids=[c[1] + str(i) for i, c in enumerate(CONSTRUCTORS)])
def test_constructors_raise_scenario_errors_not_pydantic_ones(build, name, line):
    with pytest.raises(ScenarioError, match=rf"^{name}: \d+ problems?\n  (.*\n  )*{line}") as err:
        build()
    assert not isinstance(err.value, ValidationError)


def test_nested_problems_keep_their_paths_and_the_file_format():
    data = Scenario.paper().model_dump(mode="python")
    data["robots"][1]["model"] = "tank"
    data["simulation"]["dt"] = "fast"
    with pytest.raises(ScenarioError) as direct:
        Scenario.model_validate(data)
    with pytest.raises(ScenarioError) as from_file:
        Scenario.from_dict(data, source="paper.toml")
    body = str(direct.value).split("\n", 1)[1]
    assert str(direct.value).startswith("Scenario: 2 problems")
    assert str(from_file.value) == "paper.toml: 2 problems\n" + body
    assert "robots.1.model" in body and "simulation.dt" in body
    # a valid mapping still validates, nested tables as their classes
    ok = Scenario.model_validate(Scenario.paper().model_dump(mode="python"))
    assert ok == Scenario.paper() and isinstance(ok.robots[0], RobotConfig)


@pytest.mark.parametrize("overrides", [[1, 2], "robots.0.model", 3, {1: 2}])
def test_overrides_of_the_wrong_type_are_argument_errors(overrides):
    with pytest.raises(ArgumentError, match=r"^overrides: expected"):
        Scenario.paper().with_overrides(overrides)


def test_diagnosis_and_observer_keys_of_several_fault_diagnosis():
    s = Scenario.paper()
    d = s.diagnosis
    assert (d.fault_threshold, d.fault_persistence, d.isolation) == (0.5, 0.05, "channels")
    assert s.observer.max_settle == 1000.0
    text = (ROOT / "scenarios" / "paper.toml").read_text()
    for key in ("fault_threshold", "fault_persistence", "max_settle"):
        assert f"\n{key} = " in text  # paper.toml documents every key
    assert s.with_overrides({"diagnosis.fault_threshold": [0.4, 0.5, 0.6]}).diagnosis \
        .fault_threshold == [0.4, 0.5, 0.6]
    assert s.with_overrides({"diagnosis.fault_threshold": "nominal"}).diagnosis \
        .fault_threshold == "nominal"
    with pytest.raises(ScenarioError, match=r"diagnosis\.fault_threshold: \[0\.4, 0\.5\] — .*"
                       r"one value per actuator \(3\)"):
        s.with_overrides({"diagnosis.fault_threshold": [0.4, 0.5]})
    with pytest.raises(ScenarioError, match=r"diagnosis\.fault_threshold"):
        s.with_overrides({"diagnosis.fault_threshold": -1.0})
    with pytest.raises(ScenarioError, match=r"observer\.max_settle"):
        s.with_overrides({"observer.max_settle": 0.0})


@pytest.mark.parametrize(("dropout", "loss"), [(0.0, 0.0), (0.1, 0.0), (0.2, 0.5)])
def test_ranging_section_gives_the_measurement_model(dropout: float, loss: float) -> None:
    import coopdiag as cd
    from coopdiag.simulation.scenario import RangingSection

    sec = RangingSection(sigma=0.2, bias=0.01, dropout=dropout, scale=1.01, two_way_anchors=True)
    m = sec.measurement_model(loss)
    assert isinstance(m, cd.RangingConfig)
    # a range is missing when it drops out or its message is lost (independent events)
    assert m.dropout == pytest.approx(1 - (1 - dropout) * (1 - loss), abs=1e-15)
    assert (m.sigma, m.bias, m.scale, m.two_way, m.two_way_anchors) == (0.2, 0.01, 1.01, True, True)
    assert sec.measurement_model(loss, two_way=False).two_way is False
    assert isinstance(Scenario.paper().ranging, RangingSection)


def _schema_keys(model: type, path: str = "") -> list[tuple[str, str, list[object], bool]]:
    """(dotted path, key, allowed literal values, is a table) of every scenario field."""
    import typing

    from pydantic import BaseModel

    def parts(ann: object) -> list[object]:
        return [ann, *(p for a in typing.get_args(ann) for p in parts(a))]

    out = []
    for name, field in model.model_fields.items():  # type: ignore[attr-defined]
        key = field.alias or name
        anns = parts(field.annotation)
        lits = [v for a in anns if typing.get_origin(a) is typing.Literal
                for v in typing.get_args(a)]
        subs = [a for a in anns if isinstance(a, type) and issubclass(a, BaseModel)]
        out.append((f"{path}{key}", key, lits, bool(subs)))
        for sub in subs:
            out += _schema_keys(sub, f"{path}{key}.")
    return out


def test_paper_toml_documents_every_key_and_its_allowed_values():
    # Every field of the scenario schema is in scenarios/paper.toml: a table as its header,
    # a key set (`key = `) or shown commented (`# key = `); every allowed value of a
    # choice appears quoted. A new key or choice without its line here fails.
    import re

    text = (ROOT / "scenarios" / "paper.toml").read_text()
    keys = _schema_keys(Scenario)
    assert len(keys) > 80  # the walk reaches the nested tables
    # choices the registries hold (str fields validated against them)
    registered = {
        "faults.kind": fault_kind_names(),
        "robots.coefficients": tuple(
            {c: None for m in robot_kind_names("dynamic") for c in robot_kind(m).coefficients}),
    }
    assert all(dotted in {k[0] for k in keys} for dotted in registered)
    missing, values = [], []
    for dotted, key, lits, table in keys:
        lits = [*lits, *registered.get(dotted, ())]
        if table:
            header = re.escape(dotted.replace(".", "."))
            found = re.search(rf"(?m)^\[\[?{header}\]\]?", text) or re.search(
                rf"(?m)^\s*#?\s*{re.escape(key)}\s*=", text)
        else:
            found = re.search(rf"(?m)^\s*#?\s*{re.escape(key)}\s*=", text)
        if not found:
            missing.append(dotted)
        values += [f"{dotted}: {v!r}" for v in lits
                   if (f'"{v}"' if isinstance(v, str) else str(v).lower()) not in text]
    assert not missing, f"keys not documented in scenarios/paper.toml: {missing}"
    assert not values, f"allowed values not documented in scenarios/paper.toml: {values}"


@pytest.mark.parametrize(("overrides", "says"), [
    # the registry's entry for the model decides (docs/architecture.md, the model registry)
    ({**{f"robots.{i}.model": "unicycle" for i in range(3)}, "robots.0.coefficients": "paper",
      "faults": []}, 'coefficients "paper": the "unicycle" model offers "physical"'),
    ({"robots.0.coefficients": "fast"}, 'the "omni3" model offers "physical" or "paper"'),
    ({"robots.0.initial_state": [0.0, 0.0, 0.0, 0.0]},
     'initial_state has 4 values, the "omni3" model 6 states'),
    ({"observer.poles": [-1.0, -2.0]}, "one pole per state (6)"),
    ({"robots.1.model": "unicycle"}, '"omni3": 6 states, 3 inputs, 2 disturbances; '
     '"unicycle": 6 states, 2 inputs, 2 disturbances'),
])
def test_what_the_registry_does_not_offer_is_refused(overrides, says):
    with pytest.raises(ScenarioError) as exc:
        Scenario.paper().with_overrides(overrides)
    assert says in str(exc.value), str(exc.value)


def test_a_team_of_one_size_validates():
    s = Scenario.paper().with_overrides({"robots.1.coefficients": "paper"})
    assert [r.coefficients for r in s.robots] == ["physical", "paper", "physical"]
    u = Scenario.paper().with_overrides(
        {**{f"robots.{i}.model": "unicycle" for i in range(3)}, "faults": [],
         "robots.0.initial_state": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]})
    assert u.heading_law() == "path"


@pytest.mark.parametrize(("robots", "problem"), [
    ([("a", 6, 3, 2), ("b", 6, 3, 2)], None),
    ([("a", 6, 3, 2), ("a", 6, 3, 2), ("b", 6, 2, 2)], '"a": 6 states, 3 inputs'),
    ([("a", 6, 3, 2), ("b", 6, 3, 1)], "same numbers of states, inputs and disturbances"),
    ([("k", 4, 2, 1)], "the engine needs 6-state robots"),
])
def test_team_problem_is_the_one_rule(robots, problem):
    from coopdiag.models.registry import team_problem

    got = team_problem(robots)
    assert (got is None) if problem is None else (problem in got), got
