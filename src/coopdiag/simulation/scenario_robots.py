"""The robots of a scenario: ``[[robots]]`` with their reference paths, and ``[control]``.

Indices are 0-based, angles in radians, rates in Hz (:mod:`coopdiag.simulation.scenario`).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from coopdiag.models import RobotModel
from coopdiag.models.registry import choices_text, robot_kind, robot_kind_names
from coopdiag.simulation.config_model import XY, Finite, Point, Pos, ScenarioTable, one_of

__all__ = ["CircleReference", "ControlConfig", "RobotConfig", "WaypointReference"]


class CircleReference(ScenarioTable):
    """A circular reference path: ``p_d = center + radius [cos, sin](omega t + phase)``.

    Parameters
    ----------
    center : (float, float)
        Centre (m).
    radius : float
        Radius (m); the paper's circle has 4 m.
    period : float
        Time for one lap (s); ``omega = 2 pi / period`` (counter-clockwise).
    phase : float
        Angular position on the circle at t = 0 (rad).
    heading_offset : float
        The heading reference is ``phi_d = omega t + heading_offset`` (rad).
    """

    kind: Literal["circle"] = "circle"
    center: XY = (5.0, 3.5)
    radius: Pos = 4.0
    period: Pos = 50.0
    phase: Finite = 0.0
    heading_offset: Finite = 0.0


class WaypointReference(ScenarioTable):
    """A polyline reference followed at constant speed, with a constant heading.

    Parameters
    ----------
    points : list of (float, float)
        At least two waypoints (m); consecutive points must differ.
    speed : float
        Speed along the path (m/s).
    loop : bool
        Return to the first point and start again (default True); otherwise stop at the
        last point.
    heading : float
        Constant heading reference (rad).
    """

    kind: Literal["waypoints"] = "waypoints"
    points: Annotated[list[XY], Field(min_length=2)]
    speed: Pos = 0.5
    loop: bool = True
    heading: Finite = 0.0

    @field_validator("points")
    @classmethod
    def _distinct(cls, v: list[Point]) -> list[Point]:
        for k in range(1, len(v)):
            if v[k] == v[k - 1]:
                raise ValueError(f"waypoints {k - 1} and {k} coincide ({v[k]}); remove one")
        return v


class RobotConfig(ScenarioTable):
    """``[[robots]]``: one robot of the team.

    Parameters
    ----------
    model : str
        Robot model: a dynamic kind of :mod:`coopdiag.models.registry` (``"omni3"``,
        ``"unicycle"`` or one registered since).
    coefficients : str
        Coefficient set, one the registry offers for the model
        (:attr:`~coopdiag.models.registry.RobotKind.coefficients`): ``"physical"`` or
        ``"paper"`` for Omni3 (docs/paper-notes.md M1), ``"physical"`` only for a model
        without coefficient sets (the unicycle).
    initial_state : list of float, optional
        One value per state of the model (``[xQ, yQ, phi, xQ_dot, yQ_dot, phi_dot]``);
        default: on the reference at t = 0.
    reference : CircleReference or WaypointReference
        The path to track (table ``[robots.reference]`` with ``kind``).
    """

    model: str = "omni3"
    coefficients: str = "physical"
    initial_state: list[Finite] | None = None
    reference: Annotated[
        CircleReference | WaypointReference, Field(discriminator="kind")
    ] = CircleReference()

    @field_validator("model")
    @classmethod
    def _known_model(cls, v: str) -> str:
        return one_of(v, robot_kind_names("dynamic"),
                      "a simulated robot kind of coopdiag.models.registry")

    @model_validator(mode="after")
    def _fits_the_kind(self) -> RobotConfig:
        # the coefficient sets and the state count are the registry's entry for the model
        kind = robot_kind(self.model)
        problems = []
        if self.coefficients not in kind.coefficients:
            problems.append(
                f'coefficients "{self.coefficients}": the "{self.model}" model offers '
                f"{choices_text(kind.coefficients)}"
            )
        if self.initial_state is not None and len(self.initial_state) != kind.n_states:
            problems.append(
                f"initial_state has {len(self.initial_state)} values, the \"{self.model}\" "
                f"model {kind.n_states} states: {list(kind.states)}"
            )
        if problems:
            raise ValueError("; ".join(problems))
        return self

    def make_model(self) -> RobotModel:
        """The robot model this entry describes.

        Returns
        -------
        RobotModel
            Built by the registry entry of :attr:`model`.
        """
        return robot_kind(self.model).build(self.coefficients)



class ControlConfig(ScenarioTable):
    """``[control]``: computed torque + PID tracking controller.

    Parameters
    ----------
    poles : list of float
        The three closed-loop poles of each axis' PID (error dynamics
        ``e''' + kd e'' + kp e' + ki e = 0``); default ``(s + 2)^3``.
    rate : float
        Control rate (Hz): the torques are computed at this rate and held in between
        (``1 / (rate dt)`` a whole number), so that refining ``dt`` refines the integration
        only, not the controller.
    fault_tolerant : bool
        Subtract the fault estimate from the commanded torques (the paper's correction step).
    feedback : {"measurement", "estimate"}
        What the controller feeds back: the measured outputs ``y`` (needs the full sensor
        set, ``C = I``) or the UIO estimate ``x_hat``. During an uncompensated fault ``x_hat``
        is biased by the fault estimation error until ``f_hat`` converges (the error obeys
        ``e' = M e + E F_x (f_hat - f)``), so feeding it back can destabilize the loop.
    heading_error : {"continuous", "wrapped"}
        Regulate the continuous heading angle (default; the integral rejects a constant
        torque fault) or the error wrapped to [-pi, pi) (shortest turn; a robot spun up by
        an uncompensated fault then keeps spinning).
    heading : {"reference", "path"}, optional
        Track each reference's own heading (an omnidirectional robot can face any way) or
        face along the path, turned towards it by ``atan(lateral error / lookahead)`` (what
        a differential-drive robot needs: it corrects a lateral error only by steering).
        Default (unset): ``"path"`` for a team of ``"unicycle"`` robots, ``"reference"``
        otherwise (:meth:`Scenario.heading_law`; docs/paper-notes.md, S11): tracking a
        reference heading that does not face along the path makes a differential-drive
        robot leave its path by tens of metres.
    lookahead : float
        Look-ahead distance (m) of the path heading; default 1 m (on the paper's circle,
        unicycle team, 60 s, seeds 0-1: max tracking error 0.56 m; 0.34 m with 0.5 m,
        0.82 m with 2 m; docs/paper-notes.md, S11, S20).
    torque_limit : float, optional
        Saturation of each commanded torque (N m); default none.
    """

    poles: Annotated[
        list[Annotated[float, Field(lt=0.0, allow_inf_nan=False)]],
        Field(min_length=3, max_length=3),
    ] = [-2.0, -2.0, -2.0]  # noqa: RUF012 (a pydantic field: copied per model)
    rate: Pos = 100.0
    fault_tolerant: bool = False
    feedback: Literal["measurement", "estimate"] = "measurement"
    heading_error: Literal["continuous", "wrapped"] = "continuous"
    heading: Literal["reference", "path"] | None = None
    lookahead: Pos = 1.0
    torque_limit: Pos | None = None



