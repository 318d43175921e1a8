"""The figures of a diagnosed log (:class:`~coopdiag.logs.result.LogDiagnosis`).

Trajectories and position errors are drawn here (a log has no reference path); residuals
and fault estimates reuse :func:`~coopdiag.report.figures.plot_residuals` and
:func:`~coopdiag.report.figures.plot_fault_estimates` through a read-only view that gives
the log the attributes they read. Times are shown relative to the log's first output time
(the axis label gives it); the stored data keep the log's clock.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.axes import Axes

from coopdiag.logs.result import LogDiagnosis
from coopdiag.report.figure_parts import SeriesView, color_of, legend_outside
from coopdiag.report.figures import FigureSpec
from coopdiag.report.figures_diagnosis import plot_fault_estimates, plot_residuals

__all__ = ["log_figure_set", "plot_log_position_error", "plot_log_trajectories"]


def _view(diag: LogDiagnosis, robot: int | None = None) -> SeriesView:
    t = diag.time - diag.time[0]
    units = sorted({u for i in range(diag.n_robots) for u in diag.actuator_units[i]}
                   if robot is None else set(diag.actuator_units[robot]))
    return SeriesView(t, np.where(np.isfinite(diag.residual), diag.residual, np.nan),
                 diag.threshold, diag.alarm, np.zeros_like(diag.fault_estimate),
                 diag.fault_estimate, diag.robots, diag.actuator_names,
                 ", ".join(units) or "-")


def plot_log_trajectories(ax: Axes, diag: LogDiagnosis, beacons: Any = None) -> Axes:
    """Draw each robot's best position estimate (and its truth, dashed, when logged).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    diag : LogDiagnosis
    beacons : array_like, shape (b, 2), optional
        Beacon positions, drawn as triangles.

    Returns
    -------
    matplotlib.axes.Axes
    """
    pos = diag.position
    for i, name in enumerate(diag.robots):
        ax.plot(pos[:, i, 0], pos[:, i, 1], color=color_of(i), linewidth=1.2,
                label=f"{name} estimate")
        if diag.truth is not None and np.any(np.isfinite(diag.truth[:, i, 0])):
            ax.plot(diag.truth[:, i, 0], diag.truth[:, i, 1], "--", color=color_of(i),
                    linewidth=0.9, label=f"{name} truth")
        alarm = diag.alarm[:, i]
        if np.any(alarm):
            ax.plot(pos[alarm, i, 0], pos[alarm, i, 1], ".", color="tab:red", markersize=3,
                    label=f"{name} alarm")
    if beacons is not None and np.asarray(beacons).size:
        b = np.asarray(beacons, dtype=float).reshape(-1, 2)
        ax.plot(b[:, 0], b[:, 1], "k^", label="beacons")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Fused positions")
    legend_outside(ax)
    ax.grid(True, alpha=0.3)
    return ax


def plot_log_position_error(ax: Axes, diag: LogDiagnosis) -> Axes:
    """Draw ``||position - truth||`` of the best (solid) and causal (dotted) estimates.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    diag : LogDiagnosis
        Must have truth (``diag.truth``).

    Returns
    -------
    matplotlib.axes.Axes

    Raises
    ------
    ValueError
        The log has no truth.
    """
    errs = diag.position_errors()
    if errs is None:
        raise ValueError("diag: the log has no ground truth, so no position error")
    t = diag.time - diag.time[0]
    for i, name in enumerate(diag.robots):
        ax.plot(t, errs[0][:, i], color=color_of(i), linewidth=1.1, label=f"{name} best")
        ax.plot(t, errs[1][:, i], ":", color=color_of(i), linewidth=1.0, label=f"{name} causal")
    ax.set_xlabel(f"time (s) since {diag.time[0]:.3f} s on the log's clock")
    ax.set_ylabel("position error (m)")
    ax.set_title("Position error against the logged truth")
    ax.set_ylim(bottom=0.0)
    legend_outside(ax)
    ax.grid(True, alpha=0.3)
    return ax


def log_figure_set(diag: LogDiagnosis, beacons: Any = None) -> list[FigureSpec]:
    """The figures of a diagnosed log.

    Parameters
    ----------
    diag : LogDiagnosis
    beacons : array_like, optional
        Beacon positions for the trajectory figure.

    Returns
    -------
    list of FigureSpec
        Trajectories; position error (with truth); residuals (any robot diagnosed); one
        fault-estimate figure per diagnosed robot.
    """
    t0 = f"time (s) since {diag.time[0]:.3f} s on the log's clock"
    specs = [FigureSpec("trajectories", "Fused positions", "Best position estimate of each "
                        "robot (dashed: logged truth; red dots: alarms).",
                        lambda ax: plot_log_trajectories(ax, diag, beacons), size=(8.5, 6.0))]
    if diag.truth is not None:
        specs.append(FigureSpec("position_error", "Position error", "Distance between the "
                                "estimated and the true position, best (smoothed) and causal.",
                                lambda ax: plot_log_position_error(ax, diag)))
    diagnosed = [i for i, f in enumerate(diag.findings) if f.diagnosed]
    if diagnosed:
        view = _view(diag)

        def residuals(ax: Axes) -> Axes:
            plot_residuals(ax, view)
            ax.set_xlabel(t0)
            return ax

        specs.append(FigureSpec("residuals", "Residuals", "Filtered residuals with the "
                                "thresholds and alarm intervals of the diagnosed robots.",
                                residuals))
    for i in diagnosed:
        v = _view(diag, i)

        def faults(ax: Axes, v: SeriesView = v, i: int = i) -> Axes:
            plot_fault_estimates(ax, v, robot=i)
            ax.set_xlabel(t0)
            return ax

        f = diag.findings[i]
        what = ("no alarm" if not f.detected else
                f"first alarm {f.first_alarm - diag.time[0]:.2f} s, isolated to actuator "
                f"{f.actuator}" if f.first_alarm is not None else "")
        specs.append(FigureSpec(f"fault_estimates_{diag.robots[i]}",
                                f"Fault estimates, {diag.robots[i]}",
                                f"FAFE estimates of {diag.robots[i]}'s actuator faults "
                                f"({what}).", faults))
    return specs
