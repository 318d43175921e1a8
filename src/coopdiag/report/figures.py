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
robots; at most ``_MAX_LABELLED`` robots and ``_MAX_PAIRS_LABELLED`` range pairs get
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
"""

from __future__ import annotations

import io
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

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

_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
           "tab:pink", "tab:gray", "tab:olive", "tab:cyan")
#: at most this many robots get legend entries; the others are drawn, unlabelled
_MAX_LABELLED = 10
#: above this many range pairs the distances figure shows their median and min–max band
_MAX_PAIRS_LABELLED = 12


def _color(i: int, n: int = 10) -> Any:
    """Colour of item ``i`` of ``n``: tab10 up to 10 items, tab20 (cycling) beyond."""
    if n <= len(_COLORS):
        return _COLORS[i % len(_COLORS)]
    from matplotlib import colormaps

    cmap = colormaps["tab20"]
    return cmap(i % 20)


def _more_robots(ax: Axes, n: int) -> None:
    """A legend line saying that robots ``_MAX_LABELLED..n-1`` are drawn but not listed."""
    if n > _MAX_LABELLED:
        ax.plot([], [], linestyle="none",
                label=f"robots {_MAX_LABELLED}–{n - 1}: not listed ({n} robots)")


def _legend(ax: Axes) -> None:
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


def _draw_obstacles(ax: Axes, result: SimulationResult) -> None:
    """Grey polygons for the scenario's obstacles (``communication.obstacles``), if any."""
    from matplotlib.patches import Polygon

    scenario = getattr(result, "scenario", None)
    comm = getattr(scenario, "communication", None)
    obstacles = list(getattr(comm, "obstacles", None) or [])
    for j, poly in enumerate(obstacles):
        xy = np.asarray(poly, dtype=float)
        ax.add_patch(Polygon(xy, closed=True, facecolor="0.75", edgecolor="0.35",
                             alpha=0.6, label="obstacles" if j == 0 else None))


def _node_names(result: SimulationResult) -> list[str]:
    a = int(np.asarray(result.beacons).shape[0])
    r = int(np.asarray(result.state).shape[1])
    return [f"beacon {i}" for i in range(a)] + [f"robot {i}" for i in range(r)]


def _robot_label(result: SimulationResult | SeriesView, i: int) -> str:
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


def _onsets(result: SimulationResult | SeriesView) -> list[tuple[float, int, int | None]]:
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


def _onset_label(t0: float, robot: int, actuator: int | None) -> str:
    what = f"robot {robot}" if actuator is None else f"robot {robot}, actuator {actuator}"
    return f"fault onset {what} (t = {t0:g} s)"


def _mark_onset(ax: Axes, result: SimulationResult | SeriesView) -> None:
    """A dotted vertical line at each fault's start (one per distinct time)."""
    drawn: set[float] = set()
    for t0, k, j in _onsets(result):
        if t0 in drawn:
            continue
        drawn.add(t0)
        ax.axvline(t0, color="k", linestyle=":", linewidth=1.0, label=_onset_label(t0, k, j))


