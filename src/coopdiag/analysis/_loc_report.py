"""The result types of :func:`coopdiag.analysis.localizability.localizability`.

Importable from :mod:`coopdiag.analysis.localizability` too.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from coopdiag.analysis.paper_rule import PaperRuleReport

__all__ = ["FlipGroup", "LocalizabilityReport"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


@dataclass(frozen=True)
class FlipGroup:
    """A robot group that hangs on the rest of the network through its attachment nodes.

    Attributes
    ----------
    robots : tuple of int
        The group's robots (0-based among robots).
    attachment : tuple of int
        The nodes (into ``[anchors..., robots...]``) outside the group that it ranges to.
    margin : float
        Collinearity margin of the attachment at the positions (0 for 2 nodes).
    gap : float or None
        With ``sigma``: chi-square cost of the group's reflection across the attachment's
        best-fit line, refined (module notes; ``inf``: it refines back onto the positions).
    exact : bool
        The reflection preserves every range: 2 attachment nodes, or collinear ones
        (margin at most ``COLLINEAR_RTOL``).
    near_degenerate : bool
        Not exact, but the margin is below ``NEAR_COLLINEAR`` or the gap below
        ``MIRROR_GAP_MIN``.
    """

    robots: tuple[int, ...]
    attachment: tuple[int, ...]
    margin: float
    gap: float | None
    exact: bool
    near_degenerate: bool


@dataclass(frozen=True)
class LocalizabilityReport:
    """Result of :func:`localizability`.

    Attributes
    ----------
    paper_rule : PaperRuleReport
        Algorithm 1 as printed (the paper's rule, labelled as such).
    n_unknowns : int
        2 per robot.
    n_equations : int
        Number of range equations (rows of ``pairs``).
    jacobian_rank : int
        Rank of the range Jacobian (tolerance in ``rank_tol``).
    rank_tol : float
        Singular-value tolerance used for ``jacobian_rank``.
    singular_values : ndarray
        Singular values of the range Jacobian, descending.
    locally_unique : bool
        ``jacobian_rank == n_unknowns``.
    globally_unique : bool or None
        Generic global rigidity of the anchored network (see module notes); None when the
        graph is too large for the dense test, or the group-flip search was incomplete
        (a reason says so).
    generic_positions : bool
        True when the rank was evaluated at generic (seeded random) positions.
    unlocalizable : tuple of (int, str)
        Robots whose position is not determined, with the reason.
    ambiguous : tuple of int
        Robots with an exact discrete ambiguity (a mirror image that preserves every
        range): ranges to only 2 nodes, partners collinear at the positions, or member of a
        group attached through 2 nodes or 3 collinear ones (module notes).
    reasons : tuple of str
        Human-readable explanation of every conclusion.
    anchor_margin : float
        Collinearity margin of the anchors (:func:`coopdiag.analysis.flips.collinearity_margin`:
        second over first singular value of the centred anchor matrix; 0: collinear).
    partner_margin : tuple of float
        Per robot, the same margin of its distinct range partners (anchors and robots, the
        robots at ``positions`` or the generic ones); 0 with fewer than 3 partners.
    mirror_gap : float or None
        With ``sigma``: the chi-square cost of the whole team's reflection across the
        anchors' best-fit line, refined (every robot free; module notes; ``inf``: same
        solution). The bare reflection's cost when not locally unique or anchors collinear.
    partner_gap : tuple of float or None
        With ``sigma``: per robot, the chi-square cost of reflecting that robot alone
        across its partners' best-fit line, refined (the others in place; ``inf``: it
        refines back onto its position); NaN for an unlocalizable robot. None without
        ``sigma``.
    groups : tuple of FlipGroup
        Robot groups (2 or more robots) attached to the rest through 2 or 3 nodes, or
        through 4 or more nearly collinear ones (margin <= 0.25), each with its
        attachment's margin and, with ``sigma``, its refined reflection's gap.
    near_degenerate_robots : tuple of int
        Robots whose mirror *nearly* fits (not exactly: those are in ``ambiguous``): their
        partners, or the attachment of a group they belong to, have a margin in
        ``(COLLINEAR_RTOL, NEAR_COLLINEAR)``, or (with ``sigma``) the reflection's gap is
        below ``MIRROR_GAP_MIN = 2 log(999)`` (13.8).
    near_degenerate : bool
        The anchors are near collinear (margin below :data:`NEAR_COLLINEAR`, or with sigma
        ``mirror_gap`` below :data:`MIRROR_GAP_MIN`) or ``near_degenerate_robots`` is not
        empty: ``globally_unique`` is then False.
    """

    paper_rule: PaperRuleReport
    n_unknowns: int
    n_equations: int
    jacobian_rank: int
    rank_tol: float
    singular_values: FloatArray = field(repr=False)
    locally_unique: bool
    globally_unique: bool | None
    generic_positions: bool
    unlocalizable: tuple[tuple[int, str], ...]
    ambiguous: tuple[int, ...]
    reasons: tuple[str, ...]
    anchor_margin: float = float("nan")
    partner_margin: tuple[float, ...] = ()
    mirror_gap: float | None = None
    near_degenerate: bool = False
    partner_gap: tuple[float, ...] | None = None
    groups: tuple[FlipGroup, ...] = ()
    near_degenerate_robots: tuple[int, ...] = ()
