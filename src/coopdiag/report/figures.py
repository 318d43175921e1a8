"""The figures of the paper's §6, drawn from a :class:`~coopdiag.simulation.SimulationResult`.

Every ``plot_*`` function draws on a matplotlib ``Axes`` it is given and returns it, so the
figures compose into any layout. :func:`render_png` draws one figure off-screen with the Agg
backend (no pyplot, no global state) and returns the PNG bytes; :func:`figure_set` lists
the figures of a run or of the demo's three runs.

Indices shown in labels are 0-based, as in the metrics and on the console: "robot 0" is the
paper's master robot, beacons are "beacon 0", "beacon 1", ... in the scenario's order, and
"actuator 0" (its estimate ``f̂0``, its injected fault ``f0``) is the paper's ``f1``. The
fault onset is drawn at each scenario fault's ``start`` (the first non-zero fault sample
when the result has no scenario, e.g. a log). Colours: tab10, tab20 (cycling) beyond 10
robots; at most ``MAX_LABELLED`` robots and ``MAX_PAIRS_LABELLED`` range pairs get
legend entries (beyond, the ranges are summarized by their median and min–max band).

================================  =============================================
function                          paper figure
================================  =============================================
:func:`plot_distances`            Fig. 5, distances between robots and beacons
:func:`plot_trajectories`         Fig. 6, reference path vs localization fixes
:func:`plot_localization_error`   Fig. 7, localization error
:func:`plot_tracking`             Fig. 8 (nominal) and Fig. 9 (faulty) tracking
:func:`plot_tracking_error`       (none) tracking error of several runs
:func:`plot_residuals`            Fig. 10, residual with threshold and alarm
:func:`plot_fault_estimates`      Fig. 11 (null) and Fig. 12 (faulty) estimates
================================  =============================================

The figures are drawn by job: the localization figures in
:mod:`~coopdiag.report.figures_localization`, tracking in
:mod:`~coopdiag.report.figures_tracking`, diagnosis in
:mod:`~coopdiag.report.figures_diagnosis`, their shared pieces (colours, legends, fault
onsets) in :mod:`~coopdiag.report.figure_parts`; this module lists and renders them and
re-exports every ``plot_*`` function.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from coopdiag.report.figure_parts import SeriesView as SeriesView  # importable from here
from coopdiag.report.figure_parts import faulty_robot
from coopdiag.report.figures_diagnosis import plot_fault_estimates, plot_residuals
from coopdiag.report.figures_localization import (
    plot_distances,
    plot_localization_error,
    plot_trajectories,
    window_max,
)
from coopdiag.report.figures_tracking import plot_tracking, plot_tracking_error

if TYPE_CHECKING:
    from coopdiag.simulation.result import SimulationResult

__all__ = [
    "FigureSpec",
    "faulty_robot",
    "figure_set",
    "plot_distances",
    "plot_fault_estimates",
    "plot_localization_error",
    "plot_residuals",
    "plot_tracking",
    "plot_tracking_error",
    "plot_trajectories",
    "render_png",
    "window_max",
]


@dataclass(frozen=True)
class FigureSpec:
    """One figure of a report: file name, caption, and how to draw it.

    Parameters
    ----------
    name : str
        File stem (``<name>.png``).
    title : str
        Short title for the report.
    caption : str
        What the figure shows and which paper figure it corresponds to.
    draw : callable
        ``draw(ax)`` draws the figure on ``ax``.
    size : tuple of float
        Figure size in inches.
    """

    name: str
    title: str
    caption: str
    draw: Callable[[Axes], Any]
    size: tuple[float, float] = (9.0, 4.5)


def render_png(spec: FigureSpec, *, dpi: int = 110) -> bytes:
    """Draw ``spec`` off-screen with the Agg backend and return the PNG bytes.

    Parameters
    ----------
    spec : FigureSpec
        The figure.
    dpi : int
        Resolution.

    Returns
    -------
    bytes
        The PNG file content.
    """
    fig = Figure(figsize=spec.size, dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    spec.draw(ax)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    return buf.getvalue()


def figure_set(runs: Mapping[str, SimulationResult]) -> list[FigureSpec]:
    """List the figures for one run or for the demo's runs.

    Parameters
    ----------
    runs : mapping of str to SimulationResult
        Either one run (any label), or the demo's ``nominal``, ``faulty``, ``faulty_ftc``.

    Returns
    -------
    list of FigureSpec
        For the demo: distances, trajectories, localization error (nominal run), tracking
        nominal / faulty / fault-tolerant, tracking error, residuals (faulty run), null and
        faulty fault estimates. For one run: the same figures of that run.

    Raises
    ------
    ValueError
        If ``runs`` is empty.
    """
    if not runs:
        raise ValueError("runs: expected at least one run, received none")
    demo = all(k in runs for k in ("nominal", "faulty", "faulty_ftc"))
    if demo:
        nom, fty, ftc = runs["nominal"], runs["faulty"], runs["faulty_ftc"]
        return [
            FigureSpec("distances", "Distances", "Measured ranges of the robot–beacon and "
                       "robot–robot pairs, nominal run (paper Fig. 5).",
                       lambda ax: plot_distances(ax, nom)),
            FigureSpec("trajectories", "Localization vs reference", "Reference paths and "
                       "snapshot cooperative-localization fixes, nominal run (paper Fig. 6).",
                       lambda ax: plot_trajectories(ax, nom), size=(8.5, 6.0)),
            FigureSpec("localization_error", "Localization error", "Position error of the "
                       "snapshot fixes (dots) and of the fused UIO estimate (lines), nominal "
                       "run (paper Fig. 7; the paper's 0.1 m bound holds for the fused "
                       "estimate).", lambda ax: plot_localization_error(ax, nom)),
            FigureSpec("tracking_nominal", "Nominal tracking", "True paths against the "
                       "references without fault (paper Fig. 8).",
                       lambda ax: plot_tracking(ax, nom, title="Nominal tracking"),
                       size=(8.5, 6.0)),
            FigureSpec("tracking_faulty", "Faulty tracking", "True paths with the actuator "
                       "fault and no fault-tolerant control (paper Fig. 9).",
                       lambda ax: plot_tracking(ax, fty, title="Faulty tracking"),
                       size=(8.5, 6.0)),
            FigureSpec("tracking_ftc", "Fault-tolerant tracking", "True paths with the "
                       "fault and fault-tolerant control (u - f̂: the paper's correction "
                       "step).",
                       lambda ax: plot_tracking(ax, ftc, title="Fault-tolerant tracking"),
                       size=(8.5, 6.0)),
            FigureSpec("tracking_error", "Tracking error", "Tracking error of the faulty "
                       "robot with and without fault-tolerant control (worst robot in the "
                       "nominal run), logarithmic scale; dashed: the paper's 1 m target for "
                       "the fault-tolerant run.",
                       lambda ax: plot_tracking_error(
                           ax, {"nominal": nom, "faulty": fty, "faulty_ftc": ftc},
                           bound=1.0, log=True)),
            FigureSpec("residuals", "Residuals", "Filtered residuals with thresholds and "
                       "alarms, faulty run (paper Fig. 10).",
                       lambda ax: plot_residuals(ax, fty)),
            FigureSpec("fault_estimates_nominal", "Null fault estimation", "Fault estimates "
                       "without fault, of the robot that is faulty in the faulty run "
                       "(paper Fig. 11).",
                       lambda ax: plot_fault_estimates(
                           ax, nom, robot=faulty_robot(fty) or 0,
                           title="Fault estimates without fault (nominal run)")),
            FigureSpec("fault_estimates_faulty", "Fault estimation", "Fault estimates of "
                       "the faulty robot against the injected fault (paper Fig. 12).",
                       lambda ax: plot_fault_estimates(
                           ax, fty, title="Fault estimates with the actuator fault")),
        ]
    label, run = next(iter(runs.items()))
    what = f" ({label} run)" if label else ""
    return [
        FigureSpec("distances", "Distances", f"Measured ranges{what} (paper Fig. 5).",
                   lambda ax: plot_distances(ax, run)),
        FigureSpec("trajectories", "Localization vs reference", "Reference paths and "
                   f"snapshot localization fixes{what} (paper Fig. 6).",
                   lambda ax: plot_trajectories(ax, run), size=(8.5, 6.0)),
        FigureSpec("localization_error", "Localization error", "Snapshot and fused "
                   f"position errors{what} (paper Fig. 7).",
                   lambda ax: plot_localization_error(ax, run)),
        FigureSpec("tracking", "Tracking", f"True paths against the references{what} "
                   "(paper Fig. 8/9).", lambda ax: plot_tracking(ax, run), size=(8.5, 6.0)),
        FigureSpec("residuals", "Residuals", f"Residuals, thresholds and alarms{what} "
                   "(paper Fig. 10).", lambda ax: plot_residuals(ax, run)),
        FigureSpec("fault_estimates", "Fault estimates", f"Fault estimates{what} "
                   "(paper Fig. 11/12).", lambda ax: plot_fault_estimates(ax, run)),
    ]