def _alarm_spans(t: NDArray[np.float64], alarm: NDArray[np.bool_]) -> list[tuple[float, float]]:
    if alarm.size == 0 or not alarm.any():
        return []
    a = alarm.astype(np.int8)
    edges = np.diff(np.concatenate([[0], a, [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return [(float(t[s]), float(t[e])) for s, e in zip(starts, ends, strict=True)]


def plot_distances(ax: Axes, result: SimulationResult) -> Axes:
    """Draw the measured ranges of every pair against time (the paper's Fig. 5).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    result : SimulationResult
        Uses ``fix_time``, ``ranges`` (NaN = dropout, drawn as a gap), ``pairs``.

    Returns
    -------
    matplotlib.axes.Axes
        ``ax``, with one line per pair labelled ``"b0–r1"`` etc.
    """
    t = np.asarray(result.fix_time, dtype=float)
    d = np.asarray(result.ranges, dtype=float)
    pairs = np.asarray(result.pairs, dtype=int)
    names = _node_names(result)
    m = pairs.shape[0]
    if m <= _MAX_PAIRS_LABELLED:
        for j, (a, b) in enumerate(pairs):
            ax.plot(t, d[:, j], linewidth=1.0, color=_color(j, m),
                    label=f"{names[a]}–{names[b]}")
    elif t.size:
        # many pairs: thin unlabelled lines, their median and min–max band
        ax.plot(t, d, linewidth=0.4, color="0.7", alpha=0.5)
        with warnings.catch_warnings():  # an instant without any range: NaN, no warning
            warnings.simplefilter("ignore", RuntimeWarning)
            lo, med, hi = np.nanmin(d, axis=1), np.nanmedian(d, axis=1), np.nanmax(d, axis=1)
        ax.fill_between(t, lo, hi, color="tab:blue", alpha=0.2,
                        label=f"min–max over the {m} pairs")
        ax.plot(t, med, color="tab:blue", linewidth=1.4, label=f"median over the {m} pairs")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("measured range (m)")
    ax.set_title(f"Ranges between robots and beacons ({pairs.shape[0]} pairs)")
    _legend(ax)
    ax.grid(True, alpha=0.3)
    return ax


def plot_trajectories(ax: Axes, result: SimulationResult) -> Axes:
    """Draw each robot's reference path and its cooperative-localization fixes (Fig. 6).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    result : SimulationResult
        Uses ``reference``, ``fix_position``, ``fix_converged``, ``beacons`` and the
        scenario's obstacles (drawn grey).

    Returns
    -------
    matplotlib.axes.Axes
        ``ax``: dashed reference per robot, dots for the fixes, triangles for the beacons.
    """
    ref = np.asarray(result.reference, dtype=float)
    fix = np.asarray(result.fix_position, dtype=float)
    ok = np.asarray(result.fix_converged, dtype=bool)
    beacons = np.asarray(result.beacons, dtype=float)
    n_robots = ref.shape[1]
    for i in range(n_robots):
        lab = i < _MAX_LABELLED
        c = _color(i, n_robots)
        ax.plot(ref[:, i, 0], ref[:, i, 1], "--", color=c, linewidth=1.0,
                label=f"robot {i} reference" if lab else None)
        good = ok[:, i] & np.all(np.isfinite(fix[:, i, :]), axis=1)
        ax.plot(fix[good, i, 0], fix[good, i, 1], ".", color=c, markersize=2.5,
                label=f"robot {i} localization fixes" if lab else None)
    _more_robots(ax, n_robots)
    _draw_obstacles(ax, result)
    if beacons.size:
        ax.plot(beacons[:, 0], beacons[:, 1], "k^", markersize=8, label="beacons")
        for j, (x, y) in enumerate(beacons):
            ax.annotate(f"beacon {j}", (x, y), textcoords="offset points", xytext=(5, 5),
                        fontsize="small")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Reference paths and cooperative-localization fixes")
    _legend(ax)
    ax.grid(True, alpha=0.3)
    return ax


def window_max(
    t: NDArray[np.float64], y: NDArray[np.float64], window: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Maximum of ``y`` over consecutive time windows (an upper envelope for plotting).

    Parameters
    ----------
    t : ndarray, shape (T,)
        Increasing times.
    y : ndarray, shape (T,)
        Values (NaN ignored).
    window : float
        Window length (s); ``<= 0`` returns the data unchanged.

    Returns
    -------
    t_mid, y_max : ndarray
        Centre of each non-empty window and the maximum of ``y`` in it.
    """
    if window <= 0 or t.size == 0:
        return t, y
    k = np.floor((t - t[0]) / window).astype(np.int64)
    edges = np.flatnonzero(np.diff(k)) + 1
    starts = np.concatenate([[0], edges])
    with np.errstate(invalid="ignore"):
        ymax = np.fmax.reduceat(y, starts)
    tmid = t[0] + (k[starts] + 0.5) * window
    return tmid, ymax


def plot_localization_error(
    ax: Axes, result: SimulationResult, *, bound: float | None = 0.1, window: float = 1.0
) -> Axes:
    """Draw the position error of the snapshot fixes and of the fused estimate (Fig. 7).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    result : SimulationResult
        Uses ``fix_position``, ``fix_true``, ``fix_time``, ``estimate``, ``state``, ``time``.
    bound : float or None
        Draw the paper's bound (0.1 m) as a horizontal line; ``None`` for none.
    window : float
        The fused error is drawn as its maximum over windows of this length (s), so that
        its worst case stays visible among thousands of samples; 0 draws every sample.

    Returns
    -------
    matplotlib.axes.Axes
        ``ax``: per robot, dots for the snapshot errors, a line for the fused estimate.
    """
    tf = np.asarray(result.fix_time, dtype=float)
    efix = np.linalg.norm(
        np.asarray(result.fix_position, dtype=float) - np.asarray(result.fix_true, dtype=float),
        axis=-1,
    )
    t = np.asarray(result.time, dtype=float)
    est = np.asarray(result.estimate, dtype=float)[:, :, :2]
    true = np.asarray(result.state, dtype=float)[:, :, :2]
    efused = np.linalg.norm(est - true, axis=-1)
    n_robots = efix.shape[1]
    for i in range(n_robots):
        lab = i < _MAX_LABELLED
        c = _color(i, n_robots)
        ax.plot(tf, efix[:, i], ".", color=c, markersize=2.0, alpha=0.45,
                label=f"robot {i} snapshot fix" if lab else None)
        tw, ew = window_max(t, efused[:, i], window)
        what = f" (max per {window:g} s)" if window > 0 else ""
        ax.plot(tw, ew, "-", color=c, linewidth=1.4,
                label=f"robot {i} fused estimate{what}" if lab else None)
    _more_robots(ax, n_robots)
    if bound is not None:
        ax.axhline(bound, color="k", linestyle="--", linewidth=1.0,
                   label=f"paper's bound {bound:g} m")
    _mark_onset(ax, result)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position error (m)")
    ax.set_title("Localization error: snapshot fixes and fused (UIO) estimate")
    ax.set_ylim(bottom=0.0)
    _legend(ax)
    ax.grid(True, alpha=0.3)
    return ax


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
        lab = i < _MAX_LABELLED
        c = _color(i, n_robots)
        ax.plot(ref[:, i, 0], ref[:, i, 1], "--", color=c, linewidth=0.9, alpha=0.8,
                label=f"robot {i} reference" if lab else None)
        ax.plot(x[:, i, 0], x[:, i, 1], "-", color=c, linewidth=1.3,
                label=f"robot {i} actual" if lab else None)
    _more_robots(ax, n_robots)
    _draw_obstacles(ax, result)
    t_run = np.asarray(result.time)
    for j, (t0, k, act) in enumerate(_onsets(result)):
        idx = min(int(np.searchsorted(t_run, t0)), t_run.size - 1)
        ax.plot(x[idx, k, 0], x[idx, k, 1], "kx", markersize=9, markeredgewidth=2,
                label=_onset_label(t0, k, act) if j < 3 else None)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or "Trajectory tracking")
    _legend(ax)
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
        ax.plot(np.asarray(res.time), e, color=_color(j), linewidth=1.2,
                label=f"{label} ({who})")
    faulty = next((res for res in results.values() if _onsets(res)), None)
    if faulty is not None:  # the onset of the first run with a fault
        _mark_onset(ax, faulty)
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
    _legend(ax)
    ax.grid(True, alpha=0.3)
    return ax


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
        lab = i < _MAX_LABELLED
        c = _color(i, n_robots)
        name = _robot_label(result, i)
        ax.plot(t, res[:, i], color=c, linewidth=1.1, label=f"{name} residual" if lab else None)
        if np.isfinite(thr[i]) and (i == 0 or not np.isclose(thr[i], thr[:i]).any()):
            ax.axhline(thr[i], color=c, linestyle="--", linewidth=1.0,
                       label=f"threshold = {thr[i]:.3g}" if lab else None)
        first = True
        for a, b in _alarm_spans(t, alarm[:, i]):
            ax.axvspan(a, b, color=c, alpha=0.15,
                       label=f"{name} alarm" if (lab and first) else None)
            first = False
    _more_robots(ax, n_robots)
    _mark_onset(ax, result)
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
    _legend(ax)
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
        ax.plot(t, fh[:, robot, j], color=_color(j), linewidth=1.2,
                label=f"estimate f̂{j} ({what})")
        if np.any(f[:, robot, j] != 0):
            ax.plot(t, f[:, robot, j], "--", color=_color(j), linewidth=1.0,
                    label=f"injected f{j} (actuator {j})")
    _mark_onset(ax, result)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"fault ({getattr(result, 'fault_unit', 'N m')})")
    ax.set_title(title or f"Fault estimates, robot {_robot_label(result, robot)}")
    _legend(ax)
    ax.grid(True, alpha=0.3)
    return ax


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


def figure_set(runs: Mapping[str, Any]) -> list[FigureSpec]:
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
