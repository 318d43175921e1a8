"""Figures of a Monte-Carlo campaign (ROC-style curve of the residual test)."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from numpy.typing import ArrayLike

from coopdiag.diagnosis.campaign_stats import CampaignROC
from coopdiag.report.figure_parts import legend_outside
from coopdiag.report.figures import FigureSpec

__all__ = ["plot_roc", "roc_figure"]


def plot_roc(
    ax: Axes,
    false_alarm_rate: ArrayLike,
    detection_rate: ArrayLike,
    thresholds: ArrayLike,
    *,
    operating_threshold: float | None = None,
) -> Axes:
    """Detection rate against false-alarm rate over residual thresholds.

    Parameters
    ----------
    ax : matplotlib Axes
        Where to draw.
    false_alarm_rate, detection_rate, thresholds : array_like, shape (k,)
        From :func:`coopdiag.diagnosis.campaign_stats.roc_curve`.
    operating_threshold : float, optional
        The threshold the runs used; its point on the curve is marked.

    Returns
    -------
    Axes
    """
    fa = np.asarray(false_alarm_rate, dtype=float)
    dr = np.asarray(detection_rate, dtype=float)
    th = np.asarray(thresholds, dtype=float)
    ax.step(fa, dr, where="post", color="#1f77b4", label="residual peak test")
    ax.plot([0, 1], [0, 1], ls=":", color="grey", label="chance")
    if operating_threshold is not None and th.size:
        k = int(np.searchsorted(th, operating_threshold, side="right")) - 1
        k = min(max(k, 0), th.size - 1)
        ax.plot(
            fa[k], dr[k], "o", color="#d62728", label=f"threshold in use ({operating_threshold:g})"
        )
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("false-alarm rate (share of runs, fault-free time)")
    ax.set_ylabel("detection rate (share of faulty runs)")
    ax.set_title("ROC of the residual test over thresholds")
    ax.grid(alpha=0.3)
    legend_outside(ax)
    return ax


def roc_figure(roc: CampaignROC) -> FigureSpec:
    """The ``roc.png`` figure of a campaign: :func:`plot_roc` of ``roc``, the threshold
    the runs used marked."""
    return FigureSpec("roc", "ROC", "Residual test over thresholds",
                      lambda ax: plot_roc(ax, roc.false_alarm_rate, roc.detection_rate,
                                          roc.threshold,
                                          operating_threshold=roc.threshold_in_use),
                      size=(6.5, 5.0))
