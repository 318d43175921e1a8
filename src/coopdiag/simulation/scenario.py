"""The validated scenario: every table of a scenario file (docs/outputs.md).

A scenario is a TOML file with the tables ``[simulation]``, ``[[robots]]``, ``[[beacons]]``,
``[sensors]``, ``[ranging]``, ``[communication]``, ``[disturbance]``, ``[[faults]]``,
``[observer]``, ``[diagnosis]`` and ``[control]``. It is validated by pydantic (v2): the
models are frozen and refuse unknown keys (``extra="forbid"``). Every problem of an invalid
file is reported at once, one line each (field, value received, what is allowed), in a
:class:`~coopdiag.errors.ScenarioError`; so is every problem of a model built in Python
(``SensorConfig(outputs="gps")``, ``Scenario.model_validate(...)``: :class:`ConfigModel`).

Indices (robots, actuators, disturbance channels) are 0-based: the paper's f1 is
actuator 0. Angles are in radians, frequencies of sinusoids in rad/s, rates in Hz.

The tables are defined by job: the base model and its field types
(:mod:`~coopdiag.simulation.config_model`), the error messages
(:mod:`~coopdiag.simulation.config_errors`), the robots and their control
(:mod:`~coopdiag.simulation.scenario_robots`), what they sense
(:mod:`~coopdiag.simulation.scenario_sensing`), disturbances and faults
(:mod:`~coopdiag.simulation.scenario_faults`), the observer and diagnosis
(:mod:`~coopdiag.simulation.scenario_diagnosis`); this module holds ``[simulation]``, the
:class:`Scenario` that checks the tables against each other, and its constructors, and
re-exports every table so that ``from coopdiag.simulation.scenario import FaultConfig``
keeps working.
"""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from coopdiag._validation.config_files import MAX_CONFIG_BYTES
from coopdiag._validation.options import MAX_SEED as MAX_SEED  # importable from here, as before
from coopdiag.errors import ArgumentError, ScenarioError
from coopdiag.models.registry import robot_kind, team_problem
from coopdiag.simulation.config_errors import format_validation_error, short_value
from coopdiag.simulation.config_model import XY as XY
from coopdiag.simulation.config_model import ConfigModel as ConfigModel
from coopdiag.simulation.config_model import Finite as Finite
from coopdiag.simulation.config_model import NonNeg as NonNeg
from coopdiag.simulation.config_model import Point as Point
from coopdiag.simulation.config_model import Pos, ScenarioTable
from coopdiag.simulation.config_model import Prob as Prob
from coopdiag.simulation.scenario_diagnosis import DiagnosisConfig, ObserverConfig
from coopdiag.simulation.scenario_faults import DisturbanceConfig, FaultConfig, Sinusoid
from coopdiag.simulation.scenario_robots import (
    CircleReference,
    ControlConfig,
    RobotConfig,
    WaypointReference,
)
from coopdiag.simulation.scenario_sensing import (
    BeaconConfig,
    CommunicationConfig,
    RangingSection,
    SensorConfig,
)

__all__ = [
    "BeaconConfig",
    "CircleReference",
    "CommunicationConfig",
    "ControlConfig",
    "DiagnosisConfig",
    "DisturbanceConfig",
    "FaultConfig",
    "ObserverConfig",
    "RangingSection",
    "RobotConfig",
    "Scenario",
    "SensorConfig",
    "SimulationConfig",
    "Sinusoid",
    "WaypointReference",
    "format_validation_error",
]

#: Largest scenario file read by :meth:`Scenario.from_toml` (bytes).
MAX_SCENARIO_BYTES = MAX_CONFIG_BYTES

# Rates must be whole multiples of dt: |period/dt - round(period/dt)| <= this.
_RATE_TOL = 1e-6


class SimulationConfig(ScenarioTable):
    """``[simulation]``: time grid and seed.

    Parameters
    ----------
    dt : float
        Integration step (s) of the plant and the observers (RK4), default 0.01
        (docs/paper-notes.md S1: the paper's 1 s is too slow for the designed observer).
    duration : float
        Simulated time (s), default 100.
    seed : int
        Seed of the single random generator of a run (``simulate(seed=...)`` overrides).
    store_every : int
        Store one sample in ``store_every`` steps (1 = every step).
    """

    dt: Pos = 0.01
    duration: Pos = 100.0
    seed: Annotated[int, Field(ge=0, le=MAX_SEED)] = 0
    store_every: Annotated[int, Field(ge=1)] = 1



