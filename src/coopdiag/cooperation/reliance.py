"""A range to an untrusted robot verifies nothing: trusted robots that lean on one.

After the solve, the checks and the recoveries, a trusted robot may have passed its
tests partly through a range to a robot that did not (ambiguous, inconsistent, not
converged): that range held the trusted robot where the untrusted one happens to be. On
the problems with at most :data:`~coopdiag.cooperation.recovery.SUSPECT_FEW_DOF`
redundant equations where this happens, the checks run again without the untrusted
robots' ranges (as if they were unlocalizable), and a trusted robot they fail takes that
status; one they can no longer place becomes ambiguous (docs/paper-notes.md L27; the
Huber exclusions do the same within their own pass, L24). Problems with more redundancy
are left as they are: there the other ranges verify the robot, and re-checking every
problem cost 0.2-0.9 points of accurate robots trusted without a far robot caught on
``benchmarks/bench_integrity.py``'s layouts.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from coopdiag.cooperation import integrity
from coopdiag.cooperation.recovery import SUSPECT_FEW_DOF

if TYPE_CHECKING:
    from coopdiag.cooperation._loc_options import SolveOptions
    from coopdiag.cooperation.localization import LocalizationProblem

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["distrust_leaning"]


def distrust_leaning(
    problem: LocalizationProblem, out: dict[str, Any], sig: FloatArray | None,
    opts: SolveOptions,
) -> BoolArray:
    """Distrust the few-dof problems' trusted robots that lean on an untrusted robot.

    Parameters
    ----------
    problem : LocalizationProblem
    out : dict
        The flat solve's arrays (``checks``, ``solved``, ``tolerance_met``,
        ``check_args``, ``robust_cost``) after the recoveries; ``checks.status`` is
        updated in place. Huber fixes with sigma are left alone: their exclusion pass
        drops the ranges to untrusted robots itself (docs/paper-notes.md L24).
    sig : ndarray (m,) or None
        Range standard deviations (None: the checks without sigma).
    opts : SolveOptions

    Returns
    -------
    ndarray of bool, shape (B, k)
        The robots that lost their trust.
    """
    chk: integrity.Integrity = out["checks"]
    st = chk.status
    lost = np.zeros(st.shape, dtype=bool)
    bad = st != integrity.OK
    if not bad.any() or out["robust_cost"] is not None:
        return lost  # Huber with sigma: its exclusion pass did this on its inliers (L24)
    # the measured ranges (Dz, Wc) and the structurally ambiguous robots (from the
    # measured network: the same for a problem a recovery replaced); its unlocalizable
    # robots and tolerance flags from the kept solution
    Dz, Wc, _, _, tl, _, amb = out["check_args"]
    unl, tmet = out["unlocalizable"], out["tolerance_met"]
    idx = problem._idx
    pad = np.concatenate([bad & ~unl, np.zeros((bad.shape[0], 1), dtype=bool)], axis=1)
    to_bad = (Wc > 0.0) & (pad[:, idx["ri0"]] | pad[:, idx["ri1"]])  # (B, m)
    few = chk.dof <= SUSPECT_FEW_DOF
    sub = np.flatnonzero(to_bad.any(axis=1) & (~bad).any(axis=1) & few)
    if sub.size == 0:
        return lost
    again = integrity.check(problem, out["solved"][sub], Dz[sub], Wc[sub], unl[sub] | bad[sub],
                            tmet[sub], sig, opts.false_alarm, opts.max_dop, tl, None,
                            amb[sub] & ~bad[sub])
    s2 = st[sub]
    now = ~bad[sub] & (again.status != integrity.OK) & (again.status != integrity.UNLOCALIZABLE)
    unl_now = ~bad[sub] & (again.status == integrity.UNLOCALIZABLE)
    s2[now] = again.status[now]
    s2[unl_now] = integrity.AMBIGUOUS  # placed only through untrusted robots
    st[sub] = s2
    lost[sub] = now | unl_now
    return lost
