"""The PBH test of unobservable modes, ``rank([λI - A; C]) < n`` (section 3).

An independent route to the modes the observability staircase finds
(:func:`coopdiag.analysis.observability.observability`); importable from
:mod:`coopdiag.analysis.observability` too.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag.analysis._obs_report import (
    _EPS,
    _check_tol,
    _decide,
    _report,
    _sorted_modes,
    _unit_dependence,
)
from coopdiag.analysis.staircase import (
    balancing,
    coupling_components,
    scaled_frobenius,
    scaled_norm2,
    unit_rows,
)
from coopdiag.errors import ObservabilityWarning
from coopdiag.models.statespace import as_ac

__all__ = ["pbh_unobservable_modes"]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


def _pbh_deficiency(Am: FloatArray, Cm: FloatArray, lam: complex, tol: float | None) -> int:
    n = Am.shape[0]
    P = np.vstack([lam * np.eye(n) - Am, Cm.astype(np.complex128)])
    sv = np.linalg.svd(P, compute_uv=False)
    tl = np.sqrt(_EPS) * float(sv[0]) if tol is None else tol
    return int(n - int(np.sum(sv > tl)))


def _match(stair: ComplexArray, ev: ComplexArray) -> list[complex | None]:
    """Each staircase mode's distinct eigenvalue of A, the closest pairs first (greedy)."""
    out: list[complex | None] = [None] * stair.size
    if stair.size == 0 or ev.size == 0:
        return out
    dist = np.abs(stair[:, None] - ev[None, :])
    used: set[int] = set()
    for flat in np.argsort(dist, axis=None, kind="stable"):
        i, j = divmod(int(flat), ev.size)
        if out[i] is None and j not in used:
            out[i] = complex(ev[j])
            used.add(j)
    return out


def _component_modes(
    Am: FloatArray, Cm: FloatArray, t: float | None
) -> tuple[list[complex], list[str], str]:
    """The PBH-confirmed unobservable modes of one coupling component, disagreements, and
    the staircase's unit-dependence warning text ("" if none)."""
    n = Am.shape[0]
    pieces = _decide(Am, Cm, None, False)
    units = _unit_dependence(pieces)
    stair = _report(pieces, n, None, False, Am, Cm, warn=False).unobservable_modes
    a_norm = scaled_norm2(Am)
    if t is None:
        # the same ranks in balanced coordinates: rank([λI - T^-1 A T; E C T]) for the
        # diagonal T of gebal and the outputs' rows E C scaled to the size of A, so the
        # relative tolerance sees both blocks whatever the units of states and outputs
        Cu = unit_rows(Cm)
        dsc = balancing(Am, Cu)
        Am = Am * (dsc[None, :] / dsc[:, None])
        a_norm = scaled_norm2(Am)
        Cm = unit_rows(Cu * dsc[None, :]) * (a_norm if a_norm > 0.0 else 1.0)
    out: list[complex] = []
    disagree: list[str] = []
    ev = np.linalg.eigvals(Am)
    ctol = np.sqrt(_EPS) * a_norm  # relative to the system's scale (unit of time)
    # the staircase's eigenvalues carry its own rounding (eps times the norm of the
    # unbalanced A: 1e-7 to 1e-3 relative after a change of state units of condition
    # 1e6-1e8),
    # the balanced A's are accurate: each staircase mode is matched to a distinct
    # eigenvalue of A, nearest first, and confirmed at either (docs/paper-notes.md O7)
    match = _match(stair, ev.astype(np.complex128))
    for lam, mu in zip(stair, match, strict=True):
        if _pbh_deficiency(Am, Cm, complex(lam), t) > 0:
            out.append(complex(lam))  # (a defective mode: A's eigenvalues spread, A22's not)
        elif mu is not None and _pbh_deficiency(Am, Cm, mu, t) > 0:
            out.append(mu)
        else:
            disagree.append(f"{complex(lam):.4g} (staircase: unobservable, PBH: observable)")
    groups: list[list[complex]] = []
    for lam in ev[np.lexsort((ev.imag, ev.real))]:
        for g in groups:
            if abs(lam - np.mean(g)) <= ctol:
                g.append(complex(lam))
                break
        else:
            groups.append([complex(lam)])
    for g in groups:
        lam = complex(np.mean(g))
        # an eigenvalue of a Jordan block of size d spreads by about eps^(1/d) (d at
        # most the number of staircase modes): within that of one it is that mode
        spread = 10.0 * _EPS ** (1.0 / max(stair.size, 1)) * max(a_norm, abs(lam))
        near = stair.size and float(np.min(np.abs(stair - lam))) <= max(
            max(ctol, np.sqrt(_EPS) * abs(lam)) * 1e4, spread)
        if near:
            continue
        d = _pbh_deficiency(Am, Cm, lam, t)
        if d > 0:
            out.extend([lam] * min(d, len(g)))
            disagree.append(f"{lam:.4g} (PBH: unobservable, staircase: observable)")
    return out, disagree, units


