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
"""

from __future__ import annotations

import copy
import json
import re
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal, Self

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from coopdiag._validation import MAX_CONFIG_BYTES, MAX_SEED
from coopdiag.cooperation.ranging import RangingConfig
from coopdiag.diagnosis.fault_kinds import fault_kind_names
from coopdiag.errors import ArgumentError, ScenarioError
from coopdiag.models import RobotModel
from coopdiag.models.registry import (
    SCENARIO_OUTPUT_ALIASES,
    ScenarioOutputSet,
    choices_text,
    robot_kind,
    robot_kind_names,
    team_problem,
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


Point = tuple[float, float]


def _list_to_tuple(v: Any) -> Any:
    # TOML has arrays, not tuples: strict mode takes a list for a fixed-length pair.
    return tuple(v) if isinstance(v, list) else v


NonNeg = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Pos = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
Prob = Annotated[float, Field(ge=0.0, lt=1.0, allow_inf_nan=False)]
XY = Annotated[tuple[Finite, Finite], BeforeValidator(_list_to_tuple)]
#: Largest scenario file read by :meth:`Scenario.from_toml` (bytes).
MAX_SCENARIO_BYTES = MAX_CONFIG_BYTES

# Rates must be whole multiples of dt: |period/dt - round(period/dt)| <= this.
_RATE_TOL = 1e-6


class ConfigModel(BaseModel):
    """Base of every configuration model (scenario tables, team-file tables).

    Frozen, unknown keys refused, strict (``"0.01"`` is not a float and ``"yes"`` not a
    bool; an int is still a float). Built directly (``SensorConfig(outputs="gps")``) or
    by :meth:`model_validate`, an invalid model raises
    :class:`~coopdiag.errors.ScenarioError` with the one-line-per-problem message of
    :func:`format_validation_error` (headed by the class name), never pydantic's
    ``ValidationError``. :meth:`from_dict` names the source instead (a file path).
    """

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)

    def __init__(self, /, **data: Any) -> None:
        try:
            super().__init__(**data)
        except ValidationError as exc:
            raise ScenarioError(format_validation_error(
                exc, type(self).__name__, root=type(self))) from None

    # Not a "custom" __init__ for pydantic: nested models are still validated by
    # pydantic-core (their errors gathered into the outer one), as for BaseModel.
    __init__.__pydantic_base_init__ = True  # type: ignore[attr-defined]

    @classmethod
    def model_validate(cls, obj: Any, *, strict: bool | None = None,
                       extra: Literal["allow", "ignore", "forbid"] | None = None,
                       from_attributes: bool | None = None, context: Any | None = None,
                       by_alias: bool | None = None, by_name: bool | None = None,
                       ) -> Self:
        """Validate ``obj``; an invalid one raises :class:`ScenarioError` (class name)."""
        return cls.validated(obj, cls.__name__, strict=strict, extra=extra,
                             from_attributes=from_attributes, context=context,
                             by_alias=by_alias, by_name=by_name)

    @classmethod
    def validated(cls, data: Any, source: str, **options: Any) -> Self:
        """Validate ``data`` (a mapping: a parsed TOML table) into this model.

        Parameters
        ----------
        data : mapping
            The table.
        source : str
            Name of the file or object, the first line of the message.
        **options
            Passed to pydantic's ``model_validate``.

        Raises
        ------
        ScenarioError
            One line per problem: field, value received, what is allowed.
        """
        if isinstance(data, Mapping) and not isinstance(data, dict):
            data = dict(data)
        try:
            return super().model_validate(data, **options)
        except ValidationError as exc:
            raise ScenarioError(format_validation_error(exc, source, root=cls)) from None


class _Strict(ConfigModel):
    """The scenario's tables."""


class SimulationConfig(_Strict):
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


class CircleReference(_Strict):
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


class WaypointReference(_Strict):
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


class RobotConfig(_Strict):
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
        if v not in robot_kind_names("dynamic"):
            raise ValueError(
                f"should be {choices_text(robot_kind_names('dynamic'))} (a simulated robot "
                "kind of coopdiag.models.registry)"
            )
        return v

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


class BeaconConfig(_Strict):
    """``[[beacons]]``: a fixed anchor of known position (m)."""

    position: XY


