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

import numpy as np
from numpy.typing import NDArray

__all__ = ["FAR_SCALES", "GROWING_SCALES", "tracking_divergence"]

#: A robot farther than this many reference scales from its reference is flagged.
FAR_SCALES = 5.0
#: A robot farther than this many reference scales in the last quarter of the run, with the
#: error still growing in the last eighth, is flagged.
GROWING_SCALES = 2.0
#: Smallest reference scale (m): a robot holding still is measured against 1 m.
MIN_SCALE = 1.0


def tracking_divergence(
    time: NDArray[np.float64],
    state: NDArray[np.float64],
    reference: NDArray[np.float64],
    startup: float,
) -> tuple[str, ...]:
    """Notes for the robots whose tracking error diverges (module notes: the definition).

    Parameters
    ----------
    time : ndarray, shape (T,)
    state, reference : ndarray, shape (T, R, n)
        True and reference states; columns 0 and 1 are the position (m).
    startup : float
        Seconds at the start of the run that are not judged (the start-up transient).

    Returns
    -------
    tuple of str
        One note per diverging robot (empty when every robot tracks).
    """
    keep = np.asarray(time) >= startup
    if int(keep.sum()) < 8:
        return ()
    t = np.asarray(time)[keep]
    err = np.linalg.norm(state[keep, :, :2] - reference[keep, :, :2], axis=2)  # (T', R)
    ref = reference[:, :, :2]
    centre = 0.5 * (np.nanmin(ref, axis=0) + np.nanmax(ref, axis=0))  # (R, 2)
    scale = np.maximum(MIN_SCALE, np.nanmax(np.linalg.norm(ref - centre, axis=2), axis=0))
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
        notes.append(
            f"robot {i}: tracking diverged: the position tracking error reached "
            f"{peak[i]:.4g} m ({how} the {scale[i]:.3g} m scale of its reference path); "
            "the controller does not follow this reference (differential-drive robots: "
            "control.heading = 'path'; docs/paper-notes.md, S11)"
        )
    return tuple(notes)
