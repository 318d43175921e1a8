"""What diagnosing a log returns: fused poses, observer outputs, alarms, findings, metrics.

:class:`LogDiagnosis` holds everything the writers need (``results.nc``, ``metrics.json``,
figures, ``report.html``, ``diagnostics.mcap``); it is data plus the metrics it implies, no
I/O. Arrays are on the fusion time grid ``time`` (s, the log's clock); a robot that is not
diagnosed (no command topic) has NaN fault estimates and residuals, an infinite threshold and
no alarm.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coopdiag.fusion.result import FusionResult

__all__ = ["LOG_METRIC_KEYS", "ActuatorFinding", "LogDiagnosis", "RobotFinding"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Per-robot metric keys of a diagnosed log (``per_robot`` lists), in order.
LOG_METRIC_KEYS: tuple[str, ...] = (
    "diagnosed",
    "threshold",
    "fault_detected",
    "first_alarm_s",
    "alarm_episodes",
    "isolated_actuator",
    "findings",
    "identified_fault_size",
    "identified_effectiveness",
    "diagnosed_time_s",
    "localized_share",
    "localization_trusted",
    "position_estimate_rmse_m",
    "position_estimate_max_error_m",
    "position_estimate_causal_rmse_m",
    "position_estimate_causal_max_error_m",
)


@dataclass(frozen=True)
class ActuatorFinding:
    """One actuator alarm episode: a fault isolated to one actuator of one robot.

    Attributes
    ----------
    actuator : int
        0-based actuator whose own alarm (``|f_hat_j|`` above its threshold for
        ``fault_persistence`` s) was on.
    start, end : float
        First and last sample of the episode (s, log clock); ``start`` is the rising edge.
    size : float or None
        Mean of ``f_hat_j`` from ``start + isolation_window`` to ``end`` (from ``start``
        when the episode is shorter), in the input's unit.
    effectiveness : float or None
        Loss-of-effectiveness factor of that channel over the same samples
        (:func:`coopdiag.models.kinematic.effectiveness`; None if the command was ~0).
    """

    actuator: int
    start: float
    end: float
    size: float | None
    effectiveness: float | None


@dataclass(frozen=True)
class RobotFinding:
    """The diagnosis of one robot over the log.

    Attributes
    ----------
    diagnosed : bool
        The robot's observer ran (it has commands and was localized).
    status : str
        ``"diagnosed"`` or why not (one sentence).
    detected : bool
        An alarm was raised.
    first_alarm : float or None
        Time of the first alarm (s, log clock).
    episodes : tuple of (float, float)
        Start and end of each alarm episode.
    actuator : int or None
        The first isolated actuator (0-based): with ``isolation = "channels"`` that of the
        first :class:`ActuatorFinding`; with ``"mean_abs"``/``"peak_abs"`` the argmax of
        :func:`coopdiag.diagnosis.isolate` over ``isolation_window`` after the first alarm.
    size : float or None
        Its identified size (the first finding's; argmax rules: the mean of the isolated
        channel from the first alarm + ``isolation_window`` to the end of that valid
        stretch), in the input's unit.
    effectiveness : float or None
        Its loss-of-effectiveness factor (None if the command was ~0).
    faults : tuple of ActuatorFinding
        Every actuator alarm episode, in time order (``isolation = "channels"``).
    """

    diagnosed: bool
    status: str
    detected: bool = False
    first_alarm: float | None = None
    episodes: tuple[tuple[float, float], ...] = ()
    actuator: int | None = None
    size: float | None = None
    effectiveness: float | None = None
    faults: tuple[ActuatorFinding, ...] = ()


@dataclass(frozen=True)
class LogDiagnosis:
    """A diagnosed log.

    Attributes
    ----------
    robots : tuple of str
        Names, in the team file's order.
    models : tuple of str
        Each robot's team-file model.
    time : ndarray, shape (T,)
        Fusion grid (s, the log's clock, not shifted).
    fusion : FusionResult
        The estimator's output (``pose`` best, ``pose_causal`` filter only).
    actuator_names : tuple of tuple of str
        Each robot's input names (``("v", "omega")``, ``("tau1", "tau2", "tau3")`` ...).
    actuator_units : tuple of tuple of str
    command : ndarray, shape (T, R, F)
        Inputs on the grid (ZOH), ``F`` the largest input count, NaN padding.
    fault_estimate : ndarray, shape (T, R, F)
        FAFE estimate f_hat, NaN where not diagnosed.
    state_estimate : ndarray, shape (T, R, 6)
        The observer's ``x_hat`` padded to 6 columns (kinematic: ``x, y, yaw, yaw_rate``).
    residual : ndarray, shape (T, R)
        Filtered residual ``||e_y||``, NaN where not diagnosed.
    threshold : ndarray, shape (R,)
        Detection threshold (``inf`` for a robot that is not diagnosed).
    alarm : ndarray of bool, shape (T, R)
        The residual alarm.
    active : ndarray of bool, shape (T, R)
        The diagnosis was armed (valid inputs and outputs, after the start-up).
    truth : ndarray, shape (T, R, 3) or None
        Ground-truth pose on the grid (NaN outside a robot's truth stream), when the log
        has any.
    findings : tuple of RobotFinding
    warnings : tuple of str
    source : str
        What the log was read from.
    dropped : dict of str to int
        The reader's dropped-message counts.
    fault_threshold : ndarray, shape (R, F) or None
        Per-actuator thresholds on ``|f_hat_j|`` (``inf`` where not diagnosed, padding).
    fault_alarm : ndarray of bool, shape (T, R, F) or None
        Per-actuator alarms (``fault_persistence`` s above ``fault_threshold``, armed).
    settings : dict
        The diagnosis settings used (for the report): ``dt``, ``diagnosis``, ``observer``,
        ``designs`` (margin, eta per model) and ``sources`` (where each robot's rates came
        from).
    """

    robots: tuple[str, ...]
    models: tuple[str, ...]
    time: FloatArray
    fusion: FusionResult
    actuator_names: tuple[tuple[str, ...], ...]
    actuator_units: tuple[tuple[str, ...], ...]
    command: FloatArray
    fault_estimate: FloatArray
    state_estimate: FloatArray
    residual: FloatArray
    threshold: FloatArray
    alarm: BoolArray
    active: BoolArray
    truth: FloatArray | None
    findings: tuple[RobotFinding, ...]
    warnings: tuple[str, ...] = ()
    source: str = ""
    dropped: dict[str, int] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)
    fault_threshold: FloatArray | None = None
    fault_alarm: BoolArray | None = None

    @property
    def n_robots(self) -> int:
        """Number of robots R."""
        return len(self.robots)

    @property
    def position(self) -> FloatArray:
        """Best position estimate (T, R, 2) (smoothed where a smoother runs)."""
        return np.asarray(self.fusion.pose[:, :, :2], dtype=np.float64)

    @property
    def position_causal(self) -> FloatArray:
        """Causal position estimate (T, R, 2)."""
        return np.asarray(self.fusion.pose_causal[:, :, :2], dtype=np.float64)

    @property
    def heading(self) -> FloatArray:
        """Best heading estimate (T, R) (rad)."""
        return np.asarray(self.fusion.pose[:, :, 2], dtype=np.float64)

    def position_errors(self) -> tuple[FloatArray, FloatArray] | None:
        """``||position - truth||`` for the best and the causal estimate, (T, R) each, or
        None without truth (NaN where either is missing)."""
        if self.truth is None:
            return None
        tr = self.truth[:, :, :2]
        best = np.linalg.norm(self.position - tr, axis=-1)
        causal = np.linalg.norm(self.position_causal - tr, axis=-1)
        return best, causal

    def metrics(self) -> dict[str, Any]:
        """``metrics.json`` content: top-level scalars and ``per_robot`` lists.

        Per robot: :data:`LOG_METRIC_KEYS`. ``findings``: every actuator alarm episode of
        every robot (robot, actuator, its name, start/end, size, effectiveness), by start
        time. Top level: ``robots``/``diagnosed_robots``
        counts, ``alarmed_robots``, the largest position errors over robots (when the log
        has truth), the estimator's ``consistency`` numbers (``fusion_<key>``) and the
        reader's dropped-message counts (``dropped_<reason>``).

        Returns
        -------
        dict
            JSON-ready (``None`` for a missing value).
        """
        R = self.n_robots
        dt = float(np.median(np.diff(self.time))) if self.time.size > 1 else 0.0
        errs = self.position_errors()
        per: dict[str, list[Any]] = {k: [] for k in LOG_METRIC_KEYS}
        for i, fnd in enumerate(self.findings):
            per["diagnosed"].append(fnd.diagnosed)
            th = float(self.threshold[i])
            per["threshold"].append(th if np.isfinite(th) else None)
            per["fault_detected"].append(fnd.detected if fnd.diagnosed else None)
            per["first_alarm_s"].append(fnd.first_alarm)
            per["alarm_episodes"].append(len(fnd.episodes) if fnd.diagnosed else None)
            per["isolated_actuator"].append(fnd.actuator)
            per["findings"].append(len(fnd.faults) if fnd.diagnosed else None)
            per["identified_fault_size"].append(fnd.size)
            per["identified_effectiveness"].append(fnd.effectiveness)
            per["diagnosed_time_s"].append(float(np.sum(self.active[:, i])) * dt)
            per["localized_share"].append(float(np.mean(self.fusion.localized[:, i]))
                                          if self.time.size else 0.0)
            per["localization_trusted"].append(self.robots[i] not in self.fusion.untrusted)
            for key, k in (("position_estimate", 0), ("position_estimate_causal", 1)):
                e = None if errs is None else errs[k][:, i]
                e = None if e is None or not np.any(np.isfinite(e)) else e[np.isfinite(e)]
                per[f"{key}_rmse_m"].append(None if e is None else float(np.sqrt(np.mean(e**2))))
                per[f"{key}_max_error_m"].append(None if e is None else float(np.max(e)))

        def top_max(key: str) -> float | None:
            vals = [v for v in per[key] if v is not None]
            return float(max(vals)) if vals else None

        out: dict[str, Any] = {
            "robots": R,
            "diagnosed_robots": int(sum(f.diagnosed for f in self.findings)),
            "alarmed_robots": int(sum(f.detected for f in self.findings)),
            "duration_s": float(self.time[-1] - self.time[0]) if self.time.size else 0.0,
            "position_estimate_rmse_m": top_max("position_estimate_rmse_m"),
            "position_estimate_max_error_m": top_max("position_estimate_max_error_m"),
            "position_estimate_causal_rmse_m": top_max("position_estimate_causal_rmse_m"),
            "position_estimate_causal_max_error_m": top_max(
                "position_estimate_causal_max_error_m"),
        }
        for key, value in self.fusion.consistency.items():
            out[f"fusion_{key}"] = float(value)
        for key, n in self.dropped.items():
            out[f"dropped_{key}"] = int(n)
        out["findings"] = [
            {"robot": self.robots[i], "actuator": f.actuator,
             "actuator_name": (self.actuator_names[i][f.actuator]
                               if f.actuator < len(self.actuator_names[i]) else None),
             "start_s": f.start, "end_s": f.end, "size": f.size,
             "effectiveness": f.effectiveness}
            for i, fnd in enumerate(self.findings) for f in fnd.faults
        ]
        out["findings"].sort(key=lambda e: (e["start_s"], e["robot"], e["actuator"]))
        out["per_robot"] = per
        return out