class SensorConfig(_Strict):
    """``[sensors]``: each robot's own sensors.

    The position outputs always come from cooperative localization; the output sets
    (:data:`coopdiag.models.registry.OUTPUT_SETS`) are ``"augmented"`` = the positions and the
    paper's ``[phi, xQ_dot, yQ_dot]`` (§6 of the paper) or ``"full"`` = those plus a gyro
    for ``phi_dot`` (docs/paper-notes.md U2: only the full set admits the UIO and FAFE).
    ``outputs = "paper"`` (the name before the output sets had one meaning) is read as
    ``"augmented"``.

    Parameters
    ----------
    outputs : {"full", "augmented"}
        :data:`~coopdiag.models.registry.ScenarioOutputSet`.
    rate : float
        Sampling rate (Hz) of the local sensors; the measurement is held between samples.
        ``1 / (rate dt)`` must be a whole number.
    phi_std, velocity_std, phidot_std : float
        Standard deviation of the white Gaussian noise on phi (rad), on each velocity
        (m/s) and on phi_dot (rad/s).
    """

    outputs: ScenarioOutputSet = "full"
    rate: Pos = 100.0
    phi_std: NonNeg = 0.0
    velocity_std: NonNeg = 0.0
    phidot_std: NonNeg = 0.0

    @field_validator("outputs", mode="before")
    @classmethod
    def _output_alias(cls, v: Any) -> Any:
        # "paper" named the 5-row set before the output sets had one meaning
        return SCENARIO_OUTPUT_ALIASES.get(v, v) if isinstance(v, str) else v


class RangingSection(_Strict):
    """``[ranging]``: range measurements between robots and to beacons.

    The scenario-file section (rate, solver, schedule and the noise parameters); the
    measurement model it implies is :meth:`measurement_model`, a
    :class:`coopdiag.RangingConfig` (one name, one meaning: ``RangingConfig`` is the
    model :func:`coopdiag.measure_ranges` draws from, this class the file section).

    Parameters
    ----------
    rate : float
        Ranging / localization rate (Hz); ``1 / (rate dt)`` must be a whole number.
    sigma : float
        Standard deviation of the Gaussian range noise (m).
    bias : float
        Constant range bias (m).
    nlos_probability : float
        Probability that a measurement is a non-line-of-sight outlier.
    nlos_scale : float
        Mean of the exponential excess range of an outlier (m).
    dropout : float
        Probability that a measurement is missing.
    two_way : bool
        Measure ``d_ij`` and ``d_ji`` between robots and average them, as the paper does.
    two_way_anchors : bool
        Average beacon-robot ranges too (beacons that range actively); default: beacons
        are passive, one measurement per beacon-robot pair.
    method : {"gauss-newton", "levenberg-marquardt"}
        Solver of the range equations.
    fix_gain : float
        How a new fix corrects the position output, in (0, 1]: the output is the
        dead-reckoned position (integrated measured velocities) ``p_dr`` and a fix ``p_fix``
        moves it to ``p_dr + fix_gain (p_fix - p_dr)`` (a complementary filter of fixes and
        odometry). 1 (default): the output jumps to each fix and is propagated with the
        measured velocity until the next one.
    scale : float
        Range scale error: a measured range is ``scale * d + bias + noise`` (a UWB clock or
        antenna-delay error; 1 = none). ``bias`` is the range offset.
    schedule : {"snapshot", "tdma"}
        How a *recorded* log (``coopdiag run --record``) ranges: ``"snapshot"``: every
        pair at each ranging instant (``rate``); ``"tdma"``: one pair per time slot of
        ``slot`` seconds, the pairs in turn, as real UWB devices do. The simulation's own
        localization always solves snapshots at ``rate``.
    slot : float
        TDMA slot length (s).
    """

    rate: Pos = 10.0
    sigma: NonNeg = 0.05
    bias: Finite = 0.0
    nlos_probability: Prob = 0.0
    nlos_scale: Pos = 0.5
    dropout: Prob = 0.0
    two_way: bool = True
    two_way_anchors: bool = False
    method: Literal["gauss-newton", "levenberg-marquardt"] = "gauss-newton"
    fix_gain: Annotated[float, Field(gt=0.0, le=1.0)] = 1.0
    scale: Pos = 1.0
    schedule: Literal["snapshot", "tdma"] = "snapshot"
    slot: Pos = 0.01

    def measurement_model(
        self, loss: float = 0.0, *, two_way: bool | None = None
    ) -> RangingConfig:
        """The range measurement model of this section.

        Parameters
        ----------
        loss : float
            Probability that a range message is lost (``[communication] loss``): a range
            is missing if the measurement drops out *or* its message is lost.
        two_way : bool, optional
            Override of :attr:`two_way` (a recorded log stores one-way ranges).

        Returns
        -------
        coopdiag.RangingConfig
        """
        return RangingConfig(
            sigma=self.sigma,
            bias=self.bias,
            nlos_probability=self.nlos_probability,
            nlos_scale=self.nlos_scale,
            dropout=1.0 - (1.0 - self.dropout) * (1.0 - loss),
            two_way=self.two_way if two_way is None else two_way,
            two_way_anchors=self.two_way_anchors,
            scale=self.scale,
        )


