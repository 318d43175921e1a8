"""The localization figures of the paper's §6: the ranges (Fig. 5), the fixes against the
reference paths (Fig. 6) and the localization error (Fig. 7)."""

from __future__ import annotations

import warnings

import numpy as np
from matplotlib.axes import Axes
from numpy.typing import NDArray

from coopdiag.report.figure_parts import (
    MAX_LABELLED,
    MAX_PAIRS_LABELLED,
    color_of,
    draw_obstacles,
    legend_outside,
    mark_onsets,
    node_names,
    note_more_robots,
)
from coopdiag.simulation.result import SimulationResult

__all__ = ["plot_distances", "plot_localization_error", "plot_trajectories", "window_max"]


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
    names = node_names(result)
    m = pairs.shape[0]
    if m <= MAX_PAIRS_LABELLED:
        for j, (a, b) in enumerate(pairs):
            ax.plot(t, d[:, j], linewidth=1.0, color=color_of(j, m),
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
    legend_outside(ax)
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
        lab = i < MAX_LABELLED
        c = color_of(i, n_robots)
        ax.plot(ref[:, i, 0], ref[:, i, 1], "--", color=c, linewidth=1.0,
                label=f"robot {i} reference" if lab else None)
        good = ok[:, i] & np.all(np.isfinite(fix[:, i, :]), axis=1)
        ax.plot(fix[good, i, 0], fix[good, i, 1], ".", color=c, markersize=2.5,
                label=f"robot {i} localization fixes" if lab else None)
    note_more_robots(ax, n_robots)
    draw_obstacles(ax, result)
    if beacons.size:
        ax.plot(beacons[:, 0], beacons[:, 1], "k^", markersize=8, label="beacons")
        for j, (x, y) in enumerate(beacons):
            ax.annotate(f"beacon {j}", (x, y), textcoords="offset points", xytext=(5, 5),
                        fontsize="small")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Reference paths and cooperative-localization fixes")
    legend_outside(ax)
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
        lab = i < MAX_LABELLED
        c = color_of(i, n_robots)
        ax.plot(tf, efix[:, i], ".", color=c, markersize=2.0, alpha=0.45,
                label=f"robot {i} snapshot fix" if lab else None)
        tw, ew = window_max(t, efused[:, i], window)
        what = f" (max per {window:g} s)" if window > 0 else ""
        ax.plot(tw, ew, "-", color=c, linewidth=1.4,
                label=f"robot {i} fused estimate{what}" if lab else None)
    note_more_robots(ax, n_robots)
    if bound is not None:
        ax.axhline(bound, color="k", linestyle="--", linewidth=1.0,
                   label=f"paper's bound {bound:g} m")
    mark_onsets(ax, result)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position error (m)")
    ax.set_title("Localization error: snapshot fixes and fused (UIO) estimate")
    ax.set_ylim(bottom=0.0)
    legend_outside(ax)
    ax.grid(True, alpha=0.3)
    return ax
