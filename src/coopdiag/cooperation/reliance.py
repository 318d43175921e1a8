"""A range to an untrusted robot verifies nothing: trusted robots that lean on one.

After the solve, the checks and the recoveries, a trusted robot may have passed its
tests partly through a range to a robot that did not (ambiguous, inconsistent, not
converged): that range held the trusted robot where the untrusted one happens to be. On
the problems with at most :data:`~coopdiag.cooperation.recovery.SUSPECT_FEW_DOF`
redundant equations where this happens, the checks run again without the untrusted
robots' ranges (as if they were unlocalizable), and a trusted robot they fail takes that
status (docs/paper-notes.md L27; the Huber exclusions do the same within their own pass,
L24, with :func:`recheck_without_untrusted` too). Problems with more redundancy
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

__all__ = ["distrust_leaning", "recheck_without_untrusted"]


def distrust_leaning(
    problem: LocalizationProblem, out: dict[str, Any], sig: FloatArray | None,
    opts: SolveOptions,
) -> None:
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
    """
    chk: integrity.Integrity = out["checks"]
    if out["robust_cost"] is not None:
        return  # Huber with sigma: its exclusion pass did this on its inliers (L24)
    rows = np.flatnonzero(chk.dof <= SUSPECT_FEW_DOF)
    if rows.size == 0:
        return
    # the measured ranges (Dz, Wc) and the structurally ambiguous robots (from the
    # measured network: the same for a problem a recovery replaced); its unlocalizable
    # robots and tolerance flags from the kept solution
    Dz, Wc, _, _, _, _, amb = out["check_args"]
    st = chk.status[rows]
    recheck_without_untrusted(problem, out["solved"][rows], Dz[rows], Wc[rows],
                              out["unlocalizable"][rows], st, out["tolerance_met"][rows],
                              sig, opts, amb[rows])
    chk.status[rows] = st


def recheck_without_untrusted(
    problem: LocalizationProblem, X: FloatArray, Dz: FloatArray, W: FloatArray,
    skip: BoolArray, status: NDArray[np.int8], tolerance_met: BoolArray,
    sig: FloatArray | None, opts: SolveOptions, structural: BoolArray | None = None,
) -> None:
    """A range to an untrusted robot verifies nothing: check again without such ranges.

    On the problems (R of them) where a trusted robot has a range (``W > 0``) to a robot
    whose ``status`` is not ok, the checks run again with the untrusted robots left out
    (as unlocalizable, with ``skip``), and a trusted robot they fail takes their status.

    Parameters
    ----------
    problem : LocalizationProblem
    X : ndarray (R, k, 2)
        The solutions (finite: unlocalizable robots at 0).
    Dz, W : ndarray (R, m)
        The ranges (0 where not measured) and the weights of the checked ones.
    skip : ndarray of bool (R, k)
        Robots left out of the checks (unlocalizable).
    status : ndarray of int8 (R, k)
        The robots' statuses (:data:`~coopdiag.cooperation.integrity.STATUS_NAMES`),
        updated in place.
    tolerance_met : ndarray of bool (R,)
    sig : ndarray (m,) or None
    opts : SolveOptions
    structural : ndarray of bool (R, k), optional
        Robots with an exact mirror of the measured ranges (ambiguous whatever the flips).
    """
    bad = status != integrity.OK
    idx = problem._idx
    pad = np.concatenate([bad & ~skip, np.zeros((bad.shape[0], 1), dtype=bool)], axis=1)
    to_bad = (W > 0.0) & (pad[:, idx["ri0"]] | pad[:, idx["ri1"]])  # (R, m)
    sub = np.flatnonzero(to_bad.any(axis=1) & (~bad).any(axis=1))
    if sub.size == 0:
        return
    again = integrity.check(problem, X[sub], Dz[sub], W[sub], skip[sub] | bad[sub],
                            tolerance_met[sub], sig, opts.false_alarm, opts.max_dop,
                            opts.tol, None,
                            None if structural is None else structural[sub] & ~bad[sub])
    s2 = status[sub]
    now = ~bad[sub] & (again.status != integrity.OK)
    s2[now] = again.status[now]
    status[sub] = s2