class CommunicationConfig(_Strict):
    """``[communication]``: who can range to whom, and message delivery.

    Parameters
    ----------
    range : float
        Communication (and ranging) range (m).
    latency : float
        Delay (s) between a ranging instant and the moment its position fix is available
        to the robot's observer (computation + communication); rounded to whole steps.
    loss : float
        Probability that a range message is lost (on top of ``ranging.dropout``).
    obstacles : list of polygons
        Each polygon a list of at least three (x, y) vertices; a pair of nodes without line
        of sight does not range.
    """

    range: Pos = 20.0
    latency: NonNeg = 0.0
    loss: Prob = 0.0
    obstacles: list[Annotated[list[XY], Field(min_length=3)]] = []


class Sinusoid(_Strict):
    """One term ``amplitude sin(frequency t + phase)`` of a disturbance channel.

    Parameters
    ----------
    channel : int
        Disturbance channel (0-based column of ``Dx``).
    amplitude : float
    frequency : float
        Angular frequency (rad/s).
    phase : float
        Phase (rad); ``cos w t`` is ``phase = pi/2``.
    """

    channel: Annotated[int, Field(ge=0)]
    amplitude: Finite = 1.0
    frequency: NonNeg = 1.0
    phase: Finite = 0.0


class DisturbanceConfig(_Strict):
    """``[disturbance]``: the unknown input ``d(t)`` entering through ``Dx``.

    ``d(t) = amplitude * (sum of sinusoids + band-limited noise)``; the noise is white
    Gaussian noise through a first-order low-pass of cut-off ``noise_bandwidth`` (Hz),
    scaled to the stationary standard deviation ``noise_std``, independent per robot and
    channel.

    Parameters
    ----------
    amplitude : float
        Overall scale.
    sinusoids : list of Sinusoid
    noise_std : float
    noise_bandwidth : float
    """

    amplitude: NonNeg = 0.2
    sinusoids: list[Sinusoid] = []
    noise_std: NonNeg = 0.0
    noise_bandwidth: Pos = 1.0


class FaultConfig(_Strict):
    """``[[faults]]``: an additive actuator fault ``f(t)`` on one robot (entering via ``F_x``).

    Parameters
    ----------
    robot : int
        0-based robot index.
    actuator : int
        0-based actuator (the paper's f1 is 0).
    kind : str
        A kind of the fault-kind registry (:mod:`coopdiag.diagnosis.fault_kinds`):
        ``abrupt``: a step of ``magnitude``; ``ramp`` (incipient): rises linearly to
        ``magnitude`` over ``ramp_time``; ``intermittent``: ``magnitude`` during the first
        ``duty * period`` of every ``period`` from ``start``; or one registered since.
    magnitude : float
        Size (N m of wheel torque).
    start : float
        Onset (s).
    end : float, optional
        End (s), default: the end of the run.
    ramp_time, period, duty : float
        Shape parameters (s, s, fraction).
    """

    robot: Annotated[int, Field(ge=0)] = 0
    actuator: Annotated[int, Field(ge=0)] = 0
    kind: str = "abrupt"
    magnitude: Finite = 5.0
    start: NonNeg = 40.0
    end: NonNeg | None = None
    ramp_time: Pos = 2.0
    period: Pos = 4.0
    duty: Annotated[float, Field(gt=0.0, le=1.0)] = 0.5

    @field_validator("kind")
    @classmethod
    def _known_kind(cls, v: str) -> str:
        if v not in fault_kind_names():
            raise ValueError(
                f"should be {choices_text(fault_kind_names())} (a fault kind of "
                "coopdiag.diagnosis.fault_kinds)"
            )
        return v

    @model_validator(mode="after")
    def _end_after_start(self) -> FaultConfig:
        if self.end is not None and self.end <= self.start:
            raise ValueError(
                f"end ({self.end}) must be after start ({self.start}); omit end for a "
                "fault lasting to the end of the run"
            )
        return self


