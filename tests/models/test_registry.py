"""The model registry: one table of robot kinds and output sets, used by every consumer."""

from __future__ import annotations

import re
from collections.abc import Iterator
from typing import Literal

import numpy as np
import pytest

from coopdiag import cli
from coopdiag.errors import ArgumentError, ScenarioError
from coopdiag.logs.signals import model_for
from coopdiag.logs.team import RobotEntry
from coopdiag.models import KinematicOmni, KinematicUnicycle, Omni3, Unicycle
from coopdiag.models.registry import (
    OUTPUT_SETS,
    RobotKind,
    choices_text,
    output_matrix,
    register_robot_kind,
    robot_kind,
    robot_kind_names,
    unregister_robot_kind,
)
from coopdiag.simulation.engine import output_matrix as engine_output_matrix
from coopdiag.simulation.inspection import model_groups, shared_actuators
from coopdiag.simulation.scenario import Scenario, SensorConfig


@pytest.mark.parametrize(
    ("name", "cls", "n_in", "n_d"),
    [("omni3", Omni3, 3, 2), ("unicycle", Unicycle, 2, 2),
     ("kinematic-unicycle", KinematicUnicycle, 2, 1), ("kinematic-omni", KinematicOmni, 3, 1)],
)
def test_builtin_kinds_and_their_sets(name: str, cls: type, n_in: int, n_d: int) -> None:
    k = robot_kind(name)
    assert (k.n_inputs, k.n_disturbances) == (n_in, n_d)  # hand counts of §6 / kinematic.py
    assert len(k.inputs) == n_in
    assert type(model_for(name)) is cls
    assert k.simulated == (name in ("omni3", "unicycle"))


@pytest.mark.parametrize("model", [Omni3(), Omni3("paper"), Unicycle()])
def test_output_sets_have_one_meaning(model: Omni3 | Unicycle) -> None:
    # hand matrices: paper = [xQ_dot, yQ_dot, phi] (3 rows), augmented = positions + those
    # in state order (5 rows), full = I6
    paper = output_matrix(model, "paper")
    assert paper.shape == (3, 6)
    np.testing.assert_array_equal(paper, model.C_paper)
    np.testing.assert_array_equal(output_matrix(model, "augmented"), np.eye(6)[:5])
    np.testing.assert_array_equal(output_matrix(model, "full"), np.eye(6))
    # the engine takes its C from the same table
    assert engine_output_matrix is output_matrix
    assert set(OUTPUT_SETS) == {"paper", "augmented", "full"}


def test_unknown_output_set_and_kind_are_argument_errors() -> None:
    with pytest.raises(ArgumentError, match="augmented"):
        output_matrix(Omni3(), "gps")
    with pytest.raises(ArgumentError, match="omni3"):
        robot_kind("tank")
    with pytest.raises(ArgumentError, match="kinematic-omni"):
        model_for("tank")
    with pytest.raises(ArgumentError, match="already registered"):
        register_robot_kind(robot_kind("omni3"))


class _Shuffled(Unicycle):
    """A unicycle whose class names its states in another order (positions at 3 and 4)."""

    state_names = ("xQ_dot", "yQ_dot", "phi_dot", "xQ", "yQ", "phi")


class _KinematicShuffled(KinematicUnicycle):
    state_names = ("yaw", "x", "y", "yaw_rate")


class _MisIndexed(Unicycle):
    """The right names, but phi read from index 5."""

    phi_index = 5


@pytest.mark.parametrize(("cls", "dynamics"), [(_Shuffled, "dynamic"),
                                               (_KinematicShuffled, "kinematic"),
                                               (_MisIndexed, "dynamic")])
def test_a_kind_whose_state_layout_is_not_the_engines_is_refused(cls: type,
                                                                  dynamics: str) -> None:
    # the engine and the log pipeline read states by index (review 11b F7)
    with pytest.raises(ArgumentError, match=r"state layout\s+must be \['x"):
        register_robot_kind(RobotKind("shuffled", cls, lambda _c: cls(), dynamics, (),  # type: ignore[arg-type]
                                      "states in another order", holonomic=False))
    assert "shuffled" not in robot_kind_names()


@pytest.mark.parametrize("dynamics", ["x", "Dynamic", 1, True])
def test_a_bad_dynamics_is_blamed_not_the_name(dynamics: object) -> None:
    # before: "model: expected one of [], received 'omni3'"
    with pytest.raises(ArgumentError, match=r"^dynamics: expected 'dynamic' or 'kinematic'"):
        robot_kind("omni3", dynamics=dynamics)  # type: ignore[arg-type]
    with pytest.raises(ArgumentError, match=r"^dynamics: "):
        robot_kind_names(dynamics)  # type: ignore[arg-type]


