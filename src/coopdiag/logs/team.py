"""The team file: which robots, beacons, topics and ranging devices a recorded log holds.

A team file is TOML, validated by pydantic like a scenario (frozen models, unknown keys are
errors, every problem reported at once). Tables: ``[[robots]]``, ``[[beacons]]``,
``[ranging]``, ``[time]``, ``[fusion]``, ``[observer]`` and ``[diagnosis]`` (the scenario's
tables; ``[diagnosis]`` with two log keys, :class:`LogDiagnosisConfig`). The
format is documented in ``docs/logs.md``.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from coopdiag.fusion.options import FusionOptions
from coopdiag.models.registry import choices_text, robot_kind_names
from coopdiag.simulation.config_model import ConfigModel
from coopdiag.simulation.scenario_diagnosis import DiagnosisConfig, ObserverConfig

__all__ = [
    "BeaconEntry",
    "FusionConfig",
    "LogDiagnosisConfig",
    "LogObserverConfig",
    "RangingEntry",
    "RobotEntry",
    "RobotTopics",
    "TeamConfig",
    "TimeConfig",
]

Finite = Annotated[float, Field(allow_inf_nan=False)]
Pos = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NodeId = int | str
_FO = FusionOptions()  # the estimator's defaults, one source



class _Strict(ConfigModel):
    """The team file's tables (an invalid one raises ScenarioError, as a scenario's)."""


class RobotTopics(_Strict):
    """``[robots.topics]``: the topics of one robot; a missing one is not logged.

    Parameters
    ----------
    odom : str, optional
        ``nav_msgs/msg/Odometry``.
    cmd : str, optional
        ``geometry_msgs/msg/Twist`` / ``TwistStamped`` (kinematic models) or
        ``sensor_msgs/msg/JointState`` with efforts (dynamic models).
    imu : str, optional
        ``sensor_msgs/msg/Imu``.
    ranges : str, optional
        The robot's ranging topic (its adapter: ``[ranging] adapter``).
    truth : str, optional
        Ground truth as ``nav_msgs/msg/Odometry`` in the beacons' frame (simulations,
        motion capture); used for metrics only, never fused.
    """

    odom: str | None = None
    cmd: str | None = None
    imu: str | None = None
    ranges: str | None = None
    truth: str | None = None


class RobotEntry(_Strict):
    """``[[robots]]``: one robot.

    Parameters
    ----------
    name : str
        Unique name (results use it).
    model : str
        A robot kind of :mod:`coopdiag.models.registry` (``"omni3"``, ``"unicycle"``,
        ``"kinematic-unicycle"``, ``"kinematic-omni"`` or one registered since).
    id : int or str
        The robot's ranging node id (as its UWB device reports it).
    topics : RobotTopics
    """

    name: Annotated[str, Field(min_length=1)]
    model: str = "kinematic-omni"
    id: NodeId
    topics: RobotTopics = RobotTopics()

    @field_validator("model")
    @classmethod
    def _known_model(cls, v: str) -> str:
        if v not in robot_kind_names():
            raise ValueError(f"should be {choices_text(robot_kind_names())}")
        return v


class BeaconEntry(_Strict):
    """``[[beacons]]``: a fixed ranging anchor with known position (m)."""

    id: NodeId
    x: Finite
    y: Finite


class RangingEntry(_Strict):
    """``[ranging]``: the ranging devices.

    Parameters
    ----------
    adapter : str
        The message type of the ranging topics, e.g. ``"uwb_ros/msg/RangeStamped"``,
        ``"sensor_msgs/msg/Range"``, ``"nlink_parser/msg/LinktrackNodeframe2"``,
        ``"dwm1001c_ros/msg/UWBMeas"``. A ranges topic whose own type has an adapter uses
        that one; this adapter reads topics of other types with the same fields (a driver
        fork under another package name).
    sigma : float
        The user's rough guess of the range standard deviation (m); the estimator refines it.
    frame_id_pattern : str
        For ``sensor_msgs/msg/Range``: a regular expression on ``header.frame_id`` whose
        group ``remote`` names the far node, default ``"(?P<remote>[^/]+)$"`` (the last path
        element).
    calibration : {"per_device", "per_beacon", "none"}
        Which range scale/offset errors are estimated online.
    max_range : float
        Ranges above this (m) are absurd: counted and dropped.
    """

    adapter: str = "uwb_ros/msg/RangeStamped"
    sigma: Pos = 0.1
    frame_id_pattern: str = "(?P<remote>[^/]+)$"
    calibration: Literal["per_device", "per_beacon", "none"] = "per_device"
    max_range: Pos = 200.0


class TimeConfig(_Strict):
    """``[time]``: which clock orders the messages.

    Parameters
    ----------
    source : {"header", "log"}
        ``"header"``: the message's ``header.stamp`` (falls back to the log time for
        messages without a header); ``"log"``: the time the recorder received it.
    reorder_buffer : float
        Messages may arrive this late (s) and still be fused in order; later ones are
        counted as ``late`` and dropped.
    """

    source: Literal["header", "log"] = "header"
    reorder_buffer: Annotated[float, Field(ge=0.0, allow_inf_nan=False)] = 0.5


class FusionConfig(_Strict):
    """``[fusion]``: the asynchronous estimator (see ``docs/logs.md``, section Fusion).

    Every field has the name, meaning and default of the same field of
    :class:`coopdiag.fusion.FusionOptions` (documented there); ``[ranging] sigma`` and
    ``calibration`` complete them.

    Parameters
    ----------
    loss : {"huber", "tukey", "none"}
        Robust loss on the normalized range innovation.
    gate_probability : float
        χ² gate: an innovation beyond this quantile of χ²(1) is rejected.
    smoother_lag : float
        Fixed lag (s) of the smoothed estimate; 0 = causal only.
    huber_threshold, tukey_threshold : float
        Loss thresholds (innovation standard deviations).
    odom_velocity_noise, odom_yaw_rate_noise : float
        Odometry / gyro white-noise densities (m/s/√Hz, rad/s/√Hz).
    command_velocity_noise, command_yaw_rate_noise : float
        The same for robots propagated with twist commands.
    no_input_velocity_noise : float
        Random walk (m/√s) of a robot without motion input.
    yaw_rate_bias_walk, velocity_scale_walk : float
        Random-walk densities of the odometry biases.
    yaw_rate_bias_prior, velocity_scale_prior, scale_prior, offset_prior : float
        Prior standard deviations of the biases and the range calibration.
    init_window, init_max_window, init_min_travel : float
        Initialization window (s), its maximum (s), the travel (m) it waits for.
    input_timeout, max_step : float
        How long (s) a motion input is held; longest propagation step (s).
    dt_out : float
        Output grid step (s) of the fused poses, which is also the step the diagnosis
        runs its observers on (``fuse(log, team)`` uses it).
    """

    loss: Literal["huber", "tukey", "none"] = _FO.loss
    gate_probability: Annotated[float, Field(gt=0.0, lt=1.0)] = _FO.gate_probability
    smoother_lag: Annotated[float, Field(ge=0.0, allow_inf_nan=False)] = _FO.smoother_lag
    huber_threshold: Pos = _FO.huber_threshold
    tukey_threshold: Pos = _FO.tukey_threshold
    odom_velocity_noise: Pos = _FO.odom_velocity_noise
    odom_yaw_rate_noise: Pos = _FO.odom_yaw_rate_noise
    command_velocity_noise: Pos = _FO.command_velocity_noise
    command_yaw_rate_noise: Pos = _FO.command_yaw_rate_noise
    no_input_velocity_noise: Pos = _FO.no_input_velocity_noise
    yaw_rate_bias_walk: Pos = _FO.yaw_rate_bias_walk
    velocity_scale_walk: Pos = _FO.velocity_scale_walk
    yaw_rate_bias_prior: Pos = _FO.yaw_rate_bias_prior
    velocity_scale_prior: Pos = _FO.velocity_scale_prior
    scale_prior: Pos = _FO.scale_prior
    offset_prior: Pos = _FO.offset_prior
    init_window: Pos = _FO.init_window
    init_max_window: Pos = _FO.init_max_window
    init_min_travel: Pos = _FO.init_min_travel
    input_timeout: Pos = _FO.input_timeout
    max_step: Pos = _FO.max_step
    dt_out: Pos = 0.1


class LogDiagnosisConfig(DiagnosisConfig):
    """``[diagnosis]`` of a team file: the scenario's table, read for a log.

    A log has no nominal twin run, so ``threshold = "nominal"`` (the default here) sets each
    robot's threshold from its own residual over the fault-free stretch
    ``[t0 + startup, t0 + startup + nominal_duration]``, ``t0`` the robot's first diagnosed
    sample (see ``docs/logs.md``), and ``fault_threshold = "nominal"`` (also the default)
    each actuator's threshold from its own ``|f_hat_j|`` there; a number is a fixed
    threshold (a list: one per actuator). ``startup`` is counted
    from ``t0`` and again after every gap.

    Parameters
    ----------
    nominal_duration : float
        Length (s) of the fault-free stretch the thresholds are set from.
    command_timeout : float
        A command older than this (s) is stale: the robot is not diagnosed until the next
        command, and the observer restarts then.
    """

    threshold: Pos | Literal["nominal"] = "nominal"
    fault_threshold: Pos | Annotated[list[Pos], Field(min_length=1)] | Literal["nominal"] = (
        "nominal")
    isolation: Literal["channels", "mean_abs", "peak_abs"] = "channels"
    startup: Annotated[float, Field(ge=0.0, allow_inf_nan=False)] = 2.0
    nominal_duration: Pos = 10.0
    command_timeout: Pos = 0.5


class LogObserverConfig(ObserverConfig):
    """``[observer]`` of a team file: the scenario's table with a normalized learning rate
    by default (``psi`` a rate in 1/s in every actuator direction, so one value suits
    torque and velocity inputs)."""

    psi: Pos | Annotated[list[Pos], Field(min_length=1)] = 2.0
    psi_scaling: Literal["normalized", "none"] = "normalized"


class TeamConfig(_Strict):
    """A team file: robots, beacons, ranging, time, fusion, observer and diagnosis settings."""

    robots: Annotated[list[RobotEntry], Field(min_length=1)]
    beacons: list[BeaconEntry] = Field(default_factory=list)
    ranging: RangingEntry = RangingEntry()
    time: TimeConfig = TimeConfig()
    fusion: FusionConfig = FusionConfig()
    observer: LogObserverConfig = LogObserverConfig()
    diagnosis: LogDiagnosisConfig = LogDiagnosisConfig()

    @model_validator(mode="after")
    def _unique(self) -> TeamConfig:
        names = [r.name for r in self.robots]
        # ids compare as text: a device reporting node 3 matches id = 3 and id = "3" alike
        ids = [str(r.id) for r in self.robots] + [str(b.id) for b in self.beacons]
        dup_n = sorted({n for n in names if names.count(n) > 1})
        dup_i = sorted({i for i in ids if ids.count(i) > 1})
        problems = []
        if dup_n:
            problems.append(f"robot names must be unique, repeated: {', '.join(dup_n)}")
        if dup_i:
            problems.append(f"node ids must be unique over robots and beacons: {', '.join(dup_i)}")
        if problems:
            raise ValueError("; ".join(problems))
        return self