class ObserverConfig(_Strict):
    """``[observer]``: UIO (16)-(17) and FAFE (19)-(23) parameters (not given by the paper).

    Parameters
    ----------
    sigma : float
        FAFE parameter sigma of (20)-(21).
    mu : float
        FAFE parameter mu of (20).
    psi : float or list of float
        Learning rate Psi (a scalar times I, or its diagonal, one entry per actuator); with
        ``psi_scaling = "normalized"`` a rate in 1/s (see there).
    psi_scaling : {"normalized", "none"}
        ``"none"``: ``Psi = psi`` as given. ``"normalized"``: ``Psi = psi H^-1`` with
        ``H`` the heading average of ``N(phi)^T P N(phi)`` (``N = E F_x``): then the
        fault-error dynamics ``e_f' = -Psi N^T P (e' + sigma e)`` have the rate ``psi`` in
        every actuator direction. With a scalar Psi the three actuators of the Omni3, which
        all turn the robot alike (B's phi_dot row is ``[v2, v2, v2]``), converge at rates
        that differ by two orders of magnitude; normalizing also makes ``psi`` independent
        of the scale of the LMI solution ``P``.
    decay : float
        Decay rate imposed on the UIO error dynamics.
    poles : list of float, optional
        Eigenvalues of the UIO matrix M (one per state); default: the design's choice.
    n_phi : int
        Number of phi grid points of the FAFE LMI.
    phidot_max : float
        |phi_dot| range (rad/s) of the LPV design.
    max_settle : float
        Longest accepted 5 % settling time (s) of the observer's slowest mode, default
        1000. The slowest mode is the eigenvalue ``lambda`` with the largest real part of
        the linearized UIO + FAFE error dynamics at ``phi_dot = 0`` (24 headings; the
        matrices of the step-size check); its time constant is ``tau = -1 / Re lambda`` and
        its 5 % settling time ``ln(20) tau``. A run shorter than that settling time gets a
        warning in its notes; a design slower than ``max_settle`` is refused
        (:class:`~coopdiag.errors.SlowObserverError`), e.g. an invariant zero or a
        learning rate ``psi`` close to 0.
    """

    sigma: Pos = 2.0
    mu: Pos = 1.0
    psi: Pos | Annotated[list[Pos], Field(min_length=1)] = 1e-4
    psi_scaling: Literal["normalized", "none"] = "none"
    decay: NonNeg = 0.5
    poles: list[Annotated[float, Field(lt=0.0, allow_inf_nan=False)]] | None = None
    n_phi: Annotated[int, Field(ge=4)] = 24
    phidot_max: Pos = 10.0
    max_settle: Pos = 1000.0