class Scenario(ScenarioTable):
    """A complete, validated scenario (docs/outputs.md).

    Build it with :meth:`from_toml`, :meth:`from_dict` or :meth:`paper`; derive variants with
    :meth:`with_overrides`. All fields are frozen.

    Raises
    ------
    ScenarioError
        From the constructors, listing every problem on its own line.
    """

    simulation: SimulationConfig = SimulationConfig()
    robots: Annotated[list[RobotConfig], Field(min_length=1)]
    beacons: list[BeaconConfig] = []  # noqa: RUF012 (a pydantic field: copied per model)
    sensors: SensorConfig = SensorConfig()
    ranging: RangingSection = RangingSection()
    communication: CommunicationConfig = CommunicationConfig()
    disturbance: DisturbanceConfig = DisturbanceConfig()
    faults: list[FaultConfig] = []  # noqa: RUF012 (a pydantic field: copied per model)
    observer: ObserverConfig = ObserverConfig()
    diagnosis: DiagnosisConfig = DiagnosisConfig()
    control: ControlConfig = ControlConfig()

    @model_validator(mode="after")
    def _cross_checks(self) -> Scenario:
        problems: list[str] = []
        n = len(self.robots)
        dt = self.simulation.dt
        if not self.beacons:
            problems.append("beacons: none given — localization from ranges needs fixed "
                            "anchors of known position: add at least 3 [[beacons]] tables "
                            "(position = [x, y], not all on one line)")
        if self.simulation.duration < dt:
            problems.append(
                f"simulation.duration: {self.simulation.duration} — must be at least dt ({dt})"
            )
        rates = (("sensors.rate", self.sensors.rate), ("ranging.rate", self.ranging.rate),
                 ("control.rate", self.control.rate))
        for name, rate in rates:
            ratio = 1.0 / (rate * dt)
            if ratio < 1.0 - _RATE_TOL or abs(ratio - round(ratio)) > _RATE_TOL * max(ratio, 1):
                problems.append(
                    f"{name}: {rate} — its period 1/rate must be a whole multiple of "
                    f"simulation.dt ({dt}), e.g. rate = {1.0 / (max(1, round(ratio)) * dt):g}"
                )
        models = {r.model for r in self.robots}
        for k, f in enumerate(self.faults):
            if f.robot >= n:
                problems.append(
                    f"faults.{k}.robot: {f.robot} — must be a robot index 0..{n - 1}"
                )
            else:
                n_in = robot_kind(self.robots[f.robot].model).n_inputs
                if f.actuator >= n_in:
                    problems.append(
                        f"faults.{k}.actuator: {f.actuator} — robot {f.robot} "
                        f"({self.robots[f.robot].model}) has actuators 0..{n_in - 1}"
                    )
        n_d = min(robot_kind(m).n_disturbances for m in models)
        for k, s in enumerate(self.disturbance.sinusoids):
            if s.channel >= n_d:
                problems.append(
                    f"disturbance.sinusoids.{k}.channel: {s.channel} — disturbance "
                    f"channels are 0..{n_d - 1}"
                )
        psi = self.observer.psi
        if isinstance(psi, list):
            n_in = min(robot_kind(m).n_inputs for m in models)
            if len(psi) != n_in:
                problems.append(
                    f"observer.psi: {psi} — a scalar or one value per actuator ({n_in})"
                )
        ft = self.diagnosis.fault_threshold
        if isinstance(ft, list):
            n_in = min(robot_kind(m).n_inputs for m in models)
            if len(ft) != n_in:
                problems.append(
                    f"diagnosis.fault_threshold: {ft} — a number, \"nominal\" or one value "
                    f"per actuator ({n_in})"
                )
        kinds = [robot_kind(r.model) for r in self.robots]
        team = team_problem([(k.name, k.n_states, k.n_inputs, k.n_disturbances) for k in kinds])
        if team is not None:
            problems.append(f"robots: {team}")
        n_x = min(k.n_states for k in kinds)
        if self.observer.poles is not None and len(self.observer.poles) != n_x:
            problems.append(
                f"observer.poles: {self.observer.poles} — one pole per state ({n_x}), or omit"
            )
        if self.control.feedback == "measurement" and self.sensors.outputs != "full":
            alias = " (outputs = 'paper' is read as this)" if (
                self.sensors.outputs == "augmented") else ""
            problems.append(
                f"control.feedback: 'measurement' — needs sensors.outputs = 'full' (the "
                f"controller feeds back the whole measured state); received outputs = "
                f"{self.sensors.outputs!r}{alias}. Use feedback = 'estimate'"
            )
        if problems:
            raise ValueError("\n".join(problems))
        return self

    def heading_law(self) -> Literal["reference", "path"]:
        """The heading the controller tracks: ``control.heading``, or the model's default.

        Returns
        -------
        {"reference", "path"}
            ``control.heading`` when set; unset, ``"path"`` if every robot is non-holonomic
            (``"unicycle"``; :attr:`RobotKind.holonomic`), else ``"reference"``
            (docs/paper-notes.md, S11, S19).
        """
        if self.control.heading is not None:
            return self.control.heading
        holonomic = [robot_kind(r.model).holonomic for r in self.robots]
        return "reference" if any(holonomic) else "path"

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "scenario") -> Scenario:
        """Validate a mapping (the parsed TOML) into a scenario.

        Parameters
        ----------
        data : mapping
            Tables of docs/outputs.md.
        source : str
            Name used in the error message (e.g. the file path).

        Returns
        -------
        Scenario

        Raises
        ------
        ScenarioError
            One line per problem: field, value received, what is allowed.
        """
        return cls.validated(data, source)

    @classmethod
    def from_toml(cls, path: str | Path, *, max_bytes: int = MAX_SCENARIO_BYTES) -> Scenario:
        """Read and validate a scenario TOML file.

        Parameters
        ----------
        path : str or Path
            The file.
        max_bytes : int
            Refuse, unread, a file larger than this (default :data:`MAX_SCENARIO_BYTES`).

        Returns
        -------
        Scenario

        Raises
        ------
        ScenarioError
            If the file is missing, too large, is not valid TOML, or fails validation.
        ArgumentError
            ``max_bytes`` is not a positive integer.
        """
        from coopdiag._validation import check_int
        from coopdiag._validation.config_files import parse_toml, read_config_text

        limit = check_int(max_bytes, "max_bytes", low=1, high=None)
        p = Path(path)
        text = read_config_text(p, "scenario", limit)
        return cls.from_dict(parse_toml(text, str(p)), source=str(p))

    @classmethod
    def paper(cls) -> Scenario:
        """The paper's scenario (§6), shipped as ``coopdiag/data/paper.toml``.

        Returns
        -------
        Scenario
        """
        text = resources.files("coopdiag").joinpath("data/paper.toml").read_text("utf-8")
        return cls.from_dict(tomllib.loads(text), source="coopdiag/data/paper.toml")

    def with_overrides(self, overrides: Mapping[str, Any] | None = None, /, **kw: Any) -> Scenario:
        """Return a re-validated copy with some values replaced.

        Parameters
        ----------
        overrides : mapping, optional
            Dotted paths to new values, e.g. ``{"control.fault_tolerant": True,
            "faults": [], "robots.0.coefficients": "paper"}``.
        **kw
            Top-level tables or dotted paths with ``__`` for ``.``, e.g.
            ``control__fault_tolerant=True``.

        Returns
        -------
        Scenario

        Raises
        ------
        ScenarioError
            If a path does not exist or the result is invalid.
        ArgumentError
            ``overrides`` is not a mapping, or a path is not a string.
        """
        if overrides is not None and not isinstance(overrides, Mapping):
            raise ArgumentError(
                f"overrides: expected a mapping of dotted paths to values, e.g. "
                f"{{'control.fault_tolerant': True}}, received {type(overrides).__name__} "
                f"{short_value(overrides)}")
        data = copy.deepcopy(self.model_dump(mode="python"))
        items = dict(overrides or {})
        items.update({k.replace("__", "."): v for k, v in kw.items()})
        bad = [p for p in items if not isinstance(p, str)]
        if bad:
            raise ArgumentError(f"overrides: expected dotted paths (strings) as keys, e.g. "
                                f"'robots.0.model', received {bad[0]!r}")
        for path, value in items.items():
            keys = path.split(".")
            node: Any = data
            for k in keys[:-1]:
                node = _step(node, k, path)
            last = keys[-1]
            if isinstance(node, list):
                idx = _index(node, last, path)
                node[idx] = value
            elif isinstance(node, dict):
                if last not in node:
                    raise ScenarioError(
                        f"override {path!r}: no key {last!r}; allowed: {', '.join(sorted(node))}"
                    )
                node[last] = value
            else:
                raise ScenarioError(f"override {path!r}: {keys[-2]!r} is not a table")
        return Scenario.from_dict(data, source="overrides")

    # ------------------------------------------------------------------ helpers
    @property
    def n_robots(self) -> int:
        """Number of robots."""
        return len(self.robots)

    @property
    def n_steps(self) -> int:
        """Number of integration steps, ``round(duration / dt)``."""
        return round(self.simulation.duration / self.simulation.dt)

    def nominal(self) -> Scenario:
        """The same scenario without faults."""
        return self.with_overrides({"faults": []})


def _step(node: Any, key: str, path: str) -> Any:
    if isinstance(node, list):
        return node[_index(node, key, path)]
    if isinstance(node, dict):
        if key not in node:
            raise ScenarioError(
                f"override {path!r}: no key {key!r}; allowed: {', '.join(sorted(node))}"
            )
        return node[key]
    raise ScenarioError(f"override {path!r}: {key!r} is below a value, not a table")


def _index(node: list[Any], key: str, path: str) -> int:
    try:
        idx = int(key)
    except ValueError:
        raise ScenarioError(f"override {path!r}: {key!r} must be a list index") from None
    if not -len(node) <= idx < len(node):
        raise ScenarioError(f"override {path!r}: index {idx} outside 0..{len(node) - 1}")
    return idx


