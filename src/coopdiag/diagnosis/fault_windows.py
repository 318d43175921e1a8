"""The injected faults as the metrics see them: their windows, and the fault-free time.

A fault's window is ``[start, end + recovery]``; the fault-free time of a robot is every
sample at or after ``startup`` outside all of its windows (:mod:`coopdiag.diagnosis.metrics`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from coopdiag._validation.arrays import check_finite
from coopdiag.errors import ArgumentError, DimensionError

__all__ = ["FaultWindow", "fault_free_mask"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FaultWindow:
    """One injected fault, as the metrics see it.

    Parameters
    ----------
    robot, actuator : int
        0-based indices.
    start, end : float
        Onset and end (s).
    magnitude : float
        Size of the fault.
    kind : str
        A fault kind of :mod:`coopdiag.diagnosis.fault_kinds` (``"abrupt"``, ``"ramp"``,
        ``"intermittent"`` or one registered since).
    ramp_time, period, duty : float
        Shape of a ramp / an intermittent fault (s, s, fraction), as in
        :class:`~coopdiag.simulation.scenario_faults.FaultConfig`.
    """

    robot: int
    actuator: int
    start: float
    end: float
    magnitude: float
    kind: str = "abrupt"
    ramp_time: float = 2.0
    period: float = 4.0
    duty: float = 0.5


def fault_free_mask(
    time: FloatArray, windows: Sequence[FaultWindow], startup: float, recovery: float
) -> NDArray[np.bool_]:
    """Samples that are fault-free: after ``startup`` and outside every fault window.

    Parameters
    ----------
    time : ndarray, shape (T,)
        Sample times (s).
    windows : sequence of FaultWindow
        Injected faults; a window ``[start, end + recovery]`` is excluded.
    startup : float
        Start-up time excluded at the beginning (s).
    recovery : float
        Time after a fault's end still excluded (s).

    Returns
    -------
    ndarray of bool, shape (T,)

    Raises
    ------
    DimensionError
        If ``time`` is not a finite 1-D array, ``startup`` is not finite, or ``recovery``
        is negative or not finite.
    ArgumentError
        ``startup`` not finite, or ``recovery`` negative or not finite.
    """
    time = np.asarray(time, dtype=np.float64)
    if time.ndim != 1:
        raise DimensionError(f"time: expected shape (T,), received {time.shape}")
    check_finite(time, "time")
    if not np.isfinite(startup):
        raise ArgumentError(f"startup: expected a finite number, received {startup!r}")
    if not (np.isfinite(recovery) and recovery >= 0):
        raise ArgumentError(f"recovery: expected a finite number >= 0, received {recovery!r}")
    keep = time >= startup
    for w in windows:
        keep &= ~((time >= w.start) & (time <= w.end + recovery))
    return keep