class DiagnosisConfig(_Strict):
    """``[diagnosis]``: residual evaluation, thresholds, detection and isolation.

    Parameters
    ----------
    threshold : float or "nominal"
        A fixed threshold on the filtered residual, or ``"nominal"``: set from a nominal run
        (same scenario without faults, seed + 1) by ``threshold_rule``.
    threshold_rule : {"mean_std", "quantile"}
        ``mean + threshold_k * std`` or ``threshold_margin * quantile(threshold_quantile)``
        of the nominal residual after the start-up.
    threshold_k, threshold_quantile, threshold_margin : float
    filter_time_constant : float
        Time constant (s) of the first-order low-pass applied to the output-error norm.
    persistence : float
        The residual must stay above the threshold this long (s) to raise an alarm.
    fault_threshold : float, list of float or "nominal"
        Per-actuator thresholds on ``|f_hat_j|`` (N m): one value for every actuator, one
        value per actuator, or ``"nominal"``: each robot's and actuator's own threshold set
        from the nominal run (as ``threshold``) by ``threshold_rule`` on ``|f_hat_j|``.
        Default 0.5 (10 % of the default fault magnitude 5).
    fault_persistence : float
        ``|f_hat_j|`` must stay above its threshold this long (s) to raise actuator
        ``j``'s alarm; default 0.05.
    isolation_window : float
        Window (s) after detection in which the actuators' alarms (or, with the argmax
        rules, the fault-estimate channels) are read.
    isolation : {"channels", "mean_abs", "peak_abs"}
        Isolation rule. ``"channels"`` (default): the actuators whose own alarm rises
        between the fault's onset and ``isolation_window`` after detection (several
        actuators, and faults on several robots, at once). ``"mean_abs"`` / ``"peak_abs"``:
        the one actuator with the largest mean or peak ``|f_hat_j|`` over the window (the
        older argmax rule: a second fault on a robot is blamed on the first one's
        actuator if that estimate is larger).
    settle_tolerance : float
        Relative band for the settling time of the fault estimate (0.05 = 5 %).
    startup : float
        Start-up time (s) excluded from the nominal error metrics and from alarms.
    recovery_time : float
        Time (s) after a fault ends during which alarms still belong to that fault.
    """

    threshold: Pos | Literal["nominal"] = 1.0
    threshold_rule: Literal["mean_std", "quantile"] = "mean_std"
    threshold_k: Pos = 6.0
    threshold_quantile: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.999
    threshold_margin: Pos = 2.0
    filter_time_constant: Pos = 0.1
    persistence: NonNeg = 0.05
    fault_threshold: Pos | Annotated[list[Pos], Field(min_length=1)] | Literal["nominal"] = 0.5
    fault_persistence: NonNeg = 0.05
    isolation_window: Pos = 1.0
    isolation: Literal["channels", "mean_abs", "peak_abs"] = "channels"
    settle_tolerance: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.05
    startup: NonNeg = 5.0
    recovery_time: NonNeg = 2.0


class ControlConfig(_Strict):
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
    ] = [-2.0, -2.0, -2.0]
    rate: Pos = 100.0
    fault_tolerant: bool = False
    feedback: Literal["measurement", "estimate"] = "measurement"
    heading_error: Literal["continuous", "wrapped"] = "continuous"
    heading: Literal["reference", "path"] | None = None
    lookahead: Pos = 1.0
    torque_limit: Pos | None = None


class Scenario(_Strict):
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
    beacons: list[BeaconConfig] = []
    sensors: SensorConfig = SensorConfig()
    ranging: RangingSection = RangingSection()
    communication: CommunicationConfig = CommunicationConfig()
    disturbance: DisturbanceConfig = DisturbanceConfig()
    faults: list[FaultConfig] = []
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
            problems.append(
                f"control.feedback: 'measurement' — needs sensors.outputs = 'full' (the "
                f"controller feeds back the whole measured state); received outputs = "
                f"{self.sensors.outputs!r}. Use feedback = 'estimate'"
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
    def from_toml(cls, path: str | Path) -> Scenario:
        """Read and validate a scenario TOML file.

        Parameters
        ----------
        path : str or Path
            The file.

        Returns
        -------
        Scenario

        Raises
        ------
        ScenarioError
            If the file is missing, is not valid TOML, or fails validation.
        """
        from coopdiag._validation import parse_toml, read_config_text

        p = Path(path)
        text = read_config_text(p, "scenario", MAX_SCENARIO_BYTES)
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
                f"{_short(overrides)}")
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


# ---------------------------------------------------------------------- error messages
def _model_at(loc: tuple[int | str, ...], root: type[BaseModel] | None = None
              ) -> type[BaseModel] | None:
    """The pydantic model whose field set applies at ``loc`` (for 'allowed keys')."""
    model: Any = Scenario if root is None else root
    for part in loc:
        if isinstance(part, int):
            continue
        if not (isinstance(model, type) and issubclass(model, BaseModel)):
            return None
        if part in ("circle", "waypoints"):
            model = CircleReference if part == "circle" else WaypointReference
            continue
        field = model.model_fields.get(part)
        if field is None:
            return model
        model = _inner_model(field.annotation)
    return model if isinstance(model, type) and issubclass(model, BaseModel) else None


def _inner_model(annotation: Any) -> Any:
    args = getattr(annotation, "__args__", None)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    if args:
        for a in args:
            m = _inner_model(a)
            if m is not None:
                return m
    meta = getattr(annotation, "__origin__", None)
    if meta is not None and isinstance(meta, type) and issubclass(meta, BaseModel):
        return meta
    return None


