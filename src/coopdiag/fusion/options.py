"""The asynchronous estimator's settings: one frozen dataclass, the single source of defaults.

The team file's ``[fusion]`` table (``coopdiag.logs.team.FusionConfig``) and ``[ranging]``
table carry the same names; :meth:`FusionOptions.from_team` reads them (by attribute, so this
module does not import the log layer). Noise densities are continuous-time: a white velocity
error of standard deviation ``s`` on each sample at rate ``f`` has density
``s / sqrt(f)``. See ``docs/logs.md`` (section Fusion).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any, Literal

from coopdiag.errors import ArgumentError

__all__ = ["FusionOptions", "resolve_options"]

Loss = Literal["huber", "tukey", "none"]
Calibration = Literal["per_device", "per_beacon", "none"]


@dataclass(frozen=True)
class FusionOptions:
    """Settings of :func:`coopdiag.fusion.fuse`.

    Parameters
    ----------
    loss : {"huber", "tukey", "none"}
        Robust loss on the normalized range innovation ``e = nu / sqrt(S)``: the update uses
        the measurement variance ``R / w(e)`` (one IRLS step), Huber ``w = min(1, k/|e|)``,
        Tukey ``w = (1 - (e/c)^2)^2`` for ``|e| < c`` else rejected.
    gate_probability : float
        χ² gate: a range whose NIS exceeds this quantile of χ²(1) is rejected.
    smoother_lag : float
        Fixed lag (s) of the smoothed estimate ``FusionResult.pose`` (pose clones inside the
        filter, see ``_kernel.py``); 0 = causal only.
    sigma : float
        Range standard deviation (m) where the device reported no variance.
    calibration : {"per_device", "per_beacon", "none"}
        Range scale/offset states (``measured = scale * true + offset``): one pair per robot
        radio (a robot-beacon range uses the robot's, a robot-robot range the ``src``
        robot's), one per beacon (robot-robot ranges share one more pair), or none.
    huber_threshold, tukey_threshold : float
        ``k`` and ``c`` of the losses, in units of the innovation's standard deviation.
    odom_velocity_noise, odom_yaw_rate_noise : float
        White-noise densities of odometry velocity (m/s/√Hz) and yaw rate (rad/s/√Hz); the
        yaw rate of a gyro uses ``odom_yaw_rate_noise`` too.
    command_velocity_noise, command_yaw_rate_noise : float
        The same for a robot propagated with its twist commands (tracking error included).
    no_input_velocity_noise : float
        Position random walk (m/√s) of a robot with no motion input (none logged, effort
        commands only, or the input older than ``input_timeout``).
    yaw_rate_bias_walk, velocity_scale_walk : float
        Random-walk densities of the yaw-rate bias (rad/s/√s) and of the velocity scale
        (1/√s): the slowly drifting odometry biases.
    yaw_rate_bias_prior, velocity_scale_prior : float
        Prior standard deviations of the bias (rad/s, mean 0) and the scale (mean 1).
    scale_prior, offset_prior : float
        Prior standard deviations of each range scale (mean 1) and offset (m, mean 0).
    init_window, init_max_window : float
        Initialization uses a robot's first ``init_window`` s of beacon ranges, extended up
        to ``init_max_window`` s until it has travelled ``init_min_travel`` m.
    init_min_travel : float
        Odometry path length (m) that makes the heading observable from ranges.
    input_timeout : float
        A motion input is held this long (s); older, the robot is treated as having none.
    max_step : float
        Longest propagation sub-step (s).
    """

    loss: Loss = "huber"
    gate_probability: float = 0.999
    smoother_lag: float = 2.0
    sigma: float = 0.1
    calibration: Calibration = "per_device"
    huber_threshold: float = 2.0
    tukey_threshold: float = 4.685
    odom_velocity_noise: float = 0.01
    odom_yaw_rate_noise: float = 0.01
    command_velocity_noise: float = 0.05
    command_yaw_rate_noise: float = 0.05
    no_input_velocity_noise: float = 0.5
    yaw_rate_bias_walk: float = 0.001
    velocity_scale_walk: float = 0.001
    yaw_rate_bias_prior: float = 0.05
    velocity_scale_prior: float = 0.05
    scale_prior: float = 0.1
    offset_prior: float = 0.5
    init_window: float = 6.0
    init_max_window: float = 30.0
    init_min_travel: float = 2.0
    input_timeout: float = 0.5
    max_step: float = 0.1

    def __post_init__(self) -> None:
        bad = []
        if self.loss not in ("huber", "tukey", "none"):
            bad.append(f"loss={self.loss!r} (huber, tukey or none)")
        if self.calibration not in ("per_device", "per_beacon", "none"):
            bad.append(f"calibration={self.calibration!r} (per_device, per_beacon or none)")
        if not 0.0 < self.gate_probability < 1.0:
            bad.append(f"gate_probability={self.gate_probability} (in (0, 1))")
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, float) and not (v == v and abs(v) != float("inf")):
                bad.append(f"{f.name}={v} (finite)")
            elif isinstance(v, float) and f.name != "smoother_lag" and v <= 0.0:
                bad.append(f"{f.name}={v} (> 0)")
        if self.smoother_lag < 0:
            bad.append(f"smoother_lag={self.smoother_lag} (>= 0)")
        if bad:
            raise ArgumentError("FusionOptions: invalid " + "; ".join(bad))

    @classmethod
    def from_team(cls, team: Any) -> FusionOptions:
        """Options from a team file (``coopdiag.logs.TeamConfig``): its ``[fusion]`` table
        (every field of this class it has) and ``[ranging] sigma, calibration``."""
        kw: dict[str, Any] = {}
        names = {f.name for f in fields(cls)}
        fusion = getattr(team, "fusion", None)
        if fusion is not None:
            for name in names:
                if hasattr(fusion, name):
                    kw[name] = getattr(fusion, name)
        ranging = getattr(team, "ranging", None)
        if ranging is not None:
            kw["sigma"] = float(ranging.sigma)
            kw["calibration"] = ranging.calibration
        for name, v in list(kw.items()):
            if isinstance(v, int) and not isinstance(v, bool):
                kw[name] = float(v)
        return replace(cls(), **kw)


def resolve_options(config: Any) -> FusionOptions:
    """``None`` -> defaults, a :class:`FusionOptions` as is, else a team file (read with
    :meth:`FusionOptions.from_team`)."""
    if config is None:
        return FusionOptions()
    if isinstance(config, FusionOptions):
        return config
    return FusionOptions.from_team(config)