@pytest.mark.parametrize(("given", "read"), [("paper", "augmented"), ("augmented", "augmented"),
                                             ("full", "full")])
def test_scenario_outputs_alias(given: str, read: str) -> None:
    # backward compatible: [sensors] outputs = "paper" meant the 5-row set
    s = SensorConfig(outputs=given)  # type: ignore[arg-type]
    assert s.outputs == read
    rows = output_matrix(Omni3(), s.outputs).shape[0]
    assert rows == (5 if read == "augmented" else 6)


def test_scenario_outputs_rejects_unknown_set() -> None:
    with pytest.raises(ScenarioError, match="outputs"):
        Scenario.paper().with_overrides({"sensors.outputs": "gps"})


class _Toy(Unicycle):
    """A toy robot: the unicycle's dynamics under another name (two inputs)."""


@pytest.fixture
def toy() -> Iterator[RobotKind]:
    kind = register_robot_kind(RobotKind("toy-bot", _Toy, lambda _c: _Toy(), "dynamic", (),
                                         "a toy robot registered by a test", holonomic=False))
    try:
        yield kind
    finally:
        unregister_robot_kind("toy-bot")
    assert "toy-bot" not in robot_kind_names()


def test_a_registered_model_is_known_everywhere(
    toy: RobotKind, capsys: pytest.CaptureFixture[str]
) -> None:
    paper = Scenario.paper()
    team = {f"robots.{i}.model": "toy-bot" for i in range(paper.n_robots)}
    s = paper.with_overrides(team)
    assert isinstance(s.robots[0].make_model(), _Toy)
    assert s.heading_law() == "path"  # holonomic=False: the non-holonomic default
    # scenario validation counts the toy's inputs from the registry: actuator 2 is refused
    fault = paper.faults[0]
    assert fault.robot == 0 and fault.actuator < 2
    with pytest.raises(ScenarioError, match=r"actuators 0\.\.1"):
        paper.with_overrides({**team, "faults.0.actuator": 2})
    # a team the engine cannot stack (2 and 3 inputs) is refused at validation, by name
    with pytest.raises(ScenarioError, match=r'"toy-bot": 6 states, 2 inputs.*"omni3": 6'):
        paper.with_overrides({"robots.0.model": "toy-bot"})
    assert RobotEntry(name="r", model="toy-bot", id=1).model == "toy-bot"
    assert cli.main(["--help"]) == 0
    assert "toy-bot" in capsys.readouterr().out
    assert shared_actuators(s) == 2
    assert any(label == "toy-bot" for label, _, _ in model_groups(s))
    # the divergence advice asks the registry whether the kind is holonomic
    from coopdiag.simulation.divergence import divergence_advice

    advice = divergence_advice(s.with_overrides({"control.heading": "reference"}), 0, 10.0)
    assert "non-holonomic (differential-drive) toy-bot robot" in advice
    assert "set control.heading = 'path'" in advice


@pytest.mark.parametrize(("cls", "dynamics"), [(KinematicOmni, "dynamic"), (Omni3, "kinematic")])
def test_dynamics_must_agree_with_the_class(cls: type, dynamics: Literal["dynamic", "kinematic"]
                                            ) -> None:
    # the log pipeline tells kinematic from dynamic models by class; the registry agrees
    with pytest.raises(ArgumentError, match="KinematicRobot"):
        register_robot_kind(RobotKind("bad-bot", cls, lambda _c: cls(), dynamics))
    assert "bad-bot" not in robot_kind_names()


def test_an_unregistered_model_is_refused_by_name(capsys: pytest.CaptureFixture[str]) -> None:
    # the kinds listed are the registry's (a kind registered since is listed too)
    simulated = re.escape(choices_text(robot_kind_names("dynamic")))
    with pytest.raises(ScenarioError, match=rf"toy-bot.*should be {simulated}"):
        Scenario.paper().with_overrides({"robots.0.model": "toy-bot"})
    with pytest.raises(ValueError, match=re.escape(choices_text(robot_kind_names()))):
        RobotEntry(name="r", model="toy-bot", id=1)
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "toy-bot" not in out and "omni3" in out and "kinematic-omni" in out
