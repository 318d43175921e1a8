"""The tracking figures of the paper's §6: true paths against the references (Fig. 8 and
9) and the tracking error of several runs."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.axes import Axes

from coopdiag.report.figure_parts import (
    MAX_LABELLED,
    color_of,
    draw_obstacles,
    fault_onsets,
    faulty_robot,
    legend_outside,
    mark_onsets,
    note_more_robots,
    onset_label,
)
from coopdiag.simulation.result import SimulationResult

__all__ = ["plot_tracking", "plot_tracking_error"]


def plot_tracking(ax: Axes, result: SimulationResult, *, title: str | None = None) -> Axes:
    """Draw each robot's true path against its reference (Fig. 8 nominal, Fig. 9 faulty).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    result : SimulationResult
        Uses ``state``, ``reference``, ``fault``, ``time``.
    title : str, optional
        Axes title (default "Trajectory tracking").

    Returns
    -------
    matplotlib.axes.Axes
        ``ax``: dashed reference, solid true path per robot; a cross where the fault starts.
    """
    x = np.asarray(result.state, dtype=float)
    ref = np.asarray(result.reference, dtype=float)
    n_robots = x.shape[1]
    for i in range(n_robots):
        lab = i < MAX_LABELLED
        c = color_of(i, n_robots)
        ax.plot(ref[:, i, 0], ref[:, i, 1], "--", color=c, linewidth=0.9, alpha=0.8,
                label=f"robot {i} reference" if lab else None)
        ax.plot(x[:, i, 0], x[:, i, 1], "-", color=c, linewidth=1.3,
                label=f"robot {i} actual" if lab else None)
    note_more_robots(ax, n_robots)
    draw_obstacles(ax, result)
    t_run = np.asarray(result.time)
    for j, (t0, k, act) in enumerate(fault_onsets(result)):
        idx = min(int(np.searchsorted(t_run, t0)), t_run.size - 1)
        ax.plot(x[idx, k, 0], x[idx, k, 1], "kx", markersize=9, markeredgewidth=2,
                label=onset_label(t0, k, act) if j < 3 else None)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or "Trajectory tracking")
    legend_outside(ax)
    ax.grid(True, alpha=0.3)
    return ax


def plot_tracking_error(
    ax: Axes,
    results: Mapping[str, SimulationResult],
    *,
    bound: float | None = None,
    log: bool = False,
) -> Axes:
    """Draw the tracking error of the faulty robot (or the worst robot) for several runs.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    results : mapping of str to SimulationResult
        Runs by label (e.g. ``{"faulty": ..., "faulty_ftc": ...}``).
    bound : float, optional
        Draw this error bound (m) as a horizontal line (e.g. the paper's 1 m).
    log : bool
        Logarithmic error axis (runs of very different error sizes).

    Returns
    -------
    matplotlib.axes.Axes
        ``ax``: one line per run, ``|position - reference position|`` against time.
    """
    for j, (label, res) in enumerate(results.items()):
        x = np.asarray(res.state, dtype=float)[:, :, :2]
        ref = np.asarray(res.reference, dtype=float)[:, :, :2]
        err = np.linalg.norm(x - ref, axis=-1)
        k = faulty_robot(res)
        if k is None:
            e, who = err.max(axis=1), "worst robot"
        else:
            e, who = err[:, k], f"robot {k}"
        ax.plot(np.asarray(res.time), e, color=color_of(j), linewidth=1.2,
                label=f"{label} ({who})")
    faulty = next((res for res in results.values() if fault_onsets(res)), None)
    if faulty is not None:  # the onset of the first run with a fault
        mark_onsets(ax, faulty)
    ax.set_xlabel("time (s)")
    if bound is not None:
        ax.axhline(bound, color="k", linestyle="--", linewidth=1.0, label=f"target {bound:g} m")
    ax.set_ylabel("tracking error (m)")
    ax.set_title("Tracking error")
    if log:
        ax.set_yscale("log")
        ax.set_ylim(bottom=1e-3)
    else:
        ax.set_ylim(bottom=0.0)
    legend_outside(ax)
    ax.grid(True, alpha=0.3)
    return ax
