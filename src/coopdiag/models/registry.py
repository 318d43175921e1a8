"""The robot kinds coopdiag knows, by name: one entry per model, and the output sets.

Every place that names a robot kind derives from this table: the scenario's
``[[robots]] model`` (:mod:`coopdiag.simulation.scenario`), the team file's
(:mod:`coopdiag.logs.team`), :func:`coopdiag.logs.signals.model_for`, the engine and the
CLI (``coopdiag analyze``, ``coopdiag campaign``, ``coopdiag --help``). Adding a robot
model is one :func:`register_robot_kind` call (docs/architecture.md, "Where to add").

Output sets have one meaning everywhere (:data:`OUTPUT_SETS`):

- ``"paper"``: the paper's local sensors only, ``model.C_paper`` = ``[phi, xQ_dot, yQ_dot]``
  (3 rows, §6 of the paper);
- ``"augmented"``: the positions from cooperative localization stacked on the paper's
  sensors (5 rows);
- ``"full"``: every state, ``model.C_full`` (positions, the paper's sensors and a gyro).

A scenario's ``[sensors] outputs`` chooses between ``"augmented"`` and ``"full"`` (the
positions always come from localization); the name ``"paper"`` there is read as
``"augmented"`` (:data:`SCENARIO_OUTPUT_ALIASES`, docs/architecture.md).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation.arrays import as_matrix
from coopdiag._validation.options import check_choice
from coopdiag.errors import ArgumentError
from coopdiag.models.kinematic import KinematicOmni, KinematicRobot, KinematicUnicycle
from coopdiag.models.omni3 import Omni3
from coopdiag.models.robot import RobotModel
from coopdiag.models.unicycle import Unicycle

__all__ = [
    "OUTPUT_SETS",
    "SCENARIO_OUTPUT_ALIASES",
    "SCENARIO_OUTPUT_SETS",
    "SIMULATED_STATES",
    "OutputSetName",
    "RobotKind",
    "ScenarioOutputSet",
    "choices_text",
    "output_matrix",
    "output_sets",
    "register_robot_kind",
    "robot_kind",
    "robot_kind_names",
    "select_outputs",
    "team_problem",
    "unregister_robot_kind",
]

FloatArray = NDArray[np.float64]
#: The output-set names (:data:`OUTPUT_SETS` describes each).
OutputSetName = Literal["paper", "augmented", "full"]
#: The sets a scenario's ``[sensors] outputs`` may name (positions come from localization).
ScenarioOutputSet = Literal["augmented", "full"]

#: Output-set name -> what it measures (the rows of its ``C``).
OUTPUT_SETS: dict[str, str] = dict(zip(get_args(OutputSetName), (
    "the paper's outputs, local sensors only (C_paper)",
    "positions from localization + the paper's outputs",
    "every state: + positions, + gyro (C_full)",
), strict=True))
#: :data:`ScenarioOutputSet` as a tuple.
SCENARIO_OUTPUT_SETS: tuple[str, ...] = get_args(ScenarioOutputSet)
#: The state count of every robot the simulation engine runs: its state layout is
#: ``[xQ, yQ, phi, xQ_dot, yQ_dot, phi_dot]`` (docs/architecture.md, "Where to add").
SIMULATED_STATES = 6
#: The state names of that layout (a dynamic kind's ``state_names``).
SIMULATED_LAYOUT: tuple[str, ...] = ("xQ", "yQ", "phi", "xQ_dot", "yQ_dot", "phi_dot")
#: The state layout of a kinematic kind (``models.kinematic.KinematicRobot``).
KINEMATIC_LAYOUT: tuple[str, ...] = ("x", "y", "yaw", "yaw_rate")
#: Older names still read in scenario files: ``outputs = "paper"`` meant the 5-row set.
SCENARIO_OUTPUT_ALIASES: dict[str, str] = {"paper": "augmented"}


@dataclass(frozen=True)
class RobotKind:
    """One robot kind: its name, how to build it, and its input/disturbance/output sets.

    Parameters
    ----------
    name : str
        The name scenario and team files use (``model = "omni3"``).
    model_class : type
        The class; its ``n_inputs``, ``input_names``, ``n_disturbances``, ``n_states`` and
        ``state_names`` are the kind's sets (read from the class, written once).
    build : callable
        ``build(coefficients) -> RobotModel``; ``coefficients`` is a name of
        :attr:`coefficient_sets` (kinds with a single set ignore it).
    dynamics : {"dynamic", "kinematic"}
        Dynamic kinds take wheel torques and can be simulated; kinematic ones take
        commanded body velocities and are diagnosed from logs only.
    coefficient_sets : tuple of str
        Coefficient sets of the model (``("physical", "paper")`` for Omni3), or empty: the
        model has its physical coefficients only (:attr:`coefficients`).
    description : str
        One line for ``coopdiag --help``.
    holonomic : bool
        Whether the robot can move sideways (the engine's tracking controller assumes it;
        a team of non-holonomic robots defaults to ``control.heading = "path"``).
    """

    name: str
    model_class: type
    build: Callable[[str], RobotModel] = field(compare=False)
    dynamics: Literal["dynamic", "kinematic"]
    coefficient_sets: tuple[str, ...] = ()
    description: str = ""
    holonomic: bool = True

    @property
    def n_inputs(self) -> int:
        """Number of inputs (actuators or commanded velocities)."""
        return int(getattr(self.model_class, "n_inputs"))  # noqa: B009 (ClassVar on a type)

    @property
    def inputs(self) -> tuple[str, ...]:
        """Input names."""
        return tuple(getattr(self.model_class, "input_names"))  # noqa: B009

    @property
    def n_disturbances(self) -> int:
        """Number of disturbance channels (columns of ``Dx``)."""
        return int(getattr(self.model_class, "n_disturbances"))  # noqa: B009

    @property
    def n_states(self) -> int:
        """Number of states."""
        return int(getattr(self.model_class, "n_states"))  # noqa: B009

    @property
    def states(self) -> tuple[str, ...]:
        """State names."""
        return tuple(getattr(self.model_class, "state_names"))  # noqa: B009

    @property
    def coefficients(self) -> tuple[str, ...]:
        """The coefficient names a scenario may give: the sets, or ``("physical",)``."""
        return self.coefficient_sets or ("physical",)

    @property
    def simulated(self) -> bool:
        """Whether the simulation engine runs this kind (the dynamic ones)."""
        return self.dynamics == "dynamic"

    def label(self, coefficients: str) -> str:
        """``"omni3 (physical coefficients)"``, or the bare name without coefficient sets."""
        return f"{self.name} ({coefficients} coefficients)" if self.coefficient_sets else self.name


_KINDS: dict[str, RobotKind] = {}


def register_robot_kind(kind: RobotKind) -> RobotKind:
    """Add a robot kind to the table (scenario, team file, engine and CLI then know it).

    The table is per process: a Monte-Carlo campaign's Dask workers know a kind only if
    a module they import registers it at import time (a module of coopdiag, or of your
    package imported by the scenario's code path; ``if __name__ == "__main__"`` of a
    script is not run on the workers). A kind they do not know fails every run, and
    :meth:`coopdiag.workflows.Campaign.run` then raises
    :class:`~coopdiag.errors.CampaignFailedError` with the first run's error.

    Parameters
    ----------
    kind : RobotKind

    Returns
    -------
    RobotKind
        ``kind``.

    Raises
    ------
    ArgumentError
        A kind of that name is already registered, the name is empty, ``dynamics``
        disagrees with the class (a kinematic kind's class subclasses
        :class:`~coopdiag.models.kinematic.KinematicRobot`, a dynamic one's does not), or
        the class's ``state_names`` are not the layout of its dynamics
        (:data:`SIMULATED_LAYOUT` for a dynamic kind of :data:`SIMULATED_STATES` states,
        :data:`KINEMATIC_LAYOUT`).
    """
    if not kind.name or kind.name in _KINDS:
        raise ArgumentError(
            f"register_robot_kind: the name {kind.name!r} is empty or already registered "
            f"({sorted(_KINDS)}); choose another"
        )
    # the log pipeline reads a model's commands and state layout from its class
    # (KinematicRobot: commanded velocities, [x, y, yaw, yaw_rate]); the two must agree
    if issubclass(kind.model_class, KinematicRobot) != (kind.dynamics == "kinematic"):
        raise ArgumentError(
            f"register_robot_kind: {kind.name!r} has dynamics {kind.dynamics!r} but its class "
            f"{kind.model_class.__name__} {'is' if kind.dynamics == 'dynamic' else 'is not'} "
            "a KinematicRobot; a kinematic kind subclasses models.kinematic.KinematicRobot, "
            "a dynamic one does not"
        )
    # the engine and the log pipeline index states by position: the layout is checked here
    # (a dynamic kind of another state count is not simulated: team_problem refuses it)
    want = SIMULATED_LAYOUT if kind.dynamics == "dynamic" else KINEMATIC_LAYOUT
    names = tuple(getattr(kind.model_class, "state_names", ()))
    cls = kind.model_class
    index = (tuple(getattr(cls, "position_indices", (0, 1))), getattr(cls, "phi_index", 2),
             getattr(cls, "phidot_index", len(want) - 1))
    if (names != want or index != ((0, 1), 2, len(want) - 1)) and (
            kind.dynamics == "kinematic" or len(names) == SIMULATED_STATES):
        raise ArgumentError(
            f"register_robot_kind: {kind.name!r} ({kind.dynamics}) has states {list(names)} "
            f"(positions, phi, phi_dot at {index}); a {kind.dynamics} kind's state layout "
            f"must be {list(want)}, positions (0, 1), phi 2, its rate last (the engine and the "
            "log pipeline read positions, heading and rates by index: docs/architecture.md, "
            "\"Where to add\")"
        )
    _KINDS[kind.name] = kind
    return kind


def unregister_robot_kind(name: str) -> None:
    """Remove a registered kind (tests that register a toy model clean up with this)."""
    _KINDS.pop(name, None)


def robot_kind_names(dynamics: Literal["dynamic", "kinematic"] | None = None) -> tuple[str, ...]:
    """Registered kind names in registration order, optionally of one dynamics class.

    Raises
    ------
    ArgumentError
        ``dynamics`` neither None, ``"dynamic"`` nor ``"kinematic"``.
    """
    if dynamics is not None:
        check_choice(dynamics, "dynamics", ("dynamic", "kinematic"))
    return tuple(k for k, v in _KINDS.items() if dynamics is None or v.dynamics == dynamics)


def choices_text(names: tuple[str, ...]) -> str:
    """``'"a", "b" or "c"'``: the names as a message lists them (TOML's quotes)."""
    q = [f'"{n}"' for n in names]
    return q[0] if len(q) == 1 else ", ".join(q[:-1]) + " or " + q[-1]


def robot_kind(name: str, dynamics: Literal["dynamic", "kinematic"] | None = None) -> RobotKind:
    """The registered kind of that name.

    Parameters
    ----------
    name : str
    dynamics : {"dynamic", "kinematic"}, optional
        Require that dynamics class (the simulation accepts only dynamic kinds).

    Returns
    -------
    RobotKind

    Raises
    ------
    ArgumentError
        An unknown name (the message lists the known ones), or a bad ``dynamics``.
    """
    known = robot_kind_names(dynamics)
    if name not in known:
        raise ArgumentError(f"model: expected one of {list(known)}, received {name!r}")
    return _KINDS[name]


def team_problem(robots: Sequence[tuple[str, int, int, int]]) -> str | None:
    """Why the simulation engine cannot run a team, or None (the one rule of both checks).

    The engine stacks every robot's matrices per step: its robots must share their numbers
    of states, inputs and disturbances, and the state count must be
    :data:`SIMULATED_STATES` (its state layout). The scenario's validation and the
    engine's set-up (``simulation/_setup.py``) both ask this function.

    Parameters
    ----------
    robots : sequence of (label, n_states, n_inputs, n_disturbances)
        One row per robot (``label``: its model name, shown in the message).

    Returns
    -------
    str or None
        The problem, naming the models and their counts, or None when the team can run.
    """
    by_dims: dict[tuple[int, int, int], list[str]] = {}
    for label, n, r, q in robots:
        names = by_dims.setdefault((int(n), int(r), int(q)), [])
        if label not in names:
            names.append(label)
    shown = "; ".join(f"{choices_text(tuple(v))}: {n} states, {r} inputs, {q} disturbances"
                      for (n, r, q), v in by_dims.items())
    if len(by_dims) > 1:
        return ("every robot of a team must have the same numbers of states, inputs and "
                f"disturbances (the engine stacks them); received {shown}. Use models of "
                "one size per scenario")
    if by_dims and next(iter(by_dims))[0] != SIMULATED_STATES:
        return (f"the engine needs {SIMULATED_STATES}-state robots "
                "([xQ, yQ, phi, xQ_dot, yQ_dot, phi_dot]); received " + shown)
    return None


def output_matrix(model: RobotModel, outputs: str) -> FloatArray:
    """The output matrix ``C`` of an output set (:data:`OUTPUT_SETS`) for a robot model.

    Parameters
    ----------
    model : RobotModel
    outputs : {"paper", "augmented", "full"}

    Returns
    -------
    ndarray, shape (p, n_states)
        ``"paper"``: ``C_paper``; ``"augmented"``: the identity rows of the positions and
        of the states ``C_paper`` selects, in state order (``[xQ, yQ, phi, xQ_dot, yQ_dot]``
        for Omni3); ``"full"``: ``C_full``.

    Raises
    ------
    ArgumentError
        An unknown set name.
    """
    if outputs == "paper":
        return np.asarray(model.C_paper, dtype=np.float64)
    if outputs == "augmented":
        # C_paper selects states; the augmented set adds the positions, in state order
        measured = set(np.flatnonzero(np.any(np.asarray(model.C_paper) != 0, axis=0)).tolist())
        states = sorted(measured | {int(i) for i in model.position_indices})
        return np.eye(model.n_states)[states]
    if outputs == "full":
        return np.asarray(model.C_full, dtype=np.float64)
    raise ArgumentError(f"outputs: expected one of {list(OUTPUT_SETS)}, received {outputs!r}")


def select_outputs(model: RobotModel, outputs: str | ArrayLike, name: str = "outputs"
                   ) -> FloatArray:
    """An output matrix given by set name (:func:`output_matrix`) or explicitly.

    The one way every model/analysis entry point (``LinearModel.from_robot``,
    ``LargeScaleSystem.from_team``, ``robot_observability``) turns its ``outputs`` argument
    into ``C``.

    Parameters
    ----------
    model : RobotModel
    outputs : {"paper", "augmented", "full"} or array_like
        A name of :data:`OUTPUT_SETS`, or a ``(p, n_states)`` matrix.
    name : str
        The argument's name in messages.

    Returns
    -------
    ndarray, shape (p, n_states)

    Raises
    ------
    ArgumentError
        An unknown set name (the message lists the names).
    DimensionError
        A matrix of the wrong shape or with non-finite entries.
    """
    if isinstance(outputs, str):
        if outputs not in OUTPUT_SETS:
            raise ArgumentError(
                f"{name}: expected an output set ({choices_text(tuple(OUTPUT_SETS))}) or a "
                f"(p, {model.n_states}) matrix, received {outputs!r}"
            )
        return output_matrix(model, outputs)
    return as_matrix(outputs, name, cols=model.n_states)


def output_sets(model: RobotModel) -> list[tuple[str, str, FloatArray]]:
    """Every output set of :data:`OUTPUT_SETS` for a model, with the states it measures.

    Returns
    -------
    list of (name, description, C)
        ``description`` ends with the measured states, ``[xQ_dot, yQ_dot, phi]`` (a row
        mixing states is ``mix``).
    """
    names = list(model.state_names)
    out = []
    for name, desc in OUTPUT_SETS.items():
        C = output_matrix(model, name)
        measured = [names[int(np.flatnonzero(row)[0])] if np.count_nonzero(row) == 1 else "mix"
                    for row in C]
        out.append((name, f"{desc} [{', '.join(measured)}]", C))
    return out


def _omni3(coefficients: str) -> RobotModel:
    return Omni3(coefficients)  # type: ignore[arg-type]  # Omni3 checks the name


register_robot_kind(RobotKind(
    "omni3", Omni3, _omni3, "dynamic", ("physical", "paper"),
    "three-wheeled omnidirectional robot of the paper (wheel torques)",
))
register_robot_kind(RobotKind(
    "unicycle", Unicycle, lambda _c: Unicycle(), "dynamic", (),
    "differential-drive robot (two wheel torques)", holonomic=False,
))
register_robot_kind(RobotKind(
    "kinematic-unicycle", KinematicUnicycle, lambda _c: KinematicUnicycle(), "kinematic", (),
    "differential drive commanded by body velocities (v, omega); logs only", holonomic=False,
))
register_robot_kind(RobotKind(
    "kinematic-omni", KinematicOmni, lambda _c: KinematicOmni(), "kinematic", (),
    "holonomic base commanded by body velocities (vx, vy, omega); logs only",
))
