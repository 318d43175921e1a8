"""Observability of a large-scale system: each subsystem alone, and the whole (section 3.1).

These lived as methods of :class:`coopdiag.models.LargeScaleSystem`; they are functions of
the analysis layer so that ``models`` never imports ``analysis`` (docs/architecture.md).
"""

from __future__ import annotations

from coopdiag.analysis.observability import ObservabilityReport, observability
from coopdiag.models.lss import LargeScaleSystem

__all__ = ["global_observability", "local_observability"]


def local_observability(
    system: LargeScaleSystem, tol: float | None = None
) -> list[ObservabilityReport]:
    """Observability of each subsystem ``(A_ii, C_ii)`` on its own (section 3.1).

    Parameters
    ----------
    system : LargeScaleSystem
    tol : float, optional
        Staircase tolerance passed to :func:`coopdiag.analysis.observability.observability`.

    Returns
    -------
    list of ObservabilityReport
        One per subsystem, in order.
    """
    out = []
    for i in range(system.n_subsystems):
        s = system.subsystem(i)
        out.append(observability(s.A, s.C, tol=tol))
    return out


def global_observability(
    system: LargeScaleSystem, tol: float | None = None, *, balance: bool = False
) -> ObservabilityReport:
    """Observability of the whole system (1), ``(A, C)`` with all couplings.

    Exact and linear in the number of members for teams: the states are split into the
    connected components of the coupling graph (i ~ j when ``A[i, j] != 0``,
    ``A[j, i] != 0`` or an output row sees both; a block-diagonal team splits at least
    member by member) and each component is decided by the orthogonal observability
    staircase at its own scale (dense per component); the ranks add. O and the powers of
    A are never formed. See :func:`coopdiag.analysis.observability.observability`.

    Parameters
    ----------
    system : LargeScaleSystem
    tol : float, optional
        Absolute tolerance of every staircase step (default: relative to each component's
        ``||C||_F`` and ``||A||_F``).
    balance : bool
        Balance each component by a diagonal similarity first (default False).

    Returns
    -------
    ObservabilityReport
        ``n_components`` says how many groups were decided separately.
    """
    return observability(system.A, system.C, tol=tol, balance=balance)
