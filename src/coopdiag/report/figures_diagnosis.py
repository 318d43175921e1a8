"""The diagnosis figures of the paper's §6: the residuals with their thresholds and alarms
(Fig. 10) and the fault estimates against the injected fault (Fig. 11 and 12)."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes

from coopdiag.report.figure_parts import (
    MAX_LABELLED,
    SeriesView,
    alarm_spans,
    color_of,
    faulty_robot,
    legend_outside,
    mark_onsets,
    note_more_robots,
    robot_label,
)
from coopdiag.simulation.result import SimulationResult

__all__ = ["plot_fault_estimates", "plot_residuals"]


def plot_residuals(ax: Axes, result: SimulationResult | SeriesView) -> Axes:
    """Draw each robot's residual with its threshold and alarm intervals (Fig. 10).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    result : SimulationResult
        Uses ``time``, ``residual``, ``threshold``, ``alarm``, ``fault``, and
        ``robot_names`` for the labels when it has them (a diagnosed log's view).

    Returns
    -------
    matplotlib.axes.Axes
        ``ax``: residual lines, dashed thresholds, shaded alarm spans, the fault onset.
    """
    t = np.asarray(result.time, dtype=float)
    res = np.asarray(result.residual, dtype=float)
    thr = np.asarray(result.threshold, dtype=float)
    alarm = np.asarray(result.alarm, dtype=bool)
    n_robots = res.shape[1]
    for i in range(n_robots):
        lab = i < MAX_LABELLED
        c = color_of(i, n_robots)
        name = robot_label(result, i)
        ax.plot(t, res[:, i], color=c, linewidth=1.1, label=f"{name} residual" if lab else None)
        if np.isfinite(thr[i]) and (i == 0 or not np.isclose(thr[i], thr[:i]).any()):
            ax.axhline(thr[i], color=c, linestyle="--", linewidth=1.0,
                       label=f"threshold = {thr[i]:.3g}" if lab else None)
        first = True
        for a, b in alarm_spans(t, alarm[:, i]):
            ax.axvspan(a, b, color=c, alpha=0.15,
                       label=f"{name} alarm" if (lab and first) else None)
            first = False
    note_more_robots(ax, n_robots)
    mark_onsets(ax, result)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("residual ‖e_y‖ (filtered)")
    ax.set_title("Residuals, thresholds and alarms")
    finite = res[np.isfinite(res) & (res > 0)]
    top = float(finite.max()) if finite.size else 0.0
    ref = float(np.nanmin(thr)) if np.isfinite(thr).any() else top
    if finite.size and ref > 0 and top > 20 * ref:
        # a fault residual far above the threshold would flatten the nominal part
        ax.set_yscale("log")
        ax.set_ylim(bottom=max(float(np.quantile(finite, 0.01)), ref * 1e-3))
    else:
        ax.set_ylim(bottom=0.0)
    legend_outside(ax)
    ax.grid(True, alpha=0.3)
    return ax


def plot_fault_estimates(
    ax: Axes,
    result: SimulationResult | SeriesView,
    *,
    robot: int | None = None,
    title: str | None = None,
) -> Axes:
    """Draw one robot's fault estimates f_hat with the injected fault (Fig. 11 and 12).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    result : SimulationResult
        Uses ``time``, ``fault_estimate``, ``fault``, and when present ``robot_names``,
        ``actuator_labels`` (per robot) and ``fault_unit`` (a diagnosed log's view).
    robot : int, optional
        Robot to show; default the faulty robot, or robot 0 in a fault-free run.
    title : str, optional
        Axes title.

    Returns
    -------
    matplotlib.axes.Axes
        ``ax``: solid f_hat per actuator, dashed injected f.

    Raises
    ------
    IndexError
        If ``robot`` is out of range.
    """
    t = np.asarray(result.time, dtype=float)
    fh = np.asarray(result.fault_estimate, dtype=float)
    f = np.asarray(result.fault, dtype=float)
    if robot is None:
        k = faulty_robot(result)
        robot = 0 if k is None else k
    if not 0 <= robot < fh.shape[1]:
        raise IndexError(f"robot: expected 0..{fh.shape[1] - 1}, received {robot}")
    labels = getattr(result, "actuator_labels", None)
    for j in range(fh.shape[2]):
        if not np.any(np.isfinite(fh[:, robot, j])):
            continue  # padding of a robot with fewer inputs (a log)
        what = f"actuator {j}" if labels is None else f"actuator {j}, {labels[robot][j]}"
        ax.plot(t, fh[:, robot, j], color=color_of(j), linewidth=1.2,
                label=f"estimate f̂{j} ({what})")
        if np.any(f[:, robot, j] != 0):
            ax.plot(t, f[:, robot, j], "--", color=color_of(j), linewidth=1.0,
                    label=f"injected f{j} (actuator {j})")
    mark_onsets(ax, result)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"fault ({getattr(result, 'fault_unit', 'N m')})")
    ax.set_title(title or f"Fault estimates, robot {robot_label(result, robot)}")
    legend_outside(ax)
    ax.grid(True, alpha=0.3)
    return ax