def pbh_unobservable_modes(
    A: ArrayLike | Any, C: ArrayLike | None = None, tol: float | None = None
) -> ComplexArray:
    """Unobservable modes, each checked by the PBH test ``rank([λI - A; C]) < n``.

    Two routes, so that the answer agrees with :func:`observability` and
    :func:`kalman_decomposition` and any disagreement is reported:

    * *which* eigenvalues: the PBH rank test, run at every eigenvalue of the staircase's
      unobservable block ``A22`` and at every eigenvalue of A (grouped when closer than
      ``sqrt(eps) * ||A||_2``). Testing at the ``A22`` eigenvalues finds defective
      modes whose computed eigenvalues of A spread by ``eps^(1/k)`` (a Jordan block of size
      k), where ``[λI - A; C]`` at the spread values is not numerically singular; an
      ``A22`` eigenvalue that fails is tried again at its own distinct eigenvalue of the
      balanced A (matched nearest first): after a change of state units the staircase's
      eigenvalues carry its rounding, up to 1e-3 relative at a condition of 1e8, and the
      matched eigenvalue is returned (docs/paper-notes.md O7).
    * *how many*: algebraic multiplicity, the number of ``A22`` eigenvalues the PBH test
      confirms (the geometric multiplicity, ``n - rank``, undercounts Jordan blocks).

    When an eigenvalue of A fails the PBH test but is no ``A22`` eigenvalue, or an ``A22``
    eigenvalue passes it, an :class:`~coopdiag.errors.ObservabilityWarning` names them; the
    PBH-failing eigenvalues are returned (the former with their geometric multiplicity).
    When the unbalanced staircase's decision depends on the state units (its rank differs
    in gebal's balanced coordinates, see :func:`observability`'s ``reliable``), a second
    :class:`~coopdiag.errors.ObservabilityWarning` says so (docs/paper-notes.md, O8).

    Parameters
    ----------
    A : array_like, shape (n, n), or control.StateSpace or LinearModel
        State matrix, or a system (then ``C`` is omitted).
    C : array_like, shape (p, n), optional
        Output matrix.
    tol : float, optional
        Absolute tolerance on the singular values of ``[λI - A; C]``. Default, per λ:
        ``sqrt(eps) * ||[λI - A; C']||_2`` with ``C'`` the rows of C each scaled to a
        largest entry ``||A||_2`` (the same rank; the outputs' units do not matter).
        Computed eigenvalues carry errors of order
        ``eps ||A|| kappa``, so an eps-level tolerance would miss genuine unobservable
        modes; modes observable only to a relative margin below ``sqrt(eps)`` are reported
        as unobservable. The staircase runs with its default tolerance.

    Returns
    -------
    ndarray of complex
        The unobservable eigenvalues with multiplicity, sorted by real then imaginary part
        (empty if observable).

    Raises
    ------
    DimensionError
        Bad shapes, non-finite entries, or a negative / non-finite ``tol``.
    """
    Am, Cm = as_ac(A, C)
    t = _check_tol(tol)
    n = Am.shape[0]
    if n == 0:
        return _sorted_modes(np.zeros(0))
    # A block diagonal over the coupling components, each output row seeing one of them:
    # [λI - A; C] is singular at λ exactly when a component's block is; identical
    # components (a team of equal robots) are tested once
    out: list[complex] = []
    disagree: list[str] = []
    units: list[str] = []
    seen: dict[tuple[Any, ...], tuple[list[complex], list[str], str]] = {}
    scale = 0.0  # ||A||_F over the components (the modes' rounding level)
    for S, rows in coupling_components(Am, Cm):
        A_s = np.ascontiguousarray(Am[np.ix_(S, S)])
        C_s = np.ascontiguousarray(Cm[np.ix_(rows, S)])
        key = (A_s.shape, C_s.shape, A_s.tobytes(), C_s.tobytes())
        if key not in seen:
            seen[key] = _component_modes(A_s, C_s, t)
            disagree.extend(seen[key][1])
            if seen[key][2]:
                units.append(f"the component of state {int(S[0])}: {seen[key][2]}")
        out.extend(seen[key][0])
        scale = float(np.hypot(scale, scaled_frobenius(A_s)))
    if disagree:
        warnings.warn(
            ObservabilityWarning(
                "pbh_unobservable_modes: the PBH test and the observability staircase "
                f"disagree on {', '.join(disagree)}; their tolerances differ (PBH: sqrt(eps) "
                "relative to ||[lam I - A; C]||, see tol; the staircase: observability's "
                "rank tolerance), so a mode observable only to a margin below sqrt(eps) is "
                "unobservable for PBH; PBH answer returned, observability(A, C) gives the "
                "staircase's rank, gap and reliability"
            ),
            stacklevel=2,
        )
    if units:
        warnings.warn(
            ObservabilityWarning(
                "pbh_unobservable_modes: the test starts from the unbalanced staircase, "
                f"whose decision depends on the state units in {len(units)} component(s); "
                f"{units[0]}"
            ),
            stacklevel=2,
        )
    return _sorted_modes(np.asarray(out, dtype=np.complex128), scale)
