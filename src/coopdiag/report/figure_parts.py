"""The pieces every figure of :mod:`coopdiag.report.figures` shares: colours, legends,
labels, the fault onsets and alarm spans, and the read-only view of a diagnosed log.

Colours: tab10, tab20 (cycling) beyond 10 robots; at most :data:`MAX_LABELLED` robots and
:data:`MAX_PAIRS_LABELLED` range pairs get legend entries.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from numpy.typing import NDArray

from coopdiag.simulation.result import SimulationResult

__all__ = [
    "MAX_LABELLED",
    "MAX_PAIRS_LABELLED",
    "SeriesView",
    "alarm_spans",
    "color_of",
    "draw_obstacles",
    "fault_onsets",
    "faulty_robot",
    "legend_outside",
    "mark_onsets",
    "node_names",
    "note_more_robots",
    "onset_label",
    "robot_label",
]

_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
           "tab:pink", "tab:gray", "tab:olive", "tab:cyan")
#: at most this many robots get legend entries; the others are drawn, unlabelled
MAX_LABELLED = 10
#: above this many range pairs the distances figure shows their median and min–max band
MAX_PAIRS_LABELLED = 12


def color_of(i: int, n: int = 10) -> Any:
    """Colour of item ``i`` of ``n``: tab10 up to 10 items, tab20 (cycling) beyond."""
    if n <= len(_COLORS):
        return _COLORS[i % len(_COLORS)]
    from matplotlib import colormaps

    cmap = colormaps["tab20"]
    return cmap(i % 20)


def note_more_robots(ax: Axes, n: int) -> None:
    """A legend line saying that robots ``MAX_LABELLED..n-1`` are drawn but not listed."""
    if n > MAX_LABELLED:
        ax.plot([], [], linestyle="none",
                label=f"robots {MAX_LABELLED}–{n - 1}: not listed ({n} robots)")


def legend_outside(ax: Axes) -> None:
    """Legend outside the axes, on the right, so that it never hides data."""
    n = len(ax.get_legend_handles_labels()[1])
    if n == 0:
        return
    leg = ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
                    fontsize="small", ncol=2 if n > 14 else 1, frameon=False)
    for h in leg.legend_handles:  # legible markers whatever their size in the plot
        if h is not None and hasattr(h, "set_markersize"):
            h.set_markersize(6.0)


@dataclass(frozen=True)
class SeriesView:
    """What :func:`plot_residuals` and :func:`plot_fault_estimates` read from a diagnosed log.

    (A :class:`~coopdiag.simulation.result.SimulationResult` has these fields too; time is
    relative to the log's start.)
    """

    time: NDArray[np.float64]
    residual: NDArray[np.float64]
    threshold: NDArray[np.float64]
    alarm: NDArray[np.bool_]
    fault: NDArray[np.float64]
    fault_estimate: NDArray[np.float64]
    robot_names: tuple[str, ...]
    actuator_labels: tuple[tuple[str, ...], ...]
    fault_unit: str


def draw_obstacles(ax: Axes, result: SimulationResult) -> None:
    """Grey polygons for the scenario's obstacles (``communication.obstacles``), if any."""
    from matplotlib.patches import Polygon

    scenario = getattr(result, "scenario", None)
    comm = getattr(scenario, "communication", None)
    obstacles = list(getattr(comm, "obstacles", None) or [])
    for j, poly in enumerate(obstacles):
        xy = np.asarray(poly, dtype=float)
        ax.add_patch(Polygon(xy, closed=True, facecolor="0.75", edgecolor="0.35",
                             alpha=0.6, label="obstacles" if j == 0 else None))


def node_names(result: SimulationResult) -> list[str]:
    a = int(np.asarray(result.beacons).shape[0])
    r = int(np.asarray(result.state).shape[1])
    return [f"beacon {i}" for i in range(a)] + [f"robot {i}" for i in range(r)]


def robot_label(result: SimulationResult | SeriesView, i: int) -> str:
    """``robot <i>``, or the robot's name when the result has ``robot_names`` (a log)."""
    names = getattr(result, "robot_names", None)
    return str(names[i]) if names is not None else f"robot {i}"


def faulty_robot(result: SimulationResult | SeriesView) -> int | None:
    """Return the robot with the largest injected fault, or ``None`` in a fault-free run.

    Parameters
    ----------
    result : SimulationResult or SeriesView
        A run (or a diagnosed log's view).

    Returns
    -------
    int or None
        0-based robot index.
    """
    f = np.abs(np.asarray(result.fault, dtype=float))
    if f.size == 0 or not np.any(f > 0):
        return None
    return int(np.argmax(f.max(axis=(0, 2))))


def fault_onsets(result: SimulationResult | SeriesView) -> list[tuple[float, int, int | None]]:
    """``(start, robot, actuator)`` of each fault that starts within the run.

    From the scenario's faults (their ``start``); without a scenario (a log), the first
    non-zero fault sample of the faulty robot (actuator ``None``).
    """
    t = np.asarray(result.time, dtype=float)
    t_end = float(t[-1]) if t.size else 0.0
    faults = getattr(getattr(result, "scenario", None), "faults", None)
    if faults is not None:
        return sorted((float(f.start), int(f.robot), int(f.actuator))
                      for f in faults if f.start <= t_end)
    k = faulty_robot(result)
    if k is None:
        return []
    f = np.abs(np.asarray(result.fault, dtype=float)[:, k, :]).max(axis=1)
    idx = np.flatnonzero(f > 0)
    return [(float(t[idx[0]]), k, None)] if idx.size else []


def onset_label(t0: float, robot: int, actuator: int | None) -> str:
    what = f"robot {robot}" if actuator is None else f"robot {robot}, actuator {actuator}"
    return f"fault onset {what} (t = {t0:g} s)"


def mark_onsets(ax: Axes, result: SimulationResult | SeriesView) -> None:
    """A dotted vertical line at each fault's start (one per distinct time)."""
    drawn: set[float] = set()
    for t0, k, j in fault_onsets(result):
        if t0 in drawn:
            continue
        drawn.add(t0)
        ax.axvline(t0, color="k", linestyle=":", linewidth=1.0, label=onset_label(t0, k, j))


def alarm_spans(t: NDArray[np.float64], alarm: NDArray[np.bool_]) -> list[tuple[float, float]]:
    if alarm.size == 0 or not alarm.any():
        return []
    a = alarm.astype(np.int8)
    edges = np.diff(np.concatenate([[0], a, [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return [(float(t[s]), float(t[e])) for s, e in zip(starts, ends, strict=True)]