def _as_toml(value: Any) -> str:
    """A received value written as TOML writes it (``true``, ``"text"``, ``[1, 2]``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_as_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_as_toml(v)}" for k, v in value.items()) + "}"
    return repr(value)


def _short(value: Any) -> str:
    """The received value as the user wrote it (in TOML), shortened."""
    text = _as_toml(value)
    return text if len(text) <= 60 else text[:57] + "..."


#: Location parts pydantic adds for the members of a union (``constrained-float``,
#: ``literal['nominal']``, ``list[...]``, ``function-after[...]``, ``float`` ...): not keys.
_UNION_TAG = re.compile(r"^(constrained-\w+|function-\w+\[.*\]|(literal|list|dict|tuple|set|"
                        r"nullable|json-or-python|tagged-union)\[.*\]|float|int|str|bool|"
                        r"bytes|none|list|dict)$")


def _merge_union_errors(errors: list[Any]) -> list[Any]:
    """One error per key and value where pydantic reports one per member of a union.

    ``threshold = true`` fails both ``float`` and ``"nominal"``: one problem, "input
    should be a valid number or 'nominal'", at ``diagnosis.threshold`` (not at
    ``diagnosis.threshold.constrained-float`` and ``...literal['nominal']``).
    """
    out: list[Any] = []
    where: dict[tuple[Any, ...], int] = {}
    for err in errors:
        loc = tuple(err.get("loc", ()))
        clean = tuple(p for p in loc if not (isinstance(p, str) and _UNION_TAG.search(p)))
        if clean == loc:
            out.append(err)
            continue
        key = (clean, repr(err.get("input")))
        msg = str(err.get("msg", ""))
        if key in where:
            prev = out[where[key]]
            extra = msg.removeprefix("Input should be ").removeprefix("input should be ")
            if extra not in prev["msg"]:
                prev["msg"] = f"{prev['msg']} or {extra}"
            continue
        where[key] = len(out)
        out.append({**err, "loc": clean, "msg": msg})
    for err in out:  # "a, b or c" rather than "a or b or c"
        parts = str(err.get("msg", "")).split(" or ")
        if len(parts) > 2:
            err["msg"] = ", ".join(parts[:-1]) + " or " + parts[-1]
    return out


def format_validation_error(exc: ValidationError, source: str = "scenario", *,
                            root: type[BaseModel] | None = None) -> str:
    """Turn a pydantic error into one line per problem: field, value, what is allowed.

    Parameters
    ----------
    exc : pydantic.ValidationError
    source : str
        Name of the file or object validated (first line of the message).
    root : pydantic model class, optional
        The model validated (for the allowed keys of an unknown key); default
        :class:`Scenario`.

    Returns
    -------
    str
        ``"<source>: N problem(s)"`` followed by one indented line per problem.
    """
    lines: list[str] = []
    for err in _merge_union_errors(list(exc.errors(include_url=False))):
        loc = tuple(err.get("loc", ()))
        # drop the discriminator tags pydantic puts in the location
        shown = ".".join(str(p) for p in loc if p not in ("circle", "waypoints"))
        kind = err.get("type", "")
        value = err.get("input")
        msg = str(err.get("msg", ""))
        if kind == "extra_forbidden":
            model = _model_at(loc[:-1], root)
            allowed = ", ".join(model.model_fields) if model is not None else "?"
            lines.append(f"{shown}: unknown key (value {_short(value)}); allowed keys: {allowed}")
        elif kind == "missing":
            lines.append(f"{shown}: missing — this key is required")
        elif kind == "value_error":
            text = msg.removeprefix("Value error, ")
            for part in text.split("\n"):
                if ":" in part and part.split(":", 1)[0].count(" ") == 0:
                    lines.append(part)
                else:
                    lines.append(f"{shown or '(scenario)'}: {_short(value)} — {part}")
        else:
            # pydantic quotes allowed strings the Python way ('nominal'); TOML's is "nominal"
            msg = re.sub(r"'([\w.\-]*)'", r'"\1"', msg)
            msg = msg[:1].lower() + msg[1:]
            lines.append(f"{shown or '(scenario)'}: {_short(value)} — {msg}")
    n = len(lines)
    head = f"{source}: {n} problem{'s' if n != 1 else ''}"
    return head + "".join(f"\n  {line}" for line in lines)

