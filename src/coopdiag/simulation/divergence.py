"""Flag a run whose tracking error grows without bound (a note, not an exception).

A robot whose controller cannot follow its reference (e.g. a differential-drive robot
told to track a heading that does not face along its path) drifts away by tens of metres
or kilometres while the run still completes. :func:`tracking_divergence` turns that into a
warning in ``SimulationResult.notes`` (which reach metrics.json ``warnings`` and the command
line), so that no run silently diverges with exit status 0.

Definition (per robot ``i``, position tracking error ``e_i(t) = ||p_i - p_ref,i||`` after
``diagnosis.startup``; scale ``s_i = max(1 m, radius of the disk containing the reference
path over the run)``, e.g. 4 m on the paper's circle):

* **far off**: ``max e_i > FAR_SCALES * s_i`` at any time after start-up, or
* **still growing**: over the last quarter of the run ``max e_i > GROWING_SCALES * s_i``
  and that maximum is reached in the last eighth of the run (the error grows up to the end).

See docs/paper-notes.md, S11 and S19.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from coopdiag.models.registry import robot_kind

if TYPE_CHECKING:
    from coopdiag.simulation.scenario import Scenario

__all__ = ["FAR_SCALES", "GROWING_SCALES", "divergence_advice", "tracking_divergence"]

#: A robot farther than this many reference scales from its reference is flagged.
FAR_SCALES = 5.0
#: A robot farther than this many reference scales in the last quarter of the run, with the
#: error still growing in the last eighth, is flagged.
GROWING_SCALES = 2.0
#: Smallest reference scale (m): a robot holding still is measured against 1 m.
MIN_SCALE = 1.0


def _norm2(dx: NDArray[np.float64], dy: NDArray[np.float64]) -> NDArray[np.float64]:
    """``sqrt(dx^2 + dy^2)`` in place, as ``np.linalg.norm`` of the pairs (bit for bit)."""
    dx *= dx
    dy *= dy
    dx += dy
    return np.sqrt(dx, out=dx)


def tracking_divergence(
    time: NDArray[np.float64],
    state: NDArray[np.float64],
    reference: NDArray[np.float64],
    startup: float,
    advice: Callable[[int, float], str] | None = None,
    first: int = 0,
) -> tuple[str, ...]:
    """Notes for the robots whose tracking error diverges (module notes: the definition).

    Parameters
    ----------
    time : ndarray, shape (T,)
    state, reference : ndarray, shape (T, R, n)
        True and reference states; columns 0 and 1 are the position (m).
    startup : float
        Seconds at the start of the run that are not judged (the start-up transient).
    advice : callable, optional
        ``advice(robot, t_div)``: the likely cause and the fix for a robot that diverges
        from ``t_div`` (s; the first time its error passed the flag's bound), from the
        run's settings (the simulation passes one built from the scenario). Default: a
        generic sentence.
    first : int
        Index of the first robot of ``state`` in the team (a chunk of robots: the notes
        and ``advice`` name the team's robot ``first + i``).

    Returns
    -------
    tuple of str
        One note per diverging robot (empty when every robot tracks).
    """
    keep = np.asarray(time) >= startup
    if int(keep.sum()) < 8:
        return ()
    # the samples kept are a tail of the run (time grows): views, not copies (a large
    # team's series are hundreds of MB, and each fresh temporary costs its page faults)
    i0 = int(np.argmax(keep))
    rows = slice(i0, None) if bool(keep[i0:].all()) else keep
    t = np.asarray(time)[rows]
    err = _norm2(state[rows, :, 0] - reference[rows, :, 0],
                 state[rows, :, 1] - reference[rows, :, 1])  # (T', R)
    ref = reference[:, :, :2]
    centre = 0.5 * (np.nanmin(ref, axis=0) + np.nanmax(ref, axis=0))  # (R, 2)
    scale = np.maximum(MIN_SCALE, np.nanmax(
        _norm2(reference[:, :, 0] - centre[:, 0], reference[:, :, 1] - centre[:, 1]), axis=0))
    with np.errstate(invalid="ignore"):
        peak = np.nanmax(np.where(np.isfinite(err), err, -np.inf), axis=0)
        t_end = t[-1]
        span = t_end - t[0]
        last_q = t >= t_end - 0.25 * span
        last_e = t >= t_end - 0.125 * span
        e_q = np.where(np.isfinite(err[last_q]), err[last_q], -np.inf)
        e_e = np.where(np.isfinite(err[last_e]), err[last_e], -np.inf)
        q_max = e_q.max(axis=0)
        growing = (q_max > GROWING_SCALES * scale) & (e_e.max(axis=0) >= q_max)
        far = peak > FAR_SCALES * scale
    notes = []
    for i in np.flatnonzero(far | growing).tolist():
        how = (f"more than {FAR_SCALES:g} x" if far[i]
               else f"more than {GROWING_SCALES:g} x, and still growing at the end of the run,")
        bound = (FAR_SCALES if far[i] else GROWING_SCALES) * scale[i]
        with np.errstate(invalid="ignore"):
            t_div = float(t[np.argmax(err[:, i] > bound)])
        why = (advice(first + i, t_div) if advice is not None else
               "the controller does not follow this reference; docs/paper-notes.md, S11")
        notes.append(
            f"robot {first + i}: tracking diverged: the position tracking error reached "
            f"{peak[i]:.4g} m, above {bound:.3g} m from t = {t_div:.4g} s ({how} the "
            f"{scale[i]:.3g} m scale of its reference path: the radius of the disk holding "
            f"that path over this run, at least {MIN_SCALE:g} m); {why}"
        )
    return tuple(notes)


def divergence_advice(scenario: Scenario, robot: int, t_div: float) -> str:
    """The likely cause of robot ``robot`` diverging from ``t_div`` (s), and the fix.

    From the scenario's settings: a differential-drive robot tracking each reference's
    heading (``control.heading = 'reference'``) cannot follow its path: set ``'path'``.
    Otherwise a fault of that robot that started before ``t_div`` is the likely cause: not
    compensated (``control.fault_tolerant = false``: set it, or use a smaller fault) or
    too large to compensate (a smaller fault). Without either, the reference itself is too
    fast or too tight for the robot.

    Parameters
    ----------
    scenario : Scenario
        The run's scenario.
    robot : int
        The robot (0-based).
    t_div : float
        When its error first passed the divergence bound (s).

    Returns
    -------
    str
        One clause naming the settings it is based on.
    """
    rc = scenario.robots[robot]
    # a question about the kind: the registry says whether it can move sideways
    diff_drive = not robot_kind(rc.model).holonomic
    law = scenario.heading_law()
    if diff_drive and law == "reference":
        return (f"a non-holonomic (differential-drive) {rc.model} robot with control.heading "
                "= 'reference' cannot follow its path: set control.heading = 'path' (the "
                "default for teams of non-holonomic robots; docs/paper-notes.md, S11)")
    kind = "differential-drive " if diff_drive else ""
    done = f"control.heading is already '{law}'; " if diff_drive else ""
    early = [f for f in scenario.faults if f.robot == robot and f.start < t_div]
    if early:
        f = min(early, key=lambda g: g.start)
        what = (f"its fault on actuator {f.actuator} ({f.kind}, {f.magnitude:g}, from "
                f"{f.start:g} s, before the divergence)")
        if not scenario.control.fault_tolerant:
            return (f"{done}the likely cause is {what}, not compensated on this {kind}robot: "
                    "set control.fault_tolerant = true, or use a smaller fault")
        return (f"{done}the likely cause is {what}, larger than fault-tolerant control "
                "compensates here: use a smaller fault")
    return (f"{done}no fault of this robot had started: its reference is likely too fast or "
            "too tight for it (a slower or wider path), or its control gains do not suit it; "
            "docs/paper-notes.md, S11")
